"""``energy-stereo compare``: scenes x solvers to a report, with a progress bar on a terminal."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any


class _Bar:
    """Overall progress (and the current run's iterations when runs execute in this process),
    on one line of stderr; silent when stderr is not a terminal."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self.state: dict[str, Any] = {"done": 0, "total": 0, "running": []}
        self.detail = ""
        self.start = time.perf_counter()

    def _draw(self) -> None:
        if not self.tty:
            return
        done, total = self.state["done"], max(self.state["total"], 1)
        filled = round(20 * done / total)
        running = ", ".join(self.state["running"][:3])
        elapsed = time.perf_counter() - self.start
        text = f"[{'#' * filled}{'.' * (20 - filled)}] {done}/{total} runs  {elapsed:.0f}s"
        if running:
            text += f"  running {running}"
        if self.detail:
            text += f"  {self.detail}"
        print("\r" + text[:150].ljust(150), end="", file=sys.stderr, flush=True)

    def overall(self, state: dict[str, Any]) -> None:
        self.state = state
        self.detail = ""
        self._draw()

    def run(self, label: str, info: Any) -> None:
        bound = "" if info.bound is None else f" bound {info.bound:.6g}"
        self.detail = f"{label}: it {info.iteration} E {info.energy.total}{bound}"
        self._draw()

    def close(self) -> None:
        if self.tty:
            print("\r" + " " * 150 + "\r", end="", file=sys.stderr, flush=True)


def cmd_compare(args: argparse.Namespace) -> int:
    from .cli import _parse_options
    from .compare import CompareConfig, run_compare
    from .report import table_rows, write_reports

    flags: dict[str, Any] = {
        "scenes": args.scenes or None,
        "solvers": args.solvers,
        "output": args.output,
        "benchmark": args.benchmark,
        "workers": args.workers,
        "scheduler": args.scheduler,
        "data": args.data,
        "energy": _parse_options(args.energy, "--energy") if args.energy else None,
        "figures": False if args.no_figures else None,
        "teaching": False if args.no_teaching else None,
    }
    if args.config:
        config = CompareConfig.from_toml(args.config, **flags)
    else:
        config = CompareConfig.from_mapping(
            {k: v for k, v in flags.items() if v is not None}, source="compare"
        )
    bar = _Bar()
    try:
        result = run_compare(config, progress=bar.overall, run_callback=bar.run)
    finally:
        bar.close()
    paths = write_reports(result)
    from ._text import table
    from .report import COLUMNS

    for scene in dict.fromkeys(r["scene"] for r in result.records):
        print(f"\n{scene}")
        print(table([COLUMNS, *table_rows(result, scene)]))
    expected = len(config.scenes) * len(config.solvers)
    print(
        f"\n{len(result.records)} of {expected} runs ({result.skipped} already finished in {config.output})"
    )
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    if result.interrupted:
        print(
            "interrupted: every finished run is kept; run the same command again to finish", file=sys.stderr
        )
        return 130
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="run scenes x solvers and write a report (HTML, Markdown, JSON, CSV)",
        description="Compare solvers on scenes: energy against the best lower bound, seconds, iterations "
        "and bad-pixel rates, with figures. Finished runs are kept in OUTPUT/runs; a re-run with the "
        "same output skips them.",
    )
    p.add_argument(
        "scenes",
        nargs="*",
        help="mrf2008:tsukuba|venus|teddy, a Middlebury set by name (tsukuba, cones, ...) or its folder, "
        "synthetic:planes[:SEED], synthetic:dots[:SEED] (file triples: in a --config)",
    )
    p.add_argument(
        "-s",
        "--solvers",
        nargs="+",
        help="solvers, e.g. icm expansion bp-m trws:max_iter=100 (see `methods`)",
    )
    p.add_argument("--config", help="TOML file with scenes, solvers, energy, output, ... (flags override it)")
    p.add_argument("--benchmark", choices=["mrf2008"], help="a published comparison's scenes and solvers")
    p.add_argument("-o", "--output", help="output folder (reports, figures, runs/)")
    p.add_argument("--workers", type=int, help="local processes (default all cores; 1 = in this process)")
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786 (needs the dask extra)")
    p.add_argument("--energy", action="append", metavar="KEY=VALUE", help="energy setting (repeatable)")
    p.add_argument("--data", help="Middlebury data folder (default ENERGY_STEREO_DATA)")
    p.add_argument("--no-figures", action="store_true", help="tables only")
    p.add_argument("--no-teaching", action="store_true", help="skip the DSI slice and window-size figures")
    p.set_defaults(func=cmd_compare)
