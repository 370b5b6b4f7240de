"""Tests of the analytic leg inverse kinematics against the body model's forward kinematics."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON, BodyDimensions, Pose, Skeleton, forward_kinematics, rest_landmarks
from tracker_core.geometry.rotation import rotvec_from_matrix
from tracker_core.synth.leg_ik import (
    KNEE_MIN, check_leg_axes, foot_frame, foot_points, foot_rotation, leg_reach, max_hip_height,
    min_jerk, rot_x, rot_y, rot_z, solve_leg,
)

SK = DEFAULT_SKELETON
DIMS = BodyDimensions.from_height(1.68)


def _fk(side: str, root: np.ndarray, rot: np.ndarray, sol: dict) -> tuple[np.ndarray, np.ndarray]:
    pose = Pose(root, rotvec_from_matrix(rot), np.zeros(SK.n_dofs)).with_angles(SK, **sol)
    kin = forward_kinematics(SK, DIMS, pose)
    return kin.joint_positions[SK.joint_index(f"{side}_ankle")], kin.world_from_link[SK.link_index(f"{side}_foot")][:3, :3]


@pytest.mark.parametrize("side", ["r", "l"])
def test_round_trip_through_forward_kinematics(side: str) -> None:
    rng = np.random.default_rng(4)
    hip_in_body = rest_landmarks(DIMS)[f"{side}_hip"]
    for _ in range(100):
        rot = rot_z(rng.uniform(-3, 3)) @ rot_y(rng.uniform(-0.4, 0.6)) @ rot_x(rng.uniform(-0.2, 0.2))
        root = rng.normal(size=3)
        hip = root + rot @ hip_in_body
        direction = rot @ np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3), -1.0])
        ankle = hip + direction / np.linalg.norm(direction) * rng.uniform(0.45, 0.95 * leg_reach(DIMS))
        yaw, pitch = rng.uniform(-0.5, 0.5), rng.uniform(-0.6, 0.3)
        sol = solve_leg(side, rot, hip, ankle, thigh=DIMS.thigh_length, shank=DIMS.shank_length,
                        hip_yaw=yaw, foot_pitch=pitch)
        assert set(sol) == {f"{side}_{n}" for n in ("hip_roll", "hip_pitch", "hip_yaw", "knee_flexion", "ankle_flexion")}
        got_ankle, foot = _fk(side, root, rot, sol)
        np.testing.assert_allclose(got_ankle, ankle, atol=1e-9)
        assert math.asin(foot[2, 0]) == pytest.approx(pitch, abs=1e-9)  # toe axis above horizontal
        assert sol[f"{side}_hip_yaw"] == yaw
        np.testing.assert_allclose(foot_rotation(side, rot, sol), foot, atol=1e-12)


def test_known_angles_leg_forward() -> None:
    # Knee bent by k, hip-to-ankle line swung forward by 0.3 rad: the thigh is ahead of that line
    # by atan2(b sin k, a + b cos k); a flat foot needs ankle = knee - hip pitch.
    a, b, k = DIMS.thigh_length, DIMS.shank_length, 0.2
    length = math.sqrt(a * a + b * b + 2 * a * b * math.cos(k))
    hip = np.array([0.0, -0.1, 1.0])
    ankle = hip + length * np.array([math.sin(0.3), 0.0, -math.cos(0.3)])
    sol = solve_leg("r", np.eye(3), hip, ankle, thigh=a, shank=b)
    pitch = 0.3 + math.atan2(b * math.sin(k), a + b * math.cos(k))
    assert sol["r_knee_flexion"] == pytest.approx(k, abs=1e-9)
    assert sol["r_hip_pitch"] == pytest.approx(pitch, abs=1e-9)
    assert sol["r_hip_roll"] == pytest.approx(0.0, abs=1e-9)
    assert sol["r_ankle_flexion"] == pytest.approx(k - pitch, abs=1e-9)


def test_knee_from_the_law_of_cosines() -> None:
    a, b, d = DIMS.thigh_length, DIMS.shank_length, 0.6
    hip = np.zeros(3)
    sol = solve_leg("l", np.eye(3), hip, np.array([0.0, 0.0, -d]), thigh=a, shank=b)
    assert sol["l_knee_flexion"] == pytest.approx(math.pi - math.acos((a * a + b * b - d * d) / (2 * a * b)))
    assert sol["l_hip_pitch"] > 0  # the knee goes forward: the thigh is flexed


def test_out_of_reach_target_gets_a_straight_leg_pointing_at_it() -> None:
    hip = np.array([0.0, 0.1, 1.0])
    target = hip + np.array([0.2, 0.05, -2.0])
    sol = solve_leg("l", np.eye(3), hip, target, thigh=DIMS.thigh_length, shank=DIMS.shank_length)
    ankle, _ = _fk("l", hip - rest_landmarks(DIMS)["l_hip"], np.eye(3), sol)
    assert sol["l_knee_flexion"] < 1e-3
    direction = (target - hip) / np.linalg.norm(target - hip)
    np.testing.assert_allclose((ankle - hip) / np.linalg.norm(ankle - hip), direction, atol=1e-6)


def test_reach_and_hip_height() -> None:
    a, b = DIMS.thigh_length, DIMS.shank_length
    assert leg_reach(DIMS) == pytest.approx(math.sqrt(a * a + b * b + 2 * a * b * math.cos(KNEE_MIN)))
    top = max_hip_height(np.array([[0.3, 0.0]]), np.array([[0.0, 0.0, 0.07]]), 0.9)
    assert top[0] == pytest.approx(0.07 + math.sqrt(0.81 - 0.09))


def test_foot_geometry() -> None:
    heel, toe = foot_points(DIMS)
    np.testing.assert_allclose(heel, [-DIMS.heel_length, 0, -DIMS.ankle_height])
    np.testing.assert_allclose(toe, [DIMS.foot_length - DIMS.heel_length, 0, -DIMS.ankle_height])
    f = foot_frame(math.pi / 2, 0.2)
    np.testing.assert_allclose(f @ [1, 0, 0], [0, math.cos(0.2), math.sin(0.2)], atol=1e-12)


def test_min_jerk_ends_at_rest() -> None:
    u = np.array([-1.0, 0.0, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(min_jerk(u), [0, 0, 0.5, 1, 1])
    h = 1e-5
    assert (min_jerk(h) - min_jerk(0.0)) / h < 1e-6 and (min_jerk(1.0) - min_jerk(1 - h)) / h < 1e-6


def test_check_leg_axes_rejects_other_conventions() -> None:
    check_leg_axes(SK)
    dofs = tuple(replace(d, axis=(0.0, 1.0, 0.0)) if d.name == "l_knee_flexion" else d for d in SK.dofs)
    other = Skeleton(SK.links, SK.joints, tuple(replace(d, axis=(0.0, -1.0, 0.0)) if d.name == "l_knee_flexion" else d for d in dofs))
    with pytest.raises(ValueError, match="l_knee_flexion has axis"):
        check_leg_axes(other)
