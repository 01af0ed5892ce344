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

from .energy import Problem, evaluate
from .errors import InputError

__all__ = ["BenchRow", "bench_graphcut", "main"]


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


def bench_graphcut(
    names: Sequence[str] = ("tsukuba", "venus", "teddy"),
    *,
    methods: Sequence[str] = ("expansion", "swap"),
    peers: bool = True,
    unweighted: bool = True,
    root: Path | str | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[BenchRow]:
    """Run our graph cuts and the installed peers on the mrf2008 energies.

    Our solvers run with their defaults (all-zero start, fixed label order). GCO runs with a
    fixed label order from its default all-zero start. PyMaxflow's ``fastmin`` cannot weight
    edges, so with ``unweighted`` it runs on the energy without its gradient weights, beside our
    expansion on that same energy.
    """
    from solvers import solve

    from .benchmarks import mrf2008

    say = progress or (lambda _msg: None)
    rows: list[BenchRow] = []
    has_gco = peers and _has("gco")
    for name in names:
        problem = mrf2008(name, root)
        for method in methods:
            say(f"{name}: {method} (energy-stereo)")
            ours = solve(problem, method)
            row = BenchRow(
                name,
                method,
                "energy-stereo",
                ours.energy.total,
                ours.seconds,
                moves=ours.info.get("moves"),
                cycles=ours.iterations,
                status=ours.status,
                note=ours.message,
                extra={k: v for k, v in ours.info.items() if k.endswith("seconds")},
            )
            rows.append(row)
            if has_gco:
                say(f"{name}: {method} (GCO)")
                try:
                    labels, seconds = _gco_run(problem, method)
                except Exception as exc:  # GCO refuses non-regular energies (venus expansion)
                    rows.append(
                        BenchRow(
                            name,
                            method,
                            "GCO 3 (gco 2.0.2)",
                            None,
                            None,
                            status="refused",
                            note=str(exc).splitlines()[0][:120],
                        )
                    )
                else:
                    peer = evaluate(problem, labels).total
                    rows.append(BenchRow(name, method, "GCO 3 (gco 2.0.2)", peer, seconds))
                    row.ratio = ours.seconds / seconds
                    reach = _time_to_reach(ours.history, peer)
                    row.seconds_to_peer_energy = reach
                    row.ratio_at_peer_energy = None if reach is None else reach / seconds
            if peers and unweighted and method == "expansion" and problem.is_weighted:
                plain = Problem(problem.unary, problem.smoothness, problem.lam, info={"unweighted": name})
                say(f"{name} (unweighted): expansion (energy-stereo)")
                ours_plain = solve(plain, "expansion")
                ours_row = BenchRow(
                    f"{name} (unweighted)",
                    method,
                    "energy-stereo",
                    ours_plain.energy.total,
                    ours_plain.seconds,
                    moves=ours_plain.info.get("moves"),
                    cycles=ours_plain.iterations,
                    status=ours_plain.status,
                )
                rows.append(ours_row)
                say(f"{name} (unweighted): expansion (PyMaxflow fastmin)")
                labels, seconds = _fastmin_run(plain, method)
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
                ours_row.ratio = ours_plain.seconds / seconds
    return rows


def format_rows(rows: Sequence[BenchRow]) -> str:
    """The benchmark as a plain-text table."""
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
        "status",
    ]
    table = [head]
    for r in rows:
        table.append(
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
                r.status + (f" ({r.note})" if r.note and r.status != "converged" else ""),
            ]
        )
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in table]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


BENCHMARKS: dict[str, Callable[..., list[BenchRow]]] = {"graphcut": bench_graphcut}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="energy-stereo bench", description="Shipped benchmarks.")
    parser.add_argument("suite", choices=sorted(BENCHMARKS), help="which benchmark")
    parser.add_argument(
        "--energies",
        nargs="+",
        default=["tsukuba", "venus", "teddy"],
        help="mrf2008 energies (default all three)",
    )
    parser.add_argument("--methods", nargs="+", default=["expansion", "swap"])
    parser.add_argument("--no-peers", action="store_true", help="run only energy-stereo")
    parser.add_argument("--json", help="write the records to this JSON file")
    args = parser.parse_args(argv)
    if args.json and not Path(args.json).parent.is_dir():
        raise InputError(f"cannot write {args.json}: its folder does not exist")
    tty = sys.stderr.isatty()

    def progress(msg: str) -> None:
        if tty:
            print("\r" + msg[:100].ljust(100), end="", file=sys.stderr, flush=True)

    rows = BENCHMARKS[args.suite](
        args.energies, methods=args.methods, peers=not args.no_peers, progress=progress
    )
    if tty:
        print("\r" + " " * 100 + "\r", end="", file=sys.stderr)
    print(format_rows(rows))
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
