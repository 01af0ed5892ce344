"""Energy minimisation solvers behind one front door.

>>> from solvers import available, solve
>>> "dp" in available()
True

Each solver family lives in its own module and registers its methods by name:
``wta`` (:mod:`solvers.wta`), ``dp`` (:mod:`solvers.dp`), ``icm`` (:mod:`solvers.icm`),
``expansion`` and ``swap`` (:mod:`solvers.graphcut`).
"""

from __future__ import annotations

from . import bp, dp, graphcut, icm, sgm, trws, wta  # noqa: F401  (registration)
from ._base import (
    STATUSES,
    HistoryPoint,
    IterationInfo,
    Outcome,
    Run,
    SolveResult,
    SolverSpec,
    available,
    get_solver,
    register,
    solve,
)

__all__ = [
    "STATUSES",
    "HistoryPoint",
    "IterationInfo",
    "Outcome",
    "Run",
    "SolveResult",
    "SolverSpec",
    "available",
    "get_solver",
    "register",
    "solve",
]
