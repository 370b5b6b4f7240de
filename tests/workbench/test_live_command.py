"""``fieldtrack track --live`` and ``fieldtrack serve --live`` end to end on a synthetic walk
whose videos are played in real time (the server without a browser)."""

from __future__ import annotations

import csv
import json
import shutil
import time

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions
from tracker_core.errors import InputError
from tracker_core.io import read_trc
from tracker_core.synth import load_ground_truth_poses
from workbench.app import WorkbenchServer, load_track
from workbench.cli import build_parser

N_FRAMES = 24


@pytest.fixture(scope="module")
def recording(two_view_walk):
    return two_view_walk(N_FRAMES)


@pytest.fixture(scope="module")
def quick_start(recording, tmp_path_factory):
    """``--init`` (the true first pose) and ``--config`` (no girth rounds): starts at once."""
    folder = tmp_path_factory.mktemp("live-init")
    truth = load_ground_truth_poses(recording / "ground_truth" / "poses.json")
    init = folder / "pose.json"
    init.write_text(json.dumps({"persons": [truth[0][0].to_dict(SK)]}), encoding="utf-8")
    config = folder / "tracker.toml"
    config.write_text("[body]\ngirth_rounds = 0\n", encoding="utf-8")
    return ("--init", str(init), "--config", str(config))


def run(*argv: str) -> int:
    """The command through fieldtrack's own parser, errors raised rather than reported."""
    args = build_parser().parse_args(list(argv))
    return args.run(args)


