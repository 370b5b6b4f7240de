"""The offline tracker's start-up: the start race and the length calibration after it."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.recording import load_recording
from tracker_core.tracking import RecordingTracker, TrackerConfig
from tracker_core.tracking.tracker import initial_state


@pytest.mark.slow
def test_the_start_that_tracks_better_over_the_first_frames_is_kept(walk_2cam):
    rec = load_recording(walk_2cam)
    cfg = TrackerConfig()
    cfg = replace(cfg, init=replace(cfg.init, hypothesis_frames=10))
    tracker = RecordingTracker(rec, cfg, stop=12)
    good_pose, good_body = tracker.state.poses[0], tracker.state.bodies[0]
    # An alternative turned round and set 30 cm aside cannot match; offered as the first
    # frame's choice instead, the good start must win as the alternative.
    bad_pose = good_pose.with_root(position=good_pose.root_position + (0.3, 0.0, 0.0),
                                   rotvec=(0.0, 0.0, math.pi))
    tracker.init = replace(tracker.init, alternatives=(((good_pose, good_body),),))
    tracker.state = initial_state(SK, (good_body,), (bad_pose,), fps=rec.fps)
    sampled = tracker._choose_start()
    assert tracker.hypothesis == 1 and len(tracker.hypothesis_scores) == 2
    assert tracker.hypothesis_scores[1] < tracker.hypothesis_scores[0]
    assert tracker.state.poses[0] is good_pose
    assert sampled[0].observation.frame == 0 and len(sampled) >= 3
    assert tracker.start_note.startswith("start: alternative 1 kept over 10 frames")


@pytest.mark.slow
def test_the_length_calibration_after_the_start_race_samples_its_own_frames(walk_2cam):
    """The race scores frames spread over its span; the length calibration takes the frames
    it would have tracked itself, spread over ``length_span_frames``, from the kept run."""
    rec = load_recording(walk_2cam)
    cfg = TrackerConfig()
    cfg = replace(cfg, init=replace(cfg.init, hypothesis_frames=24),
                  body=replace(cfg.body, length_span_frames=12, length_frames=4))
    tracker = RecordingTracker(rec, cfg, stop=30)  # two cameras: no calibration of its own
    assert tracker.lengths is None and len(tracker.hypothesis_scores) == 2  # the swap raced
    sampled = tracker._choose_start()
    race, lengths = {0, 8, 15, 23}, {0, 4, 7, 11}  # 4 frames spread over [0, 24), [0, 12)
    assert {f.observation.frame for f in sampled} == race | lengths
    tracker._calibrate_lengths(sampled)
    assert len(tracker.lengths.poses) == 4  # one per length frame (it was frame 0 alone)
