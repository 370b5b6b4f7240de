"""Scene: the floor where projectPoints puts it, the checker texture, shadows, the chair."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import trimesh

from tracker_core.geometry import Camera
from tracker_core.synth.config import SynthConfig
from tracker_core.synth.raster import LABEL_PROP, LensWarp
from tracker_core.synth.scene import (
    CEILING,
    FLOOR,
    WALL,
    Room,
    box_mesh,
    chair_mesh,
    intersect_room,
    render_plate,
    shadow_map,
)

DIST = np.array([-0.2, 0.05, 0.001, -0.001, 0.0])


def _room(**kwargs) -> Room:
    return Room.from_config(SynthConfig(**kwargs))


def _camera(dist=DIST) -> Camera:
    return Camera.look_at("cam01", 160, 120, centre_in_world=np.array([4.0, 1.0, 2.0]),
                          target_in_world=np.array([0.0, 0.0, 0.5]), focal_px=140.0, dist=dist)


@pytest.mark.parametrize("dist", [np.zeros(5), DIST])
def test_floor_renders_where_projectpoints_puts_floor_points(dist):
    cam = _camera(dist)
    plate = render_plate(LensWarp.for_camera(cam), _room(), supersampling=1)
    vs, us = np.nonzero(np.abs(plate.floor_xy[..., 0]) < 100)
    assert len(vs) > 0.4 * cam.width * cam.height  # the camera looks down: much of the image is floor
    floor_points = np.column_stack([plate.floor_xy[vs, us].astype(np.float64), np.zeros(len(vs))])
    uv, _ = cv2.projectPoints(floor_points, cam.rvec, cam.translation, cam.K, dist)
    # float32 storage of the floor coordinates limits this to ~1e-3 px
    np.testing.assert_allclose(uv.reshape(-1, 2), np.column_stack([us, vs]), atol=5e-3)


def test_floor_checker_tiles_show_where_they_project():
    cam = _camera()
    room = _room(floor_tile_m=0.5)
    plate = render_plate(LensWarp.for_camera(cam), room, supersampling=2)
    grey = plate.rgb.mean(axis=2)
    i, j = np.meshgrid(np.arange(-6, 6), np.arange(-6, 6))
    centres = np.column_stack([(i.ravel() + 0.5) * 0.5, (j.ravel() + 0.5) * 0.5, np.zeros(i.size)])
    light = (i.ravel() + j.ravel()) % 2 == 1  # the checker's definition: alternate tiles
    uv, _ = cv2.projectPoints(centres, cam.rvec, cam.translation, cam.K, cam.dist)
    uv = np.round(uv.reshape(-1, 2)).astype(int)
    seen = (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
    value = grey[uv[seen, 1], uv[seen, 0]]
    assert seen.sum() > 20
    assert value[light[seen]].min() > value[~light[seen]].max()


def test_rays_hit_floor_walls_and_ceiling():
    o = np.zeros((4, 3)) + (0.0, 0.0, 1.5)
    d = np.array([[0.1, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.1, 1.0], [-1.0, -1.0, 0.1]])
    surface, hit, wall = intersect_room(o, d, _room(room_half_size_m=5.0, room_height_m=3.0, ring_radius_m=4.0))
    np.testing.assert_array_equal(surface, [FLOOR, WALL, CEILING, WALL])
    np.testing.assert_allclose(hit[0], [0.15, 0.0, 0.0])
    np.testing.assert_allclose(hit[1], [5.0, 0.0, 1.5])
    np.testing.assert_allclose(hit[2], [0.0, 0.15, 3.0])
    np.testing.assert_allclose(hit[3], [-5.0, -5.0, 2.0])
    assert wall[1] == 0


def test_plate_is_finite_deterministic_and_in_range():
    warp = LensWarp.for_camera(_camera())
    a, b = (render_plate(warp, _room(seed=3), supersampling=2) for _ in range(2))
    np.testing.assert_array_equal(a.rgb, b.rgb)
    assert np.isfinite(a.rgb).all() and a.rgb.min() >= 0.0 and a.rgb.max() <= 1.0
    assert not np.array_equal(a.rgb, render_plate(warp, _room(seed=4), supersampling=2).rgb)  # the seed changes the texture


def test_shadow_falls_along_the_light_direction():
    # a 0.6 m square lid at 1 m height; light travelling (0.5, 0, -1): the shadow shifts by +0.5 m in x
    verts, faces = box_mesh(np.array([0.0, 0.0, 1.0]), np.array([0.3, 0.3, 0.01]), np.eye(4))
    shadow = shadow_map(verts, faces, np.array([0.5, 0.0, -1.0]), softness_m=0.02)
    query = np.array([[[0.5, 0.0], [0.5, 0.25], [-0.2, 0.0], [1.5, 0.0]]], np.float32)
    dark = shadow.sample(query)[0]
    assert dark[0] == pytest.approx(1.0, abs=1e-3)  # under the lid's shadow centre
    assert dark[1] == pytest.approx(1.0, abs=0.05)  # 5 cm inside its edge (2 cm blur)
    assert dark[2] == pytest.approx(0.0, abs=1e-3)  # below the lid itself, but outside the shadow
    assert dark[3] == 0.0                            # outside the map


def test_box_mesh_is_closed_with_the_right_volume():
    verts, faces = box_mesh(np.array([0.1, 0.2, 0.3]), np.array([0.2, 0.1, 0.05]), np.eye(4), cell_m=0.03)
    mesh = trimesh.Trimesh(verts, faces)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(0.4 * 0.2 * 0.1)


def test_chair_seat_height_back_and_labels():
    yaw, seat = 0.7, 0.46
    chair = chair_mesh((1.0, -0.5, 0.0), yaw, seat)
    mesh = trimesh.Trimesh(chair.vertices, chair.faces)
    assert mesh.volume > 0 and mesh.is_winding_consistent
    assert np.all(chair.labels == LABEL_PROP)
    local = chair.vertices - (1.0, -0.5, 0.0)
    c, s = np.cos(yaw), np.sin(yaw)
    forward = local[:, 0] * c + local[:, 1] * s
    side = -local[:, 0] * s + local[:, 1] * c
    on_seat = (np.abs(forward) < 0.15) & (np.abs(side) < 0.15)
    assert local[on_seat, 2].max() == pytest.approx(seat)
    assert local[:, 2].min() == pytest.approx(0.0)
    back = local[:, 2] > seat + 0.1
    assert forward[back].max() < -0.15  # the back is behind the seat, opposite the facing direction
