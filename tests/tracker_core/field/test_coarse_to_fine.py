"""Coarse-to-fine FMM: exact in the band, close far away, less work than the full grid."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.field import (
    FieldConfig,
    coarse_to_fine_distance,
    compute_distance_field,
    field_difference_in_band,
    fine_region,
    signed_distance,
)

CENTRE = (160.37, 118.71)
RADIUS = 60.0


def disc_distance(h=240, w=320):
    vv, uu = np.mgrid[:h, :w]
    return np.hypot(uu - CENTRE[0], vv - CENTRE[1]) - RADIUS


def person_phi(h=480, w=640):
    """A stick-figure silhouette with limbs a few px wide, as a blurred-mask phi."""
    s = h / 480
    m = np.zeros((h, w), np.uint8)
    cx = w // 2
    cv2.circle(m, (cx, int(80 * s)), int(28 * s), 1, -1)
    cv2.rectangle(m, (int(cx - 45 * s), int(110 * s)), (int(cx + 45 * s), int(260 * s)), 1, -1)
    cv2.line(m, (int(cx - 45 * s), int(120 * s)), (int(cx - 150 * s), int(200 * s)), 1, max(3, int(8 * s)))
    cv2.line(m, (int(cx + 45 * s), int(120 * s)), (int(cx + 110 * s), int(40 * s)), 1, max(3, int(14 * s)))
    cv2.line(m, (int(cx - 25 * s), int(255 * s)), (int(cx - 70 * s), int(460 * s)), 1, int(26 * s))
    cv2.line(m, (int(cx + 25 * s), int(255 * s)), (int(cx + 50 * s), int(460 * s)), 1, int(26 * s))
    blurred = cv2.GaussianBlur(m.astype(np.float32), (0, 0), 1.0)
    return 0.5 - blurred.astype(np.float64)


CFG = dict(band_px=6.0, blend_px=3.0, coarse_factor=4)


@pytest.mark.parametrize("phi_fn", [disc_distance, person_phi], ids=["disc", "person"])
def test_band_values_equal_full_grid_fmm(phi_fn):
    phi = phi_fn()
    full, _ = signed_distance(phi)
    T, band = coarse_to_fine_distance(phi, **CFG)
    assert T.dtype == np.float32 and band.dtype == np.bool_
    # The band is every pixel within band_px of the contour ...
    np.testing.assert_array_equal(band, np.abs(full) <= CFG["band_px"])
    # ... and there the fine march is the full-grid march (float32 rounding only).
    assert np.abs(T[band] - full[band]).max() < 1e-4


@pytest.mark.parametrize("f", [2, 3, 4, 6])
def test_fine_region_covers_everything_within_reach(f):
    phi = person_phi(240, 320)
    full, _ = signed_distance(phi)
    reach = 6.0 + 3.0 + 0.5 * f + 2.0  # any reach large enough for the factor
    region = fine_region(phi, reach_px=reach, coarse_factor=f)
    pixels = np.repeat(np.repeat(region, f, axis=0), f, axis=1)[:240, :320]
    assert pixels[np.abs(full) <= reach].all()
    assert not pixels.all()  # and it is a real restriction


def test_far_field_close_to_the_analytic_distance():
    exact = disc_distance()
    T, _ = coarse_to_fine_distance(exact, **CFG)
    r = exact + RADIUS
    err = np.abs(T - exact)
    # Off the medial point (the disc centre), the coarse march is within about a pixel;
    # at the centre |T| has a cone tip that bilinear up-sampling of a grid of spacing f
    # rounds off by up to f / sqrt 2 = 2.8 px.
    assert err[r > 2 * CFG["coarse_factor"]].max() < 1.1
    assert err.max() < CFG["coarse_factor"] / np.sqrt(2) + 0.1
    assert err.mean() < 0.3


def test_thin_limb_is_seen_by_the_coarse_grid():
    # A line 2 px wide is thinner than one 4 px coarse cell; the coarse march is seeded
    # from the fine field, so far from the line T is still the distance to it.
    phi = np.ones((200, 200))
    phi[:, 99:101] = -1.0   # columns 99, 100: edges at u = 98.5 and u = 100.5
    T, _ = coarse_to_fine_distance(phi, **CFG)
    vv, uu = np.mgrid[:200, :200]
    exact = np.where(uu < 99, 98.5 - uu, uu - 100.5)
    exact = np.where((uu >= 99) & (uu <= 100), -0.5, exact)
    assert np.abs(T - exact).max() < 0.6


def test_image_size_not_a_multiple_of_the_factor():
    vv, uu = np.mgrid[:101, :133]
    exact = np.hypot(uu - 70.2, vv - 48.9) - 30.0
    full, _ = signed_distance(exact)
    T, band = coarse_to_fine_distance(exact, band_px=6.0, blend_px=3.0, coarse_factor=4)
    assert T.shape == (101, 133)
    assert np.abs(T[band] - full[band]).max() < 1e-4
    assert np.abs(T - exact).max() < 3.0


def test_field_continuous_across_the_blend_ring():
    exact = disc_distance()
    field = compute_distance_field(exact, FieldConfig(**CFG))
    ring = (np.abs(exact) > 5) & (np.abs(exact) < 11)
    # Fine values are exact to 0.3 px, the coarse march (spacing 4 px) to about 0.8 px
    # near its seed level, and the ring blends the two linearly.
    assert np.abs(field.T - exact)[ring].max() < 1.0
    # The mismatch (< 0.8 px) spread over blend_px = 3 px changes |grad T| by < 0.3 and,
    # being mostly along the normal, hardly turns the gradient.
    norm = np.hypot(field.Tx, field.Ty)
    assert np.abs(norm[ring] - 1).max() < 0.3
    r = exact + RADIUS
    vv, uu = np.mgrid[:240, :320]
    radial = ((uu - CENTRE[0]) * field.Tx + (vv - CENTRE[1]) * field.Ty) / (r * norm)
    assert radial[ring].min() > 0.99


def test_contour_near_image_border_and_tiny_blob():
    phi = np.ones((64, 80))
    phi[0:3, 0:3] = -1.0  # a blob in the corner
    full, _ = signed_distance(phi)
    T, band = coarse_to_fine_distance(phi, **CFG)
    assert np.abs(T[band] - full[band]).max() < 1e-4
    assert np.abs(T - full).max() < 1.5


def test_blob_smaller_than_a_coarse_cell_does_not_break_the_coarse_march():
    # With reach 5 px the seed level T = +0.76 px around a one-pixel blob passes through
    # no coarse cell centre; scikit-fmm would find no zero level and raise. The coarse
    # march then starts from the nearest cell, within a cell (4 px) of the truth.
    phi = np.ones((64, 80))
    phi[30, 40] = -1.0
    full, _ = signed_distance(phi)
    T, band = coarse_to_fine_distance(phi, band_px=3.0, blend_px=2.0, coarse_factor=4)
    assert np.abs(T[band] - full[band]).max() < 1e-4
    assert np.abs(T - full).max() < 5.0


def test_marches_far_fewer_cells_than_the_full_grid():
    """Work count, not time (timings belong in benchmarks/): the full-grid FMM solves all
    H W pixels; coarse-to-fine solves the fine region's pixels plus at most every cell of the
    coarse grid in each of its two coarse marches."""
    phi = person_phi()
    h, w = phi.shape
    cfg = FieldConfig(backend="coarse_to_fine")
    f, reach = cfg.coarse_factor, cfg.band_px + cfg.blend_px
    region = fine_region(phi, reach_px=reach, coarse_factor=f)
    fine_px = int(np.repeat(np.repeat(region, f, axis=0), f, axis=1)[:h, :w].sum())
    coarse_cells = 2 * region.size
    # Analytically, the fine region is the contour blocks dilated by k blocks, and a contour
    # block holds (or touches a block holding) a contour point, so every fine pixel lies
    # within (k + 2) f sqrt 2 of the contour: the fine work scales with the contour's length
    # times a width set by the band and the coarse factor, not with the image area.
    k = math.ceil((reach + 1.0) / f) + 1
    full, _ = signed_distance(phi)
    assert fine_px <= np.count_nonzero(np.abs(full) <= (k + 2) * f * math.sqrt(2.0))
    # For this 640x480 figure: 54656 fine px + 2 x 19200 coarse cells, 3.3x fewer than H W.
    assert fine_px + coarse_cells < h * w / 3
    a = compute_distance_field(phi, cfg)
    b = compute_distance_field(phi, FieldConfig(backend="fmm"))
    assert field_difference_in_band(a, b)[1] < 0.5


def test_errors():
    with pytest.raises(InputError, match="band_px \\+ blend_px"):
        coarse_to_fine_distance(disc_distance(), band_px=1.0, blend_px=1.0, coarse_factor=4)
    with pytest.raises(InputError, match="FieldConfig: band_px \\+ blend_px"):
        FieldConfig(band_px=1.0, blend_px=1.0, coarse_factor=8)
    with pytest.raises(InputError, match="coarse_factor"):
        coarse_to_fine_distance(disc_distance(), band_px=6.0, blend_px=3.0, coarse_factor=1)
    with pytest.raises(InputError, match="no zero level"):
        coarse_to_fine_distance(np.ones((20, 20)), **CFG)


@pytest.mark.parametrize("f", [2, 3, 4, 8])
@pytest.mark.parametrize("cells", [(5, 7), (30, 40)])
def test_upsampling_reproduces_a_plane_up_to_the_border(f, cells):
    # Bilinear interpolation with a linearly extrapolated ring is exact for a plane, at
    # every pixel including the f / 2 px along the border (power-of-two f takes the path
    # without the padded intermediate; others the padded one).
    from tracker_core.field.coarse_to_fine import _upsample_extrapolated

    hc, wc = cells
    ii, jj = np.mgrid[:hc, :wc]
    coarse = 3.0 * ii - 2.0 * jj + 1.5                     # at cell centres f i + (f - 1) / 2
    vv, uu = np.mgrid[:hc * f, :wc * f]
    plane = 3.0 * (vv - (f - 1) / 2) / f - 2.0 * (uu - (f - 1) / 2) / f + 1.5
    up = _upsample_extrapolated(coarse, f, (hc * f, wc * f))
    assert up.dtype == np.float32 and up.flags.c_contiguous and up.shape == plane.shape
    np.testing.assert_allclose(up, plane, atol=1e-4 * (1 + np.abs(plane).max()))
