"""EasyMocap intri.yml + extri.yml: known values, rotation fallbacks, image sizes, errors."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.calibration import calibration_format, load_calibration, read_easymocap
from tracker_core.errors import CalibrationError

KNOWN = {
    "01": dict(K=[[1150.0, 0.0, 959.5], [0.0, 1152.5, 539.5], [0.0, 0.0, 1.0]], dist=[-0.05, 0.02, 0.0, 0.001, 0.0],
               rvec=[0.25, -1.1, 0.15], tvec=[0.3, 1.1, 4.2]),
    "02": dict(K=[[980.0, 0.0, 612.0], [0.0, 980.0, 356.0], [0.0, 0.0, 1.0]], dist=[0.0, 0.0, 0.0, 0.0, 0.0],
               rvec=[-0.4, 1.3, 0.2], tvec=[-0.6, 0.9, 3.8]),
}


def mat(key, rows, cols, values):
    data = ", ".join(repr(float(v)) for v in np.ravel(values))
    return f"{key}: !!opencv-matrix\r\n  rows: {rows}\r\n  cols: {cols}\r\n  dt: d\r\n  data: [{data}]\r\n"


def write_easymocap(folder, *, sizes=True, with_R=True, with_Rot=True):
    """EasyMocap's own writer output: CRLF lines, %YAML:1.0 header, quoted names."""
    folder.mkdir(parents=True, exist_ok=True)
    header = "%YAML:1.0\r\n---\r\n"
    names = 'names:\r\n  - "01"\r\n  - "02"\r\n'
    intri, extri = header + names, header + names
    for name, k in KNOWN.items():
        intri += mat(f"K_{name}", 3, 3, k["K"]) + mat(f"dist_{name}", 1, 5, k["dist"])
        if sizes:
            intri += f"H_{name}: 1080\r\nW_{name}: 1920\r\n"
        if with_R:
            extri += mat(f"R_{name}", 3, 1, k["rvec"])
        if with_Rot:
            extri += mat(f"Rot_{name}", 3, 3, Rotation.from_rotvec(k["rvec"]).as_matrix())
        extri += mat(f"T_{name}", 3, 1, k["tvec"])
    (folder / "intri.yml").write_text(intri, newline="")
    (folder / "extri.yml").write_text(extri, newline="")
    return folder


@pytest.mark.parametrize("with_R, with_Rot", [(True, True), (True, False), (False, True)])
def test_reads_known_cameras(tmp_path, with_R, with_Rot):
    folder = write_easymocap(tmp_path / "calibration", with_R=with_R, with_Rot=with_Rot)
    assert calibration_format(folder) == "easymocap"
    rig = load_calibration(folder)
    assert rig.names == ("01", "02")
    for cam in rig:
        k = KNOWN[cam.name]
        assert cam.size == (1920, 1080)
        np.testing.assert_array_equal(cam.K, k["K"])
        np.testing.assert_array_equal(cam.dist, k["dist"])
        np.testing.assert_allclose(cam.rvec, k["rvec"], atol=1e-12)
        np.testing.assert_array_equal(cam.translation, k["tvec"])
        R = Rotation.from_rotvec(k["rvec"]).as_matrix()
        np.testing.assert_allclose(cam.centre_in_world, -R.T @ k["tvec"], atol=1e-12)


def test_extri_path_finds_intri(tmp_path):
    folder = write_easymocap(tmp_path / "calib")
    assert calibration_format(folder / "extri.yml") == "easymocap"
    assert load_calibration(folder / "extri.yml").names == ("01", "02")


def test_missing_sizes_from_image_sizes_or_estimated(tmp_path, caplog):
    folder = write_easymocap(tmp_path / "calibration", sizes=False)
    rig = read_easymocap(folder / "intri.yml", image_sizes={"01": (1920, 1080), "02": (1224, 712)})
    assert rig["01"].size == (1920, 1080) and rig["02"].size == (1224, 712)
    with caplog.at_level(logging.WARNING, logger="tracker_core.calibration"):
        rig = read_easymocap(folder / "intri.yml", image_sizes={"01": (1920, 1080)})
    assert rig["02"].size == (2 * 612 + 1, 2 * 356 + 1)  # principal point at the centre
    assert "camera '02': image size unknown; estimated 1225x713" in caplog.text
    assert "'01'" not in caplog.text


