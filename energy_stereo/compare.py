"""Solver comparisons: the grid scenes x solvers, run on local processes or a Dask cluster.

A comparison is described by a :class:`CompareConfig` (from flags or a TOML file, validated as
a whole before anything runs) and produces one plain record per run: energy (recomputed by the
one evaluator), the best lower bound over every solver of that energy, the gap, seconds,
iterations, the per-iteration history and bad-pixel rates where ground truth exists. Each
finished run is written to ``OUTPUT/runs/KEY.json`` (and its disparity to ``KEY.npy``) at once,
atomically, so an interrupted comparison keeps every finished run and a re-run with the same
output folder skips them (the key hashes scene, solver, options and energy settings).

:func:`run_compare` returns the records; :mod:`energy_stereo.report` turns them into HTML,
Markdown, JSON and CSV. The library never prints: progress goes to a callback.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .errors import EnergyStereoError, InputError

__all__ = [
    "BENCHMARK_SUITES",
    "CompareConfig",
    "CompareResult",
    "SceneSpec",
    "SolverRun",
    "parse_scene",
    "parse_solver",
    "run_compare",
]

#: Named solver presets: label -> (method, options).
PRESETS: dict[str, tuple[str, dict[str, Any]]] = {
    "bp-m": ("bp", {"variant": "M"}),
    "bp-s": ("bp", {"variant": "S"}),
}

#: ``--benchmark`` suites: the scenes and solvers of a published comparison.
BENCHMARK_SUITES: dict[str, dict[str, Any]] = {
    # Szeliski et al., "A comparative study of energy minimization methods for Markov random
    # fields with smoothness-based priors", TPAMI 30(6), 2008: the stereo table
    "mrf2008": {
        "scenes": ["mrf2008:tsukuba", "mrf2008:venus", "mrf2008:teddy"],
        "solvers": ["icm", "expansion", "swap", "bp-m", "bp-s", "trws"],
    },
}

#: Energy settings of Middlebury and file scenes (keyword arguments of ``stereo_problem``).
ENERGY_KEYS = (
    "metric",
    "truncation",
    "window",
    "smoothness",
    "vmax",
    "lam",
    "neighborhood",
    "gradient_threshold",
    "gradient_penalty",
    "contrast_sigma",
)


@dataclass(frozen=True)
class SceneSpec:
    """A scene of the grid: ``kind`` is ``mrf2008`` (a benchmark energy), ``middlebury`` (a set
    by name), ``synthetic`` (``planes`` or ``dots`` with a seed) or ``files`` (left, right and
    optional ground truth)."""

    label: str
    kind: str
    args: tuple[tuple[str, Any], ...] = ()

    def arg(self, name: str, default: Any = None) -> Any:
        return dict(self.args).get(name, default)

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "kind": self.kind, **dict(self.args)}


@dataclass(frozen=True)
class SolverRun:
    """A solver of the grid: ``label`` names it in the tables, ``method`` and ``options`` are
    what :func:`solvers.solve` receives."""

    label: str
    method: str
    options: tuple[tuple[str, Any], ...] = ()
    max_iter: int | None = None
    time_limit: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "method": self.method,
            "options": dict(self.options),
            "max_iter": self.max_iter,
            "time_limit": self.time_limit,
        }


def _frozen(mapping: Mapping[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted((str(k), v) for k, v in mapping.items()))


def parse_scene(spec: str | Mapping[str, Any]) -> SceneSpec:
    """A :class:`SceneSpec` from text (``mrf2008:tsukuba``, ``teddy``, ``synthetic:planes:3``,
    ``synthetic:dots``) or a mapping ``{left, right, gt?, gt_scale?, max_disparity, label?}``."""
    from .benchmarks import MRF2008
    from .data import MIDDLEBURY_SETS

    if isinstance(spec, Mapping):
        unknown = set(spec) - {"left", "right", "gt", "gt_scale", "max_disparity", "min_disparity", "label"}
        if unknown:
            raise InputError(f"scene {dict(spec)}: unknown key(s) {', '.join(sorted(unknown))}")
        for key in ("left", "right", "max_disparity"):
            if key not in spec:
                raise InputError(f"scene {dict(spec)}: a file scene needs {key!r}")
        for key in ("left", "right", "gt"):
            if key in spec and not Path(spec[key]).is_file():
                raise InputError(f"scene {spec.get('label', spec['left'])}: {key} {spec[key]}: no such file")
        label = str(spec.get("label") or Path(str(spec["left"])).stem)
        args = {k: (str(v) if k in ("left", "right", "gt") else v) for k, v in spec.items() if k != "label"}
        return SceneSpec(label, "files", _frozen(args))
    text = str(spec).strip()
    if text.startswith("mrf2008:"):
        name = text.split(":", 1)[1].lower()
        if name not in MRF2008:
            raise InputError(f"unknown mrf2008 energy {name!r}; valid: {', '.join(MRF2008)}")
        return SceneSpec(text.lower(), "mrf2008", (("name", name),))
    if text.startswith("synthetic:"):
        parts = text.split(":")
        if parts[1] not in ("planes", "dots") or len(parts) > 3:
            raise InputError(
                f"synthetic scenes are synthetic:planes[:SEED] or synthetic:dots[:SEED], got {text!r}"
            )
        try:
            seed = int(parts[2]) if len(parts) == 3 else 0
        except ValueError:
            raise InputError(f"synthetic scene seed must be an integer, got {parts[2]!r}") from None
        return SceneSpec(f"{parts[1]}-{seed}", "synthetic", (("pattern", parts[1]), ("seed", seed)))
    if text.lower() in MIDDLEBURY_SETS:
        return SceneSpec(text.lower(), "middlebury", (("name", text.lower()),))
    folder = Path(text)
    if folder.is_dir():
        # a Middlebury set's own folder (e.g. .../2003/teddy): its layout is known by its name
        name = folder.name.lower()
        if name not in MIDDLEBURY_SETS:
            raise InputError(
                f"scene folder {folder}: not a known Middlebury set ({', '.join(MIDDLEBURY_SETS)}); "
                "give other pairs as a file scene {left, right, gt, max_disparity} in a config"
            )
        depth = len(Path(MIDDLEBURY_SETS[name].folder).parts)
        root = folder.resolve().parents[depth - 1]
        return SceneSpec(name, "middlebury", (("name", name), ("root", str(root))))
    raise InputError(
        f"unknown scene {text!r}: use mrf2008:NAME, a Middlebury set "
        f"({', '.join(list(MIDDLEBURY_SETS)[:4])}, ...), "
        "synthetic:planes[:SEED], synthetic:dots[:SEED] or a file scene in a config"
    )


def _parse_value(raw: str) -> Any:
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        return raw


def parse_solver(spec: str | Mapping[str, Any]) -> SolverRun:
    """A :class:`SolverRun` from text (``trws``, ``bp-m``, ``icm:schedule=checkerboard,max_iter=20``)
    or a mapping ``{method, label?, options?, max_iter?, time_limit?}``. Options are checked
    against the solver's signature."""
    from solvers import get_solver

    if isinstance(spec, Mapping):
        unknown = set(spec) - {"method", "label", "options", "max_iter", "time_limit"}
        if unknown:
            raise InputError(f"solver {dict(spec)}: unknown key(s) {', '.join(sorted(unknown))}")
        if "method" not in spec:
            raise InputError(f"solver {dict(spec)}: needs a method")
        name, options = str(spec["method"]), dict(spec.get("options") or {})
        label, max_iter, time_limit = spec.get("label"), spec.get("max_iter"), spec.get("time_limit")
    else:
        text = str(spec).strip()
        name, _, rest = text.partition(":")
        options = {}
        for pair in filter(None, rest.split(",")):
            if "=" not in pair:
                raise InputError(f"solver {text!r}: options are KEY=VALUE, got {pair!r}")
            key, raw = pair.split("=", 1)
            options[key.strip()] = _parse_value(raw.strip())
        label = text if rest else None
        max_iter, time_limit = options.pop("max_iter", None), options.pop("time_limit", None)
    method, preset = PRESETS.get(name, (name, {}))
    options = {**preset, **options}
    spec_ = get_solver(method)  # raises with the list of methods
    valid = set(spec_.options)
    bad = sorted(set(options) - valid)
    if bad:
        raise InputError(
            f"solver {name}: unknown option(s) {', '.join(bad)}; valid: {', '.join(sorted(valid))}"
        )
    if max_iter is not None and (not isinstance(max_iter, int) or max_iter < 1):
        raise InputError(f"solver {name}: max_iter must be a positive integer, got {max_iter!r}")
    if time_limit is not None and (not isinstance(time_limit, (int, float)) or time_limit <= 0):
        raise InputError(f"solver {name}: time_limit must be > 0, got {time_limit!r}")
    return SolverRun(str(label or name), method, _frozen(options), max_iter, time_limit)


