"""A small synthetic walk (2 cameras, 160x120, 10 frames) with ground truth, built once."""

from __future__ import annotations

import pytest

from tracker_core.body import DEFAULT_SKELETON, load_dimensions
from tracker_core.recording import load_recording
from tracker_core.synth import SynthConfig, load_ground_truth_poses, synthesize

WALK = SynthConfig(motion="walk", n_cameras=2, width=160, height=120, n_frames=10, fps=10, seed=1)


@pytest.fixture(scope="session")
def walk_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("workbench") / "walk"
    synthesize(out, WALK)
    return out


@pytest.fixture
def walk(walk_folder):
    rec = load_recording(walk_folder)
    yield rec
    rec.close()


@pytest.fixture(scope="session")
def truth(walk_folder):
    """(poses [frame][person], dims per person) of the walk's ground truth."""
    poses = load_ground_truth_poses(walk_folder / "ground_truth" / "poses.json", DEFAULT_SKELETON)
    dims = [load_dimensions(walk_folder / "ground_truth" / "dimensions.toml")]
    return poses, dims
