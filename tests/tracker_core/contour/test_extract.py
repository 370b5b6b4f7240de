"""Contour tracing, the sub-pixel level-set function, and the method switch."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.contour import (
    ContourConfig,
    contour_from_silhouette,
    extract_contour,
    fill_holes,
    phi_from_mask,
)
from tracker_core.errors import InputError


def rectangle_with_hole():
    m = np.zeros((40, 50), bool)
    m[10:30, 5:45] = True      # 20 rows x 40 columns
    m[18:22, 20:26] = False    # 4 x 6 hole
    return m


def inner_boundary(m):
    eroded = cv2.erode(m.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)))
    return m & (eroded == 0)


def test_rectangle_outline_points_and_mask():
    m = np.zeros((40, 50), bool)
    m[10:30, 5:45] = True
    polylines, cmask = extract_contour(m)
    assert len(polylines) == 1
    p = polylines[0]
    assert p.dtype == np.float64 and p.shape == (2 * (20 + 40) - 4, 2)
    # Every point is a boundary-pixel centre: u in {5, 44} or v in {10, 29}.
    on_edge = np.isin(p[:, 0], [5, 44]) | np.isin(p[:, 1], [10, 29])
    assert on_edge.all()
    np.testing.assert_array_equal(cmask, inner_boundary(m))


def test_holes_traced_or_filled():
    m = rectangle_with_hole()
    polylines, cmask = extract_contour(m, include_holes=True)
    assert len(polylines) == 2
    np.testing.assert_array_equal(cmask, inner_boundary(m))
    hole = polylines[1]
    # The hole boundary runs through the foreground pixels around the 4 x 6 hole.
    assert hole[:, 0].min() == 19 and hole[:, 0].max() == 26
    assert hole[:, 1].min() == 17 and hole[:, 1].max() == 22
    outer_only, _ = extract_contour(m, include_holes=False)
    assert len(outer_only) == 1
    filled = fill_holes(m)
    assert filled[18:22, 20:26].all() and (filled == (m | ~m & filled)).all()
    c = contour_from_silhouette(m, ContourConfig(include_holes=False))
    assert len(c.polylines) == 1 and (c.phi[18:22, 20:26] < 0).all()


def test_phi_zero_level_half_way_between_pixel_centres_on_a_straight_edge():
    m = np.zeros((20, 30), bool)
    m[:, :12] = True  # columns 0..11 inside: the pixel edge is at u = 11.5
    for smooth in (0.0, 1.0, 2.0):
        phi = phi_from_mask(m, smooth_px=smooth)
        assert phi.dtype == np.float64
        assert (phi[:, :12] < 0).all() and (phi[:, 12:] > 0).all()
        # Linear interpolation of phi between u = 11 and u = 12 crosses zero at 11.5
        # (the blurred step is antisymmetric about the edge).
        a, b = phi[10, 11], phi[10, 12]
        assert 11 + a / (a - b) == pytest.approx(11.5, abs=1e-6)


def test_phi_sign_and_range():
    m = rectangle_with_hole()
    phi = phi_from_mask(m)
    assert phi.min() >= -0.5 and phi.max() <= 0.5
    assert (phi[m & ~inner_boundary(m)] < 0).all()


@pytest.mark.parametrize("method", ["opencv", "level_set"])
def test_contour_from_silhouette_both_methods(method):
    vv, uu = np.mgrid[:100, :120]
    m = np.hypot(uu - 60.2, vv - 50.7) <= 30
    c = contour_from_silhouette(m, ContourConfig(method=method))
    assert c.method == method and not c.is_empty
    assert len(c.polylines) == 1
    # All polyline points lie within a pixel of the circle of radius 30.
    r = np.hypot(c.polylines[0][:, 0] - 60.2, c.polylines[0][:, 1] - 50.7)
    assert np.abs(r - 30).max() < 1.0
    assert c.phi.shape == m.shape and c.contour_mask.shape == m.shape


def test_empty_silhouette_gives_empty_contour():
    c = contour_from_silhouette(np.zeros((30, 40), bool))
    assert c.is_empty and not c.contour_mask.any() and (c.phi > 0).all()


def test_errors():
    with pytest.raises(InputError, match="ContourConfig: method: got 'snake'"):
        ContourConfig(method="snake")
    with pytest.raises(InputError, match="extract_contour: mask: dtype uint8"):
        extract_contour(np.zeros((10, 10), np.uint8))
    with pytest.raises(InputError, match=r"contour_from_silhouette: mask: shape \(10,\)"):
        contour_from_silhouette(np.zeros(10, bool))


def crop_cases():
    rng = np.random.default_rng(3)
    for h, w in ((48, 70), (31, 200), (64, 20)):
        vv, uu = np.mgrid[:h, :w]
        yield f"blob {h}x{w}", np.hypot(uu - 0.4 * w, vv - 0.55 * h) < 0.3 * min(h, w)
        yield f"border {h}x{w}", (uu < 3) | (vv >= h - 2) | ((uu - w + 5) ** 2 + (vv - 6) ** 2 < 20)
        yield f"noise {h}x{w}", rng.random((h, w)) < 0.15
    yield "one pixel", np.pad(np.ones((1, 1), bool), ((17, 30), (41, 9)))


@pytest.mark.parametrize("sigma", [0.0, 0.6, 1.0, 2.5])
@pytest.mark.parametrize("name, m", list(crop_cases()), ids=[n for n, _ in crop_cases()])
def test_phi_is_the_whole_image_blur_though_computed_on_the_silhouette_box(name, m, sigma):
    # phi = 1/2 - G * mask over the whole image, the definition.
    blurred = m.astype(np.float32)
    if sigma > 0:
        blurred = cv2.GaussianBlur(blurred, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    np.testing.assert_array_equal(phi_from_mask(m, smooth_px=sigma), 0.5 - blurred.astype(np.float64))


@pytest.mark.parametrize("holes", [True, False])
@pytest.mark.parametrize("name, m", list(crop_cases()), ids=[n for n, _ in crop_cases()])
def test_tracing_the_silhouette_box_gives_the_whole_image_curves(name, m, holes):
    found, _ = cv2.findContours(m.view(np.uint8).copy(), cv2.RETR_LIST if holes else cv2.RETR_EXTERNAL,
                                cv2.CHAIN_APPROX_NONE)
    expected = [c.reshape(-1, 2).astype(np.float64) for c in found if len(c) >= 3]
    expected.sort(key=len, reverse=True)
    polylines, contour_mask = extract_contour(m, include_holes=holes)
    assert len(polylines) == len(expected)
    for got, want in zip(polylines, expected):
        np.testing.assert_array_equal(got, want)
    want_mask = np.zeros(m.shape, bool)
    for p in expected:
        want_mask[p[:, 1].astype(int), p[:, 0].astype(int)] = True
    np.testing.assert_array_equal(contour_mask, want_mask)
