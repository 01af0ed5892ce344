"""Matching costs: the disparity-space image (DSI) ``C(y, x, d)`` and edge weights.

Label ``l`` of a cost volume stands for the disparity ``d = dmin + l``: left pixel ``(x, y)`` is
compared with right pixel ``(x - d, y)``. Volumes are labels-last arrays ``(H, W, L)``; integer
images give integer (exact) costs unless a float dtype is asked for.

The out-of-image policy decides the cost where ``x - d`` falls outside the right image:
``"worst"`` (the largest cost the metric can produce for this image type, truncated like every
other cost), ``"clamp"`` (compare with the nearest column of the right image), or a number.

References
----------
S. Birchfield and C. Tomasi, "A Pixel Dissimilarity Measure That Is Insensitive to Image
Sampling", IEEE TPAMI 20(4), 1998.
D. Scharstein and R. Szeliski, "A taxonomy and evaluation of dense two-frame stereo
correspondence algorithms", IJCV 47, 2002 (matching cost and aggregation steps).
"""

from __future__ import annotations

import numpy as np

from ._cost_kernels import census_codes, hamming_cost, shifted_cost, support_weight_aggregate
from .errors import InputError

__all__ = [
    "METRICS",
    "ad_census_cost",
    "aggregate_adaptive_weights",
    "aggregate_box",
    "aggregate_shiftable",
    "birchfield_tomasi",
    "census_cost",
    "census_transform",
    "contrast_weights",
    "cost_volume",
    "disparity_range",
    "gradient_weights",
    "pixel_cost",
    "zncc_cost",
]

METRICS = ("absolute", "squared", "bt", "bt_squared", "census", "zncc", "ad_census")


