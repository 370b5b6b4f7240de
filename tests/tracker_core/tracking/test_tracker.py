"""The frame loop: prediction, divergence, dropped cameras, and the pure/stateful agreement."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import Pose, forward_kinematics, load_dimensions
from tracker_core.geometry.rotation import matrix_about_axis, matrix_from_rotvec, rotvec_from_matrix
from tracker_core.recording import load_recording
from tracker_core.synth.writer import load_ground_truth_poses
from tracker_core.tracking import (
    DivergenceConfig,
    Observer,
    PredictionConfig,
    Tracker,
    TrackerConfig,
    anchor_masks,
    body_model,
    divergence_reason,
    expected_masks,
    initial_state,
    model_silhouette,
    predict_pose,
    track_step,
)

# ----- prediction (pure, known values) ------------------------------------------------------


def yaw_pose(x: float, yaw: float, knee: float) -> Pose:
    return Pose.rest(SK, root_position=(x, 0.0, 0.9), root_rotvec=(0.0, 0.0, yaw)).with_angles(
        SK, r_knee_flexion=knee)


def test_constant_velocity_repeats_the_last_change():
    prev, cur = yaw_pose(0.0, 0.1, 0.2), yaw_pose(0.04, 0.3, 0.5)
    pred = predict_pose(prev, cur, SK)
    np.testing.assert_allclose(pred.root_position, [0.08, 0.0, 0.9], atol=1e-12)
    np.testing.assert_allclose(pred.root_rotvec, [0.0, 0.0, 0.5], atol=1e-12)
    assert pred.angle(SK, "r_knee_flexion") == pytest.approx(0.8)
    assert pred.angle(SK, "l_knee_flexion") == 0.0


def test_turn_is_composed_in_the_world_frame_not_added_as_rotation_vectors():
    # A person pitched forward who turns about the vertical: the predicted turn is the same
    # world rotation again, which differs from adding the rotation vectors.
    base = matrix_about_axis(np.array([0.0, 1.0, 0.0]), 0.4)
    turn = matrix_about_axis(np.array([0.0, 0.0, 1.0]), 0.3)
    prev = Pose(np.zeros(3), rotvec_from_matrix(base), np.zeros(SK.n_dofs))
    cur = Pose(np.zeros(3), rotvec_from_matrix(turn @ base), np.zeros(SK.n_dofs))
    pred = predict_pose(prev, cur, SK)
    np.testing.assert_allclose(matrix_from_rotvec(pred.root_rotvec), turn @ turn @ base, atol=1e-12)


def test_prediction_clips_angles_and_damps():
    upper = SK.upper[SK.dof_index("r_knee_flexion")]
    prev, cur = yaw_pose(0.0, 0.0, upper - 0.5), yaw_pose(0.1, 0.0, upper - 0.1)
    pred = predict_pose(prev, cur, SK)
    assert pred.angle(SK, "r_knee_flexion") == pytest.approx(upper)
    half = predict_pose(prev, cur, SK, PredictionConfig(damping=0.5))
    assert half.root_position[0] == pytest.approx(0.15)
    assert predict_pose(prev, cur, SK, PredictionConfig(method="none")) is cur
    assert predict_pose(None, cur, SK) is cur


# ----- divergence (pure) ----------------------------------------------------------------


def test_divergence_reasons():
    cfg = DivergenceConfig(residual_jump_factor=3.0, min_residual_px=4.0, min_history_frames=3)
    calm = (2.0, 2.2, 1.8, 2.1)
    assert divergence_reason(2.5, [0.02], calm, cfg) == ""
    assert "residual jump" in divergence_reason(7.0, [0.02], calm, cfg)
    # A jump needs history, and must exceed the absolute floor too.
    assert divergence_reason(7.0, [0.02], calm[:2], cfg) == ""
    assert divergence_reason(3.5, [0.02], (1.0, 1.0, 1.0), cfg) == ""
    assert "below the floor" in divergence_reason(2.0, [0.0, -0.2], calm, cfg)
    assert "person 2" in divergence_reason(2.0, [0.0, -0.2], calm, cfg)
    assert "not finite" in divergence_reason(math.nan, [0.0], calm, cfg)
    assert divergence_reason(2.0, [-0.2], calm, replace(cfg, enabled=False)) == ""


# ----- the loop on a rendered recording ---------------------------------------------------


@pytest.fixture(scope="module")
def scene(tiny_recording):
    rec = load_recording(tiny_recording)
    config = TrackerConfig()
    observer = Observer.for_recording(rec, config)
    truth = load_ground_truth_poses(rec.ground_truth_poses)
    body = body_model(SK, load_dimensions(tiny_recording / "ground_truth" / "dimensions.toml"))
    return rec, config, observer, truth, body


def test_track_step_and_tracker_agree(scene):
    rec, config, observer, truth, body = scene
    observations = [observer.observe(i, rec.frames.frame(i)) for i in range(5)]
    start = initial_state(SK, (body,), truth[0], fps=rec.fps)
    state, pure = start, []
    for obs in observations:
        state, result = track_step(state, obs, config)
        pure.append(result)
    tracker = Tracker(start, config)
    stateful = [tracker.step(obs) for obs in observations]
    assert len(tracker.results) == 5
    for a, b in zip(pure, stateful):
        assert a.frame == b.frame and a.iterations == b.iterations
        np.testing.assert_array_equal(a.poses[0].root_position, b.poses[0].root_position)
        np.testing.assert_array_equal(a.poses[0].angles, b.poses[0].angles)
        assert a.residual_px == b.residual_px
    assert tracker.state.frame == 4 and tracker.state.previous is not None
    # Pure: the first state was not changed by stepping.
    assert start.frame == -1 and start.previous is None


def test_the_first_tracked_frame_anchors_the_expected_masks(scene):
    rec, config, observer, truth, body = scene
    cameras = [rec.rig[n] for n in observer.camera_names]
    start = initial_state(SK, (body,), truth[0], fps=rec.fps)
    assert start.anchor is None
    # Before any frame is tracked, the expected masks are the predicted model's projection.
    before = expected_masks(start, cameras, config)
    kin0 = forward_kinematics(SK, body.dims, truth[0][0])
    for cam in cameras:
        np.testing.assert_array_equal(before[cam.name], model_silhouette(cam, [body.mesh], [kin0]))
    obs0 = observer.observe(0, rec.frames.frame(0))
    state, first = track_step(start, obs0, config)
    # The anchor is the model on that frame (the projection of its fitted poses), cut to the
    # static pixels that showed their usual look there, in cameras with static clutter.
    kin = forward_kinematics(SK, body.dims, first.poses[0])
    for cam, view in zip(cameras, obs0.views):
        expected = model_silhouette(cam, [body.mesh], [kin])
        if view.looks_static is not None:
            expected &= view.looks_static
        np.testing.assert_array_equal(state.anchor[cam.name], expected)
    # It stays as it was over the following frames (however the model moves) ...
    state2, _ = track_step(state, observer.observe(1, rec.frames.frame(1)), config)
    assert state2.anchor is state.anchor
    # ... and the expected masks are the anchor alone: a model moved 1.5 m away claims none
    # of the pixels it now covers.
    away = replace(state2, poses=(first.poses[0].with_root(
        position=first.poses[0].root_position + np.array([1.5, 0.0, 0.0])),), previous=None)
    masks = expected_masks(away, cameras, config)
    for cam in cameras:
        np.testing.assert_array_equal(masks[cam.name], state.anchor[cam.name])
        moved = anchor_masks(SK, (body,), away.poses, [cam])[cam.name]
        assert (moved & ~masks[cam.name]).any()


def test_a_camera_that_sees_nobody_is_left_out_of_that_frame_only(scene):
    rec, config, observer, truth, body = scene
    state = initial_state(SK, (body,), truth[0], fps=rec.fps)
    names = rec.rig.names
    for i in range(4):
        images = list(rec.frames.frame(i))
        if i == 2:
            images[1] = rec.background(names[1])  # the empty room: nobody in cam02
        obs = observer.observe(i, images)
        state, result = track_step(state, obs, config)
        if i == 2:
            assert [v.used for v in obs.views] == [True, False]
            assert "empty silhouette" in obs.views[1].reason
            assert result.cameras_used == (names[0],)
            assert set(result.residual_per_camera) == {names[0]}
        else:
            assert result.cameras_used == names
        assert np.isfinite(result.residual_px)
        assert result.poses[0].root_position[2] > 0.5  # still a standing person


def test_a_frame_nobody_sees_coasts_on_the_prediction(scene):
    rec, config, observer, truth, body = scene
    state = initial_state(SK, (body,), truth[0], fps=rec.fps)
    state, _ = track_step(state, observer.observe(0, rec.frames.frame(0)), config)
    state, _ = track_step(state, observer.observe(1, rec.frames.frame(1)), config)
    plates = [rec.background(n) for n in rec.rig.names]
    before = state
    state, result = track_step(state, observer.observe(2, plates), config)
    assert result.cameras_used == () and math.isnan(result.residual_px)
    assert "no camera" in result.event and not result.reinitialised
    expected = predict_pose(before.previous[0], before.poses[0], SK, config.prediction)
    np.testing.assert_allclose(result.poses[0].root_position, expected.root_position)
    state, result = track_step(state, observer.observe(3, rec.frames.frame(3)), config)
    assert result.cameras_used == rec.rig.names and np.isfinite(result.residual_px)


def test_an_injected_bad_pose_is_detected_and_reinitialised(scene):
    rec, config, observer, truth, body = scene
    # One fit iteration cannot repair a person sunk 0.8 m into the floor.
    config = replace(config, fit=replace(config.fit, max_iterations=1))
    good = truth[3][0]
    sunk = good.with_root(position=good.root_position - (0.0, 0.0, 0.8))
    state = initial_state(SK, (body,), (sunk,), frame=2, fps=rec.fps)
    state, result = track_step(state, observer.observe(3, rec.frames.frame(3)), config)
    assert result.reinitialised
    assert "below the floor" in result.event
    markers = forward_kinematics(SK, body.dims, result.poses[0]).markers
    assert markers[:, 2].min() > -0.05
    assert np.linalg.norm(result.poses[0].root_position[:2] - good.root_position[:2]) < 0.15
    assert state.previous is None and state.residuals == ()  # the history restarts
    # The next frame tracks on normally.
    state, nxt = track_step(state, observer.observe(4, rec.frames.frame(4)), config)
    assert not nxt.reinitialised


def test_a_fit_that_breaks_down_is_reinitialised(scene, monkeypatch):
    import tracker_core.tracking.tracker as tracker_module
    from tracker_core.errors import BodyModelError

    rec, config, observer, truth, body = scene

    def broken(*args, **kwargs):
        raise BodyModelError("Pose", "angles", "[nan, ...] has NaN or infinite values", "finite")

    monkeypatch.setattr(tracker_module, "fit_frame", broken)
    state = initial_state(SK, (body,), truth[2], frame=1, fps=rec.fps)
    state, result = track_step(state, observer.observe(2, rec.frames.frame(2)), config)
    assert result.reinitialised and "broke down" in result.event
    assert np.isfinite(result.residual_px)
    assert np.linalg.norm(result.poses[0].root_position[:2] - truth[2][0].root_position[:2]) < 0.15


# ----- re-detection ---------------------------------------------------------------------------


def turned(pose: Pose, angle: float) -> Pose:
    """``pose`` turned by ``angle`` about the vertical through its root."""
    rot = matrix_about_axis(np.array([0.0, 0.0, 1.0]), angle) @ matrix_from_rotvec(pose.root_rotvec)
    return pose.with_root(rotvec=rotvec_from_matrix(rot))


def heading(pose: Pose) -> float:
    forward = matrix_from_rotvec(pose.root_rotvec)[:, 0]
    return math.atan2(forward[1], forward[0])


def heading_error(a: Pose, b: Pose) -> float:
    """Unsigned difference of the two facings, radians in [0, pi]."""
    return abs((heading(a) - heading(b) + math.pi) % (2 * math.pi) - math.pi)


def test_redetection_turns_round_a_track_facing_the_wrong_way_and_keeps_a_good_one(scene):
    from tracker_core.fitting import measure_residual
    from tracker_core.tracking import redetect

    rec, config, observer, truth, body = scene
    obs = observer.observe(3, rec.frames.frame(3))
    true_pose = truth[3][0]
    wrong = turned(true_pose, math.pi / 2)           # a quarter turn off: another outline
    state = initial_state(SK, (body,), (wrong,), fps=rec.fps)
    res_wrong = measure_residual(SK, (body,), obs.observations(), (wrong,), config.fit)[0]
    fresh = redetect(state, obs, (wrong,), res_wrong, config)
    assert fresh is not None
    init, ours, theirs = fresh
    assert theirs < config.divergence.redetect_gain * ours
    # Much nearer the true facing than the track's 90 degrees (at 160x120 with two views the
    # facing is only good to a few tens of degrees).
    off = heading_error(init.poses[0], true_pose)
    assert off < math.radians(60), math.degrees(off)
    # A track fitted from the true pose: no fresh search does clearly better.
    from tracker_core.fitting import fit_frame
    fitted = fit_frame(SK, (body,), obs.observations(), (true_pose,), config.fit)
    assert redetect(state, obs, fitted.poses, fitted.residual_px, config) is None


def test_track_step_searches_afresh_once_the_residual_stays_above_the_baseline(scene):
    rec, config, observer, truth, body = scene
    # The forward term only: with the backward term the fit from the turned pose gets
    # close enough that the fresh search scores 0.703 of it on this 160x120 clip, just
    # short of the 0.7 the re-detection asks for.
    config = replace(config, fit=replace(config.fit, backward_weight=0.0))
    obs = observer.observe(3, rec.frames.frame(3))
    wrong = turned(truth[3][0], math.pi / 2)
    # A track whose baseline was far lower than its recent residuals.
    state = replace(initial_state(SK, (body,), (wrong,), fps=rec.fps), frame=2,
                    residuals=(5.0,) * 6, baseline_px=0.5)
    new, result = track_step(state, obs, config)
    assert result.event.startswith("re-detected") and not result.reinitialised
    assert new.last_redetect == 3 and math.isnan(new.baseline_px) and new.previous is None
    assert new.residuals == (result.residual_px,)
    off = heading_error(result.poses[0], truth[3][0])
    assert off < math.radians(60), math.degrees(off)
    # Switched off, or searched too recently: the fit alone.
    off_cfg = replace(config, divergence=replace(config.divergence, redetect_factor=0.0))
    _, plain = track_step(state, obs, off_cfg)
    assert not plain.event.startswith("re-detected")
    _, recent = track_step(replace(state, last_redetect=0), obs, config)
    assert not recent.event.startswith("re-detected")
    # The baseline: the median of the first window of residuals after a start.
    window = config.divergence.window_frames
    seeded = replace(state, poses=truth[3], residuals=(1.0,) * (window - 1),
                     baseline_px=math.nan)
    after, _ = track_step(seeded, obs, config)
    assert after.baseline_px == pytest.approx(1.0)
