"""The workbench server without a browser: its GUI handles, callbacks, jobs and redraw."""

from __future__ import annotations

import math
import statistics
import time

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON, save_poses_json
from tracker_core.geometry.rotation import matrix_about_axis
from workbench.app import WorkbenchServer, has_track
from workbench.app.posing import wxyz_from_matrix

SK = DEFAULT_SKELETON


@pytest.fixture
def app(walk, tmp_path):
    server = WorkbenchServer(walk, track_dir=tmp_path / "track", port=0)
    yield server
    server.stop()


def settle(app: WorkbenchServer) -> set[str]:
    """Redraw what changed (what the loop would do), return the change kinds."""
    with app.lock:
        changes = app.state.take_changes()
    app.redraw(changes)
    return changes


def press(button) -> None:
    """What a click does on the server: viser sets the value and runs the callbacks."""
    button.value = True


def load_truth(app, truth, frame, tmp_path):
    poses, _ = truth
    path = tmp_path / f"truth{frame}.json"
    save_poses_json(path, SK, poses[frame])
    app.set_frame(frame)
    app.load_pose(str(path))


def test_frame_slider_moves_the_state_and_the_image(app):
    settle(app)
    before = app.gui.camera_image.image.copy()
    app.gui.frame.value = 4
    assert app.state.frame == 4
    assert "frame" in settle(app)
    after = app.gui.camera_image.image
    assert after.shape == (120, 160, 3) and not np.array_equal(before, after)
    with app.gui.sync():          # the app's own writes do not act
        app.gui.frame.value = 7
    assert app.state.frame == 4


def test_step_buttons_and_playback(app):
    app.start()
    app.gui.step.value = "+1"
    assert app.state.frame == 1
    app.gui.speed.value = 4.0
    app.gui.playing.value = True
    deadline = time.time() + 5
    while app.state.frame < 4 and time.time() < deadline:
        time.sleep(0.02)
    app.gui.playing.value = False
    assert app.state.frame >= 4 and not app.state.playing


def test_config_controls_are_bound_and_invalid_values_revert(app):
    app.gui.config["fit.gains.knee"].value = 1.5
    assert app.state.config.fit.gains.knee == 1.5
    app.gui.config["field.backend"].value = "edt"
    assert app.state.config.field.backend == "edt"
    good = app.state.config
    app.gui.config["field.coarse_factor"].value = 16     # too coarse for the band: rejected
    assert app.state.config is good and "coarse_factor" in app.state.status
    settle(app)
    assert app.gui.config["field.coarse_factor"].value == good.field.coarse_factor


def test_step_one_iteration_then_reset(app, truth, tmp_path):
    load_truth(app, truth, 3, tmp_path)
    press(app.gui.step_iteration)
    assert app.jobs.wait_idle(30)
    assert app.state.steps[3][0] == 1 and "step 1 at frame 3" in app.state.status
    press(app.gui.step_iteration)
    app.jobs.wait_idle(30)
    assert app.state.steps[3][0] == 2
    press(app.gui.reset)
    assert 3 not in app.state.edits and 3 not in app.state.steps


def test_track_this_frame_then_from_here_and_worst_frames(app, truth, tmp_path):
    load_truth(app, truth, 2, tmp_path)
    press(app.gui.track_this_frame)
    app.jobs.wait_idle(60)
    assert sorted(app.state.results) == [2] and math.isfinite(app.state.results[2].residual_px)
    app.set_frame(3)
    press(app.gui.track_from_here)
    app.jobs.wait_idle(60)
    assert sorted(app.state.results) == list(range(2, 10))
    assert app.state.frame == 9                               # followed the tracker
    worst = int(np.nanargmax(app.state.residuals()))
    app.set_frame(0)                                          # untracked: the worst comes first
    press(app.gui.next_worst)
    assert app.state.frame == worst
    press(app.gui.next_worst)
    assert app.state.frame == app.state.worst_frames()[1]
    settle(app)
    assert app.gui.worst.options[0].startswith(f"frame {worst}:")
    app.gui.worst.value = app.gui.worst.options[2]
    assert app.state.frame == app.state.worst_frames()[2]


def test_save_track_then_serve_it_again(app, walk, truth, tmp_path):
    load_truth(app, truth, 6, tmp_path)
    app.track_from_here()
    app.jobs.wait_idle(60)
    app.gui.track_path.value = str(tmp_path / "saved")
    press(app.gui.save_track)
    assert has_track(tmp_path / "saved") and (tmp_path / "saved" / "joints.trc").is_file()
    again = WorkbenchServer(walk, track_dir=tmp_path / "saved", port=0)
    try:
        assert sorted(again.state.results) == [6, 7, 8, 9]
        np.testing.assert_allclose(again.state.residuals()[6:], app.state.residuals()[6:], atol=1e-4)
    finally:
        again.stop()


def test_pose_controls_show_the_chosen_joint_and_set_it(app):
    app.gui.joint.value = "r_elbow"
    settle(app)
    shown = [n for n, h in app.gui.angles.items() if h.visible]
    assert shown == ["r_elbow_flexion"] and not app.gui.root_position.visible
    app.gui.angles["r_elbow_flexion"].value = 1.2
    pose = app.state.poses_at(app.state.frame)[0]
    assert pose.angle(SK, "r_elbow_flexion") == pytest.approx(1.2)
    app.gui.joint.value = "root"
    app.gui.root_position.value = (0.5, -0.25, 0.95)
    np.testing.assert_allclose(app.state.poses_at(0)[0].root_position, (0.5, -0.25, 0.95))


