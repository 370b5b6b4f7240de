"""WorkbenchState: playback, view, config binding, track bookkeeping, pose edits (pure)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON, Pose
from tracker_core.errors import InputError
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.tracker import FrameResult
from workbench.app.state import WorkbenchState, config_value, config_with

SK = DEFAULT_SKELETON


def state(n_frames=20, n_persons=1, fps=10.0) -> WorkbenchState:
    s = WorkbenchState(n_frames, ("cam01", "cam02"), n_persons, fps)
    s.take_changes()
    return s


def result(frame: int, residual: float, n_persons=1, x=0.0) -> FrameResult:
    poses = tuple(Pose.rest(SK, root_position=(x + frame, p, 0.9)) for p in range(n_persons))
    return FrameResult(frame, poses, 5, residual, {"cam01": residual}, ("cam01",))


def test_everything_needs_drawing_at_first():
    s = WorkbenchState(5, ("a",), 1, 10.0)
    assert s.take_changes() == {"frame", "track", "config", "pose", "status"}
    assert s.take_changes() == set()


def test_set_frame_clamps_and_marks():
    s = state()
    assert s.set_frame(25) and s.frame == 19
    assert s.take_changes() == {"frame", "pose"}
    assert not s.set_frame(19) and s.take_changes() == set()
    s.step_frame(-30)
    assert s.frame == 0


def test_playback_advances_by_fps_times_speed_and_loops():
    s = state(n_frames=20, fps=10.0)
    assert not s.advance(1.0)  # not playing
    s.set_playing(True)
    s.set_speed(2.0)
    assert s.advance(0.25) and s.frame == 5        # 0.25 s x 10 fps x 2
    assert not s.advance(0.02) and s.frame == 5    # 0.4 of a frame: not yet
    assert s.advance(0.03) and s.frame == 6        # 0.4 + 0.6 = 1 frame
    s.set_frame(18)
    s.advance(0.15)                                # 3 frames: 18 -> 21 -> 1 (loops)
    assert s.frame == 1
    with pytest.raises(InputError, match="speed"):
        s.set_speed(0.0)


def test_view_settings_validate():
    s = state()
    s.set_camera("cam02")
    s.set_view("field")
    assert (s.camera, s.view) == ("cam02", "field") and "frame" in s.take_changes()
    with pytest.raises(InputError, match="cam09"):
        s.set_camera("cam09")
    with pytest.raises(InputError, match="one of"):
        s.set_view("depth")
    with pytest.raises(InputError, match="unknown flag"):
        s.set_flag("show_everything", True)


def test_config_with_nested_path_and_type_conversion():
    c = TrackerConfig()
    before = c.fit.gains.knee
    d = config_with(c, "fit.gains.knee", 2)  # a GUI int for a float field
    assert d.fit.gains.knee == 2.0 and isinstance(d.fit.gains.knee, float)
    assert c.fit.gains.knee == before and d.fit.gains.elbow == c.fit.gains.elbow  # a changed copy
    e = config_with(c, "field.coarse_factor", 3.0)
    assert e.field.coarse_factor == 3 and isinstance(e.field.coarse_factor, int)
    assert config_value(e, "field.backend") == c.field.backend
    with pytest.raises(InputError, match="fit.gains.kneee: no field 'kneee'"):
        config_with(c, "fit.gains.kneee", 1.0)
    with pytest.raises(InputError, match="coarse_factor"):  # the sub-config's own validation
        config_with(c, "field.coarse_factor", 40)


def test_set_config_value_marks_config_and_frame():
    s = state()
    s.set_config_value("field.backend", "edt")
    assert s.config.field.backend == "edt"
    assert s.take_changes() == {"config", "frame"}


def test_residuals_and_worst_frames_cycle():
    s = state()
    for f, r in ((2, 1.0), (3, 5.0), (4, 3.0), (7, math.nan)):
        s.record(result(f, r))
    res = s.residuals()
    assert res[3] == 5.0 and np.isnan(res[0]) and np.isnan(res[7])
    assert s.worst_frames() == [3, 4, 2]
    assert s.next_worst() == 3
    s.set_frame(3)
    assert s.next_worst() == 4
    s.set_frame(2)
    assert s.next_worst() == 3  # cycles


def test_contiguous_results_is_the_longest_run():
    s = state()
    for f in (0, 1, 4, 5, 6, 9):
        s.record(result(f, 1.0))
    assert [r.frame for r in s.contiguous_results()] == [4, 5, 6]


def test_edits_take_precedence_until_tracked_or_reset():
    s = state()
    s.record(result(3, 2.0))
    s.set_frame(3)
    tracked = s.poses_at(3)
    s.set_angle(0, "r_elbow_flexion", 5.0)   # beyond the limit: clipped
    edited = s.poses_at(3)[0]
    assert edited.angle(SK, "r_elbow_flexion") == SK.dofs[SK.dof_index("r_elbow_flexion")].upper
    assert s.results[3].poses == tracked      # the track is untouched
    s.reset_frame()
    assert s.poses_at(3) == tracked
    s.set_root(0, position=(1.0, 2.0, 0.9))
    assert np.array_equal(s.poses_at(3)[0].root_position, [1.0, 2.0, 0.9])
    s.record(result(3, 1.5))                  # tracked again: the edit is superseded
    assert 3 not in s.edits


def test_editable_poses_fall_back_to_previous_frame_then_rest():
    s = state(n_persons=2)
    rest = s.editable_poses(5)
    assert len(rest) == 2 and rest[0].root_position[2] == pytest.approx(s.dims[0].hip_height)
    assert rest[0].root_position[1] == -rest[1].root_position[1] != 0   # persons side by side
    s.record(result(4, 1.0, n_persons=2, x=10.0))
    assert s.editable_poses(5) == s.results[4].poses


def test_start_point_cases():
    s = state()
    assert s.start_point(5).poses is None                     # nothing: initialise
    s.record(result(9, 1.0))
    sp = s.start_point(9)                                     # its own result, nothing before
    assert sp.fitted_here and sp.poses == s.results[9].poses and sp.previous is None
    for f in (2, 3, 4, 5):
        s.record(result(f, 1.0 + f))
    for f in (5, 6):                                          # tracked or not: predicted from f - 1
        sp = s.start_point(f)
        assert (sp.poses, sp.previous, sp.fitted_here) == (s.results[f - 1].poses,
                                                           s.results[f - 2].poses, False)
    assert s.start_point(5).history == (3.0, 4.0, 5.0)
    s.set_edit(5, s.editable_poses(5))
    sp = s.start_point(5)                                     # a hand edit wins
    assert sp.fitted_here and sp.poses == s.edits[5] and sp.previous == s.results[4].poses


def test_record_step_counts_and_drop_results_after():
    s = state()
    s.record(result(1, 1.0))
    s.record(result(2, 1.0))
    s.record_step(1, s.editable_poses(1), 4.0)
    s.record_step(1, s.editable_poses(1), 3.0)
    assert s.steps[1] == (2, 3.0)
    s.drop_results_after(1)
    assert sorted(s.results) == [1]


def test_record_rejects_wrong_person_count():
    s = state(n_persons=2)
    with pytest.raises(InputError, match="1 persons, expected 2"):
        s.record(result(0, 1.0, n_persons=1))
