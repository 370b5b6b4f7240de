"""Morphological Chan-Vese level set: curvature operators, segmentation, silhouette clean-up."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.contour import curvature_step, morphological_chan_vese, refine_silhouette
from tracker_core.errors import InputError


def iou(a, b):
    return float((a & b).sum()) / float((a | b).sum())


def disc(shape, centre, radius):
    vv, uu = np.mgrid[: shape[0], : shape[1]]
    return np.hypot(uu - centre[0], vv - centre[1]) <= radius


@pytest.mark.parametrize("first_is", [True, False])
def test_curvature_step_removes_isolated_pixel_and_fills_isolated_hole(first_is):
    u = np.zeros((9, 9), np.uint8)
    u[4, 4] = 1  # no 3-pixel line fits in it: every erosion, hence SI, removes it
    assert curvature_step(u, first_is=first_is).sum() == 0
    hole = 1 - u  # the dual case: IS fills it
    assert curvature_step(hole, first_is=first_is).all()


@pytest.mark.parametrize("first_is", [True, False])
def test_curvature_step_keeps_straight_edge(first_is):
    u = np.zeros((10, 10), np.uint8)
    u[:, :5] = 1  # zero curvature: a half-plane is a fixed point
    np.testing.assert_array_equal(curvature_step(u, first_is=first_is), u)


def test_chan_vese_finds_bright_square_from_a_loose_start():
    rng = np.random.default_rng(0)
    truth = np.zeros((80, 80), bool)
    truth[20:50, 25:60] = True
    image = np.where(truth, 1.0, 0.0) + rng.normal(0, 0.2, truth.shape)
    init = np.zeros_like(truth)
    init[10:70, 10:70] = True
    out = morphological_chan_vese(image, init, iterations=60, smoothing=1)
    # Corners round off under curvature flow, the rest is exact.
    assert iou(out, truth) > 0.97


def test_refine_cleans_salt_and_pepper_and_holes():
    rng = np.random.default_rng(1)
    clean = disc((160, 160), (80.3, 79.6), 45.0)
    noisy = clean ^ (rng.random(clean.shape) < 0.05)      # 5 % of pixels flipped
    noisy[70:74, 60:64] = False                           # 4 x 4 hole
    noisy[94:97, 94:97] = False                           # 3 x 3 hole, 21 px from the centre
    refined = refine_silhouette(noisy)
    assert iou(refined, clean) > iou(noisy, clean) + 0.1
    assert iou(refined, clean) > 0.98
    assert refined[70:74, 60:64].all() and refined[94:97, 94:97].all()
    # No salt left far from the disc.
    assert not refined[~disc((160, 160), (80.3, 79.6), 50.0)].any()


def test_refine_keeps_a_clean_silhouette():
    clean = disc((120, 140), (70.0, 60.0), 35.0)
    assert iou(refine_silhouette(clean), clean) > 0.99


def test_refine_empty_mask_is_empty():
    assert not refine_silhouette(np.zeros((30, 40), bool)).any()


def test_errors():
    with pytest.raises(InputError, match="refine_silhouette: mask"):
        refine_silhouette(np.zeros((30, 40), np.uint8))
    with pytest.raises(InputError, match="morphological_chan_vese: init"):
        morphological_chan_vese(np.zeros((5, 5)), np.zeros((4, 5), bool), iterations=1)
