"""format_inspect: the values `fieldtrack inspect` prints, in an aligned table."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tracker_core.recording import format_inspect, load_recording
from tracker_core.recording.summary import format_table


def test_known_values(tmp_path, footage):
    """Camera k stands at (k, -3, 1.5) m with f = 50 px (see conftest.calib_toml_text)."""
    root = footage.make_recording(tmp_path / "walk", cameras=("cam1", "cam2", "cam3"), n_frames=20)
    (root / "background").mkdir()
    footage.write_video(root / "background" / "cam2.avi", 4)
    text = format_inspect(load_recording(root))
    rows = {line.split()[0]: line.split() for line in text.splitlines() if line.startswith("cam")}
    assert rows["cam1"] == ["cam1", "64x48", "50.0", "50.0", "+0.000", "-3.000", "+1.500", "20", "-"]
    assert rows["cam3"][4:7] == ["+2.000", "-3.000", "+1.500"]
    assert rows["cam2"][-1] == "background/cam2.avi"
    facts = dict(re.split(r"\s{2,}", line, maxsplit=1) for line in text.splitlines()
                 if line and not line.startswith(("cam", "-")) and "  " in line and "size px" not in line)
    assert facts["recording"] == "walk"
    assert facts["fps"] == "25 (from videos)"
    assert facts["persons"] == "1"
    assert facts["frames"] == "20 (0.80 s)"
    assert facts["backgrounds"] == "1 of 3 cameras"
    assert facts["ground truth"] == "none"


def test_table_is_aligned(tmp_path, footage):
    root = footage.make_recording(tmp_path / "r", cameras=("c1", "camera_with_long_name"), n_frames=5)
    lines = format_inspect(load_recording(root)).splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("camera "))
    table = lines[header:header + 4]
    frames_end = table[0].index("frames") + len("frames")
    for line in table[2:]:
        assert line[frames_end - 1] == "5" and line[frames_end] == " "  # right-aligned under "frames"
    assert set(table[1]) <= {"-", " "}


def test_format_table_alignment():
    lines = format_table(["a", "num"], [["xyz", "1"], ["q", "123"]], right=[False, True])
    assert lines == ["a    num", "---  ---", "xyz    1", "q    123"]


def test_fps_and_persons_from_recording_toml(tmp_path, footage):
    root = footage.make_recording(tmp_path / "r", cameras=("c1",), n_frames=5)
    (root / "recording.toml").write_text('fps = 25.2\npersons = 3\nname = "trio"\nup_axis = "z"\n')
    (root / "ground_truth").mkdir()
    for k in (1, 2, 3):
        (root / "ground_truth" / f"joints_P{k}.trc").write_text("x")
    text = format_inspect(load_recording(root))
    assert "fps           25.2 (from recording.toml)" in text
    assert "persons       3" in text
    assert "recording     trio" in text
    assert "up axis       z" in text
    assert "ground truth  ground_truth/joints_P1.trc, ground_truth/joints_P2.trc, ground_truth/joints_P3.trc" in text


@pytest.mark.slow
def test_uu_sitting(uu_sitting):
    rec = load_recording(uu_sitting)
    text = format_inspect(rec)
    for cam in rec.rig:
        row = next(line for line in text.splitlines() if line.startswith(cam.name + " "))
        assert "644x486" in row and row.split()[7] == "426"
        np.testing.assert_allclose([float(v) for v in row.split()[2:4]], [cam.fx, cam.fy], atol=0.05)
    assert "fps           50 (from videos)" in text
    assert "backgrounds   4 of 4 cameras" in text
    rec.close()
