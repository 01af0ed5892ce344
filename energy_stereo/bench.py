"""Shipped benchmarks: our solvers beside their peers, measured in the same run.

``energy-stereo bench graphcut`` (or ``python -m energy_stereo.bench graphcut``) runs expansion
and swap on the mrf2008 energies together with the peers that are installed: GCO v3 through the
``gco`` package (the ``bench`` extra) and PyMaxflow's ``fastmin`` (unweighted grids only, so it
runs on the unweighted version of each energy, beside our expansion on that same energy). Every
energy in the table is recomputed by :func:`energy_stereo.evaluate`; times are wall-clock seconds
of the solve call on this machine, meaningful only as ratios within one run.

The functions return plain records; :func:`main` prints the table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._text import number, table
from .bench_stereo import STEREO_METHODS, StereoRow, bench_stereo, format_stereo_rows
from .energy import Problem, evaluate
from .errors import InputError

__all__ = ["BenchRow", "MessageRow", "StereoRow", "bench_graphcut", "bench_messages", "bench_stereo", "main"]


@dataclass
class BenchRow:
    """One measured run."""

    energy_name: str
    method: str
    implementation: str
    energy: int | float | None
    seconds: float | None
    moves: int | None = None
    cycles: int | None = None
    status: str = "ok"
    note: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    ratio: float | None = None  # seconds / peer seconds (GCO), same energy and method
    seconds_to_peer_energy: float | None = None  # our time to first reach the peer's final energy
    ratio_at_peer_energy: float | None = None


def _timed(fn: Callable[[], Any]) -> tuple[Any, float]:
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def _gco_run(problem: Problem, method: str) -> tuple[np.ndarray, float]:
    """GCO v3 (``gco`` 2.0.2) on a weighted 4-connected grid problem; returns labels, seconds."""
    import gco

    height, width = problem.shape
    n_labels = problem.n_labels
    unary = problem.unary_flat().astype(np.float64)
    smooth = (problem.V * problem.lam).astype(np.float64)
    horizontal = np.zeros((height, width))
    vertical = np.zeros((height, width))
    horizontal[:, :-1] = problem.weights[0]
    vertical[:-1, :] = problem.weights[1]

    def run():
        graph = gco.GCOGridGraph(width, height, n_labels)
        graph.set_data_cost(unary)
        graph.set_smooth_cost(smooth, vertical, horizontal)
        graph.random_label_order = False
        (graph.expansion if method == "expansion" else graph.swap)(-1)
        return graph

    graph, seconds = _timed(run)
    labels = np.fromiter((graph.get_label(i) for i in range(height * width)), dtype=np.int64)
    return labels.reshape(height, width), seconds


def _fastmin_run(problem: Problem, method: str) -> tuple[np.ndarray, float]:
    from maxflow import fastmin

    unary = problem.unary.astype(np.float64)
    binary = (problem.V * problem.lam).astype(np.float64)
    labels = np.zeros(problem.shape, dtype=np.int64)
    fn = fastmin.aexpansion_grid if method == "expansion" else fastmin.abswap_grid
    _, seconds = _timed(lambda: fn(unary, binary, labels=labels))
    return labels, seconds


def _has(module: str) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def _time_to_reach(history, target: float) -> float | None:
    for point in history:
        if point.energy <= target:
            return point.seconds
    return None


def _median(values: Sequence[float]) -> float:
    return float(np.median(np.asarray(values, dtype=np.float64)))


def _warm_up(method: str, **options: Any) -> None:
    """Compile (or load from numba's cache) our kernels on a tiny integer problem."""
    from solvers import solve

    from .energy import Smoothness

    tiny = Problem(
        np.arange(16, dtype=np.int32).reshape(2, 2, 4),
        Smoothness.potts(),
        1,
        weights=[np.ones((2, 1), np.int64), np.ones((1, 2), np.int64)],
    )
    solve(tiny, method, **options)


def bench_graphcut(
    names: Sequence[str] = ("tsukuba", "venus", "teddy"),
    *,
    methods: Sequence[str] = ("expansion", "swap"),
    peers: bool = True,
    unweighted: bool = True,
    repeat: int = 1,
    root: Path | str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[BenchRow]:
    """Run our graph cuts and the installed peers on the mrf2008 energies, in one process.

    Our solvers run from the all-zero start with the fixed label order twice: with their default
    full cycles, and with ``schedule="adaptive"`` (GCO's adaptive cycles; with the same tie rule
    they reproduce GCO's result to the unit, so that pair is timed at exactly equal energy). GCO
    runs with a fixed label order from its default all-zero start. With ``repeat > 1`` the runs
    are interleaved and each row reports the median time. Our kernels are compiled (or loaded
    from numba's cache) before any timing. PyMaxflow's ``fastmin`` cannot weight edges, so with
    ``unweighted`` it runs on the energy without its gradient weights, beside our expansion on
    that same energy.
    """
    from solvers import solve

    from .benchmarks import mrf2008

    if repeat < 1:
        raise InputError(f"repeat must be >= 1, got {repeat}")
    say = progress or (lambda _msg: None)
    rows: list[BenchRow] = []
    has_gco = peers and _has("gco")
    for method in methods:
        _warm_up(method)
    ours_configs = (("energy-stereo", {}), ("energy-stereo adaptive", {"schedule": "adaptive"}))
    for name in names:
        problem = mrf2008(name, root)
        for method in methods:
            runs: dict[str, list] = {label: [] for label, _ in ours_configs}

            gco_runs: list = []
            gco_error = None
            configs = ours_configs if method == "expansion" else ours_configs[:1]
            for k in range(repeat):
                for label, options in configs:
                    say(f"{name}: {method} ({label}) {k + 1}/{repeat}")
                    runs[label].append(solve(problem, method, **options))
                if has_gco and gco_error is None:
                    say(f"{name}: {method} (GCO) {k + 1}/{repeat}")
                    try:
                        gco_runs.append(_gco_run(problem, method))
                    except Exception as exc:  # GCO refuses non-regular energies (venus expansion)
                        gco_error = str(exc).splitlines()[0][:120]
            peer_energy = evaluate(problem, gco_runs[0][0]).total if gco_runs else None
            peer_seconds = _median([sec for _, sec in gco_runs]) if gco_runs else None
            for label, _ in configs:
                results = runs[label]
                first = results[0]
                row = BenchRow(
                    name,
                    method,
                    label,
                    first.energy.total,
                    _median([r.seconds for r in results]),
                    moves=first.info.get("moves"),
                    cycles=first.iterations,
                    status=first.status,
                    note=first.message,
                    extra={
                        key: _median([r.info[key] for r in results])
                        for key in first.info
                        if key.endswith("seconds")
                    },
                )
                if peer_seconds:
                    row.ratio = row.seconds / peer_seconds
                    reach = [_time_to_reach(r.history, peer_energy) for r in results]
                    if all(t is not None for t in reach):
                        row.seconds_to_peer_energy = _median(reach)
                        row.ratio_at_peer_energy = row.seconds_to_peer_energy / peer_seconds
                rows.append(row)
            if gco_error is not None:
                rows.append(
                    BenchRow(name, method, "GCO 3 (gco 2.0.2)", None, None, status="refused", note=gco_error)
                )
            elif gco_runs:
                rows.append(
                    BenchRow(
                        name,
                        method,
                        "GCO 3 (gco 2.0.2)",
                        peer_energy,
                        peer_seconds,
                        extra={"runs": len(gco_runs)},
                    )
                )
            if peers and unweighted and method == "expansion" and problem.is_weighted:
                plain = Problem(problem.unary, problem.smoothness, problem.lam, info={"unweighted": name})
                say(f"{name} (unweighted): expansion")
                ours_plain = solve(plain, "expansion")
                labels, seconds = _fastmin_run(plain, method)
                rows.append(
                    BenchRow(
                        f"{name} (unweighted)",
                        method,
                        "energy-stereo",
                        ours_plain.energy.total,
                        ours_plain.seconds,
                        moves=ours_plain.info.get("moves"),
                        cycles=ours_plain.iterations,
                        status=ours_plain.status,
                        ratio=ours_plain.seconds / seconds,
                    )
                )
                rows.append(
                    BenchRow(
                        f"{name} (unweighted)",
                        method,
                        "PyMaxflow fastmin",
                        evaluate(plain, labels).total,
                        seconds,
                        note="no per-edge weights: run on the unweighted energy",
                    )
                )
    return rows


#: The message-passing runs of ``bench messages``: label -> (method, options, library solver).
MESSAGE_RUNS: dict[str, tuple[str, dict[str, Any], str]] = {
    "trws": ("trws", {}, "trw-s"),
    "bp-m": ("bp", {"variant": "M"}, "bp-m"),
    "bp-s": ("bp", {"variant": "S"}, "bp-s"),
}


@dataclass
class MessageRow:
    """One message-passing run of ``bench messages``."""

    energy_name: str
    method: str
    energy: int | float
    bound: float | None  # this run's lower bound (TRW-S)
    best_bound: float | None  # the best bound of all runs on this energy
    gap: float | None  # energy / best_bound - 1
    iterations: int
    seconds: float
    seconds_per_iteration: float
    seconds_to_1pct: float | None  # first time the energy was within 1 % of best_bound
    seconds_to_01pct: float | None  # ... within 0.1 %
    status: str
    library_energy: int | None = None
    library_bound: float | None = None
    library_seconds: float | None = None
    ratio_to_library: float | None = None  # seconds / library seconds (reference machine)
    profile: dict[str, float] = field(default_factory=dict)  # share of time per phase
    bad: dict[str, float] = field(default_factory=dict)  # bad-pixel % (> 1 px) per region
    extra: dict[str, Any] = field(default_factory=dict)


def _time_within(history, bound: float | None, fraction: float) -> float | None:
    if bound is None or bound <= 0:
        return None
    return _time_to_reach(history, bound * (1.0 + fraction))


def bench_messages(
    names: Sequence[str] = ("tsukuba", "venus", "teddy"),
    *,
    methods: Sequence[str] = ("trws", "bp-m", "bp-s"),
    iterations: int = 500,
    repeat: int = 1,
    root: Path | str | None = None,
    progress: Callable[[str], None] | None = None,
    peers: bool = True,
) -> list[MessageRow]:
    """Run TRW-S, BP-M and BP-S for ``iterations`` iterations on the mrf2008 energies.

    Each row gives the energy reached, TRW-S's bound and the gap to the best bound of the run,
    seconds (median of ``repeat`` interleaved runs), seconds per iteration, the time to come
    within 1 % and 0.1 % of the best bound, the share of time in message passes, decoding and
    evaluation, the bad-pixel % (error > 1 px) per region against the ground truth, and beside
    them the Middlebury library's figures. No peer of these solvers is
    installable, so ``ratio_to_library`` compares with the library's times measured on the
    project's 2-core reference machine (``shared/benchmarks.md``), not in this run: read it as
    indicative. ``peers`` is accepted for a uniform interface and ignored.
    """
    from solvers import solve

    from .benchmarks import MRF2008_LIBRARY, mrf2008_problem, mrf2008_scene
    from .evaluation import score_disparity

    del peers
    if repeat < 1:
        raise InputError(f"repeat must be >= 1, got {repeat}")
    if iterations < 1:
        raise InputError(f"iterations must be >= 1, got {iterations}")
    unknown = [m for m in methods if m not in MESSAGE_RUNS]
    if unknown:
        raise InputError(f"unknown method(s) {', '.join(unknown)}; valid: {', '.join(MESSAGE_RUNS)}")
    say = progress or (lambda _msg: None)
    for method, options, _ in MESSAGE_RUNS.values():
        _warm_up(method, **options)
    rows: list[MessageRow] = []
    for name in names:
        scene = mrf2008_scene(name, root)
        problem = mrf2008_problem(scene, name)
        runs: dict[str, list] = {m: [] for m in methods}
        for k in range(repeat):
            for label in methods:
                method, options, _ = MESSAGE_RUNS[label]
                say(f"{name}: {label} {k + 1}/{repeat}")
                runs[label].append(solve(problem, method, max_iter=iterations, **options))
        bounds = [r.lower_bound for rs in runs.values() for r in rs if r.lower_bound is not None]
        best_bound = max(bounds) if bounds else None
        for label in methods:
            results = runs[label]
            first = results[0]
            seconds = _median([r.seconds for r in results])
            phases = ("pass_seconds", "decode_seconds", "evaluate_seconds")
            spent = {p: _median([r.info[p] for r in results]) for p in phases}
            library = MRF2008_LIBRARY.get((name, MESSAGE_RUNS[label][2]))
            scores = score_disparity(problem.to_disparity(first.labels), scene.gt, scene.masks)
            rows.append(
                MessageRow(
                    name,
                    label,
                    first.energy.total,
                    first.lower_bound,
                    best_bound,
                    None if not best_bound else float(first.energy.total) / best_bound - 1.0,
                    first.iterations,
                    seconds,
                    seconds / max(first.iterations, 1),
                    _median_or_none([_time_within(r.history, best_bound, 0.01) for r in results]),
                    _median_or_none([_time_within(r.history, best_bound, 0.001) for r in results]),
                    first.status,
                    library_energy=library.energy if library else None,
                    library_bound=library.bound if library else None,
                    library_seconds=library.seconds if library else None,
                    ratio_to_library=seconds / library.seconds if library and library.seconds else None,
                    profile={p.removesuffix("_seconds"): spent[p] / seconds for p in phases},
                    bad={region: scores.bad(region) for region in scores.regions},
                    extra={key: first.info[key] for key in ("best_iteration", "schedule")},
                )
            )
    return rows


def _median_or_none(values: Sequence[float | None]) -> float | None:
    return None if any(v is None for v in values) else _median(values)  # type: ignore[arg-type]


def format_message_rows(rows: Sequence[MessageRow]) -> str:
    """``bench messages`` as a plain-text table."""
    head = [
        "energy",
        "method",
        "energy",
        "bound",
        "gap %",
        "iter",
        "seconds",
        "s/iter",
        "s to 1%",
        "s to 0.1%",
        "pass/decode/eval %",
        "bad % nonocc/all/disc",
        "library E",
        "library s",
        "ratio",
        "status",
    ]
    body = []
    for r in rows:
        shares = "/".join(f"{100 * r.profile[p]:.0f}" for p in ("pass", "decode", "evaluate"))
        body.append(
            [
                r.energy_name,
                r.method,
                f"{r.energy:,}",
                number(r.bound, ",.1f"),
                number(None if r.gap is None else 100 * r.gap, ".3f"),
                str(r.iterations),
                f"{r.seconds:.2f}",
                f"{r.seconds_per_iteration:.4f}",
                number(r.seconds_to_1pct, ".2f"),
                number(r.seconds_to_01pct, ".2f"),
                shares,
                "/".join(f"{r.bad[k]:.2f}" for k in ("nonocc", "all", "disc") if k in r.bad),
                number(r.library_energy, ","),
                number(r.library_seconds, ".1f"),
                number(r.ratio_to_library, ".2f"),
                r.status,
            ]
        )
    return table([head, *body])


#: The phases of our graph-cut runs in the ``profile %`` column: our graph construction, the
#: flow pushed before the max-flow, handing the graph to PyMaxflow, its max-flow search.
PROFILE_PHASES = ("build", "push", "graph", "maxflow")


def format_rows(rows: Sequence[BenchRow]) -> str:
    """The benchmark as a plain-text table (``profile %``: shares of :data:`PROFILE_PHASES`)."""
    head = [
        "energy",
        "method",
        "implementation",
        "final energy",
        "moves",
        "seconds",
        "ratio",
        "s to peer E",
        "ratio at peer E",
        "profile %",
        "status",
    ]
    body = []
    for r in rows:
        spent = [r.extra.get(f"{phase}_seconds") for phase in PROFILE_PHASES]
        profile = "-"
        if r.seconds and None not in spent:
            profile = "/".join(f"{100 * t / r.seconds:.0f}" for t in spent)
        body.append(
            [
                r.energy_name,
                r.method,
                r.implementation,
                "-" if r.energy is None else f"{r.energy:,}",
                "-" if r.moves is None else str(r.moves),
                "-" if r.seconds is None else f"{r.seconds:.2f}",
                "-" if r.ratio is None else f"{r.ratio:.2f}",
                "-" if r.seconds_to_peer_energy is None else f"{r.seconds_to_peer_energy:.2f}",
                "-" if r.ratio_at_peer_energy is None else f"{r.ratio_at_peer_energy:.2f}",
                profile,
                r.status + (f" ({r.note})" if r.note and r.status != "converged" else ""),
            ]
        )
    return table([head, *body])


BENCHMARKS: dict[str, Callable[..., list[Any]]] = {
    "graphcut": bench_graphcut,
    "messages": bench_messages,
    "stereo": bench_stereo,
}
FORMATS: dict[str, Callable[[Sequence[Any]], str]] = {
    "graphcut": format_rows,
    "messages": format_message_rows,
    "stereo": format_stereo_rows,
}
DEFAULT_METHODS = {
    "graphcut": ["expansion", "swap"],
    "messages": list(MESSAGE_RUNS),
    "stereo": list(STEREO_METHODS),
}
DEFAULT_SCENES = {
    "graphcut": ["tsukuba", "venus", "teddy"],
    "messages": ["tsukuba", "venus", "teddy"],
    "stereo": ["tsukuba", "venus", "teddy", "cones"],
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="energy-stereo bench", description="Shipped benchmarks.")
    parser.add_argument("suite", choices=sorted(BENCHMARKS), help="which benchmark")
    parser.add_argument(
        "--energies",
        "--scenes",
        dest="names",
        nargs="+",
        help="mrf2008 energies (default all three); stereo: Middlebury v2 sets (default all four)",
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        help="graphcut: expansion swap (default both); messages: trws bp-m bp-s (default all); "
        "stereo: bm sgbm sgbm-hh libsgm sgm pipeline (default all)",
    )
    parser.add_argument(
        "--iterations", type=int, default=500, help="messages: iterations per run (default 500)"
    )
    parser.add_argument("--no-peers", action="store_true", help="run only energy-stereo")
    parser.add_argument("--repeat", type=int, help="interleaved repeats; median times (default 1, stereo 3)")
    parser.add_argument("--no-scaling", action="store_true", help="stereo: skip teddy at half size")
    parser.add_argument("--json", help="write the records to this JSON file")
    args = parser.parse_args(argv)
    if args.json and not Path(args.json).parent.is_dir():
        raise InputError(f"cannot write {args.json}: its folder does not exist")
    tty = sys.stderr.isatty()

    def progress(msg: str) -> None:
        if tty:
            print("\r" + msg[:100].ljust(100), end="", file=sys.stderr, flush=True)

    repeat = args.repeat if args.repeat is not None else 3 if args.suite == "stereo" else 1
    options: dict[str, Any] = {"peers": not args.no_peers, "repeat": repeat, "progress": progress}
    if args.suite == "messages":
        options["iterations"] = args.iterations
    if args.suite == "stereo":
        options["scaling"] = not args.no_scaling
    methods = args.methods or DEFAULT_METHODS[args.suite]
    rows = BENCHMARKS[args.suite](args.names or DEFAULT_SCENES[args.suite], methods=methods, **options)
    if tty:
        print("\r" + " " * 100 + "\r", end="", file=sys.stderr)
    print(FORMATS[args.suite](rows))
    if args.json:
        from .io import atomic_write_bytes

        record = {
            "suite": args.suite,
            "machine": {
                "python": platform.python_version(),
                "processor": platform.processor(),
                "cpus": __import__("os").cpu_count(),
            },
            "rows": [asdict(r) for r in rows],
        }
        atomic_write_bytes(args.json, json.dumps(record, indent=2).encode())
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
