"""Graph cuts: alpha-expansion and alpha-beta swap (the only module that imports ``maxflow``).

Both methods repeat *binary moves*: every node chooses between two labels, ``a_p`` (``x_p = 0``)
and ``b_p`` (``x_p = 1``), and the best choice for all nodes at once is a minimum s-t cut.

* expansion on label ``alpha``: ``a_p = l_p``, ``b_p = alpha`` for every node;
* swap on labels ``(alpha, beta)``: nodes labelled ``alpha`` or ``beta`` choose between them,
  all others keep their label.

The move energy is built by the construction of Kolmogorov and Zabih: each pairwise term with
values ``A = E(0,0), B = E(0,1), C = E(1,0), D = E(1,1)`` is written as
``A + (C - A) x_p + (D - C) x_q + (B + C - A - D) (1 - x_p) x_q``: two unary terms and one edge
``p -> q`` of capacity ``B + C - A - D``. It is representable (regular) when that capacity is
``>= 0``: for expansion ``V(a, a) + V(b, c) <= V(a, c) + V(b, a)``, for swap
``V(a, a) + V(b, b) <= V(a, b) + V(b, a)``. A term that violates it (a truncated quadratic, as on
venus) is *truncated* the way the Middlebury MRF library does: its edge capacity is set to 0;
the number of truncated terms is reported and a move whose true energy would rise is rejected.

The graphs are built with vectorised numpy over the edge list and solved with PyMaxflow (the
Boykov–Kolmogorov algorithm). Nodes a move cannot change are left out of its graph.

References
----------
Y. Boykov, O. Veksler and R. Zabih, "Fast Approximate Energy Minimization via Graph Cuts",
IEEE TPAMI 23(11), 2001.
V. Kolmogorov and R. Zabih, "What Energy Functions Can Be Minimized via Graph Cuts?", IEEE TPAMI
26(2), 2004.
Y. Boykov and V. Kolmogorov, "An Experimental Comparison of Min-Cut/Max-Flow Algorithms for
Energy Minimization in Vision", IEEE TPAMI 26(9), 2004.
C. Rother, S. Kumar, V. Kolmogorov and A. Blake, "Digital Tapestry", CVPR 2005 (truncation of
non-regular terms).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass

import maxflow
import numba as nb
import numpy as np

from energy_stereo.energy import evaluate, evaluate_change
from energy_stereo.errors import OptionError

from ._base import Outcome, Run, register

__all__ = ["MoveGraph", "build_move", "solve_move"]

_INT32_MAX = np.iinfo(np.int32).max


@dataclass(frozen=True)
class MoveGraph:
    """The s-t graph of one binary move, in plain arrays.

    Attributes
    ----------
    nodes : ndarray of int64
        Problem nodes that take part (graph node ``i`` is problem node ``nodes[i]``).
    unary : ndarray
        ``E_p(1) - E_p(0)`` of each graph node (data and pairwise terms with fixed neighbours).
    src, dst, cap : ndarray
        Edges ``src -> dst`` (graph node indices) with capacity ``B + C - A - D > 0``; the cut
        pays ``cap`` when ``x_src = 0`` and ``x_dst = 1``.
    n_truncated : int
        Non-regular pairwise terms whose capacity was negative and set to 0.
    """

    nodes: np.ndarray
    unary: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    cap: np.ndarray
    n_truncated: int

    @property
    def offset(self) -> int | float:
        """``min_x E(x) = E(all 0) + maxflow - offset`` (exact for regular moves)."""
        return -self.unary[self.unary < 0].sum()


class _Edges:
    """The problem's edges at every node (CSR) with costs ``lambda * w``, built once per run."""

    def __init__(self, problem) -> None:
        indptr, other, weight, first = problem.incidence()
        self.indptr, self.other, self.first = indptr, other, first
        self.cost = (weight * problem.lam).astype(problem.dtype)
        self.table = np.ascontiguousarray(problem.V, dtype=problem.dtype)
        # labels-first (L, N) in its own dtype: a move reads two labels of every node, and along
        # smooth labellings this streams two rows instead of the whole (N, L) volume
        self.unary_by_label = np.ascontiguousarray(problem.unary_flat().T)
        self.dtype = problem.dtype
        self.n_nodes = problem.n_nodes
        self.n_edges = problem.n_edges
        self.integer = problem.is_integer
        self.index = np.full(problem.n_nodes, -1, dtype=np.int64)  # scratch, kept all -1
        # scratch for the edges of a move (allocated once: fresh pages cost more than the work)
        self.src_buffer = np.empty(self.n_edges, dtype=np.int64)
        self.dst_buffer = np.empty(self.n_edges, dtype=np.int64)
        self.cap_buffer = np.empty(self.n_edges, dtype=problem.dtype)


