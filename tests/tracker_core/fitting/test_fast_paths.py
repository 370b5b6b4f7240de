"""The fit's one-pass sums and gradients against the dense formulas they replace."""

from __future__ import annotations

import numpy as np

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose
from tracker_core.fitting import MotionBasis, pinhole_jacobian
from tracker_core.fitting.least_squares import pinhole_gradient_from_pixels_t, pinhole_gradient_t
from tracker_core.fitting.motion import cross_t, link_moments_t, link_sums_t
from tracker_core.geometry import Camera

DIMS = BodyDimensions()


def test_link_sums_match_add_at_in_any_order():
    rng = np.random.default_rng(0)
    for link in (np.sort(rng.integers(0, 15, 300)), rng.integers(0, 15, 300),
                 np.concatenate([np.sort(rng.integers(0, 15, 100)), np.sort(rng.integers(0, 15, 80))]),
                 np.zeros(0, np.intp)):
        rows = rng.normal(size=(5, link.size))
        expected = np.zeros((15, 5))
        np.add.at(expected, link, rows.T)
        np.testing.assert_allclose(link_sums_t(link, rows, 15), expected.T, atol=1e-12)


def test_link_moments_match_the_basis_sums():
    rng = np.random.default_rng(1)
    pose = Pose(np.array([0.1, 0.2, 0.9]), np.array([0.1, -0.2, 0.3]),
                rng.uniform(0.0, 0.4, SK.n_dofs)).clipped(SK)
    n = 500
    x, d = rng.normal(0.0, 0.5, (n, 3)), rng.normal(size=(n, 3))
    link = rng.integers(0, SK.n_links, n)
    w, r = rng.random(n), rng.normal(size=n)
    basis = MotionBasis.at(SK, DIMS, pose)
    a = basis.along(x, link, d)
    H, g = basis.normal_equations(x, link, d, w, r)
    np.testing.assert_allclose(H, a.T @ (a * w[:, None]), atol=1e-10)
    np.testing.assert_allclose(g, a.T @ (w * r), atol=1e-10)
    extra = rng.normal(size=(2, n))
    second, first, sums = link_moments_t(link, x.T.copy(), d.T.copy(), w, r, SK.n_links, extra_t=extra)
    np.testing.assert_allclose(basis.from_link_moments(second), H, atol=1e-10)
    expected = np.zeros((SK.n_links, 2))
    np.add.at(expected, link, extra.T)
    np.testing.assert_allclose(sums, expected.T, atol=1e-12)
    np.testing.assert_allclose(cross_t(x.T, d.T).T, np.cross(x, d), atol=1e-15)


def test_pinhole_gradients_match_the_jacobian():
    cam = Camera.look_at("c", 320, 240, centre_in_world=(3.0, 1.0, 1.5),
                         target_in_world=(0.0, 0.0, 1.0), focal_px=300.0)
    rng = np.random.default_rng(2)
    x = rng.normal([0.0, 0.0, 1.0], 0.4, (50, 3))
    grad = rng.normal(size=(50, 2))
    expected = np.einsum("nc,ncx->nx", grad, pinhole_jacobian(cam, x))
    np.testing.assert_allclose(pinhole_gradient_t(cam, cam.camera_points_t(x.T), grad.T).T,
                               expected, rtol=1e-12, atol=1e-9)
    uv, depth = cam.project_with_depth(x)
    np.testing.assert_allclose(pinhole_gradient_from_pixels_t(cam, uv.T, depth, grad.T).T,
                               expected, rtol=1e-10, atol=1e-8)


def test_compiled_link_moments_equal_numpy_bit_for_bit(monkeypatch):
    """The numba loop forms numpy's products and adds each link's in row order, as
    ``numpy.add.at`` does: the same sums, whatever the order of the links."""
    import tracker_core.fitting.motion as motion

    rng = np.random.default_rng(4)
    n = 3000
    cases = (np.sort(rng.integers(0, SK.n_links, n)), rng.integers(0, SK.n_links, n),
             np.concatenate([np.sort(rng.integers(0, SK.n_links, n // 2)) for _ in range(2)]))
    x, d = rng.normal(0.0, 0.5, (3, n)), rng.normal(size=(3, n))
    w, r, extra = rng.random(n), rng.normal(size=n), rng.normal(size=(6, n))
    for link in cases:
        for res, ext in ((r, extra), (None, None), (r, None)):
            compiled = link_moments_t(link, x, d, w, res, SK.n_links, extra_t=ext)
            with monkeypatch.context() as m:
                m.setattr(motion, "_kernels", None)
                reference = link_moments_t(link, x, d, w, res, SK.n_links, extra_t=ext)
            assert len(compiled) == len(reference)
            for a, b in zip(compiled, reference):
                if b is None:
                    assert a is None
                else:
                    np.testing.assert_array_equal(a, b)
