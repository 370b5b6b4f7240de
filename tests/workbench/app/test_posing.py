"""Gizmo frames <-> poses, marker bones and viser's quaternions (known values, round trips)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON, MARKER_NAMES, BodyDimensions, Pose, forward_kinematics
from tracker_core.errors import InputError
from tracker_core.geometry.rotation import matrix_about_axis, matrix_from_rotvec, transform_from
from workbench.app.posing import (
    MARKER_BONES,
    ROOT,
    bone_segments,
    gizmo_frame,
    joint_rotation,
    matrix_from_wxyz,
    pose_from_joint_gizmo,
    pose_from_root_gizmo,
    root_gizmo_transform,
    wxyz_from_matrix,
)

SK = DEFAULT_SKELETON
DIMS = BodyDimensions.from_height(1.75)


def standing() -> Pose:
    return Pose.rest(SK, root_position=(0.3, -0.2, DIMS.hip_height), root_rotvec=(0.0, 0.0, 0.4))


def test_wxyz_known_value_and_round_trip():
    r = matrix_about_axis(np.array([0.0, 0.0, 1.0]), math.pi / 2)
    np.testing.assert_allclose(wxyz_from_matrix(r), [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)],
                               atol=1e-12)
    rng = np.random.default_rng(3)
    for rv in rng.normal(size=(5, 3)):
        m = matrix_from_rotvec(rv)
        np.testing.assert_allclose(matrix_from_wxyz(wxyz_from_matrix(m)), m, atol=1e-12)


def test_bone_segments_shape_and_nan_markers_left_out():
    markers = np.arange(len(MARKER_NAMES) * 3, dtype=float).reshape(-1, 3)
    seg = bone_segments(markers)
    assert seg.shape == (len(MARKER_BONES), 2, 3)
    a, b = MARKER_BONES[0]
    np.testing.assert_array_equal(seg[0], markers[[MARKER_NAMES.index(a), MARKER_NAMES.index(b)]])
    markers[MARKER_NAMES.index("Head")] = np.nan   # only the Neck-Head bone uses Head
    assert bone_segments(markers).shape == (len(MARKER_BONES) - 1, 2, 3)
    assert bone_segments(markers[:, :2]).shape[2] == 2  # pixels work too


def test_bone_segments_error_names_the_shape():
    with pytest.raises(InputError, match=r"bone_segments: markers: shape \(3, 3\)"):
        bone_segments(np.zeros((3, 3)))


def test_root_gizmo_is_the_root_frame_and_round_trips():
    pose = standing()
    t = gizmo_frame(SK, DIMS, pose, ROOT)
    np.testing.assert_allclose(t[:3, 3], pose.root_position)
    np.testing.assert_allclose(t[:3, :3], matrix_from_rotvec(pose.root_rotvec), atol=1e-12)
    moved = transform_from(matrix_about_axis(np.array([0.0, 0.0, 1.0]), 1.0), [1.0, 2.0, 0.9])
    new = pose_from_root_gizmo(pose, moved)
    np.testing.assert_allclose(gizmo_frame(SK, DIMS, new, ROOT), moved, atol=1e-12)
    np.testing.assert_array_equal(new.angles, pose.angles)
    # viser's position + wxyz form of the same transform
    np.testing.assert_allclose(root_gizmo_transform(moved[:3, 3], wxyz_from_matrix(moved[:3, :3])), moved,
                               atol=1e-12)


def test_joint_gizmo_sits_at_the_joint():
    pose = standing()
    kin = forward_kinematics(SK, DIMS, pose)
    t = gizmo_frame(SK, DIMS, pose, "r_elbow")
    np.testing.assert_allclose(t[:3, 3], kin.joint_positions[SK.joint_index("r_elbow")], atol=1e-12)


@pytest.mark.parametrize("joint, angles", [
    ("r_elbow", {"r_elbow_flexion": 1.1}),
    ("l_knee", {"l_knee_flexion": 0.7}),
    ("r_shoulder", {"r_shoulder_roll": 0.4, "r_shoulder_pitch": 0.9, "r_shoulder_yaw": -0.3}),
    ("l_hip", {"l_hip_roll": 0.2, "l_hip_pitch": 0.6, "l_hip_yaw": 0.25}),
])
def test_joint_gizmo_round_trip_recovers_the_angles(joint, angles):
    target = standing().with_angles(SK, **angles)
    wanted = gizmo_frame(SK, DIMS, target, joint)[:3, :3]
    solved = pose_from_joint_gizmo(SK, DIMS, standing(), joint, wanted)
    for name, value in angles.items():
        assert solved.angle(SK, name) == pytest.approx(value, abs=1e-6)
    others = [d.name for d in SK.dofs if d.joint != joint]
    assert all(solved.angle(SK, n) == 0.0 for n in others)


def test_joint_gizmo_stays_within_the_limits():
    pose = standing()
    parent = forward_kinematics(SK, DIMS, pose).world_from_link[SK.link_index("r_upper_arm"), :3, :3]
    d = SK.dofs[SK.dof_index("r_elbow_flexion")]
    # Bend the elbow "backwards" (negative flexion is beyond its lower limit of 0).
    wanted = parent @ joint_rotation(SK, "r_elbow", [-0.8])
    solved = pose_from_joint_gizmo(SK, DIMS, pose, "r_elbow", wanted)
    assert solved.angle(SK, "r_elbow_flexion") == pytest.approx(d.lower, abs=1e-9)


def test_joint_gizmo_rejects_the_root():
    with pytest.raises(InputError, match="use pose_from_root_gizmo"):
        pose_from_joint_gizmo(SK, DIMS, standing(), ROOT, np.eye(3))
