"""Actor: closed parts, clothing girths unlike the tracker's mesh, colours, posing."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tracker_core.body import DEFAULT_SKELETON as SKELETON
from tracker_core.body import MARKER_NAMES, BodyDimensions, Pose, build_body_mesh, forward_kinematics
from tracker_core.geometry import Camera, matrix_from_rotvec
from tracker_core.synth.actor import STYLES, build_actor, loft
from tracker_core.synth.raster import EMPTY, link_of_label, person_of_label, rasterize

DIMS = BodyDimensions.from_height(1.70)


def _rest_kinematics(dims=DIMS, rotvec=(0.0, 0.0, 0.0), position=None):
    position = (0.0, 0.0, dims.hip_height) if position is None else position
    return forward_kinematics(SKELETON, dims, Pose.rest(SKELETON, root_position=position, root_rotvec=rotvec))


def _perimeter(vertices, faces, z):
    """Length of the cross-section of a (sub)mesh with the plane at height z, metres."""
    segments = trimesh.intersections.mesh_plane(trimesh.Trimesh(vertices, faces, process=False), [0, 0, 1], [0, 0, z])
    return float(np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1).sum())


def test_every_part_is_closed_and_outward():
    actor = build_actor(SKELETON, DIMS)
    vertices = actor.vertices(_rest_kinematics().world_from_link)
    for part in np.unique(actor.part_of_face):
        mesh = trimesh.Trimesh(vertices, actor.faces[actor.part_of_face == part])  # merges duplicate vertices
        assert mesh.is_watertight and mesh.is_winding_consistent, f"part {part}"
        assert mesh.volume > 0, f"part {part} is wound inwards"


def test_loft_of_a_cylinder_has_the_analytic_volume():
    n = 64
    v, f = loft(np.array([[0.0, 0, 0], [0, 0, 1.0]]), np.full(2, 0.5), np.full(2, 0.5), np.array([1.0, 0, 0]), n_around=n)
    mesh = trimesh.Trimesh(v, f)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(0.5 * n * 0.25 * np.sin(2 * np.pi / n), rel=1e-9)  # inscribed n-gon prism


def test_actor_differs_from_the_trackers_mesh_in_thigh_girth_and_vertex_count():
    kin = _rest_kinematics()
    actor = build_actor(SKELETON, DIMS)
    tracker = build_body_mesh(SKELETON, DIMS)
    assert actor.vertices_in_link.shape[0] != tracker.n_vertices
    thigh = SKELETON.link_index("r_thigh")
    z_mid = DIMS.hip_height - 0.5 * DIMS.thigh_length
    actor_girth = _perimeter(actor.vertices(kin.world_from_link), actor.faces[link_of_label(actor.labels) == thigh], z_mid)
    tracker_girth = _perimeter(tracker.vertices(kin), tracker.faces[tracker.face_link == thigh], z_mid)
    leg_girth = 2 * np.pi * 0.5 * (DIMS.thigh_radius + DIMS.knee_radius)  # the dimensions' own thigh at mid length
    assert tracker_girth == pytest.approx(leg_girth, rel=0.05)
    assert actor_girth > 1.2 * tracker_girth  # trousers: wider than the leg


def test_actor_stands_on_the_floor_and_is_as_tall_as_its_dimensions():
    vertices = build_actor(SKELETON, DIMS).vertices(_rest_kinematics().world_from_link)
    assert vertices[:, 2].min() == pytest.approx(0.0, abs=0.003)  # shoe soles on the floor
    assert DIMS.height - 0.01 < vertices[:, 2].max() < DIMS.height + 0.05  # hair on top


def test_posing_follows_the_link_frames():
    actor = build_actor(SKELETON, DIMS)
    rest = actor.vertices(_rest_kinematics(position=(0.0, 0.0, 0.0)).world_from_link)
    rotvec, t = np.array([0.0, 0.0, np.pi / 2]), np.array([1.0, 2.0, 0.9])
    moved = actor.vertices(_rest_kinematics(rotvec=rotvec, position=t).world_from_link)
    np.testing.assert_allclose(moved, rest @ matrix_from_rotvec(rotvec).T + t, atol=1e-12)
    bent = actor.vertices(forward_kinematics(SKELETON, DIMS, Pose.rest(SKELETON).with_angles(SKELETON, r_knee_flexion=1.0)).world_from_link)
    moved_links = np.unique(actor.vertex_link[np.linalg.norm(bent - rest, axis=1) > 1e-9])
    assert set(moved_links) == {SKELETON.link_index("r_shank"), SKELETON.link_index("r_foot")}


def test_face_and_hands_are_skin_and_people_wear_different_clothes():
    a0, a1 = build_actor(SKELETON, DIMS, person=0), build_actor(SKELETON, DIMS, person=1)
    hands = np.isin(link_of_label(a0.labels), [SKELETON.link_index("r_hand"), SKELETON.link_index("l_hand")])
    np.testing.assert_allclose(a0.albedo[hands], np.broadcast_to(STYLES[0].skin, a0.albedo[hands].shape))
    assert STYLES[0].shirt != STYLES[1].shirt and STYLES[0].trousers != STYLES[1].trousers
    assert set(np.unique(person_of_label(a1.labels))) == {1}
    # seen from the front, the middle of the face is skin and the chest is shirt
    kin = _rest_kinematics()
    cam = Camera.look_at("cam01", 200, 300, centre_in_world=np.array([3.0, 0.0, 1.2]),
                         target_in_world=np.array([0.0, 0.0, 1.0]), focal_px=400.0)
    face_id, _ = rasterize(cam, a0.vertices(kin.world_from_link), a0.faces)
    marker = dict(zip(MARKER_NAMES, kin.markers))
    head = marker["Head"]  # centre of the head
    chest = 0.5 * (marker["RShoulder"] + marker["LShoulder"]) - (0.0, 0.0, 0.1)
    for point, colour in ((head, STYLES[0].skin), (chest, STYLES[0].shirt)):
        u, v = np.round(cam.project(point[None])[0]).astype(int)
        assert face_id[v, u] != EMPTY
        np.testing.assert_allclose(a0.albedo[face_id[v, u]], colour)


@pytest.mark.parametrize("angles", [{}, {"r_elbow_flexion": 1.6, "l_shoulder_roll": 1.2, "r_knee_flexion": 1.4, "l_hip_pitch": 1.3}])
def test_every_joint_marker_is_inside_the_actor(angles):
    """Ground-truth joints must project inside the actor's silhouette in every view."""
    pose = Pose.rest(SKELETON, root_position=(0.0, 0.0, DIMS.hip_height)).with_angles(SKELETON, **angles)
    kin = forward_kinematics(SKELETON, DIMS, pose)
    actor = build_actor(SKELETON, DIMS)
    vertices = actor.vertices(kin.world_from_link)
    inside = np.zeros(len(kin.markers), dtype=bool)
    for part in np.unique(actor.part_of_face):
        mesh = trimesh.Trimesh(vertices, actor.faces[actor.part_of_face == part])
        inside |= mesh.contains(kin.markers)
    assert inside.all(), [n for n, ok in zip(MARKER_NAMES, inside) if not ok]