@nb.njit(cache=True)
def _build_move_kernel(
    unary_by_label, indptr, other, cost, first, table, a, b, nodes, index, u, gsrc, gdst, cap
):  # pragma: no cover
    """Unary terms and edges of a binary move over the moving ``nodes`` (see :func:`build_move`).

    One pass over the moving nodes and their edges; writes ``u`` and the first ``m`` entries of
    ``gsrc``/``gdst``/``cap`` and returns ``(m, truncated)``. ``index`` must be all -1 on entry
    and is left so.
    """
    n = nodes.shape[0]
    for i in range(n):
        index[nodes[i]] = i
    for i in range(n):
        p = nodes[i]
        u[i] = unary_by_label[b[p], p]
        u[i] -= unary_by_label[a[p], p]
    m = 0
    truncated = 0
    for i in range(n):
        p = nodes[i]
        ap, bp = a[p], b[p]
        for e in range(indptr[p], indptr[p + 1]):
            c = cost[e]
            if c == 0:
                continue
            q = other[e]
            j = index[q]
            aq, bq = a[q], b[q]
            if j < 0:
                # q is fixed (aq == bq): only p's unary term changes
                if first[e]:
                    u[i] += c * (table[bp, aq] - table[ap, aq])
                else:
                    u[i] += c * (table[aq, bp] - table[aq, ap])
                continue
            if not first[e]:
                continue  # a moving pair: handled once, from its first end
            va = c * table[ap, aq]
            vb = c * table[ap, bq]
            vc = c * table[bp, aq]
            vd = c * table[bp, bq]
            u[i] += vc - va
            u[j] += vd - vc
            w = vb + vc - va - vd
            if w < 0:
                truncated += 1
            elif w > 0:
                gsrc[m] = i
                gdst[m] = j
                cap[m] = w
                m += 1
    for i in range(n):
        index[nodes[i]] = -1
    return m, truncated


def build_move(edges: _Edges, a: np.ndarray, b: np.ndarray, part: np.ndarray) -> MoveGraph:
    """The graph of the binary move where node ``p`` chooses ``a[p]`` (0) or ``b[p]`` (1).

    ``part`` marks the nodes that take part (a boolean mask, or their indices); the others must
    have ``a == b`` (their label). Fixed neighbours contribute to the unary terms; each pairwise
    term between two moving nodes becomes an edge of capacity ``B + C - A - D`` (non-regular
    ones, with a negative value, are truncated to 0 and counted).
    """
    part = np.asarray(part)
    nodes = np.flatnonzero(part) if part.dtype == bool else part.astype(np.int64)
    u = np.empty(len(nodes), dtype=edges.dtype)
    src, dst, cap = edges.src_buffer, edges.dst_buffer, edges.cap_buffer
    m, truncated = _build_move_kernel(
        edges.unary_by_label,
        edges.indptr,
        edges.other,
        edges.cost,
        edges.first,
        edges.table,
        a,
        b,
        nodes,
        edges.index,
        u,
        src,
        dst,
        cap,
    )
    # copies: the buffers are reused by the next move
    return MoveGraph(
        nodes=nodes,
        unary=u,
        src=src[:m].copy(),
        dst=dst[:m].copy(),
        cap=cap[:m].copy(),
        n_truncated=int(truncated),
    )


def solve_move(move: MoveGraph, integer: bool, *, ties: str = "switch") -> tuple[np.ndarray, int | float]:
    """Minimum cut of a move graph: ``x`` (True = take ``b``) and the max-flow value.

    Where several cuts are minimal, ``ties="switch"`` returns the one that moves every undecided
    node to ``b`` (as GCO does), ``ties="keep"`` the one that keeps ``a`` (as the Middlebury MRF
    library does). The Boykov–Kolmogorov code labels undecided nodes with the source side, so
    "switch" solves the mirrored graph (``x' = 1 - x``: terminals and edge directions swapped).
    """
    n = len(move.nodes)
    if n == 0:
        return np.zeros(0, dtype=bool), 0
    total = np.abs(move.unary).sum() + move.cap.sum()
    graph_type = maxflow.Graph[int] if integer and total <= _INT32_MAX else maxflow.Graph[float]
    graph = graph_type(n, len(move.src))
    ids = np.asarray(graph.add_nodes(n))
    u = move.unary
    pay_one, pay_zero = np.maximum(u, 0), np.maximum(-u, 0)
    switch = ties == "switch"
    if len(move.src):
        head, tail = (move.dst, move.src) if switch else (move.src, move.dst)
        graph.add_edges(head, tail, move.cap, np.zeros_like(move.cap))
    # a node on the sink side pays its source capacity
    if switch:
        graph.add_grid_tedges(ids, pay_zero, pay_one)
    else:
        graph.add_grid_tedges(ids, pay_one, pay_zero)
    flow = graph.maxflow()
    sink_side = graph.get_grid_segments(ids)
    return (~sink_side if switch else sink_side), flow


