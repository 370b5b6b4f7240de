"""Forward kinematics against poses whose joint positions follow from geometry by hand."""

from __future__ import annotations


import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import forward_kinematics, joint_axes_world
from tracker_core.body.markers import MARKER_NAMES, MARKER_SPECS
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import DEFAULT_SKELETON as SK
from tracker_core.body.skeleton import DofSpec, Skeleton
from tracker_core.errors import BodyModelError

D = BodyDimensions()
STAND = Pose.rest(SK, root_position=(0.0, 0.0, D.hip_height))


def joint(kin, name, skeleton=SK):
    return kin.joint_positions[skeleton.joint_index(name)]


def marker(kin, name):
    return kin.markers[MARKER_NAMES.index(name)]


def test_shapes_and_rigid_frames():
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, r_shoulder_yaw=0.4, l_hip_roll=0.3))
    assert kin.world_from_link.shape == (15, 4, 4)
    assert kin.joint_positions.shape == (14, 3) and kin.markers.shape == (15, 3)
    rot = kin.world_from_link[:, :3, :3]
    np.testing.assert_allclose(rot @ rot.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rot.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0)
    np.testing.assert_array_equal(kin.world_from_link[:, 3], np.tile([0, 0, 0, 1.0], (15, 1)))


def test_rest_pose_known_positions():
    kin = forward_kinematics(SK, D, STAND)
    np.testing.assert_allclose(marker(kin, "Hip"), [0, 0, D.hip_height])
    np.testing.assert_allclose(marker(kin, "RAnkle"), [0, -D.hip_width / 2, D.ankle_height])
    np.testing.assert_allclose(marker(kin, "LShoulder")[1], D.shoulder_width / 2)
    np.testing.assert_allclose(marker(kin, "Head")[2], D.height - D.head_height / 2, atol=1e-6)
    np.testing.assert_allclose(kin.world_from_link[:, :3, :3],
                               np.broadcast_to(np.eye(3), (15, 3, 3)))


@pytest.mark.parametrize("pose", [
    STAND,
    STAND.with_angles(SK, r_shoulder_roll=0.7, r_shoulder_pitch=0.4, r_elbow_flexion=1.1,
                      l_hip_yaw=0.3, l_knee_flexion=1.4, spine_pitch=0.5, neck_flexion=0.3),
])
def test_segment_lengths_equal_the_dimensions(pose):
    kin = forward_kinematics(SK, D, pose)
    dist = lambda a, b: np.linalg.norm(joint(kin, a) - joint(kin, b))  # noqa: E731
    for s in "rl":
        assert dist(f"{s}_shoulder", f"{s}_elbow") == pytest.approx(D.upper_arm_length)
        assert dist(f"{s}_elbow", f"{s}_wrist") == pytest.approx(D.forearm_length)
        assert dist(f"{s}_hip", f"{s}_knee") == pytest.approx(D.thigh_length)
        assert dist(f"{s}_knee", f"{s}_ankle") == pytest.approx(D.shank_length)
    assert dist("r_hip", "l_hip") == pytest.approx(D.hip_width)
    assert dist("r_shoulder", "l_shoulder") == pytest.approx(D.shoulder_width)
    assert dist("spine", "neck") == pytest.approx(D.torso_length - D.lumbar_height)


@pytest.mark.parametrize("side", "rl")
def test_elbow_flexion_90_puts_the_wrist_forward(side):
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, **{f"{side}_elbow_flexion": np.pi / 2}))
    np.testing.assert_allclose(joint(kin, f"{side}_wrist"),
                               joint(kin, f"{side}_elbow") + [D.forearm_length, 0, 0], atol=1e-12)


def test_elbow_flexion_with_root_facing_plus_y():
    pose = STAND.with_root(rotvec=(0, 0, np.pi / 2)).with_angles(SK, r_elbow_flexion=np.pi / 2)
    kin = forward_kinematics(SK, D, pose)
    np.testing.assert_allclose(joint(kin, "r_wrist"),
                               joint(kin, "r_elbow") + [0, D.forearm_length, 0], atol=1e-12)
    # Facing +y, the person's right (body -y) is world +x.
    assert joint(kin, "r_shoulder")[0] == pytest.approx(D.shoulder_width / 2)


