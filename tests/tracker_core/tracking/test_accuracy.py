"""Whole tracks of rendered recordings against their ground truth (slow)."""

from __future__ import annotations

import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.io import read_trc
from tracker_core.recording import load_recording
from tracker_core.tracking import (
    RecordingTracker,
    TrackerConfig,
    accuracy_report,
    joint_errors_mm,
    marker_tracks,
)


def tracked(path, config: TrackerConfig, **kwargs):
    rec = load_recording(path)
    tracker = RecordingTracker(rec, config, **kwargs)
    results = list(tracker)
    tracks = marker_tracks(SK, [b.dims for b in tracker.bodies], results)
    truth = [read_trc(p).positions_in_world[: len(results)] for p in rec.ground_truth_trc]
    return tracker, results, tracks, truth


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "the issue's target, not met yet: 65 mm mean (72 before the backward term). It starts "
    "at 28 mm, but at 320x240 with two views 90 degrees apart the torso's yaw does not "
    "follow the walker's turn (7 to 42 degrees over the second; the track stays near -10, "
    "shoulders 80-110 mm off), and the arms follow it; fitted afresh from the true pose "
    "every frame it stays at 18-28 mm with about the same residual, so the silhouettes "
    "hardly tell (at 640x480 the same walk is 44 mm; a pull of the face to its skin blob, "
    "to see the yaw, did not mend it: README). Strict: it fails once the fit meets the "
    "target, and the mark must go"))
def test_one_second_two_camera_walk_under_40_mm(walk_2cam):
    _, results, tracks, truth = tracked(walk_2cam, TrackerConfig())
    report = accuracy_report(tracks, truth)
    assert len(results) == 30
    assert report.mean_mm < 40.0, f"mean {report.mean_mm:.1f} mm, p95 {report.p95_mm:.1f} mm"


@pytest.mark.slow
def test_two_people_are_tracked_without_a_swap(two_people):
    tracker, results, tracks, truth = tracked(two_people, TrackerConfig(), n_persons=2)
    assert len(tracker.bodies) == 2 and all(len(r.poses) == 2 for r in results)
    # Four cameras: both persons' lengths were calibrated on the first frames, and the
    # first frame says so.
    assert tracker.lengths is not None and len(tracker.lengths.factors) == 2
    assert "lengths:" in results[0].event
    assert [b.dims for b in tracker.bodies] == [b.dims for b in tracker.lengths.bodies]
    report = accuracy_report(tracks, truth)
    # Frame by frame, each track stays nearest to the same true person as over the clip.
    for p, q in enumerate(report.matching):
        own = joint_errors_mm(tracks[p], truth[q]).mean(axis=1)
        other = joint_errors_mm(tracks[p], truth[1 - q]).mean(axis=1)
        assert (own < other).all(), (own.round(), other.round())
    # Accuracy is the benchmark's business (fieldtrack bench accuracy); at 320x240 with the
    # two overlapping in three of the four views the tracks drift, but each stays on its own.
