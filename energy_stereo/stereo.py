"""From a rectified pair to an energy: the usual recipe in one validated call."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from .costs import contrast_weights, cost_volume, disparity_range, gradient_weights
from .energy import SMOOTHNESS_KINDS, Problem, Smoothness
from .errors import InputError

__all__ = [
    "AGGREGATIONS",
    "WindowStudy",
    "compute_disparity",
    "make_smoothness",
    "sgm_penalties",
    "stereo_problem",
    "window_size_study",
]

#: Window aggregations of :func:`window_size_study`.
AGGREGATIONS = ("box", "shiftable", "adaptive")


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
    metric: str = "ad_census",
    paths: int = 8,
    p1: float = 0.75,
    p2: float = 2.0,
    edge_factor: float = 0.5,
    edge_threshold: float = 10.0,
    lr_tolerance: float = 1.0,
    speckle_size: int = 100,
    median: int = 3,
    fill: bool = True,
    weighted_median: int = 9,
    refine: bool = False,
) -> np.ndarray:
    """The library's default stereo pipeline: a float disparity map in pixels (inf = invalid).

    1. Matching cost ``metric`` (default AD-Census, :func:`~energy_stereo.costs.ad_census_cost`,
       with Mei et al.'s constants; values in ``[0, 2)``).
    2. Semi-global matching over ``paths`` paths (:func:`solvers.sgm.aggregate`) with penalty
       ``p1`` for a one-pixel step and ``p2`` for larger jumps. Across an image edge (grey-level
       step above ``edge_threshold``) both are scaled by ``edge_factor``, so depth edges snap to
       intensity edges (Hirschmüller's intensity-adapted P2).
    3. Winner-take-all on the aggregated volume; with ``refine`` a sub-pixel parabola fit (it
       costs accuracy at 1 px against integer ground truth, hence off by default).
    4. Left-right check against the right view read off the same volume (``lr_tolerance`` px),
       speckle removal (regions under ``speckle_size`` px), a ``median`` filter.
    5. With ``fill``: invalid pixels filled from the background side along their row, then a
       colour-weighted median of radius ``weighted_median`` (0 to skip) guided by the left
       image, which repairs the filled streaks along colour edges. Without ``fill`` invalid
       pixels stay ``inf``.

    With the defaults this scores 2.0 / 0.9 / 7.8 / 3.1 % bad pixels (> 1 px, non-occluded) on
    Middlebury tsukuba / venus / teddy / cones in about 1 s per pair (``energy-stereo bench
    stereo`` measures it beside OpenCV).
    """
    from solvers.sgm import aggregate

    from .postprocess import (
        fill_invalid,
        left_right_check,
        median_filter,
        remove_speckles,
        right_disparity,
        subpixel,
        weighted_median_filter,
    )

    if max_disparity <= min_disparity:
        raise InputError(f"max_disparity ({max_disparity}) must exceed min_disparity ({min_disparity})")
    if not 0 < edge_factor <= 1:
        raise InputError(f"edge_factor must lie in (0, 1], got {edge_factor}")
    volume = cost_volume(left, right, dmin=min_disparity, dmax=max_disparity, metric=metric)
    volume = volume.astype(np.float32, copy=False)
    steps = gradient_weights(np.asarray(left, dtype=np.float64), threshold=edge_threshold, penalty=2)
    weights = [np.where(w > 1, 1.0, edge_factor) for w in steps]  # 2 marks a flat edge
    problem = Problem(volume, sgm_penalties(volume.shape[2], p1, p2), 1, weights=weights)
    total = aggregate(problem, paths)
    labels = np.argmin(total, axis=-1)
    disparity = (
        subpixel(total, labels, dmin=min_disparity) if refine else (labels + min_disparity).astype(float)
    )
    checked = left_right_check(disparity, right_disparity(total, min_disparity), lr_tolerance)
    cleaned = remove_speckles(checked, speckle_size, 1.0)
    smoothed = median_filter(cleaned, median)
    if not fill:
        return smoothed
    filled = fill_invalid(smoothed)
    if weighted_median == 0:
        return filled
    return weighted_median_filter(filled, left, radius=weighted_median)


@dataclass
class WindowStudy:
    """Error against window size: the lecture's "effect of window size" figure, as data.

    ``bad[region][i]`` is the bad-pixel rate (> ``threshold`` px) of winner-take-all with the
    window ``sizes[i]``; ``seconds[i]`` the time of aggregation plus WTA. ``to_dict`` gives a
    JSON-ready record; :func:`energy_stereo.visualize.plot_window_study` draws it.
    """

    scene: str
    metric: str
    aggregation: str
    threshold: float
    sizes: list[int]
    bad: dict[str, list[float]] = field(default_factory=dict)
    seconds: list[float] = field(default_factory=list)

    def best(self, region: str = "nonocc") -> int:
        """The window size with the fewest bad pixels in ``region``."""
        rates = self.bad[region]
        return self.sizes[int(np.nanargmin(rates))]

    def to_dict(self) -> dict:
        return asdict(self)


def window_size_study(
    left: np.ndarray,
    right: np.ndarray,
    gt: np.ndarray,
    masks: Mapping[str, np.ndarray] | None = None,
    *,
    max_disparity: int,
    min_disparity: int = 0,
    sizes: Sequence[int] = (1, 3, 5, 7, 9, 11, 15, 21, 27),
    metric: str = "absolute",
    truncation: float | None = None,
    aggregation: str = "box",
    threshold: float = 1.0,
    name: str = "scene",
) -> WindowStudy:
    """Winner-take-all disparity with each window size, scored against ground truth.

    Small windows are noisy in weak texture; large ones fatten the foreground at depth edges
    (the ``disc`` region), so the error curve has a minimum in between. ``aggregation`` is a
    centred box (``box``), the best window containing the pixel (``shiftable``), or adaptive
    support weights (``adaptive``, slow for large windows).

    Parameters
    ----------
    left, right, gt : ndarray
        Rectified pair and left ground truth in pixels (NaN/inf = unknown).
    masks : mapping, optional
        Evaluation regions (e.g. a scene's ``nonocc``/``all``/``disc``); default every pixel
        with ground truth.
    sizes : sequence of int
        Odd window sizes.
    """
    import time

    from .costs import aggregate_adaptive_weights, aggregate_box, aggregate_shiftable
    from .evaluation import score_disparity

    if aggregation not in AGGREGATIONS:
        raise InputError(f"unknown aggregation {aggregation!r}; valid: {', '.join(AGGREGATIONS)}")
    sizes = [int(w) for w in sizes]
    if not sizes or any(w < 1 or w % 2 == 0 for w in sizes):
        raise InputError(f"window sizes must be odd and >= 1, got {list(sizes)}")
    volume = cost_volume(
        left, right, dmin=min_disparity, dmax=max_disparity, metric=metric, truncation=truncation
    )
    study = WindowStudy(name, metric, aggregation, float(threshold), sizes)
    for size in sizes:
        start = time.perf_counter()
        if aggregation == "box":
            total = aggregate_box(volume, size)
        elif aggregation == "shiftable":
            total = aggregate_shiftable(volume, size)
        else:
            total = aggregate_adaptive_weights(volume, left, right, size=size, dmin=min_disparity)
        disparity = (np.argmin(total, axis=-1) + min_disparity).astype(np.float64)
        study.seconds.append(time.perf_counter() - start)
        score = score_disparity(disparity, gt, masks, thresholds=(threshold,))
        for region in score.regions:
            study.bad.setdefault(region, []).append(score.bad(region, threshold))
    return study