@dataclass
class CompareConfig:
    """What to compare and where to write it."""

    scenes: list[SceneSpec]
    solvers: list[SolverRun]
    output: Path
    energy: dict[str, Any] = field(default_factory=dict)
    workers: int = 0  # 0: all cores
    scheduler: str | None = None  # a Dask scheduler address
    figures: bool = True
    teaching: bool = True
    root: str | None = None  # Middlebury data folder

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, source: str = "config") -> CompareConfig:
        """Validate a whole configuration; every problem is listed in one :class:`InputError`."""
        errors: list[str] = []
        known = {"scenes", "solvers", "output", "energy", "workers", "scheduler", "figures", "teaching",
                 "data", "benchmark"}  # fmt: skip
        for key in sorted(set(data) - known):
            errors.append(f"unknown key {key!r} (valid: {', '.join(sorted(known))})")
        scenes_in = list(data.get("scenes") or [])
        solvers_in = list(data.get("solvers") or [])
        suite = data.get("benchmark")
        if suite is not None:
            if suite not in BENCHMARK_SUITES:
                errors.append(f"unknown benchmark {suite!r}; valid: {', '.join(BENCHMARK_SUITES)}")
            else:
                scenes_in = scenes_in or list(BENCHMARK_SUITES[suite]["scenes"])
                solvers_in = solvers_in or list(BENCHMARK_SUITES[suite]["solvers"])
        if not scenes_in:
            errors.append("no scenes: give scenes (or a benchmark)")
        if not solvers_in:
            errors.append("no solvers: give solvers (or a benchmark)")
        scenes, solvers = [], []
        for item in scenes_in:
            try:
                scenes.append(parse_scene(item))
            except InputError as exc:
                errors.append(str(exc))
        for item in solvers_in:
            try:
                solvers.append(parse_solver(item))
            except EnergyStereoError as exc:  # InputError, or OptionError from get_solver
                errors.append(str(exc))
        for what, items in (("scene", [s.label for s in scenes]), ("solver", [s.label for s in solvers])):
            dupes = sorted({x for x in items if items.count(x) > 1})
            if dupes:
                errors.append(f"{what} label(s) given twice: {', '.join(dupes)}")
        energy = dict(data.get("energy") or {})
        for key in sorted(set(energy) - set(ENERGY_KEYS)):
            errors.append(f"energy: unknown setting {key!r} (valid: {', '.join(ENERGY_KEYS)})")
        output = data.get("output")
        if not output:
            errors.append("no output folder")
        else:
            out = Path(output)
            if out.exists() and not out.is_dir():
                errors.append(f"output {out} exists and is not a folder")
            elif not out.exists() and not out.parent.is_dir():
                errors.append(f"output {out}: folder {out.parent} does not exist")
        workers = data.get("workers", 0)
        if not isinstance(workers, int) or workers < 0:
            errors.append(f"workers must be an integer >= 0, got {workers!r}")
        if errors:
            raise InputError(f"{source}: {len(errors)} problem(s): " + "; ".join(errors))
        return cls(
            scenes=scenes,
            solvers=solvers,
            output=Path(output),
            energy=energy,
            workers=workers,
            scheduler=data.get("scheduler"),
            figures=bool(data.get("figures", True)),
            teaching=bool(data.get("teaching", True)),
            root=data.get("data"),
        )

    @classmethod
    def from_toml(cls, path: Path | str, **overrides: Any) -> CompareConfig:
        """Read and validate a TOML file (``overrides`` replace its top-level keys)."""
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib

        path = Path(path)
        if not path.is_file():
            raise InputError(f"config {path}: no such file")
        try:
            data = tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"config {path}: not valid TOML ({exc})") from None
        data.update({k: v for k, v in overrides.items() if v is not None})
        return cls.from_mapping(data, source=f"config {path}")


