"""Tests of the BVH parser and the hierarchy's forward kinematics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.synth.bvh import (
    bvh_end_site_positions,
    bvh_joint_positions,
    bvh_world_transforms,
    load_bvh,
    parse_bvh,
)

CMU = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "cmu-mocap"

# Root -> A (1 unit along x) -> B (2 units along y) -> end site (3 units along z).
TINY = """HIERARCHY
ROOT Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT A
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT B
    {
      OFFSET 0 2 0
      CHANNELS 3 Xrotation Zrotation Yrotation
      End Site
      {
        OFFSET 0 0 3
      }
    }
  }
}
MOTION
Frames: 4
Frame Time: 0.1
0 0 0 0 0 0 0 0 0 0 0 0
10 0 0 90 0 0 0 0 0 0 0 0
0 0 0 0 0 0 90 0 90 0 0 0
0 0 0 0 0 0 0 0 0 90 90 0
"""


def test_tiny_parses_structure() -> None:
    bvh = parse_bvh(TINY, "tiny.bvh")
    assert bvh.names == ("Root", "A", "B")
    assert bvh.parents == (-1, 0, 1)
    np.testing.assert_array_equal(bvh.offsets, [[0, 0, 0], [1, 0, 0], [0, 2, 0]])
    assert bvh.channels[2] == ("Xrotation", "Zrotation", "Yrotation")
    assert bvh.channel_starts == (0, 6, 9)
    assert bvh.motion.shape == (4, 12)
    assert bvh.n_frames == 4 and bvh.fps == pytest.approx(10.0)
    assert len(bvh.end_sites) == 1 and bvh.end_sites[0][0] == 2


def test_tiny_rest_positions_are_summed_offsets() -> None:
    pos = bvh_joint_positions(parse_bvh(TINY), frames=[0])
    np.testing.assert_allclose(pos[0], [[0, 0, 0], [1, 0, 0], [1, 2, 0]], atol=1e-12)


def test_root_translation_and_90_degree_yaw() -> None:
    # Root moved to x = 10 and turned +90 deg about Z: x -> y, y -> -x.
    pos = bvh_joint_positions(parse_bvh(TINY), frames=[1])[0]
    np.testing.assert_allclose(pos, [[10, 0, 0], [10, 1, 0], [8, 1, 0]], atol=1e-12)
    end = bvh_end_site_positions(parse_bvh(TINY), frames=[1])[0, 0]
    np.testing.assert_allclose(end, [8, 1, 3], atol=1e-12)


def test_channel_order_zyx_applies_x_first() -> None:
    # A: Z = 90, X = 90 in order Z Y X -> R = Rz @ Rx. B's offset (0, 2, 0): Rx -> (0, 0, 2),
    # Rz leaves it. The end site (0, 0, 3) in B = A frame: Rx -> (0, -3, 0), Rz -> (3, 0, 0).
    bvh = parse_bvh(TINY)
    pos = bvh_joint_positions(bvh, frames=[2])[0]
    np.testing.assert_allclose(pos[2], [1, 0, 2], atol=1e-12)
    np.testing.assert_allclose(bvh_end_site_positions(bvh, frames=[2])[0, 0], [4, 0, 2], atol=1e-12)


def test_channel_order_xzy_applies_y_first() -> None:
    # B: X = 90, Z = 90 in order X Z Y -> R = Rx @ Rz. End (0, 0, 3): Rz leaves it, Rx -> (0, -3, 0).
    # With the opposite order (Rz @ Rx) it would land at (3, 0, 0) instead.
    end = bvh_end_site_positions(parse_bvh(TINY), frames=[3])[0, 0]
    np.testing.assert_allclose(end, [1, 2 - 3, 0], atol=1e-12)


def test_world_transforms_are_rigid() -> None:
    world = bvh_world_transforms(parse_bvh(TINY))
    r = world[..., :3, :3]
    np.testing.assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0)


# Lines of TINY: 8 = A's OFFSET, 9 = A's CHANNELS, 23 = "Frame Time", 25 = frame 1, 27 = last.
@pytest.mark.parametrize(
    ("edit", "line", "words"),
    [
        (lambda t: t.replace("OFFSET 1 0 0", "OFFSET 1 zero 0"), 8, "number"),
        (lambda t: t.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"), 9, "unknown channel"),
        (lambda t: t.replace("10 0 0 90 0 0 0 0 0 0 0 0", "10 0 0 90 0 0 0 0 0 0 0"), 25, "11 values"),
        (lambda t: t.replace("Frames: 4", "Frames: 5"), 27, "4 frame lines"),
        (lambda t: t.replace("Frame Time: 0.1", "Frame Time 0.1"), 23, "Frame Time"),
        (lambda t: t.replace("MOTION", "MOTIONS"), 27, "MOTION"),
        (lambda t: t.replace("  JOINT A", "  JIONT A"), 6, "JIONT"),
    ],
)
def test_malformed_file_names_file_and_line(tmp_path: Path, edit, line: int, words: str) -> None:
    path = tmp_path / "bad.bvh"
    path.write_text(edit(TINY))
    with pytest.raises(InputError, match=words) as info:
        load_bvh(path)
    assert str(path) in str(info.value)
    assert f"line {line}" in str(info.value) or f"lines {line}" in str(info.value)


def test_missing_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="nope.bvh.*cannot be read"):
        load_bvh(tmp_path / "nope.bvh")


@pytest.mark.skipif(not CMU.is_dir(), reason="shared CMU mocap data (../shared/data/cmu-mocap) absent")
def test_cmu_131_01_parses() -> None:
    bvh = load_bvh(CMU / "131_01.bvh")
    assert bvh.n_joints == 31
    assert bvh.n_frames == 994
    assert bvh.fps == pytest.approx(120.0, rel=1e-4)
    assert bvh.channels[0][:3] == ("Xposition", "Yposition", "Zposition")
    assert bvh.channels[bvh.index("LeftShoulder")] == ("Zrotation", "Xrotation", "Yrotation")
    pos = bvh_joint_positions(bvh)
    assert pos.shape == (994, 31, 3) and np.all(np.isfinite(pos))
    # Y is up: the head is above the hips is above the ankles in every frame.
    y = pos[..., 1]
    assert np.all(y[:, bvh.index("Head")] > y[:, bvh.index("Hips")])
    assert np.all(y[:, bvh.index("Hips")] > y[:, bvh.index("LeftAnkle")])
    # Bone lengths are constant under FK: femur = |offset of LeftKnee|.
    femur = np.linalg.norm(pos[:, bvh.index("LeftKnee")] - pos[:, bvh.index("LeftHip")], axis=1)
    np.testing.assert_allclose(femur, np.linalg.norm(bvh.offsets[bvh.index("LeftKnee")]), rtol=1e-9)
