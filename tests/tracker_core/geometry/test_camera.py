"""Camera: projection against OpenCV's own projectPoints, round trips, constructors, errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.geometry import Camera


def _camera(dist=(-0.25, 0.08, 0.001, -0.0015, -0.01), fisheye=False) -> Camera:
    rng = np.random.default_rng(3)
    rvec = rng.normal(scale=0.4, size=3)
    tvec = np.array([0.2, -0.1, 4.0])
    K = np.array([[610.0, 0.0, 322.5], [0.0, 605.0, 241.0], [0.0, 0.0, 1.0]])
    return Camera.from_rvec_tvec("cam01", 640, 480, K, np.array(dist), rvec, tvec, fisheye=fisheye)


def _points_in_front(cam: Camera, n: int = 200, seed: int = 0) -> np.ndarray:
    """World points spread over the middle of the image, 2-6 m in front of the camera."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.5, 0.5, size=(n, 2))
    z = rng.uniform(2.0, 6.0, size=n)
    p_cam = np.column_stack([xy * z[:, None], z])
    return (p_cam - cam.translation) @ cam.rotation


@pytest.mark.parametrize("dist", [(), (-0.25, 0.08, 0.001, -0.0015, -0.01), (0.1, -0.02, 0.0, 0.0)])
def test_project_matches_opencv_projectpoints(dist):
    cam = _camera(dist)
    p = _points_in_front(cam)
    expected, _ = cv2.projectPoints(p, cam.rvec, cam.translation, cam.K, np.array(dist, dtype=np.float64))
    np.testing.assert_allclose(cam.project(p), expected.reshape(-1, 2), atol=1e-9)


def test_fisheye_matches_opencv_fisheye():
    dist = (0.05, -0.01, 0.002, -0.0005)
    cam = _camera(dist, fisheye=True)
    p = _points_in_front(cam)
    expected, _ = cv2.fisheye.projectPoints(p.reshape(-1, 1, 3), cam.rvec, cam.translation, cam.K, np.array(dist))
    np.testing.assert_allclose(cam.project(p), expected.reshape(-1, 2), atol=1e-9)


def test_pinhole_projection_known_value():
    # A camera at the origin looking down +z: x = fx X/Z + cx.
    K = np.array([[500.0, 0, 320.0], [0, 400.0, 240.0], [0, 0, 1]])
    cam = Camera("c", 640, 480, K, np.zeros(5), np.eye(4))
    uv, depth = cam.project_with_depth(np.array([[1.0, -0.5, 2.0]]))
    np.testing.assert_allclose(uv, [[320 + 500 * 0.5, 240 - 400 * 0.25]])
    np.testing.assert_allclose(depth, [2.0])


@pytest.mark.parametrize("fisheye", [False, True])
def test_project_then_pixels_at_depth_round_trip(fisheye):
    cam = _camera((0.05, -0.01, 0.002, -0.0005) if fisheye else (-0.25, 0.08, 0.001, -0.0015, -0.01), fisheye)
    p = _points_in_front(cam, seed=1)
    uv, depth = cam.project_with_depth(p)
    np.testing.assert_allclose(cam.pixels_at_depth(uv, depth), p, atol=1e-7)


def test_backprojected_rays_pass_through_points():
    cam = _camera()
    p = _points_in_front(cam, seed=2)
    origins, directions = cam.backproject(cam.project(p))
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    np.testing.assert_allclose(origins, np.broadcast_to(cam.centre_in_world, p.shape))
    # distance of each point from its ray
    v = p - origins
    np.testing.assert_allclose(np.linalg.norm(np.cross(v, directions), axis=1), 0.0, atol=1e-7)
    assert np.all(np.einsum("ij,ij->i", v, directions) > 0)  # in front, not behind


def test_undistort_pixels_matches_pinhole_projection():
    cam = _camera()
    pinhole = Camera("p", 640, 480, cam.K, np.zeros(5), cam.camera_from_world)
    p = _points_in_front(cam, seed=4)
    np.testing.assert_allclose(cam.undistort_pixels(cam.project(p)), pinhole.project(p), atol=1e-6)


def test_centre_in_world_is_minus_rt_t():
    cam = _camera()
    R = Rotation.from_rotvec(cam.rvec).as_matrix()
    np.testing.assert_allclose(cam.centre_in_world, -R.T @ cam.translation)
    np.testing.assert_allclose(cam.world_from_camera @ cam.camera_from_world, np.eye(4), atol=1e-12)


def test_look_at_puts_target_at_principal_point_and_up_is_up():
    cam = Camera.look_at("c", 640, 480, centre_in_world=(4, 1, 2), target_in_world=(0, 0, 1), focal_px=500)
    np.testing.assert_allclose(cam.project(np.array([[0.0, 0.0, 1.0]])), [[319.5, 239.5]], atol=1e-9)
    above = cam.project(np.array([[0.0, 0.0, 1.5]]))
    assert above[0, 1] < 239.5  # world up is image up (smaller v)
    np.testing.assert_allclose(cam.centre_in_world, [4, 1, 2], atol=1e-12)


def test_scaled_camera_keeps_pixel_centre_convention():
    cam = _camera(())
    half = cam.scaled(0.5)
    p = _points_in_front(cam, seed=5)
    # Pixel centres: u_half = (u + 0.5) * 0.5 - 0.5.
    np.testing.assert_allclose(half.project(p), (cam.project(p) + 0.5) * 0.5 - 0.5, atol=1e-9)
    assert half.size == (320, 240)


def test_bad_inputs_name_the_field():
    with pytest.raises(ValueError, match=r"'cam02'.*K has shape \(3, 4\), expected \(3, 3\)"):
        Camera("cam02", 640, 480, np.zeros((3, 4)), np.zeros(5), np.eye(4))
    K = np.eye(3)
    with pytest.raises(ValueError, match="dist has 3 values"):
        Camera("c", 640, 480, K, np.zeros(3), np.eye(4))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="camera_from_world contains NaN"):
        Camera("c", 640, 480, K, np.zeros(5), bad)
    with pytest.raises(ValueError, match=r"points_in_world: shape \(4, 2\), expected \(N, 3\)"):
        _camera().project(np.zeros((4, 2)))