@pytest.mark.parametrize("angle", [0.3, np.pi / 2])
def test_knee_flexion_moves_the_ankle_backward(angle):
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, l_knee_flexion=angle))
    knee = joint(kin, "l_knee")
    expected = knee + D.shank_length * np.array([-np.sin(angle), 0, -np.cos(angle)])
    np.testing.assert_allclose(joint(kin, "l_ankle"), expected, atol=1e-12)


@pytest.mark.parametrize("side, sign", [("r", -1.0), ("l", 1.0)])
def test_shoulder_roll_abducts_and_pitch_flexes_forward(side, sign):
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, **{f"{side}_shoulder_roll": np.pi / 2}))
    np.testing.assert_allclose(joint(kin, f"{side}_elbow"),
                               joint(kin, f"{side}_shoulder") + [0, sign * D.upper_arm_length, 0],
                               atol=1e-12)
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, **{f"{side}_shoulder_pitch": np.pi / 2}))
    np.testing.assert_allclose(joint(kin, f"{side}_elbow"),
                               joint(kin, f"{side}_shoulder") + [D.upper_arm_length, 0, 0],
                               atol=1e-12)


@pytest.mark.parametrize("side, sign", [("r", 1.0), ("l", -1.0)])
def test_shoulder_yaw_turns_a_bent_forearm_inwards(side, sign):
    pose = STAND.with_angles(SK, **{f"{side}_elbow_flexion": np.pi / 2,
                                    f"{side}_shoulder_yaw": np.pi / 2})
    kin = forward_kinematics(SK, D, pose)
    # Internal rotation by 90 degrees turns the forward forearm towards the midline.
    np.testing.assert_allclose(joint(kin, f"{side}_wrist"),
                               joint(kin, f"{side}_elbow") + [0, sign * D.forearm_length, 0],
                               atol=1e-12)


def test_hip_pitch_swings_the_thigh_forward_and_roll_outward():
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, r_hip_pitch=np.pi / 2, l_hip_roll=0.5))
    np.testing.assert_allclose(joint(kin, "r_knee"), joint(kin, "r_hip") + [D.thigh_length, 0, 0],
                               atol=1e-12)
    expected = joint(kin, "l_hip") + D.thigh_length * np.array([0, np.sin(0.5), -np.cos(0.5)])
    np.testing.assert_allclose(joint(kin, "l_knee"), expected, atol=1e-12)


def test_spine_neck_and_ankle_signs():
    a = 0.4
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, spine_pitch=a, l_ankle_flexion=a))
    rise = D.torso_length - D.lumbar_height
    np.testing.assert_allclose(joint(kin, "neck") - joint(kin, "spine"),
                               rise * np.array([np.sin(a), 0, np.cos(a)]), atol=1e-12)
    foot_forward = kin.world_from_link[SK.link_index("l_foot"), :3, 0]
    np.testing.assert_allclose(foot_forward, [np.cos(a), 0, np.sin(a)], atol=1e-12)  # toes up
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, neck_flexion=a, spine_roll=a))
    head_up = D.neck_length + D.head_height / 2
    neck = joint(kin, "neck")
    assert marker(kin, "Head")[0] - neck[0] == pytest.approx(head_up * np.sin(a))  # nods forward
    assert neck[1] < 0  # spine roll leans the chest to the right (-y)


def test_root_rotation_moves_all_markers_rigidly_about_the_root():
    rng = np.random.default_rng(7)
    base = Pose(np.zeros(3), np.zeros(3), rng.uniform(-0.4, 0.4, SK.n_dofs)).clipped(SK)
    rotvec, shift = np.array([0.3, -1.1, 2.0]), np.array([1.0, -2.0, 0.9])
    moved = base.with_root(position=shift, rotvec=rotvec)
    r = Rotation.from_rotvec(rotvec).as_matrix()
    a = forward_kinematics(SK, D, base)
    b = forward_kinematics(SK, D, moved)
    np.testing.assert_allclose(b.markers, a.markers @ r.T + shift, atol=1e-12)
    np.testing.assert_allclose(b.world_from_link[:, :3, :3], r @ a.world_from_link[:, :3, :3],
                               atol=1e-12)


