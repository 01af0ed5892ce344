"""Synthetic scenes: exact ground truth, consistent views and masks."""

from __future__ import annotations

import numpy as np

from energy_stereo.synthetic import planar_scene, random_dot_stereogram


def test_random_dots_match_exactly_where_visible():
    s = random_dot_stereogram((40, 60), n_labels=12, n_shapes=2, seed=3)
    assert s.left.dtype == np.uint8 and s.left.shape == (40, 60)
    assert np.all(s.gt == np.round(s.gt)) and np.nanmax(s.gt) < 12
    ys, xs = np.nonzero(s.masks["nonocc"])
    xr = (xs - s.gt[ys, xs]).astype(int)
    assert np.array_equal(s.left[ys, xs], s.right[ys, xr])
    assert s.masks["nonocc"].mean() > 0.8 and (~s.masks["nonocc"]).any()


def test_planar_scene_is_consistent():
    s = planar_scene((60, 80), n_labels=16, seed=1)
    assert s.left.shape == (60, 80, 3)
    assert np.nanmin(s.gt) >= 0 and np.nanmax(s.gt) <= 15
    assert np.any(s.gt != np.round(s.gt))  # sub-pixel disparities
    # right and left ground truth agree at corresponding visible pixels
    ys, xs = np.nonzero(s.masks["nonocc"])
    xr = np.rint(xs - s.gt[ys, xs]).astype(int)
    ok = (xr >= 0) & (xr < 80)
    assert np.median(np.abs(s.gt_right[ys[ok], xr[ok]] - s.gt[ys[ok], xs[ok]])) < 0.1
    # colours match up to interpolation at visible pixels
    diff = np.abs(s.left[ys[ok], xs[ok]].astype(int) - s.right[ys[ok], xr[ok]].astype(int)).mean()
    assert diff < 8
    assert s.masks["disc"].any() and not np.any(s.masks["disc"] & ~s.masks["nonocc"])


def test_scenes_are_reproducible():
    a, b = planar_scene((30, 40), seed=5), planar_scene((30, 40), seed=5)
    assert np.array_equal(a.left, b.left) and np.array_equal(a.gt, b.gt)
    assert not np.array_equal(a.left, planar_scene((30, 40), seed=6).left)
