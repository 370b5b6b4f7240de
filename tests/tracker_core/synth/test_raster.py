"""Rasteriser: coverage against OpenCV's projectPoints, z-buffer order, culling, clipping, lens warp."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.geometry import Camera
from tracker_core.synth.raster import (
    EMPTY,
    LensWarp,
    Mesh,
    lambert,
    link_of_label,
    person_label,
    person_of_label,
    rasterize,
    render_layer,
)


def _camera(dist=(), width=320, height=240, centre=(3.0, -1.0, 1.6), target=(0.0, 0.0, 1.0)) -> Camera:
    return Camera.look_at("cam01", width, height, centre_in_world=np.array(centre), target_in_world=np.array(target),
                          focal_px=300.0, dist=np.array(dist, dtype=float))


def _square(centre, half, normal_towards):
    """Two triangles of a square (4 corners) facing the point ``normal_towards`` (outward normal)."""
    c = np.asarray(centre, float)
    n = np.asarray(normal_towards, float) - c
    n /= np.linalg.norm(n)
    a = np.cross(n, [0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)  # (a, b, n) right-handed, so a -> b is counter-clockwise seen from n
    corners = np.array([c - half * a - half * b, c + half * a - half * b, c + half * a + half * b, c - half * a + half * b])
    return corners, np.array([[0, 1, 2], [0, 2, 3]])


def _signed_distance_to_polygon(polygon_px: np.ndarray, shape) -> np.ndarray:
    """cv2.pointPolygonTest at every pixel centre: > 0 inside, px."""
    h, w = shape
    contour = polygon_px.reshape(-1, 1, 2).astype(np.float32)
    out = np.empty((h, w))
    for v in range(h):
        for u in range(w):
            out[v, u] = cv2.pointPolygonTest(contour, (float(u), float(v)), True)
    return out


def test_square_covers_the_pixels_projectpoints_predicts():
    cam = _camera()
    corners, faces = _square((0.2, 0.1, 1.1), 0.3, cam.centre_in_world)
    face_id, _ = rasterize(cam, corners, faces)
    uv, _ = cv2.projectPoints(corners, cam.rvec, cam.translation, cam.K, np.zeros(5))
    sd = _signed_distance_to_polygon(uv.reshape(-1, 2), face_id.shape)
    covered = face_id != EMPTY
    assert covered[sd > 0.01].all()          # every pixel centre inside is drawn
    assert not covered[sd < -0.01].any()     # no pixel centre outside is drawn
    assert covered.sum() > 1000


def test_nearer_of_two_overlapping_squares_is_in_front_in_either_order():
    cam = _camera()
    toward = cam.centre_in_world
    near_c = 0.6 * np.array([0.0, 0.0, 1.0]) + 0.4 * toward
    far, f_far = _square((0.0, 0.0, 1.0), 0.3, toward)
    near, f_near = _square(near_c, 0.1, toward)
    verts = np.vstack([far, near])
    for faces, near_ids in ((np.vstack([f_far, f_near + 4]), {2, 3}), (np.vstack([f_near + 4, f_far]), {0, 1})):
        face_id, depth = rasterize(cam, verts, faces)
        uv_near, z_near = cam.project_with_depth(near_c[None])
        u, v = np.round(uv_near[0]).astype(int)
        assert int(face_id[v, u]) in near_ids
        # the depth buffer holds the near square's depth, z = distance along the optical axis
        assert depth[v, u] == pytest.approx(z_near[0], rel=1e-5)
        far_only = (face_id != EMPTY) & ~np.isin(face_id, list(near_ids))
        assert far_only.sum() > 100  # the far square still shows around the near one


def test_depth_is_perspective_correct_on_a_tilted_plane():
    cam = _camera()
    corners, faces = _square((0.0, 0.0, 1.0), 0.5, cam.centre_in_world + np.array([0.0, 2.0, 0.5]))
    face_id, depth = rasterize(cam, corners, faces)
    n = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    vs, us = np.nonzero(face_id != EMPTY)
    origins, dirs = cam.backproject(np.column_stack([us, vs]).astype(float))
    t = ((corners[0] - origins) @ n) / (dirs @ n)       # ray-plane intersection
    z_expected = cam.world_to_camera(origins + t[:, None] * dirs)[:, 2]
    np.testing.assert_allclose(depth[vs, us], z_expected, rtol=1e-5)


def test_back_faces_are_culled_unless_asked_not_to():
    cam = _camera()
    corners, faces = _square((0.0, 0.0, 1.0), 0.3, cam.centre_in_world)
    reversed_faces = faces[:, ::-1]
    assert (rasterize(cam, corners, reversed_faces)[0] == EMPTY).all()
    assert (rasterize(cam, corners, reversed_faces, cull_back=False)[0] != EMPTY).sum() > 1000


def test_floor_triangle_reaching_behind_the_camera_is_clipped():
    # camera at 1.5 m looking horizontally along +x: the floor shows only below the horizon row cy
    cam = Camera.look_at("cam01", 320, 240, centre_in_world=np.array([0.0, 0.0, 1.5]),
                         target_in_world=np.array([5.0, 0.0, 1.5]), focal_px=200.0)
    verts = np.array([[-5.0, -20.0, 0.0], [30.0, 0.0, 0.0], [-5.0, 20.0, 0.0]])  # contains the camera's foot point
    face_id, depth = rasterize(cam, verts, np.array([[0, 1, 2]]))
    vs, us = np.nonzero(face_id != EMPTY)
    assert len(vs) > 0 and np.all(vs > cam.cy)
    # rows seeing the floor nearer than 10 m (v > cy + f h / 10) lie inside the triangle: fully covered
    assert (face_id[int(cam.cy + 200.0 * 1.5 / 10.0) + 1:, :] != EMPTY).all()
    # each covered pixel's depth puts its ray on the floor
    points = cam.pixels_at_depth(np.column_stack([us, vs]).astype(float), depth[vs, us].astype(float))
    np.testing.assert_allclose(points[:, 2], 0.0, atol=2e-5 * np.abs(points[:, :2]).max())


def test_batches_give_the_same_image():
    cam = _camera()
    rng = np.random.default_rng(5)
    verts = rng.uniform(-0.5, 0.5, size=(60, 3)) + (0.0, 0.0, 1.0)
    faces = rng.integers(0, 60, size=(40, 3))
    one = rasterize(cam, verts, faces, cull_back=False)
    many = rasterize(cam, verts, faces, cull_back=False, max_fragments=500)
    np.testing.assert_array_equal(one[0], many[0])
    np.testing.assert_array_equal(one[1], many[1])


def test_distorted_camera_puts_points_where_projectpoints_does():
    dist = np.array([-0.25, 0.07, 0.001, -0.0015, 0.0])
    cam = _camera(dist=dist)
    warp = LensWarp.for_camera(cam)
    assert warp.pinhole.width > cam.width and not warp.pinhole.has_distortion
    # small squares near the image corners, where the distortion shift is large
    targets = [cam.pixels_at_depth(np.array([[u, v]], float), np.array([3.0]))[0] for u, v in ((30, 25), (290, 215), (160, 120))]
    for point in targets:
        corners, faces = _square(point, 0.03, cam.centre_in_world)
        mesh = Mesh(corners, faces, np.ones((2, 3)), np.array([7, 7], np.int32))
        layer = render_layer(warp, mesh.vertices, mesh.faces, np.ones((2, 3)), mesh.labels)
        vs, us = np.nonzero(layer.labels == 7)
        expected, _ = cv2.projectPoints(point[None], cam.rvec, cam.translation, cam.K, dist)
        pinhole_uv = cam.K[:2, :2] @ (cam.world_to_camera(point[None])[0, :2] / cam.world_to_camera(point[None])[0, 2]) + cam.K[:2, 2]
        assert np.hypot(us.mean() - expected[0, 0, 0], vs.mean() - expected[0, 0, 1]) < 0.5
        if not np.allclose(point, targets[2]):
            assert np.linalg.norm(pinhole_uv - expected[0, 0]) > 5.0  # the warp really moved it
        assert layer.alpha.max() == pytest.approx(1.0) and layer.alpha[layer.labels == EMPTY].max() < 1.0


def test_layer_over_background_composites_premultiplied_colour():
    cam = _camera()
    corners, faces = _square((0.0, 0.0, 1.0), 0.3, cam.centre_in_world)
    layer = render_layer(LensWarp.for_camera(cam), corners, faces, np.array([[1.0, 0.0, 0.0]] * 2), np.array([3, 3]))
    out = layer.over(np.full((cam.height, cam.width, 3), 0.5, np.float32))
    inside = layer.labels == 3
    assert inside.sum() > 1000
    np.testing.assert_allclose(out[inside], np.broadcast_to([1.0, 0.0, 0.0], out[inside].shape))
    np.testing.assert_allclose(out[~inside], 0.5)


def test_lambert_known_values():
    albedo = np.array([[0.8, 0.4, 0.2]] * 3)
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    shaded = lambert(albedo, normals, np.array([0.0, 0.0, -2.0]), ambient=0.25)
    np.testing.assert_allclose(shaded[0], albedo[0], rtol=1e-6)          # facing the light
    np.testing.assert_allclose(shaded[1], 0.25 * albedo[0], rtol=1e-6)   # grazing: ambient only
    np.testing.assert_allclose(shaded[2], 0.25 * albedo[0], rtol=1e-6)   # facing away


def test_labels_round_trip():
    labels = np.array([EMPTY, 1, person_label(0, 5), person_label(1, 14)])
    np.testing.assert_array_equal(person_of_label(labels), [-1, -1, 0, 1])
    np.testing.assert_array_equal(link_of_label(labels), [-1, -1, 5, 14])


def test_rasterize_errors_name_the_problem():
    with pytest.raises(ValueError, match="cam01.*pinhole"):
        rasterize(_camera(dist=(-0.1, 0.0, 0.0, 0.0, 0.0)), np.zeros((3, 3)), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match=r"vertices_in_world: shape \(3, 2\)"):
        rasterize(_camera(), np.zeros((3, 2)), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match=r"faces: shape \(3,\)"):
        rasterize(_camera(), np.zeros((3, 3)), np.array([0, 1, 2]))