def test_stored_size_kept_when_videos_differ(tmp_path, caplog):
    folder = write_easymocap(tmp_path / "calibration")
    with caplog.at_level(logging.WARNING, logger="tracker_core.calibration"):
        rig = load_calibration(folder, image_sizes={"01": (960, 540)})
    assert rig["01"].size == (1920, 1080)
    assert "calibrated for 1920x1080 but the images are 960x540" in caplog.text


def _edit(path, old, new):
    text = path.read_bytes().decode()  # keep EasyMocap's CRLF line ends
    assert old in text
    path.write_text(text.replace(old, new, 1), newline="")


def test_missing_extri(tmp_path):
    folder = write_easymocap(tmp_path / "calibration")
    (folder / "extri.yml").unlink()
    with pytest.raises(CalibrationError, match=r"calibration/extri\.yml: file not found, expected extri\.yml next to intri"):
        load_calibration(folder)


def test_extri_without_intri(tmp_path):
    folder = write_easymocap(tmp_path / "calibration")
    (folder / "intri.yml").unlink()
    with pytest.raises(CalibrationError, match=r"calibration/intri\.yml: file not found"):
        load_calibration(folder)


@pytest.mark.parametrize(
    "file, old, new, match",
    [
        ("intri.yml", "K_02: !!opencv-matrix", "K_2: !!opencv-matrix",
         r"intri\.yml: K_02: missing, expected a 3x3 camera matrix for camera '02'"),
        ("intri.yml", "cols: 5\r\n  dt: d\r\n  data: [-0.05, 0.02, 0.0, 0.001, 0.0]",
         "cols: 6\r\n  dt: d\r\n  data: [-0.05, 0.02, 0.0, 0.001, 0.0, 0.0]",
         r"intri\.yml: dist_01: 6 values, expected 0 to 5, 8, 12 or 14"),
        ("extri.yml", "T_02: !!opencv-matrix", "X_02: !!opencv-matrix", r"extri\.yml: T_02: missing"),
        ("extri.yml", '  - "02"\r\n', "", r"extri\.yml: names: lacks \['02'\], expected every camera of intri\.yml"),
        ("intri.yml", '  - "02"\r\n', '  - "01"\r\n', r"intri\.yml: names: duplicate camera names \['01'\]"),
        ("intri.yml", 'names:\r\n  - "01"\r\n  - "02"\r\n', "", r"intri\.yml: names: missing or empty"),
        ("intri.yml", "data: [980.0, 0.0, 612.0", "data: [.Nan, 0.0, 612.0", r"intri\.yml: K_02: contains NaN or inf"),
        ("extri.yml", "T_01: !!opencv-matrix\r\n  rows: 3", "T_01: !!opencv-matrix\r\n  rows: 3\r\n  rows: [", r"extri\.yml: not a valid OpenCV"),
    ],
)
def test_bad_input_names_file_and_field(tmp_path, file, old, new, match):
    folder = write_easymocap(tmp_path / "calibration", with_R=False)
    _edit(folder / file, old, new)
    with pytest.raises(CalibrationError, match=match):
        load_calibration(folder)


def test_missing_rotation(tmp_path):
    folder = write_easymocap(tmp_path / "calibration", with_R=False, with_Rot=False)
    with pytest.raises(CalibrationError, match=r"extri\.yml: R_01: missing, expected R_01 \(3x1\) or Rot_01 \(3x3\)"):
        load_calibration(folder)


def test_rot_that_is_not_a_rotation(tmp_path):
    folder = write_easymocap(tmp_path / "calibration", with_R=False)
    text = (folder / "extri.yml").read_bytes().decode()
    start = text.index("Rot_02")
    data_at = text.index("data: [", start) + len("data: [")
    end = text.index("]", data_at)
    (folder / "extri.yml").write_text(text[:data_at] + "2.0, 0, 0, 0, 1, 0, 0, 0, 1" + text[end:], newline="")
    with pytest.raises(CalibrationError, match=r"extri\.yml: Rot_02: 3x3 matrix is not a rotation, expected orthonormal"):
        load_calibration(folder)
