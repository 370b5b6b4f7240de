"""Recordings shared by the command-line tests: a walk seen by two 160x120 cameras 90
degrees apart, rendered once per frame count for the whole session."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import pytest

from tracker_core.synth import SynthConfig, synthesize
from tracker_core.synth.config import CameraPlacement

TWO_VIEWS = (CameraPlacement((4.5, 0.0, 2.0)), CameraPlacement((0.0, 4.5, 2.3)))


@pytest.fixture(scope="session")
def two_view_walk(tmp_path_factory) -> Callable[[int], Path]:
    """``two_view_walk(n_frames)``: the walk's folder (30 fps, seed 2), rendered on first use.
    Tests only read it (loading never writes into a recording)."""
    made: dict[int, Path] = {}

    def make(n_frames: int) -> Path:
        if n_frames not in made:
            out = tmp_path_factory.mktemp(f"walk{n_frames}") / "rec"
            synthesize(out, SynthConfig(motion="walk", layout="explicit", width=160, height=120,
                                        n_frames=n_frames, fps=30.0, seed=2, cameras=TWO_VIEWS))
            made[n_frames] = out
        return made[n_frames]

    return make
