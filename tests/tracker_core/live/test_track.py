"""Live tracking of synthetic recordings whose videos are played in real time as live sources.

The tracker manages about 5-12 frames/s on these 160x120 two-camera walks: a source at 2
frames/s leaves it idle between frames (nothing may be dropped), the files' own 30 frames/s
outrun it (frames must be dropped, and every one counted).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from dataclasses import replace

import cv2
import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.errors import InputError, RecordingError
from tracker_core.geometry.rotation import matrix_from_rotvec
from tracker_core.io import read_trc
from tracker_core.live import (
    LiveFrames,
    LiveTracker,
    live_observer,
    load_live_setup,
    recording_videos,
    tracked_rate,
    write_live_outputs,
)
from tracker_core.recording import load_recording
from tracker_core.synth import SynthConfig, load_ground_truth_poses, synthesize
from tracker_core.synth.config import CameraPlacement
from tracker_core.tracking import RecordingTracker, TrackerConfig, marker_tracks

TWO_VIEWS = (CameraPlacement((4.5, 0.0, 2.0)), CameraPlacement((0.0, 4.5, 2.3)))
# Starting from the true pose with the girths as they are: a fast initialisation, so that
# a slow source drops nothing at all (the automatic one takes ~1.5 s: frames pass meanwhile).
FROM_TRUTH = replace(TrackerConfig(), body=replace(TrackerConfig().body, girth_rounds=0))
MAX_MEAN_MM = 300.0
"""Mean marker error bound: the offline tracker gets 100-150 mm on these walks, and live
with two thirds of the frames dropped 105-150 mm; a pose that stops following the walk (or
is compared with the wrong frames) is off by 550-1100 mm."""


def _walk(factory, name: str, n_frames: int):
    out = factory.mktemp(name) / "rec"
    synthesize(out, SynthConfig(motion="walk", layout="explicit", cameras=TWO_VIEWS, width=160,
                                height=120, n_frames=n_frames, fps=30.0, seed=1, name=name))
    return out


@pytest.fixture(scope="module")
def short_walk(tmp_path_factory):
    return _walk(tmp_path_factory, "short", 10)


@pytest.fixture(scope="module")
def long_walk(tmp_path_factory):
    return _walk(tmp_path_factory, "long", 48)


@pytest.fixture(scope="module")
def ring_walk(tmp_path_factory):
    """The demo's walk (seed 2007, four cameras round it) at 160x120: from its first frame
    alone, the automatic initialisation has it facing backwards."""
    out = tmp_path_factory.mktemp("ring") / "rec"
    synthesize(out, SynthConfig(motion="walk", n_cameras=4, width=160, height=120, n_frames=36,
                                fps=30.0, seed=2007, name="ring"))
    return out


def first_true_pose(folder):
    return load_ground_truth_poses(folder / "ground_truth" / "poses.json", SK)[0]


def run_live(folder, config: TrackerConfig, *, fps: float | None = None, init=True, **kwargs):
    setup = load_live_setup(folder)
    observer = live_observer(setup.rig, setup.plates, config)
    with LiveFrames(recording_videos(setup), names=setup.rig.names, fps=fps) as frames:
        tracker = LiveTracker(frames, observer, config, init_poses=first_true_pose(folder) if init else None,
                              source_fps=30.0, **kwargs)
        results = [r.light() for r in tracker]
    return tracker, results, tracker.summary()   # the readers have stopped: final counts


def mean_error_mm(folder, tracker, results) -> np.ndarray:
    """Per tracked frame, the mean marker error against the ground truth of its source frame."""
    track = marker_tracks(SK, [b.dims for b in tracker.bodies], [r.result for r in results])[0]
    truth = read_trc(folder / "ground_truth" / "joints.trc").positions_in_world
    frames = [r.source_frames[0] for r in results]
    return 1000.0 * np.linalg.norm(track - truth[frames], axis=2).mean(axis=1)


@pytest.fixture(scope="module")
def slow_run(short_walk):
    return run_live(short_walk, FROM_TRUTH, fps=2.0)


@pytest.fixture(scope="module")
def fast_run(long_walk):
    # Played at 120 frames/s: faster than the tracker tracks these 160x120 views (it passed
    # 30 frames/s on them, so the files' own rate no longer forces drops).
    return run_live(long_walk, FROM_TRUTH, fps=120.0)


def test_slow_source_drops_nothing_and_agrees_with_the_offline_tracker(short_walk, slow_run):
    tracker, results, summary = slow_run
    assert summary.produced == (10, 10) and summary.dropped == (0, 0) and summary.unused == (0, 0)
    assert summary.tracked == 10 and summary.skipped == 0
    assert all(r.dropped == (0, 0) for r in results)
    assert [r.index for r in results] == list(range(10))
    assert [r.source_frames for r in results] == [(i, i) for i in range(10)]
    assert summary.wall_secs >= 0.9 * 10 / 2.0          # played in real time, not decoded flat out
    # Every frame tracked, in order, from the same start: exactly the offline track.
    offline = list(RecordingTracker(load_recording(short_walk), FROM_TRUTH,
                                    init_poses=first_true_pose(short_walk)))
    for live, off in zip(results, offline):
        np.testing.assert_allclose(live.result.poses[0].root_position, off.poses[0].root_position, atol=1e-9)
        np.testing.assert_allclose(live.result.poses[0].angles, off.poses[0].angles, atol=1e-9)
        assert live.result.residual_px == pytest.approx(off.residual_px, abs=1e-9)
    assert mean_error_mm(short_walk, tracker, results).mean() < MAX_MEAN_MM


def test_fast_source_drops_frames_and_counts_every_one(long_walk, fast_run):
    tracker, results, summary = fast_run
    assert 3 <= summary.tracked < 40
    for k in range(2):
        seqs = [r.sequences[k] for r in results]
        assert seqs == sorted(set(seqs))                  # newest frames, never one twice
        # The frames between two tracked ones are exactly the ones counted as dropped.
        for a, b in zip(results, results[1:]):
            assert b.dropped[k] == b.sequences[k] - a.sequences[k] - 1
        # Every frame of the file up to the last tracked one was tracked or dropped...
        assert sum(1 + r.dropped[k] for r in results) == results[-1].sequences[k]
        assert 0 < sum(r.dropped[k] for r in results) <= summary.dropped[k]
        # ... and the source's own accounting covers the whole file: a frame or two may come
        # after the last tracked one, once the other camera has ended the run.
        assert summary.produced[k] == 48 and 48 - results[-1].sequences[k] <= 2
        assert summary.tracked + summary.dropped[k] + summary.unused[k] == 48
        assert summary.unused[k] <= 1
    assert summary.dropped_frames == max(summary.dropped)
    assert summary.tracking_fps < 120.0
    errors = mean_error_mm(long_walk, tracker, results)
    assert errors.mean() < MAX_MEAN_MM, errors.round()


def facing(pose) -> np.ndarray:
    """The body's forward direction (its x axis) in the world, horizontal unit vector."""
    forward = matrix_from_rotvec(pose.root_rotvec)[:, 0]
    return forward[:2] / np.linalg.norm(forward[:2])


