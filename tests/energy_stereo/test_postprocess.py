"""Robust costs and post-processing on cases with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from energy_stereo import InputError
from energy_stereo.costs import census_cost, census_transform, cost_volume, zncc_cost
from energy_stereo.postprocess import (
    fill_invalid,
    left_right_check,
    median_filter,
    remove_speckles,
    right_disparity,
    subpixel,
)


def test_census_codes_and_hamming():
    image = np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9]], dtype=np.uint8)
    codes = census_transform(image, 3)
    assert codes[1, 1] == 0b00001111  # the four neighbours before the centre are darker
    rng = np.random.default_rng(0)
    left = rng.integers(0, 255, size=(12, 20), dtype=np.uint8)
    right = np.roll(left, -3, axis=1)  # right(x) = left(x + 3): true disparity 3
    volume = census_cost(left, right, np.arange(6), patch=(3, 5))
    assert volume.dtype == np.int32 and volume[:, :3, 5].max() == 14  # "worst" = number of bits
    assert np.all(volume[2:-2, 8:-8, 3] == 0) and volume[2:-2, 8:-8].min(axis=-1).max() == 0
    assert np.all(census_cost(left, left + 0, np.arange(1), patch=3)[..., 0] == 0)
    with pytest.raises(InputError, match="64"):
        census_transform(left, (9, 9))


def test_zncc_is_gain_and_offset_invariant():
    rng = np.random.default_rng(1)
    left = rng.random((15, 30)) * 100
    right = np.roll(left, -2, axis=1) * 1.7 + 20
    volume = zncc_cost(left, right, np.arange(5), patch=5)
    assert np.all(np.argmin(volume[3:-3, 6:-6], axis=-1) == 2)
    assert volume[3:-3, 6:-6, 2].max() < 1e-6
    assert np.all(volume[:, :4, 4] == 2.0)
    assert cost_volume(left, right, n_labels=5, metric="zncc").shape == (15, 30, 5)
    with pytest.raises(InputError, match="patch"):
        cost_volume(left, right, n_labels=5, metric="bt", patch=3)


def test_subpixel_recovers_a_parabola():
    d = np.arange(8.0)
    volume = ((d - 3.3) ** 2)[None, None, :].repeat(2, 0)
    labels = np.argmin(volume, axis=-1)
    assert subpixel(volume, labels, dmin=10) == pytest.approx(13.3)
    edge = subpixel(volume, np.zeros((2, 1), int))
    assert np.all(edge == 0)


def test_left_right_check_and_right_view():
    width = 12
    volume = np.full((1, width, 4), 10.0)
    volume[0, :, 2] = 0.0  # every pixel matches at disparity 2
    right = right_disparity(volume)
    assert np.all(right[0, : width - 2] == 2) and np.all(right[0, width - 2 :] == 0)  # only d < 2 fit
    left = np.full((1, width), 2.0)
    left[0, 5] = 0.0  # inconsistent with the right view (which says 2 at x = 5)
    checked = left_right_check(left, np.full((1, width), 2.0))
    assert np.isinf(checked[0, 5]) and np.isinf(checked[0, :2]).all() and np.isfinite(checked[0, 6:]).all()


def test_fill_speckles_median():
    disparity = np.full((5, 10), 8.0)
    disparity[:, :5] = 2.0
    holes = disparity.copy()
    holes[2, 4:6] = np.inf
    filled = fill_invalid(holes)
    assert filled[2, 4] == 2.0 and filled[2, 5] == 2.0  # the background side
    speck = disparity.copy()
    speck[1, 7] = 30.0
    cleaned = remove_speckles(speck, max_size=3)
    assert np.isinf(cleaned[1, 7]) and np.isfinite(np.delete(cleaned.ravel(), 17)).all()
    assert median_filter(speck, 3)[1, 7] == 8.0
    assert np.isinf(median_filter(holes, 3)[2, 4])
