"""Pose2Sim Calib.toml: known values read from hand-written text, write/read round trip, errors."""

from __future__ import annotations

import os
import tomllib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.calibration import load_calibration, read_calib_toml, write_calib_toml
from tracker_core.errors import CalibrationError
from tracker_core.geometry import Camera, CameraRig

# Written by hand in Pose2Sim's own layout (Pose2Sim writes sizes as floats).
CALIB_TOML = """\
[cam_01]
name = "cam_01"
size = [ 1920.0, 1080.0]
matrix = [ [ 1500.0, 0.0, 959.5], [ 0.0, 1490.0, 539.5], [ 0.0, 0.0, 1.0]]
distortions = [ -0.1, 0.05, 0.001, -0.002]
rotation = [ 0.1, -0.2, 0.3]
translation = [ 0.5, -0.25, 3.0]
fisheye = false

[cam_02]
name = "cam_02"
size = [ 1280.0, 720.0]
matrix = [ [ 1000.0, 0.0, 640.25], [ 0.0, 1001.5, 360.75], [ 0.0, 0.0, 1.0]]
distortions = [ 0.01, 0.0, 0.0, 0.0]
rotation = [ 1.2, 0.4, -0.7]
translation = [ -1.0, 0.2, 4.5]
fisheye = false

[metadata]
adjusted = false
error = 0.0
"""

KNOWN = {
    "cam_01": dict(size=(1920, 1080), K=[[1500.0, 0, 959.5], [0, 1490.0, 539.5], [0, 0, 1]],
                   dist=[-0.1, 0.05, 0.001, -0.002], rvec=[0.1, -0.2, 0.3], tvec=[0.5, -0.25, 3.0]),
    "cam_02": dict(size=(1280, 720), K=[[1000.0, 0, 640.25], [0, 1001.5, 360.75], [0, 0, 1]],
                   dist=[0.01, 0.0, 0.0, 0.0], rvec=[1.2, 0.4, -0.7], tvec=[-1.0, 0.2, 4.5]),
}


