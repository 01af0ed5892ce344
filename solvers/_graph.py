"""Adjacency of a problem's graph in compressed (CSR) form, for the node-wise kernels."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Adjacency:
    """Neighbours of every node: ``nbr[indptr[p]:indptr[p+1]]``.

    ``cost`` is ``lambda * w`` of the edge and ``first`` is True where ``p`` is the edge's first
    end (so the pairwise term reads ``V[l_p, l_q]``), False where it is the second
    (``V[l_q, l_p]``); this keeps asymmetric tables right.
    """

    indptr: np.ndarray
    nbr: np.ndarray
    cost: np.ndarray
    first: np.ndarray


def adjacency(problem) -> Adjacency:
    """The CSR adjacency of ``problem`` with edge costs in its working dtype."""
    src, dst, weight = problem.edges()
    n = problem.n_nodes
    node = np.concatenate([src, dst])
    order = np.argsort(node, kind="stable")
    scaled = (weight * problem.lam).astype(problem.dtype)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(node, minlength=n), out=indptr[1:])
    return Adjacency(
        indptr=indptr,
        nbr=np.concatenate([dst, src])[order].astype(np.int64),
        cost=np.concatenate([scaled, scaled])[order],
        first=np.concatenate([np.ones(len(src), bool), np.zeros(len(dst), bool)])[order],
    )
