"""From a rectified pair to an energy: the usual recipe in one validated call."""

from __future__ import annotations

import numpy as np

from .costs import contrast_weights, cost_volume, disparity_range, gradient_weights
from .energy import SMOOTHNESS_KINDS, Problem, Smoothness
from .errors import InputError

__all__ = ["compute_disparity", "make_smoothness", "sgm_penalties", "stereo_problem"]


def make_smoothness(kind: str, truncation: float | None = None) -> Smoothness:
    """A :class:`Smoothness` from a family name and, for truncated families, ``truncation``."""
    if kind not in SMOOTHNESS_KINDS or kind == "table":
        valid = ", ".join(k for k in SMOOTHNESS_KINDS if k != "table")
        raise InputError(f"unknown smoothness {kind!r}; valid: {valid}")
    if kind.startswith("truncated_"):
        if truncation is None:
            raise InputError(f"{kind} smoothness needs a truncation (Vmax)")
        return Smoothness(kind, truncation)
    return Smoothness(kind)


def stereo_problem(
    left: np.ndarray,
    right: np.ndarray,
    *,
    dmin: int = 0,
    dmax: int | None = None,
    n_labels: int | None = None,
    metric: str = "bt",
    truncation: float | None = None,
    window: int = 1,
    smoothness: str = "truncated_linear",
    vmax: float | None = 2,
    lam: float = 20,
    neighborhood: int = 4,
    gradient_threshold: float | None = None,
    gradient_penalty: float = 2,
    contrast_sigma: float | None = None,
) -> Problem:
    """Build a stereo energy: cost volume, smoothness and (optionally) image-driven edge weights.

    Parameters
    ----------
    left, right : ndarray
        Rectified pair (grey or RGB, integer or float).
    dmin, dmax, n_labels : int
        Disparities ``dmin .. dmax`` (or ``n_labels`` of them); label ``l`` is ``dmin + l``.
    metric, truncation, window
        Matching cost, its cap and the aggregation window (see :func:`~energy_stereo.cost_volume`).
    smoothness : str
        ``potts``, ``linear``, ``truncated_linear``, ``quadratic`` or ``truncated_quadratic``.
    vmax : float, optional
        Truncation of the truncated families (ignored by the others).
    lam : float
        Smoothness weight; larger values give smoother maps.
    neighborhood : {4, 8}
    gradient_threshold, gradient_penalty : float
        The Middlebury benchmark's gradient cue: edges with ``sum_c dI^2 < C g^2`` get weight
        ``gradient_penalty`` (others 1).
    contrast_sigma : float, optional
        Exponential contrast weights instead (see :func:`~energy_stereo.contrast_weights`).
    """
    if gradient_threshold is not None and contrast_sigma is not None:
        raise InputError("choose either gradient weights or contrast weights, not both")
    disparities = disparity_range(dmin, dmax, n_labels)
    volume = cost_volume(
        left,
        right,
        dmin=int(disparities[0]),
        dmax=int(disparities[-1]),
        metric=metric,
        truncation=truncation,
        window=window,
    )
    smooth = make_smoothness(smoothness, vmax if smoothness.startswith("truncated_") else None)
    weights = None
    if gradient_threshold is not None:
        weights = gradient_weights(left, gradient_threshold, gradient_penalty, neighborhood=neighborhood)
    elif contrast_sigma is not None:
        weights = contrast_weights(left, contrast_sigma, neighborhood=neighborhood)
    return Problem(
        volume,
        smooth,
        lam,
        neighborhood=neighborhood,
        weights=weights,
        label_values=disparities.astype(np.float64),
        info={
            "dmin": int(disparities[0]),
            "dmax": int(disparities[-1]),
            "metric": metric,
            "truncation": truncation,
            "window": window,
        },
    )


def sgm_penalties(n_labels: int, p1: float, p2: float) -> Smoothness:
    """The SGM pairwise term as a table: 0, ``p1`` for a step of one label, ``p2`` beyond."""
    if not 0 <= p1 <= p2:
        raise InputError(f"SGM penalties need 0 <= P1 <= P2, got P1={p1}, P2={p2}")
    distance = np.abs(np.subtract.outer(np.arange(n_labels), np.arange(n_labels)))
    return Smoothness.from_table(np.where(distance == 0, 0, np.where(distance == 1, p1, p2)))


def compute_disparity(
    left: np.ndarray,
    right: np.ndarray,
    *,
    max_disparity: int,
    min_disparity: int = 0,
    paths: int = 8,
    p1: float = 10.0,
    p2: float = 120.0,
    p2_edge: float = 0.5,
    lr_tolerance: float = 1.0,
    speckle_size: int = 100,
    median: int = 3,
    fill: bool = True,
    refine: bool = False,
) -> np.ndarray:
    """The library's default stereo pipeline: a float disparity map in pixels (inf = invalid).

    Census costs (7x9 patch), semi-global matching over ``paths`` paths with penalties ``p1``
    (one-label steps) and ``p2`` (larger jumps; scaled by ``p2_edge`` across strong image edges,
    Hirschmüller's intensity-adapted P2), with ``refine`` a sub-pixel parabola fit (it costs
    accuracy at 1 px against integer ground truth), a left-right check against the right view
    read off the same aggregated volume, speckle removal, a median filter and, with
    ``fill``, occlusions filled from the background side (otherwise left as inf).
    """
    from solvers.sgm import aggregate

    from .postprocess import (
        fill_invalid,
        left_right_check,
        median_filter,
        remove_speckles,
        right_disparity,
        subpixel,
    )

    if max_disparity <= min_disparity:
        raise InputError(f"max_disparity ({max_disparity}) must exceed min_disparity ({min_disparity})")
    volume = cost_volume(left, right, dmin=min_disparity, dmax=max_disparity, metric="census")
    grey = np.asarray(left, dtype=np.float64)
    weights = gradient_weights(grey, threshold=10, penalty=1) if p2_edge == 1 else None
    if weights is None:
        # edge weight 1 in flat regions, p2_edge across an intensity step of more than 10 grey levels
        weights = [np.where(w > 1, 1.0, p2_edge) for w in gradient_weights(grey, threshold=10, penalty=2)]
    problem = Problem(volume, sgm_penalties(volume.shape[2], p1, p2), 1, weights=weights)
    total = aggregate(problem, paths)
    labels = np.argmin(total, axis=-1)
    disparity = (
        subpixel(total, labels, dmin=min_disparity) if refine else (labels + min_disparity).astype(float)
    )
    checked = left_right_check(disparity, right_disparity(total, min_disparity), lr_tolerance)
    cleaned = remove_speckles(checked, speckle_size, 1.0)
    smoothed = median_filter(cleaned, median)
    return fill_invalid(smoothed) if fill else smoothed
