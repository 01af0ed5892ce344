"""Middlebury loaders and masks on the real data (slow: reads every set)."""

from __future__ import annotations

import numpy as np
import pytest

from energy_stereo import InputError, compute_masks, list_middlebury, load_middlebury
from energy_stereo.data import MIDDLEBURY_SETS, computed_masks_for, mask_agreement, parse_calib

pytestmark = pytest.mark.slow


def test_every_set_loads(data_root):
    names = list_middlebury(data_root)
    assert len(names) == len(MIDDLEBURY_SETS)
    for name in names:
        scene = load_middlebury(name, data_root)
        h, w = scene.shape
        assert scene.right.shape == scene.left.shape and scene.gt.shape == (h, w)
        valid = np.isfinite(scene.gt)
        assert valid.mean() > 0.5
        assert np.nanmin(scene.gt) >= 0 and np.nanmax(scene.gt) < scene.n_labels + 1
        assert set(scene.masks) == {"nonocc", "all", "disc"}
        assert not np.any(scene.masks["nonocc"] & ~scene.masks["all"])
        assert not np.any(scene.masks["disc"] & ~scene.masks["nonocc"])
        if scene.gt_right is not None:
            assert scene.gt_right.shape == (h, w)


def test_ground_truth_warps_right_onto_left(data_root):
    # the stated scales are right: warping the right image by GT explains the left image
    for name in ("tsukuba", "venus", "teddy", "cones", "art", "adirondack"):
        s = load_middlebury(name, data_root)
        _h, w = s.shape
        m = s.masks["nonocc"]
        ys, xs = np.nonzero(m)
        xr = np.rint(xs - s.gt[ys, xs]).astype(int)
        ok = (xr >= 0) & (xr < w)
        diff = np.abs(s.left[ys[ok], xs[ok]].astype(int) - s.right[ys[ok], xr[ok]].astype(int)).mean()
        shuffled = np.abs(
            s.left[ys[ok], xs[ok]].astype(int) - s.right[ys[ok], np.clip(xr[ok] + 7, 0, w - 1)].astype(int)
        ).mean()
        assert diff < 0.5 * shuffled, name


def test_2014_layout(data_root):
    s = load_middlebury("adirondack", data_root)
    assert s.calib["ndisp"] == 73 and s.n_labels == 73
    assert s.calib["cam0"].shape == (3, 3)
    assert np.isclose(s.calib["baseline"], 176.252)
    assert s.mask_source == "shipped+computed"
    assert np.array_equal(s.masks["all"], np.isfinite(s.gt))


@pytest.mark.parametrize(
    "name, nonocc_iou, disc_iou",
    [
        ("tsukuba", 0.98, 0.88),
        ("venus", 0.99, 0.75),
        ("teddy", 0.98, 0.85),
        ("cones", 0.97, 0.80),
    ],
)
def test_computed_masks_agree_with_shipped(data_root, name, nonocc_iou, disc_iou):
    scene = load_middlebury(name, data_root)
    assert scene.mask_source == "shipped"
    agreement = mask_agreement(scene.masks, computed_masks_for(scene))
    assert agreement["all"]["iou"] == 1.0
    assert agreement["nonocc"]["iou"] >= nonocc_iou
    assert agreement["disc"]["iou"] >= disc_iou


def test_unknown_set(data_root):
    with pytest.raises(InputError, match="unknown Middlebury set"):
        load_middlebury("nosuchset", data_root)


def test_parse_calib_errors(tmp_path):
    p = tmp_path / "calib.txt"
    p.write_text("cam0=[1 0 2; 0 1 x; 0 0 1]\n")
    with pytest.raises(InputError, match="cam0"):
        parse_calib(p)


def test_masks_from_left_only_on_a_step():
    # a foreground strip at disparity 6 over a background at 2: the 4 background pixels left of
    # the strip are hidden in the right view, as are pixels landing outside it
    gt = np.full((3, 30), 2.0, dtype=np.float32)
    gt[:, 15:22] = 6.0
    masks = compute_masks(gt)
    occluded = ~masks["nonocc"][0]
    assert occluded[11:15].all() and not occluded[10] and not occluded[15:].any()
    assert occluded[:2].all() and not occluded[2]