@dataclass
class CompareResult:
    """The records of a comparison (finished runs, in grid order) and what was asked."""

    config: CompareConfig
    records: list[dict[str, Any]]
    skipped: int = 0  # runs found finished in the output folder and not run again
    interrupted: bool = False

    def scene_records(self, label: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r["scene"] == label]


# --- building and running one case ------------------------------------------------------------
@dataclass
class _Case:
    problem: Any
    gt: np.ndarray | None
    masks: dict[str, np.ndarray]
    left: np.ndarray | None
    right: np.ndarray | None


@lru_cache(maxsize=4)
def _case(scene_json: str, energy_json: str, root: str | None) -> _Case:
    """Build (once per process) the problem, ground truth and images of a scene."""
    from .benchmarks import mrf2008_problem, mrf2008_scene
    from .data import load_middlebury
    from .io import read_disparity, read_image
    from .stereo import stereo_problem
    from .synthetic import planar_scene, random_dot_stereogram

    spec = json.loads(scene_json)
    energy = json.loads(energy_json)
    kind = spec["kind"]
    if kind == "mrf2008":
        scene = mrf2008_scene(spec["name"], root)
        return _Case(
            mrf2008_problem(scene, spec["name"]), scene.gt, dict(scene.masks), scene.left, scene.right
        )
    if kind == "files":
        left, right = read_image(spec["left"]), read_image(spec["right"])
        gt = read_disparity(spec["gt"], scale=spec.get("gt_scale")) if spec.get("gt") else None
        problem = stereo_problem(
            left, right, dmin=int(spec.get("min_disparity", 0)), dmax=int(spec["max_disparity"]), **energy
        )
        return _Case(problem, gt, {}, left, right)
    if kind == "synthetic":
        make = planar_scene if spec["pattern"] == "planes" else random_dot_stereogram
        scene = make(seed=int(spec["seed"]))
    else:
        scene = load_middlebury(spec["name"], spec.get("root", root))
    defaults = {} if scene.left.ndim == 3 else {"window": 3, "lam": 400}
    problem = stereo_problem(scene.left, scene.right, n_labels=scene.n_labels, **{**defaults, **energy})
    return _Case(problem, scene.gt, dict(scene.masks), scene.left, scene.right)


