"""Front/back and left/right mirrors of a pose, checked by reflecting forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import forward_kinematics
from tracker_core.body.markers import MARKER_NAMES
from tracker_core.body.mesh import build_body_mesh
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import DEFAULT_SKELETON as SK
from tracker_core.body.skeleton import DofSpec, Skeleton
from tracker_core.body.symmetry import front_back_mirror, sagittal_mirror_angles
from tracker_core.errors import BodyModelError

D = BodyDimensions()


def _partner(name: str) -> str:
    for a, b in (("r_", "l_"), ("l_", "r_"), ("R", "L"), ("L", "R")):
        if name.startswith(a) and name[len(a):len(a) + 1].isalpha():
            return b + name[len(a):]
    return name


def _random_pose(rng) -> Pose:
    angles = rng.uniform(SK.lower, SK.upper)
    return Pose(rng.uniform(-1, 1, 3) + [0, 0, 1], Rotation.random(random_state=rng).as_rotvec(),
                angles)


def _coronal_reflection(pose: Pose, points: np.ndarray) -> np.ndarray:
    """Points reflected through the pose's coronal plane: x -> -x in its body frame."""
    r = Rotation.from_rotvec(np.array(pose.root_rotvec)).as_matrix()
    local = (points - pose.root_position) @ r
    local[:, 0] *= -1
    return local @ r.T + pose.root_position


@pytest.mark.parametrize("seed", range(5))
def test_front_back_mirror_is_the_coronal_reflection_with_sides_swapped(seed):
    rng = np.random.default_rng(seed)
    pose = _random_pose(rng)
    mirrored = front_back_mirror(SK, pose)
    a, b = forward_kinematics(SK, D, pose), forward_kinematics(SK, D, mirrored)
    reflected_joints = _coronal_reflection(pose, a.joint_positions)
    for j, joint in enumerate(SK.joints):
        k = SK.joint_index(_partner(joint.name))
        np.testing.assert_allclose(b.joint_positions[k], reflected_joints[j], atol=1e-9)
    reflected_markers = _coronal_reflection(pose, a.markers)
    for m, name in enumerate(MARKER_NAMES):
        k = MARKER_NAMES.index(_partner(name))
        np.testing.assert_allclose(b.markers[k], reflected_markers[m], atol=1e-9)
    np.testing.assert_allclose(mirrored.root_position, pose.root_position)


def test_the_mirrored_surface_is_the_reflected_surface():
    """Every vertex of the mirrored mesh lies on a vertex of the reflected original (as sets:
    the correspondence swaps sides)."""
    rng = np.random.default_rng(7)
    pose = _random_pose(rng)
    mesh = build_body_mesh(SK, D)
    va = mesh.vertices(forward_kinematics(SK, D, pose))
    vb = mesh.vertices(forward_kinematics(SK, D, front_back_mirror(SK, pose)))
    reflected = _coronal_reflection(pose, va)
    from scipy.spatial import cKDTree
    d, _ = cKDTree(reflected).query(vb)
    assert d.max() < 1e-6


def test_mirroring_twice_gives_the_pose_back_and_a_standing_pose_turns_half_round():
    rng = np.random.default_rng(3)
    pose = _random_pose(rng)
    twice = front_back_mirror(SK, front_back_mirror(SK, pose))
    np.testing.assert_allclose(twice.angles, pose.angles, atol=1e-12)
    np.testing.assert_allclose(Rotation.from_rotvec(np.array(twice.root_rotvec)).as_matrix(),
                               Rotation.from_rotvec(np.array(pose.root_rotvec)).as_matrix(), atol=1e-12)
    facing_x = Pose.rest(SK, root_position=(0, 0, 1))
    turned = Rotation.from_rotvec(np.array(front_back_mirror(SK, facing_x).root_rotvec)).as_matrix()
    np.testing.assert_allclose(turned[:, 0], [-1, 0, 0], atol=1e-12)


def test_sagittal_mirror_swaps_sides_and_negates_central_rolls():
    angles = np.zeros(SK.n_dofs)
    angles[SK.dof_index("r_knee_flexion")] = 1.0
    angles[SK.dof_index("l_shoulder_yaw")] = 0.4
    angles[SK.dof_index("spine_roll")] = 0.2
    angles[SK.dof_index("spine_pitch")] = 0.3
    m = sagittal_mirror_angles(SK, angles)
    assert m[SK.dof_index("l_knee_flexion")] == 1.0 and m[SK.dof_index("r_knee_flexion")] == 0.0
    assert m[SK.dof_index("r_shoulder_yaw")] == 0.4
    assert m[SK.dof_index("spine_roll")] == -0.2 and m[SK.dof_index("spine_pitch")] == 0.3


def test_a_skeleton_without_a_mirror_image_is_refused():
    from tracker_core.body.skeleton import JointSpec, LinkSpec
    sk = Skeleton((LinkSpec("pelvis", "torso"), LinkSpec("r_thigh", "r_thigh")),
                  (JointSpec("r_hip", "pelvis", "r_thigh"),),
                  (DofSpec("r_hip_pitch", "r_hip", (0.0, 1.0, 0.0), "pitch", "hip", -1.0, 1.0),))
    with pytest.raises(BodyModelError, match="l_hip_pitch"):
        sagittal_mirror_angles(sk, np.zeros(1))
