"""A track folder written by save_track (write_outputs) reads back to the same track."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON
from tracker_core.errors import InputError
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.tracker import FrameResult
from workbench.app.track_files import has_track, load_track, save_track


def test_round_trip(tmp_path, truth):
    poses, dims = truth
    results = [FrameResult(f, tuple(poses[f]), 7 + f, 1.5 + f, {"cam01": 1.0 + f}, ("cam01",),
                           event="re-initialised: test" if f == 2 else "", reinitialised=f == 2)
               for f in range(5)]
    config = TrackerConfig()
    save_track(tmp_path / "out", skeleton=DEFAULT_SKELETON, dims=dims, results=results, fps=10.0,
               camera_names=("cam01", "cam02"), config=config)
    assert has_track(tmp_path / "out") and not has_track(tmp_path)
    loaded = load_track(tmp_path / "out", DEFAULT_SKELETON)
    assert loaded.dims == tuple(dims) and loaded.config == config
    assert [r.frame for r in loaded.results] == [0, 1, 2, 3, 4]
    for a, b in zip(results, loaded.results):
        np.testing.assert_allclose(b.poses[0].angles, a.poses[0].angles, atol=1e-12)
        np.testing.assert_allclose(b.poses[0].root_position, a.poses[0].root_position, atol=1e-12)
        assert b.residual_px == pytest.approx(a.residual_px, abs=1e-4)
        assert b.residual_per_camera == pytest.approx({"cam01": a.residual_per_camera["cam01"]}, abs=1e-4)
        assert b.iterations == a.iterations and b.cameras_used == ("cam01",)
        assert (b.reinitialised, b.event) == (a.reinitialised, a.event)


def test_missing_residual_reads_as_nan(tmp_path, truth):
    poses, dims = truth
    results = [FrameResult(0, tuple(poses[0]), 0, math.nan, {}, (), event="no camera sees anybody")]
    save_track(tmp_path, skeleton=DEFAULT_SKELETON, dims=dims, results=results, fps=10.0,
               camera_names=("cam01",), config=TrackerConfig())
    r = load_track(tmp_path, DEFAULT_SKELETON).results[0]
    assert math.isnan(r.residual_px) and r.event == "no camera sees anybody"


def test_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="poses.json: cannot be read"):
        load_track(tmp_path, DEFAULT_SKELETON)
    (tmp_path / "poses.json").write_text('{"frames": []}')
    with pytest.raises(InputError, match="frames: missing or empty"):
        load_track(tmp_path, DEFAULT_SKELETON)
    with pytest.raises(InputError, match="no tracked frames"):
        save_track(tmp_path, skeleton=DEFAULT_SKELETON, dims=[], results=[], fps=10.0,
                   camera_names=(), config=TrackerConfig())


def test_a_config_from_another_version_does_not_stop_the_track_loading(tmp_path, truth):
    poses, dims = truth
    results = [FrameResult(0, tuple(poses[0]), 3, 1.0, {}, ())]
    save_track(tmp_path, skeleton=DEFAULT_SKELETON, dims=dims, results=results, fps=10.0,
               camera_names=("cam01",), config=TrackerConfig())
    with (tmp_path / "tracker.toml").open("a") as fh:
        fh.write("\n[future]\nsetting = 1\n")
    loaded = load_track(tmp_path, DEFAULT_SKELETON)
    assert len(loaded.results) == 1 and loaded.config is None
    assert "future: unknown key" in loaded.config_problem