def _label_order(n_labels: int, order: str, seed: int | None, cycle: int) -> np.ndarray:
    if order == "fixed":
        return np.arange(n_labels)
    rng = np.random.default_rng(None if seed is None else seed + cycle)
    return rng.permutation(n_labels)


TIES = ("switch", "keep")


SCHEDULES = ("adaptive", "full")


def _move_making(problem, labels, run: Run, moves, *, cycles: int, ties: str, schedule: str) -> Outcome:
    """The loop shared by expansion and swap: cycles of moves, keep a move only if it lowers E.

    ``moves(cycle, labels)`` yields ``(key, a, b, part)`` for each move of a full cycle. Two rules
    decide which moves run:

    * exact skip: a move whose key has seen no change of the labelling since its last try is
      skipped, since it would find none;
    * ``schedule="adaptive"`` (as GCO does): after a full cycle, only the keys that changed
      something in the previous cycle are tried, until such a cycle changes nothing; then a full
      cycle runs again. ``"full"`` tries every key in every cycle.

    Either way the run converges only after a full cycle without any change, so the result is
    a local minimum with respect to every move.
    """
    edges = _Edges(problem)
    labels = labels.copy().reshape(-1)
    energy = evaluate(problem, labels.reshape(problem.shape))
    n_moves = n_truncated = n_skipped = 0
    last_try: dict = {}
    changes = 0  # accepted moves so far
    status, cycle = "max_iter", 0
    timing = {"build_seconds": 0.0, "maxflow_seconds": 0.0, "update_seconds": 0.0}
    clock = time.perf_counter
    if run.record(0, labels.reshape(problem.shape), energy=energy):
        return Outcome(labels.reshape(problem.shape), iterations=0)
    stop = False
    full = True
    productive: set = set()
    for cycle in range(1, cycles + 1):
        changed = False
        productive_now: set = set()
        for key, a, b, part in moves(cycle, labels):
            if not full and key not in productive:
                continue
            if last_try.get(key, -1) == changes:
                n_skipped += 1
                continue
            last_try[key] = changes
            t0 = clock()
            move = build_move(edges, a, b, part)
            t1 = clock()
            x, _ = solve_move(move, edges.integer, ties=ties)
            t2 = clock()
            n_moves += 1
            n_truncated += move.n_truncated
            chosen = np.where(x, b[move.nodes], a[move.nodes])
            differs = chosen != labels[move.nodes]
            if differs.any():
                take, values = move.nodes[differs], chosen[differs]
                change = evaluate_change(problem, labels.reshape(problem.shape), take, values)
                if change.total < 0:
                    labels[take] = values  # in place: the move generator reads this array
                    energy = energy + change
                    changes += 1
                    changed = True
                    productive_now.add(key)
                    last_try[key] = changes
            timing["build_seconds"] += t1 - t0
            timing["maxflow_seconds"] += t2 - t1
            timing["update_seconds"] += clock() - t2
            if run.record(n_moves, labels.reshape(problem.shape), energy=energy):
                stop = True
                break
        if stop:
            break
        if not changed and full:
            status = "converged"
            break
        productive = productive_now
        full = schedule == "full" or not changed
    info = {
        "moves": n_moves,
        "skipped_moves": n_skipped,
        "truncated_terms": n_truncated,
        "accepted_moves": changes,
        **timing,
    }
    message = ""
    if n_truncated:
        message = (
            f"{n_truncated} non-regular pairwise terms were truncated over {n_moves} moves; "
            "moves that would raise the energy were rejected"
        )
    return Outcome(labels.reshape(problem.shape), status=status, iterations=cycle, message=message, info=info)


