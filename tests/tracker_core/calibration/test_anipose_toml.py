"""anipose / FreeMoCap calibration.toml: known values, millimetre detection, ordering, errors."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.calibration import calibration_format, load_calibration, read_anipose_toml
from tracker_core.errors import CalibrationError

# aniposelib's CameraGroup.dump layout; translations in millimetres (board square size in mm).
CALIBRATION_TOML = """\
[cam_0]
name = "A"
size = [ 1280, 1024,]
matrix = [ [ 1200.5, 0.0, 639.5,], [ 0.0, 1201.25, 511.5,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.2, 0.1, 0.0005, -0.0003, -0.02,]
rotation = [ 0.3, -0.6, 0.05,]
translation = [ 150.0, -420.0, 2900.0,]

[cam_1]
name = "B"
size = [ 1280, 1024,]
matrix = [ [ 1100.0, 0.0, 640.0,], [ 0.0, 1100.0, 512.0,], [ 0.0, 0.0, 1.0,],]
distortions = [ -0.15,]
rotation = [ -0.2, 0.9, -0.1,]
translation = [ -800.0, 250.0, 3600.0,]

[metadata]
adjusted = true
error = 0.43
"""


def write(tmp_path, text, name="calibration.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_reads_known_cameras_as_stored(tmp_path):
    rig = read_anipose_toml(write(tmp_path, CALIBRATION_TOML))
    assert rig.names == ("A", "B")
    a, b = rig
    assert a.size == b.size == (1280, 1024)
    np.testing.assert_array_equal(a.K, [[1200.5, 0, 639.5], [0, 1201.25, 511.5], [0, 0, 1]])
    np.testing.assert_array_equal(a.dist, [-0.2, 0.1, 0.0005, -0.0003, -0.02])
    np.testing.assert_array_equal(b.dist, [-0.15, 0.0, 0.0, 0.0])  # one value, zero-padded (exact)
    np.testing.assert_allclose(a.rotation, Rotation.from_rotvec([0.3, -0.6, 0.05]).as_matrix(), atol=1e-12)
    np.testing.assert_array_equal(a.translation, [150.0, -420.0, 2900.0])  # the reader keeps file units


def test_millimetres_detected_converted_and_logged(tmp_path, caplog):
    path = write(tmp_path, CALIBRATION_TOML)
    with caplog.at_level(logging.INFO, logger="tracker_core.calibration"):
        rig = load_calibration(path)
    np.testing.assert_allclose(rig["A"].translation, [0.150, -0.420, 2.900], rtol=1e-15)
    np.testing.assert_allclose(rig["B"].translation, [-0.800, 0.250, 3.600], rtol=1e-15)
    R = Rotation.from_rotvec([-0.2, 0.9, -0.1]).as_matrix()
    np.testing.assert_allclose(rig["B"].centre_in_world, -R.T @ np.array([-0.8, 0.25, 3.6]), atol=1e-12)
    np.testing.assert_array_equal(rig["B"].K, [[1100.0, 0, 640], [0, 1100, 512], [0, 0, 1]])  # pixels untouched
    records = [r for r in caplog.records if r.name == "tracker_core.calibration" and "as millimetres and converting to metres" in r.message]
    assert len(records) == 1 and records[0].levelno == logging.INFO
    assert "calibration.toml" in records[0].message


def test_forced_units(tmp_path, caplog):
    path = write(tmp_path, CALIBRATION_TOML)
    as_m = load_calibration(path, units="m")
    np.testing.assert_array_equal(as_m["A"].translation, [150.0, -420.0, 2900.0])
    metres = CALIBRATION_TOML.replace("[ 150.0, -420.0, 2900.0,]", "[ 0.15, -0.42, 2.9,]").replace(
        "[ -800.0, 250.0, 3600.0,]", "[ -0.8, 0.25, 3.6,]")
    write(tmp_path, metres)
    assert load_calibration(path)["A"].translation[2] == 2.9  # auto: metres stay metres
    with caplog.at_level(logging.INFO, logger="tracker_core.calibration"):
        tiny = load_calibration(path, units="mm")  # e.g. a tabletop rig stored in mm
    np.testing.assert_allclose(tiny["A"].translation, [0.00015, -0.00042, 0.0029], rtol=1e-15)
    assert "units='mm'" in caplog.text
    with pytest.raises(CalibrationError, match=r"calibration\.toml: units: 'cm', expected 'auto', 'm' or 'mm'"):
        load_calibration(path, units="cm")


def test_tables_in_index_order_and_rig_sorted_by_name(tmp_path):
    blocks = CALIBRATION_TOML.split("[metadata]")[0].split("\n\n")
    cam0, cam1 = blocks[0], blocks[1]
    tables = []
    for i in range(11):  # cam_0 .. cam_10, names c0 .. c10
        src = cam0 if i % 2 == 0 else cam1
        tables.append(src.replace("[cam_0]", f"[cam_{i}]").replace("[cam_1]", f"[cam_{i}]")
                      .replace('name = "A"', f'name = "c{i}"').replace('name = "B"', f'name = "c{i}"'))
    path = write(tmp_path, "\n\n".join(reversed(tables)) + "\n")
    assert read_anipose_toml(path).names == tuple(f"c{i}" for i in range(11))
    assert load_calibration(path).names == tuple(f"c{i}" for i in range(11))  # c2 before c10
    assert calibration_format(write(tmp_path, path.read_text(), name="rig.toml")) == "anipose"


def test_fisheye_flag_is_optional(tmp_path):
    text = CALIBRATION_TOML.replace("distortions = [ -0.15,]", "distortions = [ 0.05, -0.01, 0.002, 0.0,]\nfisheye = true")
    rig = read_anipose_toml(write(tmp_path, text))
    assert not rig["A"].fisheye and rig["B"].fisheye
    np.testing.assert_array_equal(rig["B"].dist, [0.05, -0.01, 0.002, 0.0])


def test_without_cam_tables(tmp_path):
    path = write(tmp_path, '[metadata]\nadjusted = false\n\n[camera_A]\nname = "A"\n')
    with pytest.raises(CalibrationError, match=r"calibration\.toml: no \[cam_N\] tables, expected anipose's"):
        read_anipose_toml(path)


@pytest.mark.parametrize(
    "old, new, match",
    [
        ("distortions = [ -0.15,]", "distortions = [ -0.15, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,]",
         r"calibration\.toml: cam_1\.distortions: 7 values, expected 0 to 5, 8, 12 or 14"),
        ("matrix = [ [ 1100.0, 0.0, 640.0,], [ 0.0, 1100.0, 512.0,], [ 0.0, 0.0, 1.0,],]",
         "matrix = [ [ 1100.0, 0.0, 640.0,], [ 0.0, 1100.0, 512.0,],]",
         r"calibration\.toml: cam_1\.matrix: shape \(2, 3\), expected \(3, 3\)"),
        ('size = [ 1280, 1024,]\nmatrix = [ [ 1100.0', 'matrix = [ [ 1100.0',
         r"calibration\.toml: cam_1\.size: missing"),
        ("translation = [ 150.0, -420.0, 2900.0,]", 'translation = "far away"',
         r"calibration\.toml: cam_0\.translation: not numbers \('far away'\), expected 3 numbers"),
        ('name = "B"', 'name = "A"', r"calibration\.toml: name: duplicate camera names \['A'\]"),
    ],
)
def test_bad_input_names_file_and_field(tmp_path, old, new, match):
    assert old in CALIBRATION_TOML
    with pytest.raises(CalibrationError, match=match):
        load_calibration(write(tmp_path, CALIBRATION_TOML.replace(old, new, 1)))
