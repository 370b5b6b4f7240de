"""The ``fieldtrack`` command line, run as a real subprocess: synth -> inspect, errors, demo cache."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tracker_core.synth import SynthConfig
from workbench import demo_recording

REPO = Path(__file__).resolve().parents[2]


def fieldtrack(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "workbench", *args],
        capture_output=True, text=True, cwd=REPO, env={**os.environ, **(env or {})}, timeout=300,
    )


@pytest.mark.slow
def test_synth_then_inspect(tmp_path):
    out = tmp_path / "rec"
    done = fieldtrack("synth", str(out), "--motion", "wave", "--cameras", "2", "--size", "160x120",
                      "--frames", "6", "--fps", "12", "--seed", "3")
    assert done.returncode == 0, done.stderr
    assert "2 cameras x 6 frames" in done.stdout
    shown = fieldtrack("inspect", str(out))
    assert shown.returncode == 0, shown.stderr
    lines = shown.stdout.splitlines()
    cam_rows = [ln.split() for ln in lines if ln.startswith("cam0")]
    assert [row[0] for row in cam_rows] == ["cam01", "cam02"]
    assert all(row[1] == "160x120" for row in cam_rows)
    assert all(row[7] == "6" for row in cam_rows)  # frame count column
    assert any(ln.split()[:2] == ["fps", "12"] for ln in lines)
    assert any(ln.split()[:2] == ["persons", "1"] for ln in lines)


def test_inspect_missing_folder_is_one_clear_line(tmp_path):
    done = fieldtrack("inspect", str(tmp_path / "nope"))
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert str(tmp_path / "nope") in done.stderr


def test_synth_rejects_bad_size_and_motion(tmp_path):
    done = fieldtrack("synth", str(tmp_path / "x"), "--size", "640by480")
    assert done.returncode == 2 and "expected WIDTHxHEIGHT" in done.stderr
    done = fieldtrack("synth", str(tmp_path / "x"), "--motion", "dance", "--frames", "2", "--size", "64x48")
    assert done.returncode == 2 and "Traceback" not in done.stderr and "dance" in done.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_demo_recording_is_built_once_then_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("FIELDTRACK_CACHE", str(tmp_path))
    config = SynthConfig(motion="wave", n_cameras=1, width=96, height=72, n_frames=3, fps=10, seed=5, name="t")
    path, built = demo_recording.ensure_demo_recording(config)
    assert built and (path / "recording.toml").is_file()
    assert path.parent == tmp_path
    stamp = (path / "recording.toml").stat().st_mtime_ns
    again, built_again = demo_recording.ensure_demo_recording(config)
    assert (again, built_again) == (path, False)
    assert (path / "recording.toml").stat().st_mtime_ns == stamp
    # Another config (or another DEMO_VERSION) gets another folder.
    other = demo_recording.demo_recording_path(SynthConfig(**{**config.to_dict(), "seed": 6}))
    assert other != path
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging left
