"""``fieldtrack track --rrd`` and the workbench's Rerun export, read back with rerun-sdk's reader.

Expected values come from elsewhere than the .rrd: ``diagnostics.csv`` written by the same
run, and the tracker's own :class:`~tracker_core.tracking.tracker.FrameResult` values.
"""

from __future__ import annotations

import contextlib
import csv
import importlib.util
import io
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import save_poses_json
from tracker_core.recording import load_recording
from tracker_core.synth import load_ground_truth_poses
from tracker_core.tracking import RecordingTracker, Tracker, TrackerConfig, track_step
from workbench.app import WorkbenchServer
from workbench.app.state import config_with
from workbench.cli import main
from workbench.rerun_blueprint import CameraPaths, PersonPaths

pytestmark = pytest.mark.slow


def _sink_test_helpers():
    """``read_rrd`` and ``temporal`` of test_rerun_sink.py (``--import-mode=importlib``)."""
    path = Path(__file__).with_name("test_rerun_sink.py")
    spec = importlib.util.spec_from_file_location("_rerun_sink_test_helpers", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.read_rrd, module.temporal


read_rrd, temporal = _sink_test_helpers()


@pytest.fixture(scope="module")
def recording(two_view_walk):
    """The 6-frame two-view walk of test_track_command.py."""
    return two_view_walk(6)


@pytest.fixture(scope="module")
def tracked(recording, tmp_path_factory):
    """``fieldtrack track REC --out OUT --rrd FILE``: (stdout, OUT, the .rrd's rows, its path)."""
    base = tmp_path_factory.mktemp("rrd_out")
    out, rrd = base / "out", base / "rec" / "run.rrd"   # the .rrd's folder does not exist yet
    said = io.StringIO()
    with contextlib.redirect_stdout(said):
        code = main(["track", str(recording), "--out", str(out), "--rrd", str(rrd), "--no-progress"])
    assert code == 0
    return said.getvalue(), out, read_rrd(rrd), rrd


def temporal_rows(rows, entity):
    return [r for r in rows.get(entity, []) if not r["static"]]


def _diagnostics(out: Path) -> list[dict[str, str]]:
    with (out / "diagnostics.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


# ----- fieldtrack track --rrd -----------------------------------------------------------------

def test_track_rrd_says_it_wrote_the_file(tracked):
    said, _, _, rrd = tracked
    assert f"wrote {rrd}" in said and rrd.is_file()
    assert sorted(p.name for p in rrd.parent.iterdir()) == ["run.rrd"]   # no temporary left


def test_track_rrd_has_every_stage_on_both_timelines(tracked):
    _, _, rows, rrd = tracked
    for name in ("cam01", "cam02"):
        c = CameraPaths(name)
        for path in (c.image, c.silhouette, c.contour, c.field, c.model_contour, c.forces, c.residual):
            assert temporal_rows(rows, path), path
    p = PersonPaths(0)
    for path in (p.skeleton, p.joints, p.moments, p.updates, p.link("pelvis"), p.dphi,
                 "/fit/residual_px", "/fit/iterations", "/residual_px/all"):
        assert temporal_rows(rows, path), path
    assert any(r["static"] for r in rows[p.link("pelvis")])   # the mesh piece, once
    assert "max_iterations" in rows["/config"][0]["TextDocument:text"][0]
    for chunk in RrdReader(rrd).stream():
        if not chunk.is_static and chunk.entity_path.startswith(("/cam", "/person", "/fit")):
            assert {"frame", "iteration"} <= set(chunk.timeline_names), chunk.entity_path


def test_track_rrd_iterations_per_frame_equal_diagnostics_csv(tracked):
    _, out, rows, _ = tracked
    table = _diagnostics(out)
    steps = Counter(f for f, _, _ in temporal(rows, "/fit/residual_px", "Scalars:scalars"))
    # A frame's fit logs one row per step it took (fit_frame's records); a limb search
    # or a re-initialisation adds iterations of its own, which are not fit steps.
    plain = [r for r in table if not r["event"] and r["reinitialised"] == "0"]
    assert len(plain) >= 3
    for r in plain:
        assert steps[int(r["frame"])] == int(r["iterations"]) > 0, r["frame"]
    logged = temporal(rows, "/fit/iterations", "Scalars:scalars")
    assert [int(v[0]) for _, _, v in logged] == [int(r["iterations"]) for r in table]


def test_track_rrd_residual_series_equals_diagnostics_csv(tracked):
    _, out, rows, _ = tracked
    table = _diagnostics(out)
    logged = temporal(rows, "/residual_px/all", "Scalars:scalars")
    assert [f for f, _, _ in logged] == [int(r["frame"]) for r in table]
    np.testing.assert_allclose([v[0] for _, _, v in logged], [float(r["residual_px"]) for r in table],
                               rtol=0, atol=1e-4)
    for name in ("cam01", "cam02"):
        cam = temporal(rows, CameraPaths(name).residual, "Scalars:scalars")
        np.testing.assert_allclose([v[0] for _, _, v in cam],
                                   [float(r[f"residual_px_{name}"]) for r in table], rtol=0, atol=1e-4)


def test_track_rrd_iteration_ticks_run_through_each_frame_then_its_result(tracked):
    _, out, rows, _ = tracked
    steps = temporal(rows, "/fit/residual_px", "Scalars:scalars")
    results = temporal(rows, "/residual_px/all", "Scalars:scalars")
    t = 0
    for frame, tick, _ in results:
        mine = [k for f, k, _ in steps if f == frame]
        assert mine == list(range(t, t + len(mine)))
        assert tick == t + len(mine)
        t = tick + 1


def test_track_rrd_interrupted_leaves_a_complete_recording_of_the_frames_so_far(
        recording, tmp_path, monkeypatch):
    from workbench.rerun_sink import RerunSink

    logged = RerunSink.on_frame

    def on_frame(self, result, *args, **kwargs):
        if result.frame == 2:
            raise KeyboardInterrupt          # Ctrl-C while frame 2 is being logged
        logged(self, result, *args, **kwargs)

    monkeypatch.setattr(RerunSink, "on_frame", on_frame)
    rrd = tmp_path / "cut.rrd"
    code = main(["track", str(recording), "--out", str(tmp_path / "out"), "--rrd", str(rrd),
                 "--frames", "0:4", "--no-progress"])
    assert code == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.rrd", "out"]
    logged_frames = [f for f, _, _ in temporal(read_rrd(rrd), "/residual_px/all", "Scalars:scalars")]
    assert logged_frames == [int(r["frame"]) for r in _diagnostics(tmp_path / "out")] == [0, 1]


# ----- the tracker's hook ---------------------------------------------------------------------

def test_recording_tracker_hook_gets_records_and_does_not_change_the_track(recording):
    config = TrackerConfig()
    with load_recording(recording) as rec:
        plain = list(RecordingTracker(rec, config, stop=4))
        seen = []
        hooked = RecordingTracker(rec, config, stop=4,
                                  on_frame=lambda r, obs, images: seen.append((r, obs, images)))
        order = []
        for result in hooked:
            order.append(len(seen))              # the hook ran before the result came out
            assert result.records == ()          # dropped again: memory stays bounded
    assert order == [1, 2, 3, 4]
    assert all(r.records == () for r in plain)
    for a, (b, obs, images) in zip(plain, seen):
        assert a.frame == b.frame == obs.frame and a.iterations == b.iterations
        assert len(images) == 2 and images[0].shape == (120, 160, 3)
        for p, q in zip(a.poses, b.poses):
            np.testing.assert_array_equal(p.angles, q.angles)
            np.testing.assert_array_equal(p.root_position, q.root_position)
            np.testing.assert_array_equal(p.root_rotvec, q.root_rotvec)
        if not b.event and not b.reinitialised:
            assert len(b.records) == b.iterations > 0
            assert min(s.residual_px for s in b.records) >= b.residual_px - 1e-9


def test_tracker_step_with_record_returns_the_records_but_keeps_none(recording):
    config = TrackerConfig()
    with load_recording(recording) as rec:
        runner = RecordingTracker(rec, config, stop=2)
        obs = runner.observer.observe(1, rec.frames.frame(1))
    _, pure = track_step(runner.state, obs, config)
    tracker = Tracker(runner.state, config)
    result = tracker.step(obs, record=True)
    assert len(result.records) == result.iterations == pure.iterations > 0 and pure.records == ()
    assert tracker.results[-1].records == ()
    np.testing.assert_array_equal(result.poses[0].angles, pure.poses[0].angles)


# ----- the workbench's "Save Rerun recording" -----------------------------------------------

@pytest.fixture
def app(recording, tmp_path):
    rec = load_recording(recording)
    server = WorkbenchServer(rec, track_dir=tmp_path / "track", port=0)
    yield server
    server.stop()
    rec.close()


def track_from_truth(app, recording, tmp_path, start: int, stop: int) -> None:
    """Set the true pose of frame ``start`` by hand (a pose file) and track ``start..stop-1``."""
    truth = load_ground_truth_poses(recording / "ground_truth" / "poses.json", SK)
    pose_file = tmp_path / f"truth{start}.json"
    save_poses_json(pose_file, SK, truth[start])
    app.set_frame(start)
    app.load_pose(str(pose_file))
    assert app.track_range(start, stop)
    assert app.jobs.wait_idle(60)


def test_save_rerun_logs_the_fit_iterations_of_replayed_frames(app, recording, tmp_path):
    track_from_truth(app, recording, tmp_path, 2, 5)
    results = dict(app.state.results)
    assert sorted(results) == [2, 3, 4]
    path = tmp_path / "frames.rrd"
    app.save_rerun(str(path), 2, 4)
    assert app.jobs.wait_idle(60)
    # Frame 2 started from the hand-set pose, which is not kept: logged without steps.
    assert "1 of them without fit iterations" in app.state.status, app.state.status
    rows = read_rrd(path)
    steps = temporal(rows, "/fit/residual_px", "Scalars:scalars")
    per_frame = Counter(f for f, _, _ in steps)
    assert per_frame[2] == 0
    for f in (3, 4):
        r = results[f]
        if not r.event and not r.reinitialised:
            assert per_frame[f] == r.iterations > 0
        else:
            assert per_frame[f] > 0
        # The fit keeps the best pose it evaluated: no logged step is below the result.
        assert min(v[0] for g, _, v in steps if g == f) >= r.residual_px - 1e-4
    logged = temporal(rows, "/residual_px/all", "Scalars:scalars")
    assert [f for f, _, _ in logged] == [2, 3, 4]
    np.testing.assert_allclose([v[0] for _, _, v in logged], [results[f].residual_px for f in (2, 3, 4)],
                               rtol=0, atol=1e-4)


def test_replay_refuses_what_it_cannot_recreate(app, recording, tmp_path):
    track_from_truth(app, recording, tmp_path, 1, 4)
    results, config, dims = dict(app.state.results), app.state.config, list(app.state.dims)
    replayed = app.engine.replay(3, results, config, dims)
    assert replayed is not None and replayed.records
    np.testing.assert_allclose(replayed.poses[0].angles, results[3].poses[0].angles, rtol=0, atol=1e-9)
    assert math.isclose(replayed.residual_px, results[3].residual_px, abs_tol=1e-9)
    assert app.engine.replay(1, results, config, dims) is None          # the run's first frame
    fewer = config_with(config, "fit.max_iterations", 1)                 # not how it was tracked
    assert app.engine.replay(3, results, fewer, dims) is None