def run_key(scene: SceneSpec, solver: SolverRun, energy: Mapping[str, Any]) -> str:
    """A stable key of one run: scene, solver, options, limits and energy settings."""
    blob = json.dumps(
        {"scene": scene.to_dict(), "solver": solver.to_dict(), "energy": dict(energy)},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


class _Report:
    """A picklable solver callback that sends ``(key, iteration, energy, bound)`` to a queue
    (the parent shows the progress of runs in other processes)."""

    def __init__(self, queue: Any, key: str) -> None:
        self.queue, self.key = queue, key

    def __call__(self, info: Any) -> None:
        try:
            self.queue.put_nowait((self.key, info.iteration, info.energy.total, info.bound, info.seconds))
        except Exception:  # progress is best effort, never a reason to fail a run
            pass


@dataclass(frozen=True)
class _Total:
    total: int | float


@dataclass(frozen=True)
class RunProgress:
    """What the per-run progress callback receives from a run in another process: the fields
    of :class:`solvers.IterationInfo` that progress displays use (``energy.total`` included)."""

    iteration: int
    energy: _Total
    bound: float | None
    seconds: float


def _execute_reporting(task: dict[str, Any], queue: Any) -> dict[str, Any]:
    return execute_run(task, _Report(queue, task["key"]))


def execute_run(task: dict[str, Any], callback: Callable[[Any], Any] | None = None) -> dict[str, Any]:
    """Run one cell of the grid and return its record (the disparity map under ``"disparity"``).

    A plain function of plain data, so it runs the same in this process, a process pool or a
    Dask worker.
    """
    from solvers import solve

    from . import __version__
    from .evaluation import score_disparity

    case = _case(task["scene_json"], task["energy_json"], task["root"])
    solver = task["solver"]
    result = solve(
        case.problem,
        solver["method"],
        max_iter=solver["max_iter"],
        time_limit=solver["time_limit"],
        callback=callback,
        **solver["options"],
    )
    disparity = case.problem.to_disparity(result.labels)
    bad = None
    if case.gt is not None:
        scores = score_disparity(disparity, case.gt, case.masks or None)
        bad = {region: scores.bad(region) for region in scores.regions}
    return {
        "key": task["key"],
        "scene": task["scene"],
        "solver": solver["label"],
        "method": solver["method"],
        "options": result.options,
        "max_iter": solver["max_iter"],
        "time_limit": solver["time_limit"],
        "energy_settings": json.loads(task["energy_json"]),
        "energy": result.energy.to_dict(),
        "lower_bound": result.lower_bound,
        "iterations": result.iterations,
        "seconds": result.seconds,
        "status": result.status,
        "message": result.message,
        "history": [h.to_dict() for h in result.history],
        "bad": bad,
        "problem": result.problem,
        "versions": {**result.versions, "energy_stereo": __version__},
        "disparity": disparity.astype(np.float32),
    }


def _tasks(config: CompareConfig) -> list[dict[str, Any]]:
    energy_json = json.dumps(config.energy, sort_keys=True)
    tasks = []
    for scene in config.scenes:
        scene_json = json.dumps(scene.to_dict(), sort_keys=True)
        for solver in config.solvers:
            tasks.append(
                {
                    "key": run_key(scene, solver, config.energy),
                    "scene": scene.label,
                    "scene_json": scene_json,
                    "energy_json": energy_json,
                    "root": config.root,
                    "solver": solver.to_dict(),
                }
            )
    return tasks


def _save_run(folder: Path, record: dict[str, Any]) -> dict[str, Any]:
    """Write one finished run (disparity first, then the record that marks it finished)."""
    from .io import atomic_write_bytes

    record = dict(record)
    disparity = record.pop("disparity")
    buffer = io.BytesIO()
    np.save(buffer, disparity)
    atomic_write_bytes(folder / f"{record['key']}.npy", buffer.getvalue())
    atomic_write_bytes(folder / f"{record['key']}.json", json.dumps(record, indent=1).encode())
    return record


def _load_run(folder: Path, key: str) -> dict[str, Any] | None:
    path = folder / f"{key}.json"
    if not path.is_file() or not (folder / f"{key}.npy").is_file():
        return None
    try:
        record = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None  # a damaged record is run again
    return record if record.get("key") == key else None


def load_disparity(output: Path | str, key: str) -> np.ndarray:
    """The disparity map of a finished run."""
    return np.load(Path(output) / "runs" / f"{key}.npy")


def _add_gaps(records: list[dict[str, Any]]) -> None:
    """Best lower bound over every run of a scene's energy, and each run's gap to it."""
    best: dict[str, float] = {}
    for r in records:
        if r["lower_bound"] is not None:
            best[r["scene"]] = max(best.get(r["scene"], -np.inf), float(r["lower_bound"]))
    for r in records:
        bound = best.get(r["scene"])
        r["best_bound"] = bound
        total = float(r["energy"]["total"])
        r["gap"] = None if bound is None or bound <= 0 else total / bound - 1.0


def run_compare(
    config: CompareConfig,
    *,
    progress: Callable[[dict[str, Any]], None] | None = None,
    run_callback: Callable[[str, Any], None] | None = None,
) -> CompareResult:
    """Run every cell of the grid that the output folder does not hold yet.

    ``progress`` receives ``{"done", "total", "running", "record"}`` after each finished run
    (and once at the start); ``run_callback(label, info)`` receives the per-iteration progress
    of the runs (``info.iteration``, ``info.energy.total``, ``info.bound``, ``info.seconds``),
    from this process (``workers=1``) or the worker processes (not from a Dask cluster). A
    ``KeyboardInterrupt``
    stops the comparison cleanly: the finished runs are kept and returned with
    ``interrupted=True``.
    """
    folder = config.output / "runs"
    folder.mkdir(parents=True, exist_ok=True)
    tasks = _tasks(config)
    done: dict[str, dict[str, Any]] = {}
    for task in tasks:
        record = _load_run(folder, task["key"])
        if record is not None:
            done[task["key"]] = record
    skipped = len(done)
    pending = [t for t in tasks if t["key"] not in done]
    say = progress or (lambda _state: None)
    names = {t["key"]: f"{t['scene']}/{t['solver']['label']}" for t in tasks}
    say({"done": len(done), "total": len(tasks), "running": [], "record": None})
    interrupted = False

    def finished(record: dict[str, Any], running: list[str]) -> None:
        done[record["key"]] = _save_run(folder, record)
        say({"done": len(done), "total": len(tasks), "running": running, "record": done[record["key"]]})

    try:
        if config.workers == 1 and not config.scheduler:
            for task in pending:
                label = names[task["key"]]
                cb = (lambda info, label=label: run_callback(label, info)) if run_callback else None
                say({"done": len(done), "total": len(tasks), "running": [label], "record": None})
                finished(execute_run(task, cb), [])
        elif pending and config.scheduler:
            _run_dask(config.scheduler, pending, names, finished)
        elif pending:
            _run_local(config.workers or os.cpu_count() or 1, pending, names, finished, run_callback)
    except KeyboardInterrupt:
        interrupted = True
    records = [done[t["key"]] for t in tasks if t["key"] in done]
    _add_gaps(records)
    return CompareResult(config, records, skipped, interrupted)


def _init_worker(threads: int) -> None:  # pragma: no cover - runs in the worker processes
    import signal

    import numba

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    # share the cores: OpenMP threads of several processes on the same cores spin against each
    # other (a TRW-S run on tsukuba took 25x longer with 2 processes of 2 threads on 2 cores)
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


def _run_local(workers: int, pending: list[dict], names: dict[str, str], finished, run_callback=None):
    """On a pool of processes; Ctrl-C cancels what has not started and stops what has. The
    runs' per-iteration progress comes back through a queue to ``run_callback``."""
    import multiprocessing
    import queue as queues

    # never fork this process: numba's OpenMP threads do not survive a fork
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    n_workers = min(workers, len(pending))
    threads = max(1, (os.cpu_count() or 1) // n_workers)
    pool = ProcessPoolExecutor(
        max_workers=n_workers, mp_context=context, initializer=_init_worker, initargs=(threads,)
    )
    manager = context.Manager() if run_callback is not None else None
    updates = manager.Queue() if manager is not None else None

    def drain() -> None:
        while updates is not None:
            try:
                key, iteration, energy, bound, seconds = updates.get_nowait()
            except queues.Empty:
                return
            run_callback(names[key], RunProgress(iteration, _Total(energy), bound, seconds))

    try:
        if updates is None:
            futures = {pool.submit(execute_run, task): task["key"] for task in pending}
        else:
            futures = {pool.submit(_execute_reporting, task, updates): task["key"] for task in pending}
        waiting = set(futures)
        while waiting:
            ready, waiting = wait(waiting, timeout=0.25, return_when=FIRST_COMPLETED)
            drain()
            for future in ready:
                finished(future.result(), [names[futures[f]] for f in waiting if f.running()])
    except BaseException:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:  # the runs in progress are lost anyway: do not wait for them
            process.terminate()
        raise
    finally:
        if manager is not None:
            manager.shutdown()
    pool.shutdown()


def _run_dask(address: str, pending: list[dict], names: dict[str, str], finished) -> None:
    """On a Dask distributed cluster (``pip install 'energy-stereo[dask]'``)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'energy-stereo[dask]'") from None
    try:
        client = Client(address, timeout="10s")
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        futures = [
            client.submit(execute_run, task, key=f"energy-stereo-{task['key']}", pure=False)
            for task in pending
        ]
        running = {f.key: names[t["key"]] for f, t in zip(futures, pending)}
        for future in as_completed(futures):
            record = future.result()
            running.pop(future.key, None)
            finished(record, list(running.values()))
    except BaseException:
        for future in locals().get("futures", []):
            future.cancel()
        raise
    finally:
        client.close()
