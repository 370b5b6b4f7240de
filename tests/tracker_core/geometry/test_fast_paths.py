"""The one-point-per-column projections and the scalar rotation composition against the
public (N, 3) paths they shortcut."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.geometry import Camera
from tracker_core.geometry.rotation import compose_rotvecs, matrix_from_rotvec, rotvec_from_matrix


def _camera(dist=()) -> Camera:
    K = np.array([[610.0, 0.0, 322.5], [0.0, 605.0, 241.0], [0.0, 0.0, 1.0]])
    return Camera.from_rvec_tvec("c", 640, 480, K, np.array(dist, dtype=np.float64),
                                 np.array([0.3, -0.2, 0.1]), np.array([0.2, -0.1, 4.0]))


def _points(cam: Camera, n: int = 300, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.5, 0.5, size=(n, 2))
    z = rng.uniform(1.0, 6.0, size=n)
    return (np.column_stack([xy * z[:, None], z]) - cam.translation) @ cam.rotation


@pytest.mark.parametrize("dist", [(), (-0.25, 0.08, 0.001, -0.0015, -0.01)])
def test_column_projections_match_project_with_depth(dist):
    cam = _camera(dist)
    p = _points(cam)
    uv, depth = cam.project_with_depth(p)
    uv_t, depth_t = cam.project_points_t(p.T)
    np.testing.assert_array_equal(uv_t.T, uv)
    np.testing.assert_allclose(depth_t, depth, rtol=0, atol=1e-12)
    h = np.vstack([p.T, np.ones(len(p))])
    uv_h, depth_h = cam.project_h(h)
    np.testing.assert_allclose(uv_h.T, uv, rtol=0, atol=1e-9)
    np.testing.assert_allclose(depth_h, depth, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cam.camera_points_t(p.T).T, cam.world_to_camera(p), atol=1e-12)


@pytest.mark.parametrize("dist", [(), (-0.25, 0.08, 0.001, -0.0015, -0.01)])
def test_column_back_projection_matches_pixels_at_depth(dist):
    cam = _camera(dist)
    p = _points(cam, seed=1)
    uv, depth = cam.project_with_depth(p)
    np.testing.assert_allclose(cam.pixels_at_depth_t(uv.T, depth).T,
                               cam.pixels_at_depth(uv, depth), rtol=0, atol=1e-12)


def test_steps_at_depth_are_differences_of_back_projections():
    cam = _camera()
    p = _points(cam, seed=2)
    uv, depth = cam.project_with_depth(p)
    steps = np.random.default_rng(3).normal(0.0, 5.0, uv.shape)
    expected = cam.pixels_at_depth(uv + steps, depth) - cam.pixels_at_depth(uv, depth)
    np.testing.assert_allclose(cam.steps_at_depth_t(steps.T, depth).T, expected, atol=1e-12)
    with pytest.raises(ValueError):
        _camera((-0.2, 0.0, 0.0, 0.0)).steps_at_depth_t(steps.T, depth)


def test_compose_rotvecs_is_the_matrix_product():
    rng = np.random.default_rng(4)
    for scale_a, scale_b in ((1e-9, 1.0), (1e-4, 0.5), (0.2, 2.0), (1.5, 3.0), (0.0, 0.0)):
        for _ in range(50):
            a, b = rng.normal(size=3) * scale_a, rng.normal(size=3) * scale_b
            r = compose_rotvecs(a, b)
            np.testing.assert_allclose(matrix_from_rotvec(r),
                                       matrix_from_rotvec(a) @ matrix_from_rotvec(b), atol=1e-14)
            assert np.linalg.norm(r) <= np.pi + 1e-12
            if np.linalg.norm(r) < 3.0:
                np.testing.assert_allclose(
                    r, rotvec_from_matrix(matrix_from_rotvec(a) @ matrix_from_rotvec(b)), atol=1e-13)