def test_automatic_initialisation_looks_ahead_for_the_direction_of_travel(ring_walk):
    tracker, results, summary = run_live(ring_walk, TrackerConfig(), fps=10.0, init=False)
    first = results[0]
    motion = TrackerConfig().init.motion_frames
    # Located in the first frame (skipped) and `motion_frames` later, initialised on the later one.
    assert summary.skipped == 1 and first.sequences[0] - 1 >= motion
    assert first.result.seconds["init"] >= tracker.init_seconds > 0
    first_dropped = first.sequences[0] - 1
    assert first.dropped == (first_dropped,) * 4
    truth = load_ground_truth_poses(ring_walk / "ground_truth" / "poses.json", SK)
    # Facing the way they walk, not backwards (as from the first frame alone: 180 degrees off).
    cos = float(facing(first.result.poses[0]) @ facing(truth[first.source_frames[0]][0]))
    assert cos > 0.0, math.degrees(math.acos(cos))
    for k in range(4):
        assert sum(1 + r.dropped[k] for r in results) == results[-1].sequences[k]
        assert summary.produced[k] == 36 and 36 - results[-1].sequences[k] <= 2
        assert summary.tracked + summary.skipped + summary.dropped[k] + summary.unused[k] == 36
    assert mean_error_mm(ring_walk, tracker, results).mean() < MAX_MEAN_MM


def test_outputs_are_those_of_the_offline_tracker_plus_the_drops(fast_run, tmp_path):
    tracker, results, summary = fast_run
    paths = write_live_outputs(tmp_path, skeleton=SK, dims=[b.dims for b in tracker.bodies],
                               results=results, source_fps=30.0, camera_names=("cam01", "cam02"),
                               config=FROM_TRUTH)
    trc = read_trc(paths.trc[0])
    assert trc.positions_in_world.shape == (len(results), 15, 3)
    assert np.isfinite(trc.positions_in_world).all()
    rate = tracked_rate(results, 30.0)
    span = results[-1].sequences[0] - results[0].sequences[0]
    assert rate == pytest.approx(30.0 * (len(results) - 1) / span) and rate < 30.0
    doc = json.loads(paths.poses.read_text())
    assert [f["frame"] for f in doc["frames"]] == list(range(len(results)))
    assert doc["fps"] == pytest.approx(rate)
    text = paths.diagnostics.read_text()
    assert "nan" not in text.lower()
    rows = list(csv.DictReader(text.splitlines()))
    assert [int(r["frame"]) for r in rows] == list(range(len(results)))
    assert [int(r["dropped_cam02"]) for r in rows] == [r.dropped[1] for r in results]
    assert [int(r["source_frame_cam01"]) for r in rows] == [r.source_frames[0] for r in results]
    assert sum(int(r["dropped"]) for r in rows) >= max(sum(r.dropped[k] for r in results) for k in (0, 1))
    assert float(rows[0]["residual_px"]) > 0 and (tmp_path / "tracker.toml").is_file()


