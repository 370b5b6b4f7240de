"""The body surface: closed, outward, labelled, on its bones, and posed rigidly."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tracker_core.body.dimensions import BodyDimensions, rest_landmarks
from tracker_core.body.kinematics import forward_kinematics
from tracker_core.body.mesh import build_body_mesh
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import DEFAULT_SKELETON as SK
from tracker_core.errors import BodyModelError

D = BodyDimensions()
MESH = build_body_mesh(SK, D)
POSED = Pose.rest(SK, root_position=(0.5, -0.3, D.hip_height), root_rotvec=(0.1, -0.2, 0.8)
                  ).with_angles(SK, r_shoulder_roll=1.0, r_elbow_flexion=1.2, l_shoulder_pitch=0.8,
                                l_shoulder_yaw=0.5, r_hip_pitch=1.0, r_knee_flexion=1.3,
                                l_ankle_flexion=0.3, neck_flexion=0.4, spine_pitch=0.3)


def test_size_and_labels():
    assert 2000 <= MESH.n_faces <= 6000
    assert MESH.faces.shape == (MESH.n_faces, 3) and MESH.faces.max() < MESH.n_vertices
    assert MESH.vertices_in_link.shape == MESH.normals_in_link.shape == (MESH.n_vertices, 3)
    assert set(MESH.face_link) == set(range(SK.n_links))  # every link has faces
    # A face's three vertices all belong to the face's link.
    np.testing.assert_array_equal(MESH.vertex_link[MESH.faces], np.repeat(
        MESH.face_link[:, None], 3, axis=1))


@pytest.mark.parametrize("pose", [Pose.rest(SK), POSED])
def test_closed_outward_and_positive_volume(pose):
    tm = MESH.to_trimesh(forward_kinematics(SK, D, pose))
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0
    assert len(tm.vertices) == MESH.n_vertices


def test_every_component_is_a_closed_sphere():
    n_comp = MESH.vertex_component.max() + 1
    # Each closed genus-0 component has V - E + F = 2.
    assert MESH.n_vertices - len(MESH.edges) + MESH.n_faces == 2 * n_comp
    for c in range(n_comp):
        keep = MESH.vertex_component[MESH.faces[:, 0]] == c
        part = trimesh.Trimesh(MESH.vertices_in_link, MESH.faces[keep], process=False)
        part.remove_unreferenced_vertices()
        assert part.is_watertight and part.volume > 0, c


def test_edge_topology():
    assert len(MESH.edges) * 2 == MESH.n_faces * 3  # closed: every edge in exactly 2 faces
    assert len(np.unique(np.sort(MESH.edges, axis=1), axis=0)) == len(MESH.edges)
    for e in range(0, len(MESH.edges), 97):
        a, b = MESH.edges[e]
        f0, f1 = MESH.faces[MESH.edge_faces[e]]
        assert (a, b) in {(f0[k], f0[(k + 1) % 3]) for k in range(3)}  # runs a -> b in face 0
        assert (b, a) in {(f1[k], f1[(k + 1) % 3]) for k in range(3)}  # and back in face 1


def test_normals_are_unit_and_point_outward():
    kin = forward_kinematics(SK, D, POSED)
    v, n = MESH.vertices(kin), MESH.normals(kin)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    for c in range(MESH.vertex_component.max() + 1):
        sel = MESH.vertex_component == c
        centroid = v[sel].mean(axis=0)
        assert np.mean(np.sum(n[sel] * (v[sel] - centroid), axis=1)) > 0, c


def test_posing_is_rigid_per_link():
    kin = forward_kinematics(SK, D, POSED)
    posed, rest = MESH.vertices(kin), MESH.vertices_in_link
    assert posed.shape == (MESH.n_vertices, 3)
    for li in range(SK.n_links):
        idx = np.flatnonzero(MESH.vertex_link == li)[::7]
        d_posed = np.linalg.norm(posed[idx, None] - posed[None, idx], axis=-1)
        d_rest = np.linalg.norm(rest[idx, None] - rest[None, idx], axis=-1)
        np.testing.assert_allclose(d_posed, d_rest, atol=1e-12)


def _distance_to_segment(p, a, b):
    t = np.clip((p - a) @ (b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


@pytest.mark.parametrize("side", "rl")
def test_limb_faces_lie_on_their_bones(side):
    kin = forward_kinematics(SK, D, POSED)
    v = MESH.vertices(kin)
    j = lambda name: kin.joint_positions[SK.joint_index(name)]  # noqa: E731
    bones = {
        f"{side}_upper_arm": (j(f"{side}_shoulder"), j(f"{side}_elbow"), D.upper_arm_radius),
        f"{side}_forearm": (j(f"{side}_elbow"), j(f"{side}_wrist"), D.forearm_radius),
        f"{side}_thigh": (j(f"{side}_hip"), j(f"{side}_knee"), D.thigh_radius),
        f"{side}_shank": (j(f"{side}_knee"), j(f"{side}_ankle"), D.shank_radius),
    }
    for link, (a, b, radius) in bones.items():
        pts = v[MESH.vertex_link == SK.link_index(link)]
        dist = _distance_to_segment(pts, a, b)
        assert dist.max() <= radius + 1e-9, link
        assert dist.max() >= 0.9 * radius, link  # and actually reaches that far out


def test_hand_foot_and_head_stay_in_their_boxes():
    marks = rest_landmarks(D)
    for side in "rl":
        foot = MESH.vertices_in_link[MESH.vertex_link == SK.link_index(f"{side}_foot")]
        assert foot[:, 0].min() >= -D.heel_length - 1e-9
        assert foot[:, 0].max() <= D.foot_length - D.heel_length + 1e-9
        assert np.abs(foot[:, 1]).max() <= D.foot_width / 2 + 1e-9
        assert foot[:, 2].min() == pytest.approx(-D.ankle_height)  # flat sole on the floor
        hand = MESH.vertices_in_link[MESH.vertex_link == SK.link_index(f"{side}_hand")]
        assert hand[:, 2].min() == pytest.approx(-D.hand_length)  # fingertip
        assert np.abs(hand[:, 0]).max() <= D.hand_width / 2 + 1e-9
    head = MESH.vertices_in_link[MESH.vertex_link == SK.link_index("head")]
    assert head[:, 2].max() == pytest.approx(marks["head_top"][2] - marks["neck"][2])
    assert np.abs(head[:, 1]).max() <= D.head_width / 2 + 1e-9


def test_rest_mesh_stands_on_the_floor_and_is_as_tall_as_the_person():
    tm = MESH.to_trimesh(forward_kinematics(SK, D, Pose.rest(SK, root_position=(0, 0, D.hip_height))))
    assert tm.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    assert tm.bounds[1, 2] == pytest.approx(D.height, abs=1e-6)


def test_resolution_and_bad_arguments():
    coarse = build_body_mesh(SK, D, segments=8)
    assert coarse.n_faces < MESH.n_faces
    assert coarse.to_trimesh(forward_kinematics(SK, D, Pose.rest(SK))).is_watertight
    with pytest.raises(BodyModelError, match="segments"):
        build_body_mesh(SK, D, segments=3)
    with pytest.raises(ValueError, match="read-only"):
        MESH.faces[0, 0] = 1