def _check(order: str, ties: str, schedule: str) -> None:
    if schedule not in SCHEDULES:
        raise OptionError(f"schedule must be one of {', '.join(SCHEDULES)}, got {schedule!r}")
    if order not in ("fixed", "random"):
        raise OptionError(f"label order must be 'fixed' or 'random', got {order!r}")
    if ties not in TIES:
        raise OptionError(f"ties must be one of {', '.join(TIES)}, got {ties!r}")


@register("expansion", init="zeros", monotone=True)
def alpha_expansion(
    problem,
    labels,
    run: Run,
    *,
    order: str = "fixed",
    seed: int | None = None,
    ties: str = "switch",
    schedule: str = "full",
) -> Outcome:
    """Alpha-expansion (Boykov, Veksler and Zabih 2001): every node may switch to label alpha.

    A cycle tries every label once; ``max_iter`` bounds the cycles (default 100) and the run
    stops when a full cycle changes nothing (status ``converged``). Each move is optimal for
    regular terms (``V(a, a) + V(b, c) <= V(a, c) + V(b, a)``, true for every metric); within a
    factor 2 max(V)/min(V) of the optimum for metrics. Energy never increases; the history has
    one point per move (``iteration`` counts moves).

    Parameters
    ----------
    order : {"fixed", "random"}
        Label order within a cycle: 0 .. L-1, or a permutation drawn from ``seed`` per cycle.
    seed : int, optional
        Seed of the random order.
    ties : {"switch", "keep"}
        Which optimal move to take when several are: the one that expands alpha as far as
        possible (GCO's choice; the default) or the one that changes least (the Middlebury MRF
        library's; with ``order="fixed"`` from all zeros it reproduces that library's results to
        the unit).
    schedule : {"full", "adaptive"}
        ``full`` tries every label in every cycle; ``adaptive`` (GCO's adaptive cycles) retries
        only the labels that changed something in the previous cycle until that stalls, then
        runs a full cycle. Both stop only after a full cycle without change.
    """
    _check(order, ties, schedule)
    n_labels = problem.n_labels

    def moves(cycle: int, current: np.ndarray) -> Iterator:
        for alpha in _label_order(n_labels, order, seed, cycle):
            part = current != alpha
            b = np.full_like(current, alpha)
            yield int(alpha), current, b, part

    return _move_making(problem, labels, run, moves, cycles=run.iterations(100), ties=ties, schedule=schedule)


@register("swap", init="zeros", monotone=True)
def alpha_beta_swap(
    problem,
    labels,
    run: Run,
    *,
    order: str = "fixed",
    seed: int | None = None,
    ties: str = "switch",
    schedule: str = "full",
) -> Outcome:
    """Alpha-beta swap (Boykov, Veksler and Zabih 2001): nodes labelled alpha or beta may trade.

    A cycle tries every pair ``alpha < beta`` once; ``max_iter`` bounds the cycles (default 100);
    the run stops when a full cycle changes nothing. Each move is optimal for semimetrics
    (``V(a, a) + V(b, b) <= V(a, b) + V(b, a)``). Energy never increases; the history has one
    point per move.

    Parameters
    ----------
    order : {"fixed", "random"}
        Pair order within a cycle: lexicographic, or shuffled from ``seed`` per cycle.
    seed : int, optional
    ties : {"switch", "keep"}
        Among optimal moves, the one that moves every undecided node to beta, or to alpha. With
        the default pair order (alpha ascending, beta descending, as the Middlebury MRF library)
        and "switch", that library's swap results are reproduced to the unit.
    schedule : {"full", "adaptive"}
        As for expansion, over pairs.
    """
    _check(order, ties, schedule)
    n_labels = problem.n_labels
    # the Middlebury MRF library's order: alpha ascending, beta descending from the top label
    pairs = [(a, b) for a in range(n_labels) for b in range(n_labels - 1, a, -1)]

    def moves(cycle: int, current: np.ndarray) -> Iterator:
        sequence = pairs
        if order == "random":
            rng = np.random.default_rng(None if seed is None else seed + cycle)
            sequence = [pairs[i] for i in rng.permutation(len(pairs))]
        for alpha, beta in sequence:
            part = (current == alpha) | (current == beta)
            if not part.any():
                continue
            a = np.where(part, alpha, current)
            b = np.where(part, beta, current)
            yield (alpha, beta), a, b, part

    return _move_making(problem, labels, run, moves, cycles=run.iterations(100), ties=ties, schedule=schedule)
