"""TRC files: Pose2Sim's header literally, the Y-up axis swap, round trips and errors."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.errors import BodyModelError
from tracker_core.io.trc import read_trc, trc_paths_for_persons, write_trc

POSE2SIM_FILE = (  # as Pose2Sim's make_trc writes it: no blank line, three tabs after names
    "PathFileType\t4\t(X/Y/Z)\tdemo_0-2.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
    "\tOrigNumFrames\n"
    "60\t60\t2\t2\tm\t60\t0\t2\n"
    "Frame#\tTime\tHip\t\t\tRKnee\t\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "1\t0.016666666666666666\t0.1\t0.9\t0.2\t0.15\t0.5\t0.25\n"
    "2\t0.03333333333333333\t0.11\t0.91\t0.21\t0.16\t0.51\t0.26\n"
)


def test_header_is_pose2sims_literally(tmp_path):
    path = tmp_path / "joints.trc"
    pos = np.zeros((2, 2, 3))
    write_trc(path, ["Hip", "RKnee"], pos, 30)
    lines = path.read_text().split("\n")
    assert lines[0] == "PathFileType\t4\t(X/Y/Z)\tjoints.trc"
    assert lines[1] == ("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate"
                        "\tOrigDataStartFrame\tOrigNumFrames")
    assert lines[2] == "30\t30\t2\t2\tm\t30\t1\t2"
    assert lines[3] == "Frame#\tTime\tHip\t\t\tRKnee\t\t"
    assert lines[4] == "\t\tX1\tY1\tZ1\tX2\tY2\tZ2"
    assert lines[5] == ""
    assert lines[6].split("\t")[:2] == ["1", "0.033333"]
    assert lines[-1] == "" and len(lines) == 9


def test_axis_mapping_world_to_trc(tmp_path):
    path = tmp_path / "one.trc"
    write_trc(path, ["M"], np.array([[[1.0, 2.0, 3.0]]]), 25.0)
    row = path.read_text().splitlines()[6].split("\t")
    assert [float(v) for v in row[2:]] == [2.0, 3.0, 1.0]  # X = y, Y = z, Z = x
    np.testing.assert_allclose(read_trc(path).positions_in_world, [[[1.0, 2.0, 3.0]]])


def test_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    pos = rng.uniform(-3, 3, size=(40, 15, 3))
    names = [f"m{i}" for i in range(15)]
    path = tmp_path / "joints.trc"
    write_trc(path, names, pos, 29.97, start_frame=5)
    data = read_trc(path)
    assert data.marker_names == tuple(names)
    assert data.fps == 29.97
    np.testing.assert_array_equal(data.frame_numbers, np.arange(5, 45))
    np.testing.assert_allclose(data.times, np.arange(5, 45) / 29.97, atol=1e-6)
    np.testing.assert_allclose(data.positions_in_world, pos, atol=1e-6)
    assert [p.name for p in tmp_path.iterdir()] == ["joints.trc"]  # atomic: no temp left


def test_reads_a_pose2sim_file(tmp_path):
    path = tmp_path / "demo_0-2.trc"
    path.write_text(POSE2SIM_FILE)
    data = read_trc(path)
    assert data.marker_names == ("Hip", "RKnee") and data.fps == 60.0
    np.testing.assert_array_equal(data.frame_numbers, [1, 2])
    np.testing.assert_allclose(data.positions_in_world[0], [[0.2, 0.1, 0.9], [0.25, 0.15, 0.5]])


def test_units_and_empty_cells(tmp_path):
    path = tmp_path / "mm.trc"
    text = POSE2SIM_FILE.replace("\tm\t", "\tmm\t").replace("0.15\t0.5\t0.25", "\t\t")
    path.write_text(text.replace("\r\n", "\n"))
    data = read_trc(path)
    np.testing.assert_allclose(data.positions_in_world[0, 0], [0.0002, 0.0001, 0.0009])
    assert np.isnan(data.positions_in_world[0, 1]).all()
    assert not np.isnan(data.positions_in_world[1]).any()


def test_nan_is_refused_naming_frame_and_marker(tmp_path):
    pos = np.zeros((3, 2, 3))
    pos[2, 1, 0] = np.nan
    path = tmp_path / "bad.trc"
    with pytest.raises(BodyModelError, match="frame 3, marker B: position"):
        write_trc(path, ["A", "B"], pos, 30)
    assert not path.exists()


@pytest.mark.parametrize("names, shape, fps, match", [
    (["A"], (2, 2, 3), 30, "positions_in_world: shape"),
    (["A\tB"], (2, 1, 3), 30, "marker_names"),
    ([""], (2, 1, 3), 30, "marker_names"),
    (["A"], (2, 1, 3), 0, "fps"),
])
def test_write_rejects_bad_arguments(tmp_path, names, shape, fps, match):
    with pytest.raises(BodyModelError, match=match):
        write_trc(tmp_path / "x.trc", names, np.zeros(shape), fps)


@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace("PathFileType", "Path"), "line 1"),
    (lambda t: t.replace("60\t60\t2\t2", "60\t60\t2\t3"), "line 4, marker names: 2 names"),
    (lambda t: t.replace("60\t60\t2\t2", "60\t60\t3\t2"), "NumFrames: 3 but 2 data rows"),
    (lambda t: t.replace("\tm\t", "\tinch\t"), "Units"),
    (lambda t: t.replace("60\t60", "fast\t60"), "line 3, DataRate"),
    (lambda t: t.replace("0.16\t0.51", "0.16\tabc"), r"line 7, Y2 \(RKnee\): 'abc'"),
    (lambda t: t.replace("\t0.26\n", "\n"), "line 7: 7 columns"),
    (lambda t: t.replace("\t0.26\n", "\t0.26\t9\n"), "line 7: 9 columns"),
    (lambda t: t.replace("2\t0.0333", "two\t0.0333"), "line 7, Frame#"),
    (lambda t: "\n".join(t.splitlines()[:3]), "3 lines"),
])
def test_malformed_files_name_file_line_and_field(tmp_path, edit, match):
    path = tmp_path / "bad.trc"
    path.write_text(edit(POSE2SIM_FILE))
    with pytest.raises(BodyModelError, match=match) as err:
        read_trc(path)
    assert str(err.value).startswith(str(path))


def test_paths_for_persons(tmp_path):
    assert trc_paths_for_persons(tmp_path, 1) == (tmp_path / "joints.trc",)
    assert trc_paths_for_persons(tmp_path, 3, stem="pose") == tuple(
        tmp_path / f"pose_P{i}.trc" for i in (1, 2, 3))
    with pytest.raises(BodyModelError, match="n_persons"):
        trc_paths_for_persons(tmp_path, 0)
