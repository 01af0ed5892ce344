"""From a rectified pair to an energy: the usual recipe in one validated call."""

from __future__ import annotations

import numpy as np

from .costs import contrast_weights, cost_volume, disparity_range, gradient_weights
from .energy import SMOOTHNESS_KINDS, Problem, Smoothness
from .errors import InputError

__all__ = ["make_smoothness", "stereo_problem"]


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