def test_stops_after_max_seconds_and_on_request(long_walk):
    _, results, summary = run_live(long_walk, FROM_TRUTH, max_seconds=0.4)
    assert summary.wall_secs < 0.4 + 1.0 and summary.tracked == len(results) >= 1
    assert summary.produced[0] < 48
    calls = []
    _, results, summary = run_live(long_walk, FROM_TRUTH, fps=10.0,
                                   should_stop=lambda: calls.append(1) or len(calls) > 3)
    assert 1 <= len(results) <= 3


def test_setup_reads_no_footage_and_errors_name_the_problem(short_walk, tmp_path):
    bare = tmp_path / "bare"
    shutil.copytree(short_walk, bare, ignore=shutil.ignore_patterns("videos"))
    setup = load_live_setup(bare)
    assert setup.rig.names == ("cam01", "cam02") and setup.persons == 1 and setup.fps == 30.0
    assert all(p.shape == (120, 160, 3) for p in setup.plates.values())
    with pytest.raises(RecordingError, match=r"no video of \['cam01', 'cam02'\]"):
        recording_videos(setup)
    with pytest.raises(InputError, match=r"no plate for cameras \['cam02'\]"):
        live_observer(setup.rig, {"cam01": setup.plates["cam01"], "cam02": None}, TrackerConfig())
    observer = live_observer(setup.rig, setup.plates, TrackerConfig())
    videos = recording_videos(load_live_setup(short_walk))
    with LiveFrames(videos[:1]) as one, pytest.raises(InputError, match=r"1 source\(s\) for 2 calibrated"):
        LiveTracker(one, observer, TrackerConfig())
    small = tmp_path / "small.avi"
    writer = cv2.VideoWriter(str(small), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (64, 48))
    for _ in range(3):
        writer.write(np.zeros((48, 64, 3), np.uint8))
    writer.release()
    with LiveFrames([videos[0], small]) as frames, \
            pytest.raises(InputError, match=r"cam02: 64x48 px frames, expected 160x120 px"):
        list(LiveTracker(frames, observer, TrackerConfig()))


def test_live_rival_starts_are_tracked_side_by_side_and_the_better_one_goes_on(long_walk):
    """A start turned round and set 30 cm behind is offered as the initialisation's choice,
    the true start as its alternative (as the front/back mirror would be): once the window
    is over, the live track goes on from the alternative."""
    from types import SimpleNamespace
    window = 18
    # No re-initialisation either: the rigged start must not be rescued before the end.
    config = replace(FROM_TRUTH, init=replace(FROM_TRUTH.init, hypothesis_frames=window),
                     divergence=replace(FROM_TRUTH.divergence, enabled=False))

    # Behind the walker: a start set ahead along the walk is where the walker soon is, and
    # when the start-up takes long (the frames meanwhile dropped) it matched the views after
    # that gap better than the true start did (set 30 cm ahead, with the start-up 1.5 s
    # slower: 1.33 against 1.56 px). The slow source (5 fps) and the 18-frame window leave
    # several tracked frames in the window even so.
    path = [p[0].root_position for p in load_ground_truth_poses(
        long_walk / "ground_truth" / "poses.json", SK)]
    travel = np.array([path[-1][0] - path[0][0], path[-1][1] - path[0][1], 0.0])
    behind = -0.3 * travel / np.linalg.norm(travel)

    class Rigged(LiveTracker):
        def _start(self, frame, obs):
            state, frame, obs = super()._start(frame, obs)
            good = state.poses[0]
            bad = good.with_root(position=good.root_position + behind,
                                 rotvec=(0.0, 0.0, math.pi))
            self.init = SimpleNamespace(alternatives=(((good, state.bodies[0]),),))
            return replace(state, poses=(bad,), fitted=False), frame, obs

    setup = load_live_setup(long_walk)
    observer = live_observer(setup.rig, setup.plates, config)
    with LiveFrames(recording_videos(setup), names=setup.rig.names, fps=5.0) as frames:
        tracker = Rigged(frames, observer, config, init_poses=first_true_pose(long_walk),
                         source_fps=30.0)
        results = [r.light() for r in tracker]
    assert tracker.hypothesis == 1 and len(tracker.hypothesis_scores) == 2, tracker.hypothesis_scores
    assert tracker.hypothesis_scores[1] < tracker.hypothesis_scores[0]
    switched = [i for i, r in enumerate(results) if "start: alternative 1 kept" in r.result.event]
    assert len(switched) == 1
    k = switched[0]
    assert results[k].source_frames[0] >= window - 1  # not before the window is over
    errors = mean_error_mm(long_walk, tracker, results)
    # The rigged start is about 300 mm off (turned round, 30 cm aside); the true one
    # tracks as the other walks do (about 150 mm on these 160x120 views).
    assert errors[k:].mean() < MAX_MEAN_MM and errors[k:].mean() < 0.7 * errors[:k].mean()