def write(tmp_path, text, name="Calib.toml"):
    folder = tmp_path / "calibration"
    folder.mkdir(exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def test_reads_known_cameras(tmp_path):
    rig = read_calib_toml(write(tmp_path, CALIB_TOML))
    assert rig.names == ("cam_01", "cam_02")
    for cam in rig:
        k = KNOWN[cam.name]
        assert cam.size == k["size"]
        np.testing.assert_array_equal(cam.K, k["K"])
        np.testing.assert_array_equal(cam.dist, k["dist"])
        np.testing.assert_allclose(cam.rvec, k["rvec"], atol=1e-12)
        np.testing.assert_array_equal(cam.translation, k["tvec"])
        R = Rotation.from_rotvec(k["rvec"]).as_matrix()  # independent Rodrigues
        np.testing.assert_allclose(cam.rotation, R, atol=1e-12)
        np.testing.assert_allclose(cam.centre_in_world, -R.T @ k["tvec"], atol=1e-12)
        assert not cam.fisheye


def test_load_calibration_finds_calib_toml_in_folder_and_keeps_metres(tmp_path, caplog):
    path = write(tmp_path, CALIB_TOML)
    with caplog.at_level("INFO", logger="tracker_core.calibration"):
        rig = load_calibration(path.parent)
    np.testing.assert_array_equal(rig["cam_02"].translation, KNOWN["cam_02"]["tvec"])
    assert "converting to metres" not in caplog.text


def test_fisheye_camera(tmp_path):
    text = CALIB_TOML.replace("distortions = [ -0.1, 0.05, 0.001, -0.002]\nrotation = [ 0.1, -0.2, 0.3]\n"
                              "translation = [ 0.5, -0.25, 3.0]\nfisheye = false",
                              "distortions = [ 0.1, 0.02, 0.003, 0.0004]\nrotation = [ 0.1, -0.2, 0.3]\n"
                              "translation = [ 0.5, -0.25, 3.0]\nfisheye = true")
    cam = read_calib_toml(write(tmp_path, text))["cam_01"]
    assert cam.fisheye
    np.testing.assert_array_equal(cam.dist, [0.1, 0.02, 0.003, 0.0004])


def _rig() -> CameraRig:
    rng = np.random.default_rng(7)
    cams = []
    for i, (w, h) in enumerate([(640, 480), (1920, 1080), (800, 600)]):
        K = np.array([[rng.uniform(400, 1600), 0.3 * i, w / 2 + rng.normal()], [0, rng.uniform(400, 1600), h / 2], [0, 0, 1]])
        dist = rng.normal(scale=0.01, size=(4, 5, 8)[i])
        cams.append(Camera.from_rvec_tvec(f"cam{i:02d}", w, h, K, dist, rng.normal(size=3), rng.normal(size=3) * 2,
                                          fisheye=False))
    cams.append(Camera.from_rvec_tvec("fish", 1280, 960, cams[0].K, [0.1, -0.01, 0.001, 0.0], [0.2, 0.1, 0.0],
                                      [0.0, 0.0, 2.0], fisheye=True))
    return CameraRig(tuple(cams))


def test_write_then_read_round_trips(tmp_path):
    rig = _rig()
    path = write_calib_toml(tmp_path / "Calib.toml", rig)
    back = read_calib_toml(path)
    assert back.names == rig.names
    for a, b in zip(rig, back):
        assert (a.size, a.fisheye) == (b.size, b.fisheye)
        np.testing.assert_array_equal(a.K, b.K)
        np.testing.assert_array_equal(a.dist, b.dist)
        np.testing.assert_array_equal(a.translation, b.translation)
        # the rotation is stored once as a matrix, so rvec -> matrix -> rvec costs one ulp
        np.testing.assert_allclose(a.rvec, b.rvec, rtol=0, atol=1e-15)
        np.testing.assert_allclose(a.camera_from_world, b.camera_from_world, rtol=0, atol=1e-15)
    doc = tomllib.loads(path.read_text())
    for cam in rig:  # the text itself holds every float exactly (repr precision)
        assert doc[cam.name]["rotation"] == cam.rvec.tolist()
        assert doc[cam.name]["matrix"] == cam.K.tolist()
        assert doc[cam.name]["translation"] == cam.translation.tolist()
    assert doc["metadata"] == {"adjusted": False, "error": 0.0}
    assert doc["cam01"]["size"] == [1920, 1080] and doc["fish"]["fisheye"] is True


def test_write_replaces_atomically_and_leaves_no_temp_file(tmp_path):
    path = tmp_path / "Calib.toml"
    path.write_text("old")
    write_calib_toml(path, _rig())
    assert read_calib_toml(path).names == _rig().names
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Calib.toml"]


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "Calib.toml"
    path.write_text(CALIB_TOML)

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(CalibrationError, match=r"Calib\.toml: cannot write \(disk full\)"):
        write_calib_toml(path, _rig())
    assert path.read_text() == CALIB_TOML
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Calib.toml"]


def test_write_rejects_empty_rig(tmp_path):
    with pytest.raises(CalibrationError, match=r"Calib\.toml: nothing to write"):
        write_calib_toml(tmp_path / "Calib.toml", CameraRig(()))


@pytest.mark.parametrize(
    "old, new, match",
    [
        ("[ 0.0, 1001.5, 360.75], [ 0.0, 0.0, 1.0]]", "[ 0.0, 1001.5, 360.75, 0.0], [ 0.0, 0.0, 1.0, 0.0]]",
         r"calibration/Calib\.toml: cam_02\.matrix: not a numeric array"),
        ("matrix = [ [ 1000.0, 0.0, 640.25], [ 0.0, 1001.5, 360.75], [ 0.0, 0.0, 1.0]]",
         "matrix = [ [ 1000.0, 0.0, 640.25, 0.0], [ 0.0, 1001.5, 360.75, 0.0], [ 0.0, 0.0, 1.0, 0.0]]",
         r"calibration/Calib\.toml: cam_02\.matrix: shape \(3, 4\), expected \(3, 3\)"),
        ("translation = [ 0.5, -0.25, 3.0]", "translation = [ 0.5, nan, 3.0]",
         r"Calib\.toml: cam_01\.translation: contains NaN or inf, expected finite numbers"),
        ("rotation = [ 1.2, 0.4, -0.7]", "rotation = [ 1.2, inf, -0.7]", r"Calib\.toml: cam_02\.rotation: contains NaN"),
        ("rotation = [ 0.1, -0.2, 0.3]\n", "", r"Calib\.toml: cam_01\.rotation: missing, expected a 'rotation' entry"),
        ('name = "cam_02"\n', "", r"Calib\.toml: cam_02\.name: missing"),
        ("distortions = [ 0.01, 0.0, 0.0, 0.0]", "distortions = [ 0.01, 0.0, 0.0, 0.0, 0.0, 0.0]",
         r"Calib\.toml: cam_02\.distortions: 6 values, expected 0 to 5, 8, 12 or 14"),
        ("size = [ 1280.0, 720.0]", "size = [ 1280.0, 0.0]", r"Calib\.toml: cam_02\.size: \[1280\.0, 0\.0\], expected two"),
        ("size = [ 1280.0, 720.0]", "size = [ 1280.0]", r"Calib\.toml: cam_02\.size: 1 values, expected \[width, height\]"),
        ("translation = [ -1.0, 0.2, 4.5]", "translation = [ -1.0, 0.2]", r"Calib\.toml: cam_02\.translation: shape \(2,\)"),
        ('name = "cam_02"', 'name = "cam_01"', r"Calib\.toml: name: duplicate camera names \['cam_01'\], expected unique"),
        ("[ 0.0, 0.0, 1.0]]\ndistortions = [ -0.1", "[ 0.0, 0.0, 2.0]]\ndistortions = [ -0.1",
         r"Calib\.toml: cam_01\.matrix: .* is not an intrinsic matrix"),
        ("[cam_02]", "[cam_02", r"Calib\.toml: not valid TOML"),
        ("fisheye = false\n\n[metadata]", 'fisheye = "no"\n\n[metadata]', r"Calib\.toml: cam_02\.fisheye: 'no', expected true"),
    ],
)
def test_bad_input_names_file_and_field(tmp_path, old, new, match):
    assert old in CALIB_TOML
    path = write(tmp_path, CALIB_TOML.replace(old, new, 1))
    with pytest.raises(CalibrationError, match=match):
        load_calibration(path)


def test_fisheye_with_five_coefficients_is_an_error(tmp_path):
    text = CALIB_TOML.replace("[ -0.1, 0.05, 0.001, -0.002]", "[ -0.1, 0.05, 0.001, -0.002, 0.0]")
    text = text.replace("fisheye = false", "fisheye = true", 1)
    with pytest.raises(CalibrationError, match=r"Calib\.toml: cam_01\.distortions: 5 values for a fisheye camera, expected 4"):
        load_calibration(write(tmp_path, text))


def test_file_without_camera_tables(tmp_path):
    path = write(tmp_path, "[metadata]\nadjusted = false\nerror = 0.0\n")
    with pytest.raises(CalibrationError, match=r"Calib\.toml: no camera tables"):
        read_calib_toml(path)