def test_adding_a_dof_is_a_data_change_only():
    pronation = DofSpec("r_elbow_pronation", "r_elbow", (0.0, 0.0, 1.0), "yaw", "elbow", -1.5, 1.5)
    sk = Skeleton(SK.links, SK.joints, SK.dofs + (pronation,))
    assert sk.n_dofs == SK.n_dofs + 1
    rest = Pose.rest(sk, root_position=STAND.root_position)
    np.testing.assert_allclose(forward_kinematics(sk, D, rest).markers,
                               forward_kinematics(SK, D, STAND).markers)
    pose = rest.with_angles(sk, r_elbow_flexion=np.pi / 2, r_elbow_pronation=np.pi / 2)
    kin = forward_kinematics(sk, D, pose)
    # Pronation spins the forearm about its own long axis: the wrist stays put ...
    np.testing.assert_allclose(joint(kin, "r_wrist", sk), joint(kin, "r_elbow", sk)
                               + [D.forearm_length, 0, 0], atol=1e-12)
    # ... and the forearm frame is flexion (about -y) then pronation (about its own z).
    expected = (Rotation.from_rotvec([0, -np.pi / 2, 0]) * Rotation.from_rotvec([0, 0, np.pi / 2]))
    np.testing.assert_allclose(kin.world_from_link[sk.link_index("r_forearm"), :3, :3],
                               expected.as_matrix(), atol=1e-12)


def test_joint_markers_are_joint_positions():
    kin = forward_kinematics(SK, D, STAND.with_angles(SK, r_hip_pitch=0.5, l_elbow_flexion=1.0))
    for name, j in [("RHip", "r_hip"), ("LKnee", "l_knee"), ("RAnkle", "r_ankle"),
                    ("Neck", "neck"), ("LShoulder", "l_shoulder"), ("LElbow", "l_elbow"),
                    ("RWrist", "r_wrist")]:
        np.testing.assert_allclose(marker(kin, name), joint(kin, j))


def test_joint_axes_match_finite_differences():
    rng = np.random.default_rng(11)
    pose = Pose(np.array([0.2, 0.1, 0.9]), rng.normal(scale=0.5, size=3),
                rng.uniform(-0.5, 0.5, SK.n_dofs)).clipped(SK)
    pose = pose.with_angles(SK, r_elbow_flexion=0.8, l_knee_flexion=0.6)
    axes, pivots = joint_axes_world(SK, D, pose)
    assert axes.shape == pivots.shape == (SK.n_dofs, 3)
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0)
    kin = forward_kinematics(SK, D, pose)
    np.testing.assert_allclose(pivots, kin.joint_positions[SK.dof_joint])
    h = 1e-6
    for d in range(SK.n_dofs):
        plus = pose.angles.copy()
        minus = pose.angles.copy()
        plus[d] += h
        minus[d] -= h
        num = (forward_kinematics(SK, D, Pose(pose.root_position, pose.root_rotvec, plus)).markers
               - forward_kinematics(SK, D, Pose(pose.root_position, pose.root_rotvec, minus)).markers
               ) / (2 * h)
        # A marker below the joint moves as s x (p - pivot); one above does not move.
        below = SK.below[SK.dof_joint[d]]
        moves = np.array([below[SK.link_index(m.link)] for m in MARKER_SPECS])
        expected = np.cross(axes[d], kin.markers - pivots[d]) * moves[:, None]
        np.testing.assert_allclose(num, expected, atol=1e-7, err_msg=SK.dofs[d].name)


def test_joint_axes_at_rest_are_the_skeleton_axes():
    axes, _ = joint_axes_world(SK, D, STAND)
    np.testing.assert_allclose(axes, SK.axes, atol=1e-12)


def test_wrong_number_of_angles():
    with pytest.raises(BodyModelError, match="angles: 3 values, expected 23"):
        forward_kinematics(SK, D, Pose(np.zeros(3), np.zeros(3), np.zeros(3)))
