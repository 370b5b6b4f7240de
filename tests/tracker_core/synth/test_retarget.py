"""Tests of retargeting: model points, the per-frame pose fit, and CMU BVH clips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON, BodyDimensions, Pose, forward_kinematics, rest_landmarks
from tracker_core.errors import InputError
from tracker_core.synth.bvh import bvh_joint_positions, load_bvh, parse_bvh
from tracker_core.synth.retarget import bvh_height, dims_from_bvh, fit_poses, model_points, retarget_bvh

SK = DEFAULT_SKELETON
DIMS = BodyDimensions.from_height(1.71)
CMU = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "cmu-mocap"
needs_cmu = pytest.mark.skipif(not CMU.is_dir(), reason="shared CMU mocap data (../shared/data/cmu-mocap) absent")
POINTS = SK.joint_names + ("head_centre", "r_hand_centre", "l_hand_centre", "r_toe", "l_toe")


def _world_points(dims: BodyDimensions, pose: Pose, names) -> np.ndarray:
    links, offsets = model_points(SK, dims, names)
    frames = forward_kinematics(SK, dims, pose).world_from_link[links]
    return np.einsum("kij,kj->ki", frames[:, :3, :3], offsets) + frames[:, :3, 3]


def _known_sequence(n: int = 25) -> list[Pose]:
    """A made-up motion with every limb bent (so every DOF is observable), turning and moving."""
    t = np.arange(n) / 25.0
    mid = 0.5 * (SK.lower + SK.upper)
    half = 0.5 * (SK.upper - SK.lower)
    phase = np.arange(SK.n_dofs) * 0.7
    poses = []
    for ti in t:
        angles = np.clip(0.5 * mid + 0.25 * half * np.sin(2 * np.pi * 0.8 * ti + phase), SK.lower, SK.upper)
        for name in ("r_elbow_flexion", "l_elbow_flexion", "r_knee_flexion", "l_knee_flexion"):
            angles[SK.dof_index(name)] = 0.6 + 0.3 * np.sin(2 * np.pi * ti)
        poses.append(Pose(np.array([0.3 * ti, -0.1 * ti, 0.9]), np.array([0.05, -0.1, 0.4 + 0.5 * ti]), angles))
    return poses


def test_model_points_at_rest_are_the_rest_landmarks() -> None:
    root = np.array([0.4, -1.0, DIMS.hip_height])
    names = ("r_knee", "neck", "head_top", "l_toe", "r_fingertip", "chin", "l_ball")
    pts = _world_points(DIMS, Pose.rest(SK, root), names)
    marks = rest_landmarks(DIMS)
    np.testing.assert_allclose(pts[:5], [root + marks[n] for n in names[:5]], atol=1e-12)
    np.testing.assert_allclose(pts[5], root + marks["neck"] + [0, 0, DIMS.neck_length], atol=1e-12)
    assert pts[6][2] == pytest.approx(0.0, abs=1e-12)  # the ball of the foot is on the sole
    assert marks["l_heel"][0] < pts[6][0] - root[0] < marks["l_toe"][0]


def test_unknown_model_point_is_named() -> None:
    with pytest.raises(ValueError, match="model point 'r_kneecap': expected a joint"):
        model_points(SK, DIMS, ("r_knee", "r_kneecap"))


def test_fit_recovers_a_known_pose_sequence() -> None:
    truth = _known_sequence()
    targets = np.array([_world_points(DIMS, p, POINTS) for p in truth])
    poses, errors = fit_poses(SK, DIMS, targets, POINTS)
    assert errors.max() < 1e-3  # metres
    got = np.array([p.angles for p in poses])
    want = np.array([p.angles for p in truth])
    assert np.degrees(np.abs(got - want)).max() < 2.0
    np.testing.assert_allclose([p.root_position for p in poses], [p.root_position for p in truth], atol=2e-3)


def test_fit_keeps_joint_limits() -> None:
    # A hyper-extended knee (beyond its 0 limit) cannot be reproduced: the fit stops at the limit.
    bent = Pose.rest(SK, (0, 0, 1.0)).with_angles(SK, r_knee_flexion=-0.4, l_elbow_flexion=2.0)
    targets = _world_points(DIMS, bent, POINTS)[None]
    poses, errors = fit_poses(SK, DIMS, targets, POINTS)
    angles = poses[0].angles
    assert np.all(angles >= SK.lower) and np.all(angles <= SK.upper)
    assert angles[SK.dof_index("r_knee_flexion")] == pytest.approx(0.0, abs=1e-6)
    assert angles[SK.dof_index("l_elbow_flexion")] == pytest.approx(2.0, abs=0.05)
    assert errors.max() > 0.01  # the knee targets are out of the model's reach


def test_floor_penalty_lifts_feet_out_of_the_floor() -> None:
    sunk = Pose.rest(SK, (0.0, 0.0, DIMS.hip_height - 0.05))  # soles 5 cm into the floor
    targets = _world_points(DIMS, sunk, POINTS)[None]
    sole = ("r_heel", "r_toe", "l_heel", "l_toe")
    free = _world_points(DIMS, fit_poses(SK, DIMS, targets, POINTS)[0][0], sole)[:, 2]
    held = _world_points(DIMS, fit_poses(SK, DIMS, targets, POINTS, floor=True)[0][0], sole)[:, 2]
    np.testing.assert_allclose(free, -0.05, atol=1e-3)
    assert held.min() > free.min() + 0.02


def test_a_skeleton_without_cmu_joints_is_rejected() -> None:
    text = "HIERARCHY\nROOT Root\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n" \
           " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n"
    with pytest.raises(InputError, match="odd.bvh: HIERARCHY: no joint for the model's r_hip"):
        retarget_bvh(parse_bvh(text, "odd.bvh"), fps=30.0)


@needs_cmu
def test_cmu_skeleton_height_and_proportions_are_plausible() -> None:
    bvh = load_bvh(CMU / "131_01.bvh")
    # With the CMU unit nominally (1/0.45) inch = 5.64 cm, the performer is an adult's height.
    assert 1.45 < bvh_height(bvh) * 0.0564 < 1.95
    dims = dims_from_bvh(bvh, 1.75)
    assert dims.height == 1.75
    for name, low, high in (("thigh_length", 0.2, 0.3), ("shank_length", 0.2, 0.3),
                            ("upper_arm_length", 0.13, 0.21), ("forearm_length", 0.1, 0.17),
                            ("torso_length", 0.22, 0.34), ("shoulder_width", 0.15, 0.26),
                            ("hip_width", 0.06, 0.13)):
        assert low < getattr(dims, name) / dims.height < high, name


@pytest.fixture(scope="module")
def walk():
    return retarget_bvh(CMU / "131_01.bvh", fps=30.0, height=1.7)


@needs_cmu
@pytest.mark.slow
def test_cmu_walk_retargets_with_a_small_residual(walk) -> None:
    assert len(walk.poses) == int(993 / 120 * 30) + 1
    assert walk.residual_mm < 30.0
    assert max(walk.residual_per_point_mm[n] for n in ("r_knee", "l_knee", "r_elbow", "l_elbow", "neck")) < 25.0
    for pose in walk.poses:
        assert np.all(np.isfinite(pose.angles)) and np.all(pose.angles >= SK.lower) and np.all(pose.angles <= SK.upper)
    # The residual is what it says: the fitted model's points against the targets.
    pts = np.array([_world_points(walk.dims, p, walk.point_names) for p in walk.poses])
    assert 1000 * np.linalg.norm(pts - walk.targets, axis=2).mean() == pytest.approx(walk.residual_mm, rel=1e-6)


@needs_cmu
@pytest.mark.slow
def test_cmu_walk_targets_are_the_bvh_joints_resampled_scaled_and_z_up(walk) -> None:
    bvh = load_bvh(CMU / "131_01.bvh")
    knee = bvh_joint_positions(bvh)[:, bvh.index("LeftKnee")]
    # Output frame i is at BVH frame i * fps_bvh / 30 (the file says 0.0083333 s, not 1/120 s).
    u = np.array([10, 20]) * bvh.fps / 30.0
    lo = np.floor(u).astype(int)
    resampled = knee[lo] + (u - lo)[:, None] * (knee[lo + 1] - knee[lo])
    k = walk.point_names.index("l_knee")
    moved = walk.targets[[10, 20], k] - walk.targets[0, k]
    expected = walk.scale * (resampled - knee[0])[:, [2, 0, 1]]  # (x, y, z) = (z, x, y)_bvh
    np.testing.assert_allclose(moved, expected, atol=1e-9)
    assert walk.scale == pytest.approx(1.7 / bvh_height(bvh))
    head, hips = walk.point_names.index("head_centre"), walk.point_names.index("r_hip")
    assert np.all(walk.targets[:, head, 2] > walk.targets[:, hips, 2] + 0.4)  # Z is up
    hip_mid = 0.5 * (walk.targets[:, hips, :2] + walk.targets[:, walk.point_names.index("l_hip"), :2])
    np.testing.assert_allclose(0.5 * (hip_mid.min(axis=0) + hip_mid.max(axis=0)), 0.0, atol=1e-9)


@needs_cmu
@pytest.mark.slow
def test_cmu_walk_feet_near_the_floor(walk) -> None:
    lowest = np.array([_world_points(walk.dims, p, ("r_heel", "r_toe", "l_heel", "l_toe"))[:, 2].min()
                       for p in walk.poses])
    assert abs(np.median(lowest)) < 0.02
    assert np.percentile(lowest, 2) > -0.02
    assert np.mean(lowest < 0.05) > 0.9  # some foot is on the floor nearly all the time


@needs_cmu
def test_asking_for_more_frames_than_the_clip_holds_the_last() -> None:
    result = retarget_bvh(CMU / "131_01.bvh", fps=1.0, n_frames=12, height=1.8)
    assert len(result.poses) == 12 and result.source_frames == 994
    np.testing.assert_allclose(result.targets[-1], result.targets[-3])  # clip ends at 8.3 s
    held = _world_points(result.dims, result.poses[-1], result.point_names)
    assert np.linalg.norm(held - result.targets[-1], axis=1).mean() < 0.03