def test_gizmos_set_root_and_joint(app):
    turn = matrix_about_axis(np.array([0.0, 0.0, 1.0]), 0.5)
    app.on_gizmo("root", (1.0, 2.0, 0.9), wxyz_from_matrix(turn), "end")
    pose = app.state.poses_at(0)[0]
    np.testing.assert_allclose(pose.root_position, (1.0, 2.0, 0.9))
    np.testing.assert_allclose(pose.root_rotvec, (0.0, 0.0, 0.5), atol=1e-12)
    app.set_joint("l_knee")
    app.on_gizmo("joint", (0, 0, 0), wxyz_from_matrix(turn @ matrix_about_axis(np.array([0.0, 1.0, 0.0]), 0.6)))
    assert app.state.poses_at(0)[0].angle(SK, "l_knee_flexion") == pytest.approx(0.6, abs=1e-6)


def test_save_and_load_pose_file(app, tmp_path):
    app.set_angle("l_elbow_flexion", 0.8)
    app.gui.pose_path.value = str(tmp_path / "init.json")
    press(app.gui.save_pose)
    app.set_frame(5)
    press(app.gui.load_pose)
    assert app.state.poses_at(5)[0].angle(SK, "l_elbow_flexion") == pytest.approx(0.8)
    app.load_pose(str(tmp_path / "missing.json"))
    assert "could not load" in app.state.status and "missing.json" in app.state.status


def test_fit_from_here_drops_later_frames_and_retracks(app, truth, tmp_path):
    load_truth(app, truth, 6, tmp_path)
    app.track_from_here()
    app.jobs.wait_idle(60)
    first = dict(app.state.results)
    app.set_frame(7)
    app.set_angle("r_knee_flexion", 0.3)                      # a correction at frame 7
    press(app.gui.fit_from_here)
    app.jobs.wait_idle(60)
    assert sorted(app.state.results) == [6, 7, 8, 9]
    assert app.state.results[6] is first[6] and app.state.results[8] is not first[8]


def test_stop_cancels_a_running_track(app):
    app.track_from_here()                                     # automatic initialisation
    time.sleep(0.2)
    press(app.gui.stop)
    assert app.jobs.wait_idle(60)
    assert len(app.state.results) < 10 and "stopped" in app.state.status


def test_field_view_computes_the_observation_in_the_background(app, truth, tmp_path):
    load_truth(app, truth, 4, tmp_path)
    app.gui.view.value = "field"
    settle(app)                                               # asks for the observation
    deadline = time.time() + 20
    while app.engine.cached_observation(4, app.state.config) is None and time.time() < deadline:
        time.sleep(0.05)
    settle(app)
    img = app.gui.camera_image.image
    assert img[:, :, 2].mean() > 40 and img[:, :, 0].mean() > 100   # red far away, blue inside


def test_rerun_recording_of_frames(app, truth, tmp_path):
    load_truth(app, truth, 2, tmp_path)
    assert app.track_range(2, 4)
    app.jobs.wait_idle(60)
    app.save_rerun(str(tmp_path / "out.rrd"), 2, 3)
    app.jobs.wait_idle(60)
    assert (tmp_path / "out.rrd").stat().st_size > 1000, app.state.status


def test_redraw_after_a_frame_change_is_fast(app, truth, tmp_path):
    load_truth(app, truth, 0, tmp_path)
    for f in range(10):
        app.frames.get(f)
    times = []
    for f in (3, 7, 1, 8, 5, 2, 9, 4):
        app.set_frame(f)
        with app.lock:
            changes = app.state.take_changes()
        times.append(app.redraw(changes))
    assert statistics.median(times) < 0.1


def test_a_new_frame_sends_the_camera_view_first_then_the_3d_scene(app, truth, tmp_path):
    load_truth(app, truth, 0, tmp_path)
    settle(app)
    cam = app.recording.rig.names[0]
    flushes = []
    flush = app.server.flush

    def recording_flush():
        flushes.append((time.perf_counter(), app.gui.camera_image.image.copy(),
                        app.scene.frustums[cam].image.copy()))
        flush()

    app.server.flush = recording_flush
    app.scene_gap_s = 0.2
    for playing, frame in ((False, 5), (True, 7)):
        view, frustum = app.gui.camera_image.image.copy(), app.scene.frustums[cam].image.copy()
        app.state.playing = playing
        app.set_frame(frame)
        flushes.clear()
        settle(app)
        assert len(flushes) == 2
        (t1, view1, frustum1), (t2, _, frustum2) = flushes
        assert not np.array_equal(view1, view)          # the large view went out first,
        assert np.array_equal(frustum1, frustum)        # before the 3D scene changed
        assert not np.array_equal(frustum2, frustum)
        # The page gets the pause to show the view, except in playback.
        assert (t2 - t1 >= 0.2) if not playing else (t2 - t1 < 0.2)
    app.state.playing = False
    flushes.clear()
    app._report("a status alone")                       # no new frame: one flush
    assert settle(app) == {"status"} and len(flushes) == 1


def test_the_scene_is_lit_without_shadows_or_environment_map():
    from workbench.app.scene import configure_lighting

    calls = []

    class Scene:
        def configure_default_lights(self, **kwargs):
            calls.append(("default lights", kwargs))

        def configure_environment_map(self, hdri, **kwargs):
            calls.append(("environment map", hdri))

        def add_light_hemisphere(self, name, **kwargs):
            calls.append(("hemisphere", name))

    configure_lighting(Scene())
    assert ("default lights", {"enabled": True, "cast_shadow": False}) in calls
    assert ("environment map", None) in calls
    assert ("hemisphere", "/lights/hemisphere") in calls