def _as_image(image: np.ndarray, name: str) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[2] not in (1, 2, 3, 4):
        raise InputError(f"{name} image must be (H, W) or (H, W, C) with C <= 4, got {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"{name} image is empty: {image.shape}")
    if not (np.issubdtype(image.dtype, np.integer) or np.issubdtype(image.dtype, np.floating)):
        raise InputError(f"{name} image must be integer or float, got dtype {image.dtype}")
    if np.issubdtype(image.dtype, np.floating) and not np.all(np.isfinite(image)):
        raise InputError(f"{name} image has NaN or inf values")
    return image


def _check_pair(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    left, right = _as_image(left, "left"), _as_image(right, "right")
    if left.shape != right.shape:
        raise InputError(f"left and right images differ in size: {left.shape} vs {right.shape}")
    if np.issubdtype(left.dtype, np.integer) != np.issubdtype(right.dtype, np.integer):
        raise InputError(f"left and right images differ in type: {left.dtype} vs {right.dtype}")
    return left, right


def disparity_range(dmin: int = 0, dmax: int | None = None, n_labels: int | None = None) -> np.ndarray:
    """The integer disparities ``dmin .. dmax`` of the labels (one of dmax, n_labels given)."""
    if (dmax is None) == (n_labels is None):
        raise InputError("give exactly one of dmax and n_labels")
    if n_labels is not None:
        if n_labels < 1:
            raise InputError(f"the disparity range is empty: n_labels = {n_labels}")
        dmax = dmin + n_labels - 1
    if int(dmax) != dmax or int(dmin) != dmin:
        raise InputError(f"disparities must be integers, got dmin={dmin}, dmax={dmax}")
    if dmax < dmin:
        raise InputError(f"the disparity range is empty: dmin={dmin} > dmax={dmax}")
    return np.arange(int(dmin), int(dmax) + 1)


def _value_range(left: np.ndarray, right: np.ndarray) -> int | float:
    if left.dtype.kind == "u":
        return int(np.iinfo(left.dtype).max)
    if left.dtype.kind == "i":
        return int(max(left.max(), right.max()) - min(left.min(), right.min()))
    return float(max(left.max(), right.max()) - min(left.min(), right.min()))


def _work(image: np.ndarray) -> np.ndarray:
    # int32 holds every sum of squared 16-bit differences of up to 4 channels only for 8-bit
    # images; wider integer images use int64.
    if np.issubdtype(image.dtype, np.integer):
        return image.astype(np.int32 if image.dtype.itemsize == 1 else np.int64)
    return image.astype(np.float64)


def _shift_cost(
    left: np.ndarray,
    right: np.ndarray,
    disparities: np.ndarray,
    metric: str,
    out_of_image: str | float,
    worst: int | float,
    truncation: int | float | None,
    dtype: np.dtype,
) -> np.ndarray:
    """Shared driver of the pixel costs: policy checks, then one compiled loop."""
    height, width, _ = left.shape
    if isinstance(out_of_image, str):
        if out_of_image not in ("worst", "clamp"):
            raise InputError(f"out_of_image must be 'worst', 'clamp' or a number, got {out_of_image!r}")
        fill = worst
    else:
        fill = out_of_image
        if not np.isfinite(fill) or fill < 0:
            raise InputError(f"out_of_image cost must be a finite number >= 0, got {fill}")
    if truncation is not None and (not np.isfinite(truncation) or truncation < 0):
        raise InputError(f"truncation must be a finite number >= 0, got {truncation}")
    integer = (
        left.dtype.kind in "iu"
        and float(fill).is_integer()
        and (truncation is None or float(truncation).is_integer())
    )
    work = np.int64 if integer else np.float64
    lw, rw = left.astype(work), right.astype(work)
    if metric.startswith("bt"):
        lo1, hi1 = _bt_bounds(lw)
        lo2, hi2 = _bt_bounds(rw)
    else:
        lo1 = hi1 = lo2 = hi2 = lw
    volume = np.empty((height, width, len(disparities)), dtype=dtype)
    shifted_cost(
        lw,
        rw,
        lo1,
        hi1,
        lo2,
        hi2,
        np.ascontiguousarray(disparities, dtype=np.int64),
        METRICS.index(metric),
        work(fill),
        work(0 if truncation is None else truncation),
        truncation is not None,
        out_of_image == "clamp",
        volume,
    )
    return volume


def _resolve_dtype(left: np.ndarray, dtype, truncation, fill) -> np.dtype:
    if dtype is not None:
        return np.dtype(dtype)
    exact = (
        np.issubdtype(left.dtype, np.integer)
        and (truncation is None or float(truncation).is_integer())
        and (isinstance(fill, str) or float(fill).is_integer())
    )
    return np.dtype(np.int32 if exact else np.float32)


def pixel_cost(
    left: np.ndarray,
    right: np.ndarray,
    disparities: np.ndarray,
    *,
    metric: str = "absolute",
    truncation: float | None = None,
    out_of_image: str | float = "worst",
    dtype: np.dtype | None = None,
) -> np.ndarray:
    """Pixel-wise absolute or squared differences summed over colour channels.

    Parameters
    ----------
    left, right : ndarray, (H, W) or (H, W, C)
        The rectified pair, integer or float.
    disparities : array_like of int
        Disparity of each label (e.g. :func:`disparity_range`).
    metric : {"absolute", "squared"}
        ``sum_c |L - R|`` or ``sum_c (L - R)^2``.
    truncation : float, optional
        Costs are capped at this value (in cost units), making the data term robust.
    out_of_image : {"worst", "clamp"} or float
        Cost where ``x - d`` leaves the right image (see the module docstring).
    dtype : dtype, optional
        Output type; default int32 for integer images (exact), float32 otherwise.

    Returns
    -------
    ndarray, (H, W, L)
    """
    left, right = _check_pair(left, right)
    if metric not in ("absolute", "squared"):
        raise InputError(f"unknown pixel metric {metric!r}; valid: absolute, squared")
    disparities = np.asarray(disparities, dtype=np.int64).ravel()
    channels = left.shape[2]
    span = _value_range(left, right)
    worst = channels * (span if metric == "absolute" else span * span)
    out_dtype = _resolve_dtype(left, dtype, truncation, out_of_image)
    return _shift_cost(left, right, disparities, metric, out_of_image, worst, truncation, out_dtype)


def _bt_bounds(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of a pixel and its half-pixel neighbours (averages floored for integers)."""
    if image.shape[1] == 1:
        return image, image
    left_nb = np.concatenate([image[:, :1], image[:, :-1]], axis=1)
    right_nb = np.concatenate([image[:, 1:], image[:, -1:]], axis=1)
    if np.issubdtype(image.dtype, np.integer):
        half_l, half_r = (image + left_nb) // 2, (image + right_nb) // 2
    else:
        half_l, half_r = (image + left_nb) / 2, (image + right_nb) / 2
    lo = np.minimum(np.minimum(image, half_l), half_r)
    hi = np.maximum(np.maximum(image, half_l), half_r)
    return lo, hi


def birchfield_tomasi(
    left: np.ndarray,
    right: np.ndarray,
    disparities: np.ndarray,
    *,
    squared: bool = False,
    truncation: float | None = None,
    out_of_image: str | float = "worst",
    dtype: np.dtype | None = None,
) -> np.ndarray:
    """The sampling-insensitive dissimilarity of Birchfield and Tomasi (1998).

    For each image ``lo``/``hi`` are the min/max of the pixel value and the averages with its left
    and right neighbours (rounded down for integer images; at the first and last column the
    missing neighbour's average is the pixel itself). Per channel ``bt = min(max(0, c1 - hi2,
    lo2 - c1), max(0, c2 - hi1, lo1 - c2))``; the cost is ``sum_c bt`` or, with ``squared``,
    ``sum_c bt^2``. This is exactly the data term of the Middlebury MRF benchmark.

    Parameters are those of :func:`pixel_cost`; ``truncation`` is in cost units (the benchmark
    truncates absolute costs at ``channels * t`` and squared costs at ``t * t``).
    """
    left, right = _check_pair(left, right)
    disparities = np.asarray(disparities, dtype=np.int64).ravel()
    channels = left.shape[2]
    span = _value_range(left, right)
    worst = channels * (span * span if squared else span)
    out_dtype = _resolve_dtype(left, dtype, truncation, out_of_image)
    metric = "bt_squared" if squared else "bt"
    return _shift_cost(left, right, disparities, metric, out_of_image, worst, truncation, out_dtype)


def _grey(image: np.ndarray) -> np.ndarray:
    """Float64 grey image: the channel mean of a colour image."""
    image = np.asarray(image)
    return (image.mean(axis=2) if image.ndim == 3 else image).astype(np.float64)


def _patch(patch: int | tuple[int, int], name: str) -> tuple[int, int]:
    size = (patch, patch) if np.isscalar(patch) else tuple(patch)
    if len(size) != 2 or any(int(s) != s or s < 1 or s % 2 == 0 for s in size):
        raise InputError(f"{name} must be an odd size >= 1 or a pair of them, got {patch!r}")
    return int(size[0]), int(size[1])


def census_transform(image: np.ndarray, patch: int | tuple[int, int] = (7, 9)) -> np.ndarray:
    """The census transform (Zabih and Woodfill, ECCV 1994): per pixel, one bit per neighbour of
    the ``(h, w)`` patch, set where the neighbour is darker than the centre (uint64 codes).

    Colour images are compared on their channel mean; borders are replicated. ``h * w - 1``
    must not exceed 64.
    """
    h, w = _patch(patch, "census patch")
    if h * w - 1 > 64:
        raise InputError(f"a census patch has at most 64 neighbours, got {h}x{w}")
    grey = _grey(_as_image(image, "image"))
    codes = np.empty(grey.shape, dtype=np.uint64)
    padded = np.pad(grey, ((h // 2, h // 2), (w // 2, w // 2)), mode="edge")
    census_codes(padded, h // 2, w // 2, codes)
    return codes


def census_cost(
    left: np.ndarray,
    right: np.ndarray,
    disparities: np.ndarray,
    *,
    patch: int | tuple[int, int] = (7, 9),
    out_of_image: str | float = "worst",
    dtype: np.dtype | type = np.int32,
) -> np.ndarray:
    """Hamming distance of the census codes of left ``(x, y)`` and right ``(x - d, y)``.

    The distances are written as ``dtype`` (int32 by default; float32 saves a conversion
    where a float volume is wanted).

    A robust cost: invariant to any monotonic change of brightness, and to outliers within the
    patch up to the bits they flip. ``"worst"`` is the number of bits.

    References
    ----------
    R. Zabih and J. Woodfill, "Non-parametric local transforms for computing visual
    correspondence", ECCV 1994. H. Hirschmüller and D. Scharstein, "Evaluation of stereo
    matching costs on images with radiometric differences", IEEE TPAMI 31(9), 2009.
    """
    left, right = _check_pair(left, right)
    h, w = _patch(patch, "census patch")
    bits = h * w - 1
    fill, clamp = _fill(out_of_image, bits)
    if np.dtype(dtype) not in [np.dtype(t) for t in (np.int16, np.int32, np.int64, np.float32, np.float64)]:
        raise InputError(f"census costs are int16, int32, int64, float32 or float64, got {np.dtype(dtype)}")
    volume = np.empty((*left.shape[:2], len(disparities)), dtype=dtype)
    hamming_cost(
        census_transform(left, (h, w)),
        census_transform(right, (h, w)),
        np.ascontiguousarray(disparities, dtype=np.int64),
        round(fill),
        clamp,
        volume,
    )
    return volume


def _fill(out_of_image: str | float, worst: float) -> tuple[float, bool]:
    if isinstance(out_of_image, str):
        if out_of_image not in ("worst", "clamp"):
            raise InputError(f"out_of_image must be 'worst', 'clamp' or a number, got {out_of_image!r}")
        return worst, out_of_image == "clamp"
    if not np.isfinite(out_of_image) or out_of_image < 0:
        raise InputError(f"out_of_image cost must be a finite number >= 0, got {out_of_image}")
    return float(out_of_image), False


def zncc_cost(
    left: np.ndarray,
    right: np.ndarray,
    disparities: np.ndarray,
    *,
    patch: int | tuple[int, int] = 5,
    out_of_image: str | float = "worst",
) -> np.ndarray:
    """``1 - ZNCC`` of the ``(h, w)`` patches around left ``(x, y)`` and right ``(x - d, y)``.

    Zero-mean normalised cross-correlation on the grey images, from box sums (O(1) per pixel
    and disparity, any patch size); float32 in ``[0, 2]``, 0 for patches equal up to gain and
    offset. A flat patch (no variance) correlates with nothing: cost 1. ``"worst"`` is 2.
    """
    import cv2

    left, right = _check_pair(left, right)
    h, w = _patch(patch, "zncc patch")
    fill, clamp = _fill(out_of_image, 2.0)
    a, b = _grey(left), _grey(right)
    height, width = a.shape

    def box(img: np.ndarray) -> np.ndarray:
        return cv2.boxFilter(img, cv2.CV_64F, (w, h), normalize=True, borderType=cv2.BORDER_REFLECT)

    mean_a, mean_b = box(a), box(b)
    var_a = np.maximum(box(a * a) - mean_a**2, 0.0)
    var_b = np.maximum(box(b * b) - mean_b**2, 0.0)
    volume = np.empty((height, width, len(disparities)), dtype=np.float32)
    cols = np.arange(width)
    for k, d in enumerate(np.asarray(disparities, dtype=np.int64)):
        src = np.clip(cols - d, 0, width - 1)
        shifted = b[:, src]
        cross = box(a * shifted) - mean_a * mean_b[:, src]
        denom = np.sqrt(var_a * var_b[:, src])
        flat = denom < 1e-6 * max(1.0, float(np.max(var_a, initial=0.0)))
        zncc = np.where(flat, 0.0, cross / np.where(flat, 1.0, denom))
        cost = 1.0 - np.clip(zncc, -1.0, 1.0)
        if not clamp:
            outside = (cols - d < 0) | (cols - d >= width)
            cost[:, outside] = fill
        volume[..., k] = cost
    return volume


def ad_census_cost(
    left: np.ndarray,
    right: np.ndarray,
    disparities: np.ndarray,
    *,
    lambda_census: float = 30.0,
    lambda_ad: float = 10.0,
    patch: int | tuple[int, int] = (7, 9),
    out_of_image: str | float = "worst",
) -> np.ndarray:
    """AD-Census: ``rho(census, lambda_census) + rho(AD, lambda_ad)``, ``rho(c, l) = 1 - exp(-c / l)``.

    ``AD`` is the mean over the channels of the absolute colour difference and ``census`` the
    Hamming distance of :func:`census_cost`. The robust exponential bounds each term by 1, so
    neither dominates: census is reliable in texture and under radiometric change, AD in
    repetitive or flat regions where census codes are alike. Float32 in ``[0, 2)``; ``"worst"``
    is the value for the largest cost of each term.

    References
    ----------
    X. Mei, X. Sun, M. Zhou, S. Jiao, H. Wang and X. Zhang, "On building an accurate stereo
    matching system on graphics hardware", ICCV Workshops 2011 (the defaults are theirs).
    """
    if lambda_census <= 0 or lambda_ad <= 0:
        raise InputError(f"AD-Census lambdas must be > 0, got {lambda_census} and {lambda_ad}")
    left, right = _check_pair(left, right)
    census = census_cost(left, right, disparities, patch=patch, out_of_image=out_of_image)
    channels = 1 if left.ndim == 2 else left.shape[2]
    integer = np.issubdtype(left.dtype, np.integer) and np.issubdtype(right.dtype, np.integer)
    absolute = pixel_cost(
        left,
        right,
        disparities,
        metric="absolute",
        out_of_image=out_of_image,
        dtype=None if integer else np.float32,
    )

    def rho(cost: np.ndarray, scale: float) -> np.ndarray:
        if cost.dtype.kind in "iu" and cost.size and 0 <= cost.min() and cost.max() <= 1 << 16:
            # integer costs: look the robust term up (exactly the same values, a third of the time)
            return np.take(-np.expm1(-np.arange(int(cost.max()) + 1) / scale).astype(np.float32), cost)
        return -np.expm1(-cost.astype(np.float32) / np.float32(scale))

    volume = rho(census, lambda_census)
    volume += rho(absolute, channels * lambda_ad)
    return volume


def aggregate_box(volume: np.ndarray, size: int, *, mode: str = "sum") -> np.ndarray:
    """Sum (or mean) of the costs over a ``size x size`` window around each pixel.

    Uses integral images over all labels at once, so the cost is independent of the window size.
    The image is mirrored at its borders (``reflect``, edge pixel repeated), so every window holds
    ``size^2`` costs. Integer volumes stay integer and exact with ``mode="sum"``; a window of
    absolute differences is SAD, of squared differences SSD.

    Parameters
    ----------
    volume : ndarray, (H, W, L)
    size : int
        Odd window width; 1 returns a copy.
    mode : {"sum", "mean"}
    """
    volume = np.asarray(volume)
    if volume.ndim != 3:
        raise InputError(f"cost volume must be (H, W, L), got {volume.shape}")
    if int(size) != size or size < 1 or size % 2 == 0:
        raise InputError(f"window size must be a positive odd integer, got {size}")
    if mode not in ("sum", "mean"):
        raise InputError(f"aggregation mode must be 'sum' or 'mean', got {mode!r}")
    size = int(size)
    if size == 1:
        return volume.astype(np.float32 if mode == "mean" and volume.dtype.kind in "iu" else volume.dtype)
    radius = size // 2
    integer = np.issubdtype(volume.dtype, np.integer)
    acc = np.int64 if integer else np.float64
    padded = np.pad(volume, ((radius, radius), (radius, radius), (0, 0)), mode="symmetric")
    integral = np.zeros((padded.shape[0] + 1, padded.shape[1] + 1, volume.shape[2]), dtype=acc)
    np.cumsum(padded, axis=0, dtype=acc, out=integral[1:, 1:])
    np.cumsum(integral[1:, 1:], axis=1, out=integral[1:, 1:])
    height, width = volume.shape[:2]
    total = (
        integral[size : size + height, size : size + width]
        - integral[:height, size : size + width]
        - integral[size : size + height, :width]
        + integral[:height, :width]
    )
    if mode == "mean":
        return (total / (size * size)).astype(np.float32)
    if integer:
        info = np.iinfo(np.int32)
        if total.max(initial=0) <= info.max and total.min(initial=0) >= info.min:
            return total.astype(np.int32)
        return total
    return total.astype(volume.dtype)


def aggregate_shiftable(volume: np.ndarray, size: int) -> np.ndarray:
    """Shiftable windows: per pixel and label, the least ``size x size`` box sum among all the
    windows that contain the pixel (not only the one centred on it).

    A window that straddles a depth edge gets a high cost at every label; shifting it to lie on
    one side of the edge keeps the foreground fattening of box windows small. Computed as a
    ``size x size`` minimum filter of the box sums, so it costs O(1) per pixel and label.
    Integer volumes stay integer.

    References
    ----------
    A. F. Bobick and S. S. Intille, "Large occlusion stereo", IJCV 33(3), 1999;
    D. Scharstein and R. Szeliski, IJCV 2002, Sec. 3.2 (shiftable windows as a min filter).
    """
    from scipy.ndimage import minimum_filter

    total = aggregate_box(volume, size)
    if size == 1:
        return total
    return minimum_filter(total, size=(size, size, 1), mode="nearest")


def _lab(image: np.ndarray) -> np.ndarray:
    """CIELab (L in 0..100) of an RGB image, or the grey level scaled to 0..100."""
    import cv2

    image = _as_image(image, "image").astype(np.float32)
    scale = 1.0 / 255.0 if image.max(initial=0) > 1.0 else 1.0
    if image.shape[2] == 3:
        return cv2.cvtColor(image * scale, cv2.COLOR_RGB2LAB).astype(np.float64)
    return (image[..., :1] * (100.0 * scale)).astype(np.float64)


def aggregate_adaptive_weights(
    volume: np.ndarray,
    left: np.ndarray,
    right: np.ndarray | None = None,
    *,
    size: int = 35,
    gamma_c: float = 5.0,
    gamma_p: float = 17.5,
    dmin: int = 0,
) -> np.ndarray:
    """Adaptive support weights (Yoon and Kweon): a window sum in which each neighbour ``q`` of
    ``p`` weighs ``exp(-(dc(p, q) / gamma_c + dg(p, q) / gamma_p))``.

    ``dc`` is the CIELab colour distance and ``dg`` the distance in pixels, so the support
    follows the colour segment of ``p`` without any segmentation. With ``right`` the weights
    are symmetric, ``w(p, q) w(p_d, q_d)`` with ``p_d`` the matching right pixel, as in the
    paper; without it, left weights only (a third faster, slightly fattened at depth edges).
    The result is the normalised sum (float32). The cost is ``O(size^2)`` per pixel and label:
    the paper's ``size = 35`` takes tens of seconds on a 450x375 pair with 60 labels.

    References
    ----------
    K.-J. Yoon and I. S. Kweon, "Adaptive Support-Weight Approach for Correspondence Search",
    IEEE TPAMI 28(4), 2006 (defaults: 35x35 window, gamma_c = 5, gamma_p = 17.5).
    """
    volume = np.asarray(volume)
    if volume.ndim != 3:
        raise InputError(f"cost volume must be (H, W, L), got {volume.shape}")
    if int(size) != size or size < 1 or size % 2 == 0:
        raise InputError(f"window size must be a positive odd integer, got {size}")
    if gamma_c <= 0 or gamma_p <= 0:
        raise InputError(f"gamma_c and gamma_p must be > 0, got {gamma_c} and {gamma_p}")
    lab_left = _lab(left)
    if lab_left.shape[:2] != volume.shape[:2]:
        raise InputError(f"image {lab_left.shape[:2]} and cost volume {volume.shape[:2]} differ in size")
    if right is None:
        lab_right = np.empty((0, 0, lab_left.shape[2]))
    else:
        lab_right = _lab(right)
        if lab_right.shape != lab_left.shape:
            raise InputError(f"left {lab_left.shape} and right {lab_right.shape} images differ in shape")
    out = np.empty(volume.shape, dtype=np.float32)
    disparities = np.arange(dmin, dmin + volume.shape[2], dtype=np.int64)
    support_weight_aggregate(
        np.ascontiguousarray(volume, dtype=np.float32),
        lab_left,
        lab_right,
        disparities,
        int(size) // 2,
        float(gamma_c),
        float(gamma_p),
        out,
    )
    return out


def cost_volume(
    left: np.ndarray,
    right: np.ndarray,
    *,
    dmin: int = 0,
    dmax: int | None = None,
    n_labels: int | None = None,
    metric: str = "absolute",
    truncation: float | None = None,
    out_of_image: str | float = "worst",
    window: int = 1,
    aggregation: str = "sum",
    dtype: np.dtype | None = None,
    patch: int | tuple[int, int] | None = None,
) -> np.ndarray:
    """Build the disparity-space image ``C(y, x, l)`` for disparities ``dmin + l``.

    Parameters
    ----------
    left, right : ndarray
        Rectified pair, ``(H, W)`` grey or ``(H, W, C)`` colour, integer or float.
    dmin, dmax, n_labels : int
        The disparity range: ``dmin .. dmax`` or ``n_labels`` labels from ``dmin``.
    metric : {"absolute", "squared", "bt", "bt_squared", "census", "zncc", "ad_census"}
        Pixel dissimilarity: absolute or squared difference, Birchfield–Tomasi, or the patch
        costs census (Hamming distance of census codes), ``1 - ZNCC`` and their robust
        combination AD-Census (:func:`ad_census_cost`).
    truncation : float, optional
        Cap applied to each pixel (or patch) cost before aggregation: the truncated forms.
    out_of_image : {"worst", "clamp"} or float
        Cost where the match leaves the right image.
    window : int
        Odd size of the square aggregation window (1 = pixel costs); ``metric="absolute"`` with
        a window is SAD, ``"squared"`` SSD.
    aggregation : {"sum", "mean"}
        Window sum (exact for integers) or mean.
    dtype : dtype, optional
        Output type of the pixel costs; default int32 for integer images.
    patch : int or (int, int), optional
        Patch of census (default 7x9) or ZNCC (default 5x5).

    Returns
    -------
    ndarray, (H, W, L)

    Examples
    --------
    >>> import numpy as np
    >>> left = np.array([[10, 20, 30, 40]], dtype=np.uint8)
    >>> right = np.array([[20, 30, 40, 50]], dtype=np.uint8)
    >>> cost_volume(left, right, n_labels=2)[0, 1:, 1]  # d = 1 matches exactly
    array([0, 0, 0], dtype=int32)
    """
    disparities = disparity_range(dmin, dmax, n_labels)
    if metric in ("absolute", "squared"):
        volume = pixel_cost(
            left,
            right,
            disparities,
            metric=metric,
            truncation=truncation,
            out_of_image=out_of_image,
            dtype=dtype,
        )
    elif metric in ("bt", "bt_squared"):
        volume = birchfield_tomasi(
            left,
            right,
            disparities,
            squared=metric == "bt_squared",
            truncation=truncation,
            out_of_image=out_of_image,
            dtype=dtype,
        )
    elif metric in ("census", "zncc", "ad_census"):
        if dtype is not None and metric != "census":
            raise InputError(f"{metric} costs are float32; dtype applies to pixel and census costs only")
        fn = {"census": census_cost, "zncc": zncc_cost, "ad_census": ad_census_cost}[metric]
        extra = {} if patch is None else {"patch": patch}
        if dtype is not None:
            extra["dtype"] = dtype
        volume = fn(left, right, disparities, out_of_image=out_of_image, **extra)
        if truncation is not None:
            if not truncation > 0:
                raise InputError(f"truncation must be > 0, got {truncation}")
            kind = volume.dtype.type
            cap = kind(truncation) if volume.dtype.kind == "f" else kind(int(truncation))
            np.minimum(volume, cap, out=volume)
    else:
        raise InputError(f"unknown matching cost {metric!r}; valid: {', '.join(METRICS)}")
    if patch is not None and metric not in ("census", "zncc", "ad_census"):
        raise InputError(f"patch applies to census and zncc costs, not {metric!r}")
    return aggregate_box(volume, window, mode=aggregation) if window != 1 else volume


def _neighbour_differences(image: np.ndarray, neighborhood: int) -> list[np.ndarray]:
    """Sum over channels of squared differences across each grid direction's edges."""
    from .energy import grid_directions, grid_edge_slices

    image = _work(_as_image(image, "guide"))
    height, width, _ = image.shape
    out = []
    for offset in grid_directions(neighborhood):
        s, d = grid_edge_slices(offset, height, width)
        diff = image[s] - image[d]
        out.append((diff * diff).sum(axis=-1))
    return out


def gradient_weights(
    image: np.ndarray, threshold: float, penalty: float, *, neighborhood: int = 4
) -> tuple[np.ndarray, ...]:
    """The gradient cue of the Middlebury MRF benchmark: weight ``penalty`` on flat edges.

    For each edge, ``s = sum_c (I_p - I_q)^2`` over the channels of the (left) image; the weight
    is ``penalty`` where ``s < channels * threshold^2`` and 1 elsewhere, so the smoothness is
    stronger inside uniform regions than across intensity edges, where depth edges are likely.
    Integer penalties give integer weights.

    Returns
    -------
    tuple of ndarray
        One weight array per grid direction, ready for ``Problem(weights=...)``.
    """
    channels = _as_image(image, "guide").shape[2]
    limit = channels * threshold * threshold
    dtype = np.int64 if float(penalty).is_integer() else np.float64
    return tuple(
        np.where(s < limit, penalty, 1).astype(dtype) for s in _neighbour_differences(image, neighborhood)
    )


def contrast_weights(
    image: np.ndarray, sigma: float, *, neighborhood: int = 4, floor: float = 0.0
) -> tuple[np.ndarray, ...]:
    """Exponential contrast weights ``w = floor + (1 - floor) exp(-||I_p - I_q||^2 / (2 sigma^2))``.

    The classic contrast-sensitive Potts weighting (Boykov and Jolly, ICCV 2001): edges across a
    strong intensity change cost less to cut. ``sigma`` is in intensity units (per pixel, all
    channels together); ``floor`` keeps a minimum smoothness everywhere.
    """
    if sigma <= 0:
        raise InputError(f"sigma must be > 0, got {sigma}")
    if not 0 <= floor <= 1:
        raise InputError(f"floor must lie in [0, 1], got {floor}")
    return tuple(
        floor + (1 - floor) * np.exp(-s / (2.0 * sigma * sigma))
        for s in _neighbour_differences(image, neighborhood)
    )
