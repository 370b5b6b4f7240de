"""The workbench's engine on a real synthetic recording: observe, fit, step, overlays."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.fitting import measure_residual
from tracker_core.tracking.config import TrackerConfig
from workbench.app.engine import Engine, observation_key
from tracker_core.tracking import TrackState, predicted_poses, track_step
from workbench.app.state import StartPoint, config_with

CONFIG = TrackerConfig()


def shifted(pose, dx):
    return pose.with_root(position=pose.root_position + np.array([dx, 0.0, 0.0]))


def test_observation_is_cached_per_frame_and_setting(walk):
    seen = []
    engine = Engine(walk, on_images=lambda f, ims: seen.append(f))
    a = engine.observe(3, CONFIG)
    assert engine.observe(3, CONFIG) is a and engine.cached_observation(3, CONFIG) is a
    assert seen == [3]                                  # decoded once, handed to the display cache
    assert [v.used for v in a.views] == [True, True]
    edt = config_with(CONFIG, "field.backend", "edt")
    assert observation_key(edt) != observation_key(CONFIG)
    assert engine.cached_observation(3, edt) is None
    b = engine.observe(3, edt)
    assert b.views[0].field.backend == "edt"
    assert b.views[0].silhouette is not None and np.array_equal(b.views[0].silhouette, a.views[0].silhouette)


def test_fit_from_a_shifted_pose_lowers_the_residual(walk, truth):
    poses, dims = truth
    engine = Engine(walk)
    start_poses = (shifted(poses[4][0], 0.10),)
    before, _, _ = measure_residual(engine.skeleton, engine.bodies(dims),
                                    engine.observe(4, CONFIG).observations(), start_poses, CONFIG.fit)
    result = engine.fit(StartPoint(4, start_poses, None, True), CONFIG, dims, 1)
    assert result.frame == 4 and result.cameras_used == ("cam01", "cam02")
    assert result.iterations >= 1 and result.residual_px < before


def test_one_step_lowers_the_residual(walk, truth):
    poses, dims = truth
    engine = Engine(walk)
    first = engine.step(4, CONFIG, dims, (shifted(poses[4][0], 0.15),))  # about 4 px here
    second = engine.step(4, CONFIG, dims, first.next_poses)
    assert second.residual_px < first.residual_px


def test_model_overlay_at_the_truth_lies_on_the_silhouette(walk, truth):
    poses, dims = truth
    engine = Engine(walk)
    obs = engine.observe(4, CONFIG)
    contour, forces = engine.model_overlay(0, CONFIG, dims, tuple(poses[4]), obs)
    assert len(contour) > 50 and forces is not None
    assert np.abs(forces.T[forces.kept]).mean() < 2.5          # px from the image contour
    no_obs = engine.model_overlay(0, CONFIG, dims, tuple(poses[4]), None)
    assert no_obs[1] is None


def test_track_from_poses_continues_frame_by_frame(walk, truth):
    poses, dims = truth
    engine = Engine(walk)
    # Continue a track whose frames 1 and 2 are the truth: the engine must run the core's
    # frame loop from that state (velocity from frames 1-2), frame after frame.
    start = StartPoint(3, tuple(poses[2]), tuple(poses[1]), False)
    results = list(engine.track(start, CONFIG, dims, 1, stop=6))
    assert [r.frame for r in results] == [3, 4, 5]
    state = TrackState(engine.skeleton, engine.bodies(dims), tuple(poses[2]), tuple(poses[1]),
                       (), 2, False)
    assert np.allclose(predicted_poses(state, CONFIG)[0].root_position,
                       2 * poses[2][0].root_position - poses[1][0].root_position)
    for r in results:
        state, expected = track_step(state, engine.observe(r.frame, CONFIG), CONFIG)
        assert r.iterations == expected.iterations
        got, want = r.poses[0], expected.poses[0]
        for a, b in ((got.root_position, want.root_position), (got.root_rotvec, want.root_rotvec),
                     (got.angles, want.angles)):
            assert np.allclose(a, b, atol=1e-9)


def test_engine_states_carry_the_recordings_frame_rate(walk, truth):
    # The fixture is 10 fps (not TrackState's default 30): travel-direction hints of a
    # re-initialisation turn frame-to-frame motion into speed with it.
    poses, dims = truth
    engine = Engine(walk)
    assert engine.recording.fps == 10
    for fitted_here in (True, False):
        state = engine._state(StartPoint(3, tuple(poses[2]), tuple(poses[1]), fitted_here), dims)
        assert state.fps == 10


def test_should_stop_ends_tracking(walk, truth):
    poses, dims = truth
    engine = Engine(walk)
    start = StartPoint(0, tuple(poses[0]), None, True)
    got = []
    for r in engine.track(start, CONFIG, dims, 1, should_stop=lambda: len(got) >= 2):
        got.append(r)
    assert len(got) == 2


def test_track_without_poses_needs_the_frame_range(walk):
    from tracker_core.errors import InputError

    with pytest.raises(InputError, match="frames"):
        list(Engine(walk).track(StartPoint(12, None, None, False), CONFIG, [], 1))