def test_track_live_plays_the_recordings_videos_and_writes_what_track_writes(recording, quick_start,
                                                                            tmp_path, capsys):
    out = tmp_path / "out"
    assert run("track", str(recording), *quick_start, "--live", "--source-fps", "10", "--out", str(out),
               "--no-progress") == 0
    said = capsys.readouterr()
    line = next(s for s in said.out.splitlines() if " live: tracked " in s)
    tracked = int(line.split(" live: tracked ")[1].split()[0])
    dropped = int(line.split("; dropped ")[1].split()[0])
    assert 3 <= tracked and tracked + dropped <= N_FRAMES and "sources at 10 fps" in line
    trc = read_trc(out / "joints.trc")
    assert trc.positions_in_world.shape == (tracked, 15, 3) and np.isfinite(trc.positions_in_world).all()
    with (out / "diagnostics.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == tracked and float(rows[0]["secs_init"]) > 0 and rows[0]["dropped"] == "0"
    assert sum(int(r["dropped_cam01"]) for r in rows) <= dropped
    frames = [int(r["source_frame_cam01"]) for r in rows]
    assert frames == sorted(set(frames)) and frames[-1] >= N_FRAMES - 4   # played to the end
    # The workbench reads a live track like any other.
    loaded = load_track(out, SK)
    assert [r.frame for r in loaded.results] == list(range(tracked))


def test_track_live_from_given_sources_initialises_and_stops_after_seconds(recording, tmp_path, capsys):
    videos = [str(recording / "videos" / f"cam0{k}.mp4") for k in (1, 2)]
    out = tmp_path / "out"
    t0 = time.monotonic()
    assert run("track", str(recording), "--out", str(out), "--seconds", "0.3", "--no-progress",
               "--live", *videos) == 0
    assert time.monotonic() - t0 < 15.0
    assert "initialised 1 person(s) automatically" in capsys.readouterr().err
    doc = json.loads((out / "poses.json").read_text())
    assert 1 <= len(doc["frames"]) < N_FRAMES


def test_track_live_argument_errors_are_clear(recording, tmp_path):
    one = str(recording / "videos" / "cam01.mp4")
    with pytest.raises(InputError, match=r"1 source\(s\) for the 2 calibrated cameras \(cam01, cam02\)"):
        run("track", str(recording), "--out", str(tmp_path), "--live", one)
    with pytest.raises(InputError, match=r"--live: .*nope.mp4: no such file"):
        run("track", str(recording), "--out", str(tmp_path), "--live", one, str(tmp_path / "nope.mp4"))
    with pytest.raises(InputError, match="--frames: given with --live"):
        run("track", str(recording), "--out", str(tmp_path), "--frames", "0:3", "--live")
    with pytest.raises(InputError, match="--seconds"):
        run("track", str(recording), "--out", str(tmp_path), "--seconds", "0", "--live")
    bare = tmp_path / "no-plates"
    shutil.copytree(recording, bare, ignore=shutil.ignore_patterns("background"))
    with pytest.raises(InputError, match=r"no plate for cameras \['cam01', 'cam02'\]"):
        run("track", str(bare), "--out", str(tmp_path / "o"), "--live")


def serve_live(monkeypatch, recording, inspect, *extra: str) -> int:
    """``serve --live`` with ``serve_forever`` replaced by ``inspect(app)`` (then stop)."""
    def serve_forever(self) -> None:
        try:
            inspect(self)
        finally:
            self.stop()

    monkeypatch.setattr(WorkbenchServer, "serve_forever", serve_forever)
    return run("serve", str(recording), "--live", "--port", "0", *extra)


def test_serve_live_shows_the_frames_as_they_are_tracked(recording, quick_start, monkeypatch, capsys):
    seen = {}

    def inspect(app: WorkbenchServer) -> None:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:   # a result arrives while the job still runs
            with app.lock:
                if app.state.results and app.jobs.busy == "live tracking":
                    seen["early"] = len(app.state.results)
                    break
            time.sleep(0.02)
        assert app.jobs.wait_idle(30.0)
        app.redraw()
        with app.lock:
            seen["results"] = dict(app.state.results)
            seen["status"] = app.state.status
            seen["frame"] = app.state.frame
            seen["dims"] = list(app.state.dims)
        seen["slots"] = [app.recording.frames.index_at(s) for s in range(3)]
        seen["image"] = app.frames.get(seen["frame"])[0][0]
        seen["plate"] = app.recording.background("cam01")
        seen["residuals"] = app.state.residuals()

    assert serve_live(monkeypatch, recording, inspect, *quick_start, "--keep", "3",
                      "--source-fps", "5") == 0
    assert seen["early"] >= 1
    line = next(s for s in capsys.readouterr().out.splitlines() if " live: tracked " in s)
    tracked = int(line.split(" live: tracked ")[1].split()[0])
    assert tracked > 3                           # the 3 slots wrapped round
    assert sorted(seen["results"]) == [0, 1, 2] and np.isfinite(seen["residuals"]).all()
    newest = tracked - 1
    assert seen["frame"] == newest % 3 and seen["slots"][newest % 3] == newest
    assert sorted(seen["slots"]) == list(range(tracked - 3, tracked))
    assert "live tracking ended: tracked" in seen["status"]
    assert seen["dims"][0] != BodyDimensions.from_height(1.75)  # the tracker's model, not the default
    # The slot shows the live frame (someone in view), not the empty plate.
    assert np.abs(seen["image"].astype(int) - seen["plate"].astype(int)).max() > 60


def test_stop_ends_live_tracking(recording, quick_start, monkeypatch):
    seen = {}

    def inspect(app: WorkbenchServer) -> None:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            with app.lock:
                if len(app.state.results) >= 2:
                    break
            time.sleep(0.02)
        t0 = time.monotonic()
        app.stop_tracking()                       # the "Stop" button
        assert app.jobs.wait_idle(10.0)
        seen["secs"] = time.monotonic() - t0
        with app.lock:
            seen["status"] = app.state.status
            seen["n"] = len(app.state.results)

    assert serve_live(monkeypatch, recording, inspect, *quick_start, "--source-fps", "4") == 0
    assert "live tracking stopped" in seen["status"] and 2 <= seen["n"] < N_FRAMES
    assert seen["secs"] < 2.0
