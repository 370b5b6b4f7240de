"""Initialisation: ray triangulation, components, postures, and finding a rendered walker."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose, forward_kinematics, save_poses_json
from tracker_core.body.dimensions import load_dimensions
from tracker_core.errors import BodyModelError, InputError
from tracker_core.geometry.rotation import matrix_from_rotvec
from tracker_core.recording import load_recording
from tracker_core.synth.writer import load_ground_truth_poses
from tracker_core.tracking import (
    Observer,
    TrackerConfig,
    initialise,
    locate_people,
    posture_pose,
    poses_from_file,
    silhouette_components,
    triangulate_rays,
)
from dataclasses import replace

from tracker_core.tracking.initialise import candidate_yaws, implied_height, plausible_postures


def test_triangulation_of_exact_rays_finds_their_point():
    point = np.array([0.3, -0.2, 1.1])
    origins = np.array([[4.0, 0.0, 2.0], [0.0, 4.0, 2.5], [-3.0, -3.0, 1.0]])
    directions = point - origins
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    found, rms = triangulate_rays(origins, directions)
    np.testing.assert_allclose(found, point, atol=1e-12)
    assert rms == pytest.approx(0.0, abs=1e-12)


def test_triangulation_of_two_skew_lines_is_their_midpoint():
    # x axis at z = 0 and the y axis lifted to z = 2: closest points (0,0,0) and (0,0,2).
    found, rms = triangulate_rays(np.array([[5.0, 0.0, 0.0], [0.0, -5.0, 2.0]]),
                                  np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    np.testing.assert_allclose(found, [0.0, 0.0, 1.0], atol=1e-12)
    assert rms == pytest.approx(1.0)


def test_triangulation_errors():
    with pytest.raises(InputError, match="at least two rays"):
        triangulate_rays(np.zeros((1, 3)), np.array([[1.0, 0, 0]]))
    with pytest.raises(InputError, match="parallel"):
        triangulate_rays(np.array([[0.0, 0, 0], [0, 1.0, 0]]), np.array([[1.0, 0, 0], [1.0, 0, 0]]))


def test_components_centroid_top_and_bottom():
    mask = np.zeros((50, 60), np.uint8)
    cv2.rectangle(mask, (10, 5), (19, 44), 1, -1)     # 10 x 40, centre (14.5, 24.5)
    cv2.rectangle(mask, (40, 30), (44, 34), 1, -1)    # 5 x 5
    mask[0, 59] = 1                                   # a speck
    labels, comps = silhouette_components(mask.astype(bool), 10)
    assert [c.area for c in comps] == [400, 25]
    np.testing.assert_allclose(comps[0].centroid, [14.5, 24.5])
    np.testing.assert_allclose(comps[0].top, [14.5, 5.0])
    np.testing.assert_allclose(comps[0].bottom, [14.5, 44.0])
    assert labels[20, 15] == comps[0].label and labels[0, 59] not in (0, comps[0].label, comps[1].label)


def test_postures_and_their_implied_statures():
    config = TrackerConfig()
    sitting = posture_pose(SK, "sitting", config)
    assert sitting.angle(SK, "r_hip_pitch") == pytest.approx(config.init.sitting_hip_flexion)
    assert sitting.angle(SK, "l_knee_flexion") == pytest.approx(config.init.sitting_knee_flexion)
    # A standing person's head top is at their stature (a few mm of the model's feet apart).
    assert implied_height(SK, "standing", 1.75, config) == pytest.approx(1.75, rel=0.02)
    # Seated, the head top is lower: the same head height means a taller person.
    assert implied_height(SK, "sitting", 1.3, config) > 1.6
    assert plausible_postures(SK, 1.78, config) == ("standing", "stride_right", "stride_left")
    assert plausible_postures(SK, 1.30, config) == ("sitting",)
    assert plausible_postures(SK, math.nan, config) == config.init.postures
    with pytest.raises(InputError, match="unknown posture"):
        posture_pose(SK, "kneeling", config)


def test_stride_postures_put_that_foot_forward_and_mirror_each_other():
    config = TrackerConfig()
    dims = BodyDimensions.from_height(1.75)
    a = config.init.stride_hip_pitch
    ankles = {}
    for posture in ("stride_right", "stride_left"):
        kin = forward_kinematics(SK, dims, posture_pose(SK, posture, config).with_root(position=(0, 0, 1.0)))
        ankles[posture] = {s: kin.joint_positions[SK.joint_index(f"{s}_ankle")] for s in "rl"}
    right, left = ankles["stride_right"], ankles["stride_left"]
    # The forward leg is straight: its ankle is a leg length times sin(a) ahead (body +x).
    leg = dims.thigh_length + dims.shank_length
    assert right["r"][0] == pytest.approx(leg * math.sin(a), rel=0.02)
    assert right["l"][0] < -0.8 * leg * math.sin(a)
    # Mirror images: the same x, z with left and right exchanged, y negated.
    for s, o in (("r", "l"), ("l", "r")):
        np.testing.assert_allclose(right[s][[0, 2]], left[o][[0, 2]], atol=1e-9)
        assert right[s][1] == pytest.approx(-left[o][1], abs=1e-9)


def test_candidate_yaws_follow_the_direction_of_travel():
    config = TrackerConfig()
    assert len(candidate_yaws(config)) == config.init.yaw_candidates
    yaws = candidate_yaws(config, 1.0)
    assert yaws[0] == 1.0 and max(abs(y - 1.0) for y in yaws) == pytest.approx(config.init.motion_spread_rad)


@pytest.fixture(scope="module")
def walk(walk_2cam):
    rec = load_recording(walk_2cam)
    observer = Observer.for_recording(rec, TrackerConfig())
    truth = load_ground_truth_poses(rec.ground_truth_poses)
    return rec, observer, truth


def test_the_walker_is_located_within_10_cm(walk):
    rec, observer, truth = walk
    for f in (0, 15):
        obs = observer.observe(f, rec.frames.frame(f))
        (loc,) = locate_people(obs.used_views, 1)
        true_centre = truth[f][0].root_position
        # The silhouette centroid is about the body's centroid, a few cm above the pelvis.
        assert np.linalg.norm(loc.centroid[:2] - true_centre[:2]) < 0.10
        assert 0.8 < loc.centroid[2] < 1.15
        assert loc.cameras == rec.rig.names


@pytest.mark.slow
def test_initialisation_finds_root_posture_and_heading(walk):
    rec, observer, truth = walk
    obs = observer.observe(0, rec.frames.frame(0))
    gt = truth[0][0]
    heading = math.atan2(*matrix_from_rotvec(gt.root_rotvec)[[1, 0], 0])
    result = initialise(SK, obs, 1, TrackerConfig(), heading_hints=[heading])
    pose = result.poses[0]
    assert result.postures[0] in ("standing", "stride_right", "stride_left")  # not sitting
    assert np.linalg.norm(pose.root_position - gt.root_position) < 0.10
    facing = matrix_from_rotvec(pose.root_rotvec)[:, 0]
    assert math.degrees(math.acos(np.clip(facing @ matrix_from_rotvec(gt.root_rotvec)[:, 0], -1, 1))) < 30
    # Clothes make the actor look thicker than standard proportions: the girths grew.
    assert result.bodies[0].dims.thigh_radius > BodyDimensions.from_height(
        result.bodies[0].dims.height).thigh_radius * 1.1
    assert np.isfinite(result.residual_px)


@pytest.mark.slow
def test_a_walker_caught_mid_stride_starts_with_both_feet_in_place(walk):
    """Frame 0 of the two-view walk is mid-stride (feet ~0.5 m apart); from the standing
    candidate alone the fit left the front leg bent back, its ankle 0.5 m off. The stride
    candidates start near the truth, which the ground truth checks."""
    rec, observer, truth = walk
    obs = observer.observe(0, rec.frames.frame(0))
    gt = truth[0][0]
    heading = math.atan2(*matrix_from_rotvec(gt.root_rotvec)[[1, 0], 0])
    result = initialise(SK, obs, 1, TrackerConfig(), heading_hints=[heading])
    gt_dims = load_dimensions(rec.root / "ground_truth" / "dimensions.toml")
    true_joints = forward_kinematics(SK, gt_dims, gt).joint_positions
    joints = forward_kinematics(SK, result.bodies[0].dims, result.poses[0]).joint_positions
    for name in ("r_ankle", "l_ankle", "r_knee", "l_knee"):
        j = SK.joint_index(name)
        assert np.linalg.norm(joints[j] - true_joints[j]) < 0.10, name
    feet = true_joints[[SK.joint_index("r_ankle"), SK.joint_index("l_ankle")]]
    assert np.linalg.norm(feet[0] - feet[1]) > 0.3  # the clip does start mid-stride


@pytest.mark.slow
def test_with_a_direction_of_travel_the_legs_swapped_start_is_the_first_alternative(walk):
    """Mid-stride, the first alternative has the chosen start's legs traded: along the way
    it faces (the same way), its right ankle is where the chosen left ankle is, and the other
    way round (the test above holds the chosen ankles to the true ones)."""
    rec, observer, truth = walk
    obs = observer.observe(0, rec.frames.frame(0))
    gt = truth[0][0]
    heading = math.atan2(*matrix_from_rotvec(gt.root_rotvec)[[1, 0], 0])
    result = initialise(SK, obs, 1, TrackerConfig(), heading_hints=[heading])
    swapped, model = result.alternatives[0][0]
    facing = [matrix_from_rotvec(p.root_rotvec)[:, 0] for p in (result.poses[0], swapped)]
    assert facing[0] @ facing[1] > math.cos(math.radians(20))
    ahead = {}  # how far ahead of the root each ankle is, metres
    for key, dims, pose in (("chosen", result.bodies[0].dims, result.poses[0]),
                            ("swapped", model.dims, swapped)):
        joints = forward_kinematics(SK, dims, pose).joint_positions
        ahead[key] = {n: float((joints[SK.joint_index(n)] - pose.root_position) @ facing[0])
                      for n in ("r_ankle", "l_ankle")}
    stride = ahead["chosen"]["r_ankle"] - ahead["chosen"]["l_ankle"]
    assert abs(stride) > 0.3
    for a, b in (("r_ankle", "l_ankle"), ("l_ankle", "r_ankle")):
        assert ahead["swapped"][a] == pytest.approx(ahead["chosen"][b], abs=0.1), a
    off = replace(TrackerConfig(), init=replace(TrackerConfig().init, swap_alternative=False,
                                               alternative_margin=0.0))
    assert initialise(SK, obs, 1, off, heading_hints=[heading]).alternatives == ((),)


@pytest.mark.slow
def test_without_a_direction_of_travel_the_mirrored_start_is_the_first_alternative(walk):
    rec, observer, truth = walk
    obs = observer.observe(0, rec.frames.frame(0))
    result = initialise(SK, obs, 1, TrackerConfig())
    chosen = matrix_from_rotvec(result.poses[0].root_rotvec)[:2, 0]
    mirrored = matrix_from_rotvec(result.alternatives[0][0][0].root_rotvec)[:2, 0]
    turn = math.degrees(math.acos(np.clip(chosen @ mirrored / np.linalg.norm(chosen)
                                          / np.linalg.norm(mirrored), -1, 1)))
    assert turn > 140  # half a turn, less what the short fits moved either
    off = replace(TrackerConfig(), init=replace(TrackerConfig().init, mirror_alternative=False,
                                               alternative_margin=0.0))
    assert initialise(SK, obs, 1, off).alternatives == ((),)
    # A re-initialisation mid-track asks for none (and pays for no mirror fit).
    assert initialise(SK, obs, 1, TrackerConfig(), with_alternatives=False).alternatives == ((),)


def test_nobody_in_view_is_a_clear_error(walk):
    rec, observer, _ = walk
    plates = [rec.background(n) for n in rec.rig.names]
    with pytest.raises(InputError, match="no camera sees anybody"):
        locate_people(observer.observe(0, plates).used_views, 1)


def test_poses_from_file(tmp_path):
    poses = [Pose.rest(SK, (0.0, 0.0, 0.9)), Pose.rest(SK, (1.0, 0.0, 0.9))]
    path = tmp_path / "init.json"
    save_poses_json(path, SK, poses)
    loaded = poses_from_file(path, SK, 1)
    assert len(loaded) == 1
    np.testing.assert_array_equal(loaded[0].root_position, [0.0, 0.0, 0.9])
    with pytest.raises(InputError, match="at least 3"):
        poses_from_file(path, SK, 3)
    path.write_text('{"persons": [{"angles": {"r_kneee": 1}}]}', encoding="utf-8")
    with pytest.raises(BodyModelError, match="persons\\[0\\].angles.r_kneee"):
        poses_from_file(path, SK)
    # The rest pose's feet are on the floor when the root is at hip height.
    kin = forward_kinematics(SK, BodyDimensions(), Pose.rest(SK, (0, 0, BodyDimensions().hip_height)))
    assert kin.markers[:, 2].min() == pytest.approx(BodyDimensions().ankle_height)


# ----- alternative starts (front and back) ----------------------------------------------------

def _facing_pose(yaw_deg: float) -> Pose:
    return Pose.rest(SK, root_position=(0.0, 0.0, 0.9), root_rotvec=(0.0, 0.0, math.radians(yaw_deg)))


def test_alternatives_are_near_ties_facing_far_from_the_choice():
    from types import SimpleNamespace
    from tracker_core.tracking.initialise import _alternatives
    yaws = [0.0, 180.0, 45.0, 175.0, 90.0, -90.0]
    scores = [2.00, 2.05, 2.01, 2.06, 2.30, 2.02]
    fits = [SimpleNamespace(poses=(_facing_pose(y),)) for y in yaws]
    cands = [SimpleNamespace(model=f"model {i}") for i in range(len(yaws))]
    cfg = TrackerConfig()  # margin 5 %, at least 90 degrees away, at most 2
    alts = _alternatives(fits, cands, scores, 0, cfg)
    # -90 (2.02) first, then 180 (2.05); 45 is too close in facing, 175 too close to 180,
    # 90 too far in score.
    assert [a[1] for a in alts] == ["model 5", "model 1"]
    one = replace(cfg, init=replace(cfg.init, max_alternatives=1))
    assert [a[1] for a in _alternatives(fits, cands, scores, 0, one)] == ["model 5"]
    none = replace(cfg, init=replace(cfg.init, alternative_margin=0.005))
    assert _alternatives(fits, cands, scores, 0, none) == ()


def test_the_front_back_mirror_comes_first_and_counts_towards_the_most_kept():
    from types import SimpleNamespace
    from tracker_core.tracking.initialise import _alternatives
    yaws = [0.0, 180.0, 45.0, 175.0, 90.0, -90.0]
    scores = [2.00, 2.05, 2.01, 2.06, 2.30, 2.02]
    fits = [SimpleNamespace(poses=(_facing_pose(y),)) for y in yaws]
    cands = [SimpleNamespace(model=f"model {i}") for i in range(len(yaws))]
    cfg = TrackerConfig()
    mirror = (_facing_pose(178.0), "mirror")
    # The mirror first whatever it scores; then -90 (2.02), 90 degrees from both 0 and 178;
    # 180 and 175 face too close to the mirror.
    alts = _alternatives(fits, cands, scores, 0, cfg, first=mirror)
    assert [a[1] for a in alts] == ["mirror", "model 5"]
    one = replace(cfg, init=replace(cfg.init, max_alternatives=1))
    assert [a[1] for a in _alternatives(fits, cands, scores, 0, one, first=mirror)] == ["mirror"]
