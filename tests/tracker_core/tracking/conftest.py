"""Synthetic recordings for the tracking tests, rendered once per session.

``tiny``: a walk seen by two cameras 90 degrees apart, 160x120, 8 frames: enough for the
pipeline, the outputs and the command line. ``walk_2cam``: the issue's one-second
two-camera walk, 320x240. ``two_people``: two actors passing each other, four cameras.
Cameras of the two-camera layouts are placed explicitly, 90 degrees apart: the synthetic
ring puts two cameras face to face, and two opposite views see the same outline.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tracker_core.synth import SynthConfig, synthesize
from tracker_core.synth.config import CameraPlacement

TWO_VIEWS = (CameraPlacement((4.5, 0.0, 2.0)), CameraPlacement((0.0, 4.5, 2.3)))


def _make(factory, name: str, config: SynthConfig) -> Path:
    out = factory.mktemp(name) / "rec"
    synthesize(out, config)
    return out


@pytest.fixture(scope="session")
def tiny_recording(tmp_path_factory) -> Path:
    return _make(tmp_path_factory, "tiny", SynthConfig(
        motion="walk", layout="explicit", cameras=TWO_VIEWS, width=160, height=120,
        n_frames=8, fps=30.0, seed=4, name="tiny-walk"))


@pytest.fixture(scope="session")
def walk_2cam(tmp_path_factory) -> Path:
    return _make(tmp_path_factory, "walk2", SynthConfig(
        motion="walk", layout="explicit", cameras=TWO_VIEWS, width=320, height=240,
        n_frames=30, fps=30.0, seed=1, name="walk-2cam"))


@pytest.fixture(scope="session")
def two_people(tmp_path_factory) -> Path:
    return _make(tmp_path_factory, "two", SynthConfig(
        motion="two-people", n_cameras=4, width=320, height=240, n_frames=10, fps=30.0,
        seed=3, name="two-people"))
