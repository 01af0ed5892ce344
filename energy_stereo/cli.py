"""The ``energy-stereo`` command line. It owns the terminal: tables, progress and one-line errors.

Every subcommand validates its input before computing, computes everything in memory and only
then writes its files atomically, so a failure never leaves a partial output.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from ._text import table as _table
from .errors import EnergyStereoError, InputError

PROG = "energy-stereo"
_SOLVE_DEFAULTS: dict[str, Any] = {}


# --- helpers --------------------------------------------------------------------------------
def _parse_options(pairs: Sequence[str], flag: str = "--option") -> dict[str, Any]:
    """``KEY=VALUE`` pairs to a dict; values are JSON where they parse, strings otherwise."""
    options: dict[str, Any] = {}
    for pair in pairs:
        if "=" not in pair:
            raise InputError(f"{flag} takes KEY=VALUE, got {pair!r}")
        key, raw = pair.split("=", 1)
        try:
            options[key] = json.loads(raw)
        except json.JSONDecodeError:
            options[key] = raw
    return options


def _check_output(path: Path, suffixes: Sequence[str], what: str) -> None:
    if path.suffix.lower() not in suffixes:
        raise InputError(f"{what} {path} must end in {', '.join(suffixes)}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {path}: folder {folder} does not exist")


class _Progress:
    """A one-line progress display on a terminal (stderr); silent in pipes unless verbose."""

    def __init__(self, label: str, verbose: bool) -> None:
        self.label = label
        self.tty = sys.stderr.isatty()
        self.verbose = verbose

    def __call__(self, info) -> None:
        bound = "" if info.bound is None else f"  bound {info.bound:.6g}"
        text = (
            f"{self.label}: iteration {info.iteration}  energy {info.energy.total}{bound}  "
            f"{info.seconds:.2f}s"
        )
        if self.verbose:
            print(text, file=sys.stderr)
        elif self.tty:
            print("\r" + text[:120].ljust(120), end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.tty and not self.verbose:
            print("\r" + " " * 120 + "\r", end="", file=sys.stderr, flush=True)


# --- solve ----------------------------------------------------------------------------------
def _add_energy_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("energy")
    g.add_argument("--max-disparity", type=int, help="largest disparity (labels min..max)")
    g.add_argument("--min-disparity", type=int, default=0, help="smallest disparity (default 0)")
    g.add_argument("--labels", type=int, help="number of labels instead of --max-disparity")
    g.add_argument(
        "--cost",
        default="bt",
        choices=["absolute", "squared", "bt", "bt_squared"],
        help="pixel matching cost (default bt: Birchfield-Tomasi)",
    )
    g.add_argument("--truncation", type=float, help="cap of the pixel cost")
    g.add_argument("--window", type=int, default=1, help="odd window size of cost aggregation (default 1)")
    g.add_argument(
        "--smoothness",
        default="truncated_linear",
        choices=["potts", "linear", "truncated_linear", "quadratic", "truncated_quadratic"],
        help="pairwise term V (default truncated_linear)",
    )
    g.add_argument("--vmax", type=float, default=2, help="truncation of V (default 2)")
    g.add_argument("--lambda", dest="lam", type=float, default=20, help="smoothness weight (default 20)")
    g.add_argument("--neighborhood", type=int, default=4, choices=[4, 8], help="grid connectivity")
    g.add_argument("--gradient-threshold", type=float, help="gradient cue threshold g (Middlebury)")
    g.add_argument("--gradient-penalty", type=float, default=2, help="gradient cue weight p (default 2)")


def _stereo_problem(args: argparse.Namespace, left: np.ndarray, right: np.ndarray):
    from .stereo import stereo_problem

    if args.max_disparity is None and args.labels is None:
        raise InputError("give the disparity range: --max-disparity N or --labels N")
    if args.max_disparity is not None and args.labels is not None:
        raise InputError("give only one of --max-disparity and --labels")
    lam = int(args.lam) if float(args.lam).is_integer() else args.lam
    vmax = int(args.vmax) if float(args.vmax).is_integer() else args.vmax
    truncation = args.truncation
    if truncation is not None and float(truncation).is_integer():
        truncation = int(truncation)
    return stereo_problem(
        left,
        right,
        dmin=args.min_disparity,
        dmax=args.max_disparity,
        n_labels=args.labels,
        metric=args.cost,
        truncation=truncation,
        window=args.window,
        smoothness=args.smoothness,
        vmax=vmax,
        lam=lam,
        neighborhood=args.neighborhood,
        gradient_threshold=args.gradient_threshold,
        gradient_penalty=args.gradient_penalty,
    )


#: Options of ``solve`` that shape the energy; the default pipeline builds its own.
_ENERGY_OPTIONS = ("cost", "truncation", "window", "smoothness", "vmax", "lam", "neighborhood",
                   "gradient_threshold", "gradient_penalty", "max_iter", "time_limit", "option")  # fmt: skip


def _solve_pipeline(args: argparse.Namespace, out: Path, vis: Path) -> int:
    """``solve`` without ``--method``: the default stereo pipeline (:func:`compute_disparity`)."""
    import time

    from . import __version__
    from .io import atomic_write_bytes, read_image, write_disparity, write_image
    from .stereo import compute_disparity
    from .visualize import colorize_disparity

    given = [name for name in _ENERGY_OPTIONS if getattr(args, name) != _SOLVE_DEFAULTS[name]]
    if given:
        flags = ", ".join("--" + ("lambda" if n == "lam" else n.replace("_", "-")) for n in given)
        raise InputError(
            f"{flags} shape an energy: pick its solver with --method (the default pipeline has none)"
        )
    if args.max_disparity is None and args.labels is None:
        raise InputError("give the disparity range: --max-disparity N or --labels N")
    if args.max_disparity is not None and args.labels is not None:
        raise InputError("give only one of --max-disparity and --labels")
    from .costs import disparity_range

    dmax = int(disparity_range(args.min_disparity, args.max_disparity, args.labels)[-1])
    left, right = read_image(args.left), read_image(args.right)
    options = {"paths": args.paths, "fill": not args.no_fill}
    start = time.perf_counter()
    disparity = compute_disparity(
        left, right, max_disparity=dmax, min_disparity=args.min_disparity, **options
    )
    seconds = time.perf_counter() - start
    picture = colorize_disparity(disparity, args.min_disparity, dmax)
    invalid = float(np.mean(~np.isfinite(disparity)))
    write_disparity(out, disparity)
    write_image(vis, picture)
    if args.json:
        record = {
            "method": "pipeline",
            "min_disparity": args.min_disparity,
            "max_disparity": dmax,
            "options": options,
            "seconds": seconds,
            "invalid_fraction": invalid,
            "versions": {"energy_stereo": __version__},
        }
        atomic_write_bytes(args.json, json.dumps(record, indent=2).encode())
    print(
        f"pipeline (AD-Census + SGM {args.paths} paths + checks): {seconds:.2f}s, "
        f"{100 * invalid:.1f}% invalid"
    )
    kind = (
        "float pixels, inf = invalid"
        if out.suffix.lower() == ".pfm"
        else "16-bit, disparity x 256, 0 = invalid"
    )
    print(f"wrote {out} ({kind}) and {vis}")
    return 0


def cmd_solve(args: argparse.Namespace) -> int:
    from solvers import get_solver, solve

    from .io import atomic_write_bytes, read_image, write_disparity, write_image
    from .visualize import colorize_disparity

    out = Path(args.output)
    _check_output(out, (".pfm", ".png"), "output")
    vis = Path(args.vis) if args.vis else out.with_name(out.stem + "-vis.png")
    _check_output(vis, (".png",), "visualisation")
    if args.json:
        _check_output(Path(args.json), (".json",), "result file")
    if args.method in (None, "pipeline"):
        return _solve_pipeline(args, out, vis)
    if args.paths != 8 or args.no_fill:
        raise InputError("--paths and --no-fill belong to the default pipeline, not to --method solvers")
    method = args.method
    get_solver(method)
    options = _parse_options(args.option)
    left, right = read_image(args.left), read_image(args.right)
    problem = _stereo_problem(args, left, right)
    progress = _Progress(method, args.verbose)
    try:
        result = solve(
            problem, method, max_iter=args.max_iter, time_limit=args.time_limit, callback=progress, **options
        )
    finally:
        progress.close()
    disparity = problem.to_disparity(result.labels)
    picture = colorize_disparity(disparity, problem.label_values[0], problem.label_values[-1])
    # everything is computed: now write, each file atomically
    write_disparity(out, disparity)
    write_image(vis, picture)
    if args.json:
        atomic_write_bytes(args.json, result.to_json(include_labels=False).encode())
    e = result.energy
    print(
        f"{method}: energy {e.total} (data {e.data} + smoothness {e.smoothness}), "
        f"{result.iterations} iterations, {result.seconds:.2f}s, {result.status}"
    )
    if result.message:
        print(f"note: {result.message}")
    kind = "float pixels" if out.suffix.lower() == ".pfm" else "16-bit, disparity x 256"
    print(f"wrote {out} ({kind}) and {vis}")
    return 0


# --- evaluate -------------------------------------------------------------------------------
def cmd_evaluate(args: argparse.Namespace) -> int:
    from .data import compute_masks, load_middlebury
    from .evaluation import score_disparity
    from .io import read_disparity, read_image

    disparity = read_disparity(args.disparity, scale=args.disp_scale)
    if args.scene:
        scene = load_middlebury(args.scene)
        gt, masks = scene.gt, dict(scene.masks)
    elif args.gt:
        gt = read_disparity(args.gt, scale=args.gt_scale)
        masks = {}
        for spec in args.mask:
            if "=" not in spec:
                raise InputError(f"--mask takes NAME=PATH, got {spec!r}")
            name, path = spec.split("=", 1)
            masks[name] = read_image(path) == 255
        if not masks:
            gt_right = read_disparity(args.gt_right, scale=args.gt_scale) if args.gt_right else None
            masks = compute_masks(gt, gt_right)
    else:
        raise InputError(
            "give the ground truth: --gt PATH (with --gt-scale for integer images) or --scene NAME"
        )
    scores = score_disparity(
        disparity, gt, masks, thresholds=args.thresholds, exclude_invalid=args.exclude_invalid
    )
    if args.json:
        print(json.dumps(scores.to_dict(), indent=2))
    else:
        print(scores.table())
    return 0


# --- demo -----------------------------------------------------------------------------------
def cmd_demo(args: argparse.Namespace) -> int:
    from solvers import available, solve

    from .evaluation import score_disparity
    from .io import write_disparity, write_image
    from .stereo import stereo_problem
    from .synthetic import planar_scene, random_dot_stereogram
    from .visualize import colorize_disparity

    outdir = Path(args.output) if args.output else None
    if outdir is not None and outdir.exists() and not outdir.is_dir():
        raise InputError(f"{outdir} exists and is not a folder")
    scenes = [
        planar_scene((120, 160), n_labels=20, seed=args.seed),
        random_dot_stereogram((96, 128), n_labels=16, seed=args.seed),
    ]
    methods = [m for m in ("wta", "dp", "icm", "expansion", "swap", "bp", "trws", "sgm") if m in available()]
    rows = [["scene", "method", "energy", "bound", "seconds", "bad>1 nonocc %", "all %", "disc %"]]
    pictures: dict[str, np.ndarray] = {}
    disparities: dict[str, np.ndarray] = {}
    for scene in scenes:
        problem = stereo_problem(
            scene.left,
            scene.right,
            n_labels=scene.n_labels,
            metric="bt",
            window=3 if scene.left.ndim == 2 else 1,
            smoothness="truncated_linear",
            vmax=2,
            lam=20 if scene.left.ndim == 3 else 400,
        )
        for method in methods:
            result = solve(problem, method, time_limit=args.time_limit)
            disp = problem.to_disparity(result.labels)
            s = score_disparity(disp, scene.gt, scene.masks)
            rows.append(
                [
                    scene.name,
                    method,
                    str(result.energy.total),
                    "-" if result.lower_bound is None else f"{result.lower_bound:.0f}",
                    f"{result.seconds:.2f}",
                    f"{s.bad('nonocc'):.2f}",
                    f"{s.bad('all'):.2f}",
                    f"{s.bad('disc'):.2f}",
                ]
            )
            pictures[f"{scene.name}-{method}.png"] = colorize_disparity(disp, 0, scene.n_labels - 1)
            disparities[f"{scene.name}-{method}.pfm"] = disp
        pictures[f"{scene.name}-left.png"] = scene.left
        pictures[f"{scene.name}-right.png"] = scene.right
        pictures[f"{scene.name}-truth.png"] = colorize_disparity(scene.gt, 0, scene.n_labels - 1)
    print("energy-stereo demo: built-in synthetic scenes with exact ground truth\n")
    print(_table(rows))
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
        for name, image in pictures.items():
            write_image(outdir / name, image)
        for name, disp in disparities.items():
            write_disparity(outdir / name, disp)
        print(f"\nwrote {len(pictures) + len(disparities)} files to {outdir}")
    return 0


# --- datasets -------------------------------------------------------------------------------
def cmd_datasets(args: argparse.Namespace) -> int:
    from .data import MIDDLEBURY_SETS, find_data_root, list_middlebury

    root = find_data_root()
    if root is None:
        print("no Middlebury data found; set ENERGY_STEREO_DATA to the folder holding the sets")
        return 1
    rows = [["name", "folder", "labels", "gt scale"]]
    for name in list_middlebury(root):
        info = MIDDLEBURY_SETS[name]
        rows.append([name, info.folder, str(info.n_labels or "calib"), f"{info.scale:g}"])
    print(f"Middlebury data at {root}\n")
    print(_table(rows))
    return 0


# --- parser ---------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Stereo matching as energy minimisation: solve, score, compare.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "solve",
        help="compute a disparity map from a rectified pair",
        description="Compute the disparity of a rectified pair: by default with the stereo pipeline "
        "(what the library does best in seconds); with --method, by minimising an energy built from "
        "the energy options.",
    )
    p.add_argument("left", help="left image (PNG, PGM/PPM, ...)")
    p.add_argument("right", help="right image")
    p.add_argument(
        "-o", "--output", required=True, help="disparity map: .pfm (float pixels) or .png (16-bit, x256)"
    )
    p.add_argument("--vis", help="colour visualisation PNG (default OUTPUT-vis.png)")
    p.add_argument("--json", help="write the result record (energies, history, options) as JSON")
    p.add_argument(
        "-m",
        "--method",
        help="energy solver (see `energy-stereo methods`); default: the stereo pipeline "
        "(AD-Census costs, 8-path SGM, left-right check, filling, weighted median)",
    )
    p.add_argument("--paths", type=int, default=8, choices=[4, 8, 16], help="pipeline: SGM paths (default 8)")
    p.add_argument(
        "--no-fill", action="store_true", help="pipeline: leave pixels failing the checks invalid (inf)"
    )
    p.add_argument("--max-iter", type=int, help="maximum iterations of the solver")
    p.add_argument("--time-limit", type=float, help="seconds after which the solver stops")
    p.add_argument(
        "--option", action="append", default=[], metavar="KEY=VALUE", help="solver option (repeatable)"
    )
    p.add_argument("-v", "--verbose", action="store_true", help="print every iteration")
    _add_energy_args(p)
    p.set_defaults(func=cmd_solve)
    _SOLVE_DEFAULTS.update({name: p.get_default(name) for name in _ENERGY_OPTIONS})

    p = sub.add_parser(
        "evaluate",
        help="score a disparity map against ground truth",
        description="Bad-pixel rates (nonocc / all / disc), MAE and RMS.",
    )
    p.add_argument("disparity", help="disparity map (.pfm, or an integer image with --disp-scale)")
    p.add_argument(
        "--disp-scale", type=float, help="stored = disparity x scale, for integer images (e.g. 256)"
    )
    p.add_argument("--gt", help="ground-truth disparity map")
    p.add_argument("--gt-scale", type=float, help="scale of an integer ground truth (e.g. 16 for tsukuba)")
    p.add_argument("--gt-right", help="right-view ground truth, to compute occlusion masks")
    p.add_argument(
        "--mask",
        action="append",
        default=[],
        metavar="NAME=PATH",
        help="evaluation region (255 = in), e.g. nonocc=nonocc.png (repeatable)",
    )
    p.add_argument("--scene", help="a Middlebury set by name instead of --gt (e.g. tsukuba)")
    p.add_argument("--thresholds", type=float, nargs="+", default=[0.5, 1.0, 2.0, 4.0])
    p.add_argument("--exclude-invalid", action="store_true", help="leave invalid pixels out of the rates")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser(
        "demo",
        help="run the solvers on built-in synthetic scenes",
        description="Solve and score built-in synthetic scenes with exact ground truth.",
    )
    p.add_argument("-o", "--output", help="folder for disparity maps and pictures")
    p.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    p.add_argument("--time-limit", type=float, default=60.0, help="seconds per solver (default 60)")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("methods", help="list the solvers and their options")
    p.set_defaults(func=cmd_methods)

    p = sub.add_parser("datasets", help="list the Middlebury sets found")
    p.set_defaults(func=cmd_datasets)

    from .cli_compare import add_parser as add_compare
    from .cli_geometry import add_parsers

    add_parsers(sub)
    add_compare(sub)

    p = sub.add_parser("bench", help="shipped benchmarks against peers (try: bench graphcut)", add_help=False)
    p.add_argument("args", nargs=argparse.REMAINDER)
    p.set_defaults(func=cmd_bench)
    return parser


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import main as bench_main

    return bench_main(args.args)


def cmd_methods(args: argparse.Namespace) -> int:
    from solvers import available, get_solver

    rows = [["method", "options", "summary"]]
    for name in available():
        spec = get_solver(name)
        opts = ", ".join(f"{k}={v!r}" for k, v in spec.options.items()) or "-"
        rows.append([name, opts, spec.summary])
    print(_table(rows))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    start = time.perf_counter()
    try:
        code = args.func(args)
    except EnergyStereoError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    if getattr(args, "verbose", False):
        print(f"done in {time.perf_counter() - start:.2f}s", file=sys.stderr)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
