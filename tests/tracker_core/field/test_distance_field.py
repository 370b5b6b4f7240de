"""DistanceField: every backend on a disc, gradients, sampling, direction, the empty case."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.contour import phi_from_mask
from tracker_core.errors import InputError
from tracker_core.field import (
    BACKENDS,
    DistanceField,
    FieldConfig,
    central_gradient,
    compute_distance_field,
    field_difference_in_band,
)

H, W = 240, 320
CENTRE = np.array([160.37, 118.71])   # (u, v) px, off the pixel grid
RADIUS = 60.0
VV, UU = np.mgrid[:H, :W]
R_MAP = np.hypot(UU - CENTRE[0], VV - CENTRE[1])
EXACT = R_MAP - RADIUS                 # analytic signed distance |p - c| - R
MASK = EXACT < 0


def radial_cosine(field):
    norm = np.hypot(field.Tx, field.Ty)
    return ((UU - CENTRE[0]) * field.Tx + (VV - CENTRE[1]) * field.Ty) / (R_MAP * norm + 1e-12)


def interior(sel):
    sel = sel.copy()
    sel[0, :] = sel[-1, :] = sel[:, 0] = sel[:, -1] = False
    return sel


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_backend_matches_the_analytic_disc(backend):
    phi = phi_from_mask(MASK, smooth_px=1.0)
    field = compute_distance_field(phi, FieldConfig(backend=backend))
    assert field.backend == backend
    assert field.T.dtype == np.float32 and field.T.shape == (H, W)
    assert field.Tx.dtype == np.float32 and field.Ty.dtype == np.float32
    err = np.abs(field.T - EXACT)
    near = np.abs(EXACT) < 3
    # FMM and EDT: within a pixel everywhere. Coarse-to-fine: within a pixel off the
    # disc centre, where bilinear up-sampling rounds the cone tip of |T| (< f / sqrt 2).
    off_centre = R_MAP > 8
    assert err[off_centre].max() < 1.1
    assert err[near].mean() < 0.25
    if backend != "edt":
        # The blurred-mask phi puts the zero level within a fraction of a pixel of the
        # circle, tighter than the pixel staircase (EDT's error there is up to 0.5 px).
        assert err[near].max() < 0.45
        assert err[near].mean() < 0.15
    assert (np.sign(field.T[np.abs(EXACT) > 1]) == np.sign(EXACT[np.abs(EXACT) > 1])).all()


@pytest.mark.parametrize(("backend", "r_min"), [("fmm", 5.0), ("coarse_to_fine", 8.0)])
def test_gradient_points_radially_with_exact_phi(backend, r_min):
    # Away from the centre, where T has its cone tip: for the coarse grid "away" means a
    # couple of coarse cells (2 f = 8 px).
    field = compute_distance_field(EXACT, FieldConfig(backend=backend))
    cos = radial_cosine(field)
    sel = interior(R_MAP > r_min)
    assert cos[sel].min() > 0.985
    assert (cos[sel] > 0.99).mean() > 0.999
    assert cos[interior(sel & (np.abs(EXACT) > 4))].min() > 0.99


@pytest.mark.parametrize("backend", BACKENDS)
def test_gradient_points_radially_from_a_mask(backend):
    field = compute_distance_field(phi_from_mask(MASK), FieldConfig(backend=backend))
    cos = radial_cosine(field)
    sel = interior((R_MAP > 5) & (np.abs(EXACT) > 4))
    # The pixel staircase of the mask wobbles the gradient a little (most for EDT, which
    # ignores the sub-pixel phi).
    assert cos[sel].min() > 0.9
    assert (cos[sel] > 0.99).mean() > (0.97 if backend == "edt" else 0.99)


def test_contour_and_band_masks():
    phi = phi_from_mask(MASK)
    inside = phi < 0
    eroded = cv2.erode(inside.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)))
    boundary = inside & (eroded == 0)
    for backend in BACKENDS:
        field = compute_distance_field(phi, FieldConfig(backend=backend))
        np.testing.assert_array_equal(field.contour_mask, boundary)
        # Contour pixels are within a pixel of the zero level.
        assert np.abs(field.T[field.contour_mask]).max() < 1.0
    assert compute_distance_field(phi, FieldConfig(backend="fmm")).band_mask.all()
    c2f = compute_distance_field(phi, FieldConfig(backend="coarse_to_fine", band_px=6.0))
    assert np.abs(c2f.T[c2f.band_mask]).max() <= 6.0
    assert c2f.band_mask[np.abs(EXACT) < 5].all() and not c2f.band_mask[np.abs(EXACT) > 7].any()


def test_coarse_to_fine_and_edt_against_full_fmm_in_band():
    phi = phi_from_mask(MASK)
    full = compute_distance_field(phi, FieldConfig(backend="fmm"))
    c2f = compute_distance_field(phi, FieldConfig(backend="coarse_to_fine"))
    edt = compute_distance_field(phi, FieldConfig(backend="edt"))
    mx, mean = field_difference_in_band(c2f, full)
    assert mean <= 0.5 and mx < 1e-4          # the band is the full-grid march itself
    mx, mean = field_difference_in_band(edt, full, band=c2f.band_mask)
    assert mx < 1.0 and mean < 0.5


def test_central_gradient_of_a_plane_is_exact():
    T = (2.0 * UU + 3.0 * VV).astype(np.float32)[:20, :30]
    Tx, Ty = central_gradient(T)
    np.testing.assert_allclose(Tx, 2.0)
    np.testing.assert_allclose(Ty, 3.0)


def plane_field():
    T = (0.5 * UU - 0.25 * VV + 1.0).astype(np.float32)
    Tx, Ty = central_gradient(T)
    zeros = np.zeros((H, W), bool)
    return DistanceField(T=T, Tx=Tx, Ty=Ty, contour_mask=zeros, band_mask=~zeros, backend="fmm")


def test_sample_is_bilinear_and_flags_points_off_the_image():
    field = plane_field()
    pts = np.array([[10.25, 20.5], [0.0, 0.0], [W - 1.0, H - 1.0], [-0.5, 3.0],
                    [-3.0, 5.0], [W + 10.0, 7.5]])
    s = field.sample(pts)
    # Inside the pixel-centre rectangle a plane is reproduced exactly.
    np.testing.assert_allclose(s.T[:3], 0.5 * pts[:3, 0] - 0.25 * pts[:3, 1] + 1.0, rtol=1e-6)
    np.testing.assert_allclose(s.grad, np.tile([0.5, -0.25], (6, 1)), rtol=1e-6)
    np.testing.assert_array_equal(s.in_image, [True, True, True, True, False, False])
    # Off-image points take the value at the nearest pixel centre (clamped).
    assert s.T[4] == pytest.approx(0.5 * 0.0 - 0.25 * 5.0 + 1.0)
    assert s.T[5] == pytest.approx(0.5 * (W - 1) - 0.25 * 7.5 + 1.0)
    assert s.T.dtype == np.float64 and s.grad.shape == (6, 2)


@pytest.mark.parametrize("backend", BACKENDS)
def test_displacement_moves_points_onto_the_contour_from_both_sides(backend):
    field = compute_distance_field(EXACT, FieldConfig(backend=backend))
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    for radius in (35.0, 52.0, 58.0, 63.0, 75.0, 95.0):
        pts = CENTRE + radius * dirs
        step = field.displacement_to_contour(pts)
        landed = np.linalg.norm(pts + step - CENTRE, axis=1)
        assert np.abs(landed - RADIUS).max() < 1.2, (backend, radius)
        # Towards the contour: outward from inside, inward from outside.
        radial = np.einsum("ij,ij->i", step, dirs)
        assert (np.sign(radial) == np.sign(RADIUS - radius)).all()
        # And it is minus the paper's f = T grad T / |grad T|.
        s = field.sample(pts)
        f = s.T[:, None] * s.grad / np.linalg.norm(s.grad, axis=1, keepdims=True)
        np.testing.assert_allclose(step, -f)


def test_abs_T_and_read_only_arrays():
    field = compute_distance_field(EXACT)
    np.testing.assert_array_equal(field.abs_T, np.abs(field.T))
    with pytest.raises(ValueError):
        field.T[0, 0] = 1.0
    with pytest.raises(ValueError):
        field.abs_T[0, 0] = 1.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_empty_silhouette_gives_an_empty_field(backend):
    field = compute_distance_field(phi_from_mask(np.zeros((H, W), bool)), FieldConfig(backend=backend))
    assert field.backend == "empty" and not field.has_contour
    assert (field.T > 0).all() and not field.Tx.any() and not field.Ty.any()
    assert not field.contour_mask.any() and not field.band_mask.any()
    np.testing.assert_array_equal(field.displacement_to_contour(np.array([[5.0, 5.0]])), [[0.0, 0.0]])
    full = compute_distance_field(-np.ones((H, W)), FieldConfig(backend=backend))
    assert (full.T < 0).all() and not full.has_contour


def test_errors():
    field = plane_field()
    with pytest.raises(InputError, match=r"DistanceField.sample: points: shape \(3,\)"):
        field.sample(np.zeros(3))
    with pytest.raises(InputError, match="NaN"):
        field.sample(np.array([[np.nan, 1.0]]))
    with pytest.raises(InputError, match="FieldConfig: backend: got 'gpu'"):
        FieldConfig(backend="gpu")
    small = DistanceField.empty((10, 10))
    with pytest.raises(InputError, match=r"field_difference_in_band: b: shape \(10, 10\)"):
        field_difference_in_band(field, small)
    with pytest.raises(InputError, match="band: no pixels"):
        field_difference_in_band(small, small)
    with pytest.raises(InputError, match="compute_distance_field: phi: dtype bool"):
        compute_distance_field(MASK)


def quadratic_field(h=12, w=9):
    """T = u^2 + 2 v^2 without gradient arrays: central differences computed on demand."""
    vv, uu = np.mgrid[:h, :w]
    T = (uu ** 2 + 2 * vv ** 2).astype(np.float32)
    zeros = np.zeros((h, w), bool)
    return DistanceField(T=T, Tx=None, Ty=None, contour_mask=zeros, band_mask=~zeros, backend="fmm")


def test_gradient_without_arrays_is_central_differences():
    h, w = 12, 9
    field = quadratic_field(h, w)
    vv, uu = np.mgrid[:h, :w]
    # d(u^2)/du by central differences is exactly 2u inside; one-sided on the border:
    # 1 - 0 = 1 at u = 0 and (w-1)^2 - (w-2)^2 = 2w - 3 at u = w - 1 (likewise for 2 v^2).
    tx = (2 * uu).astype(np.float32)
    tx[:, 0], tx[:, -1] = 1, 2 * w - 3
    ty = (4 * vv).astype(np.float32)
    ty[0], ty[-1] = 2, 2 * (2 * h - 3)
    np.testing.assert_array_equal(field.Tx, tx)
    np.testing.assert_array_equal(field.Ty, ty)
    with pytest.raises(ValueError):
        field.Tx[0, 0] = 1.0


def test_sample_without_gradient_arrays_matches_the_analytic_interpolation():
    h, w = 12, 9
    field = quadratic_field(h, w)
    pts = np.array([[3.25, 4.5], [0.0, 0.0], [0.5, 7.25], [w - 1.0, h - 1.0], [w - 1.5, 0.75],
                    [-2.0, 3.0], [w + 3.0, h + 3.0], [4.0, h - 1.25]])
    s = field.sample(pts)
    u = np.clip(pts[:, 0], 0, w - 1)
    v = np.clip(pts[:, 1], 0, h - 1)

    def interp_1d(x, n, slope):
        # Bilinear = linear along each axis of the central difference of slope * x^2:
        # 2 slope x inside, with the one-sided values at x = 0 and x = n - 1.
        x0 = np.minimum(np.floor(x), n - 2)
        g = lambda k: np.where(k == 0, slope, np.where(k == n - 1, slope * (2 * n - 3), 2 * slope * k))
        return g(x0) + (x - x0) * (g(x0 + 1) - g(x0))

    np.testing.assert_allclose(s.grad[:, 0], interp_1d(u, w, 1.0), rtol=1e-12)
    np.testing.assert_allclose(s.grad[:, 1], interp_1d(v, h, 2.0), rtol=1e-12)
    # T: bilinear of u^2 + 2 v^2 = u^2 + 2 v^2 + (fu - fu^2) + 2 (fv - fv^2).
    fu, fv = u - np.minimum(np.floor(u), w - 2), v - np.minimum(np.floor(v), h - 2)
    np.testing.assert_allclose(s.T, u ** 2 + 2 * v ** 2 + fu - fu ** 2 + 2 * (fv - fv ** 2), rtol=1e-12)
    # Same numbers as sampling the gradient arrays (computed on first access above).
    explicit = DistanceField(T=field.T, Tx=field.Tx, Ty=field.Ty, contour_mask=field.contour_mask,
                             band_mask=field.band_mask, backend="fmm")
    again = quadratic_field(h, w).sample(pts)
    np.testing.assert_array_equal(again.T, explicit.sample(pts).T)
    np.testing.assert_array_equal(again.grad, explicit.sample(pts).grad)
    assert again.grad.shape == (len(pts), 2) and again.T.dtype == np.float64


def test_gradient_arrays_come_in_pairs():
    T = np.zeros((4, 5), np.float32)
    zeros = np.zeros((4, 5), bool)
    with pytest.raises(InputError, match="DistanceField: Ty"):
        DistanceField(T=T, Tx=T.copy(), Ty=None, contour_mask=zeros, band_mask=zeros, backend="fmm")
    with pytest.raises(InputError, match=r"DistanceField: Tx: shape \(3, 5\)"):
        DistanceField(T=T, Tx=T[:3].copy(), Ty=T.copy(), contour_mask=zeros, band_mask=zeros,
                      backend="fmm")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_phi_rejected(bad):
    phi = phi_from_mask(MASK)
    phi[7, 9] = bad
    with pytest.raises(InputError, match="compute_distance_field: phi: contains NaN or infinity"):
        compute_distance_field(phi)
