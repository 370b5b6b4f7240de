"""Format detection, folder search order, read-only loading and the up-axis option of load_calibration."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.calibration import calibration_format, load_calibration
from tracker_core.errors import CalibrationError

K = [[900.0, 0.0, 399.5], [0.0, 900.0, 299.5], [0.0, 0.0, 1.0]]
# Two cameras 1.4-1.6 m above the floor looking at the origin region (world Z up).
R1 = Rotation.from_euler("xyz", [-110.0, 0.0, 20.0], degrees=True).as_matrix()
R2 = Rotation.from_euler("xyz", [-105.0, 0.0, -35.0], degrees=True).as_matrix()
C1, C2 = np.array([-1.2, -3.0, 1.4]), np.array([2.0, -3.2, 1.6])


def toml_table(key, name, R, centre):
    rvec = Rotation.from_matrix(R).as_rotvec()
    t = -R @ centre
    fmt = lambda v: "[" + ", ".join(repr(float(x)) for x in v) + "]"  # noqa: E731
    return (f'[{key}]\nname = "{name}"\nsize = [800, 600]\nmatrix = [{", ".join(fmt(r) for r in K)}]\n'
            f"distortions = [0.0, 0.0, 0.0, 0.0]\nrotation = {fmt(rvec)}\ntranslation = {fmt(t)}\nfisheye = false\n\n")


def calib_text(R_a=R1, R_b=R2, c_a=C1, c_b=C2):
    return (toml_table("cam_01", "cam_01", R_a, c_a) + toml_table("cam_02", "cam_02", R_b, c_b)
            + "[metadata]\nadjusted = false\nerror = 0.0\n")


XML = """<?xml version="1.0"?>
<opencv_storage>
<CameraMatrix type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>
  <data>900. 0. 399.5 0. 900. 299.5 0. 0. 1.</data></CameraMatrix>
<RotationValues type_id="opencv-matrix"><rows>3</rows><cols>1</cols><dt>d</dt><data>1.5 0. 0.</data></RotationValues>
<TranslationValues type_id="opencv-matrix"><rows>3</rows><cols>1</cols><dt>d</dt><data>0. 0. 3.</data></TranslationValues>
</opencv_storage>
"""

INTRI = ('names:\n  - "a"\nK_a: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [900, 0, 399.5, 0, 900, 299.5, 0, 0, 1]\n'
         "dist_a: !!opencv-matrix\n  rows: 1\n  cols: 5\n  dt: d\n  data: [0, 0, 0, 0, 0]\n")
EXTRI = ('names:\n  - "a"\nR_a: !!opencv-matrix\n  rows: 3\n  cols: 1\n  dt: d\n  data: [1.5, 0, 0]\n'
         "T_a: !!opencv-matrix\n  rows: 3\n  cols: 1\n  dt: d\n  data: [0, 0, 3]\n")


BOARD = '<?xml version="1.0"?>\n<opencv_storage><CheckerBoardWidth>8</CheckerBoardWidth></opencv_storage>\n'


def make(folder, files):
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


@pytest.mark.parametrize(
    "files, fmt, names",
    [
        ({"Calib.toml": calib_text()}, "pose2sim", ("cam_01", "cam_02")),
        ({"Calib_scene.toml": calib_text()}, "pose2sim", ("cam_01", "cam_02")),
        ({"calibration.toml": calib_text().replace("cam_01]", "cam_0]").replace("cam_02]", "cam_1]")}, "anipose",
         ("cam_01", "cam_02")),
        ({"intri.yml": INTRI, "extri.yml": EXTRI}, "easymocap", ("a",)),
        ({"cam1.xml": XML, "cam2.yaml": XML.replace("1.5 0. 0.", "1.4 0.2 0.")}, "opencv", ("cam1", "cam2")),
    ],
)
def test_folder_formats(tmp_path, files, fmt, names):
    folder = make(tmp_path / "calibration", files)
    assert calibration_format(folder) == fmt
    rig = load_calibration(folder, image_sizes={n: (800, 600) for n in names})
    assert rig.names == names and all(c.size == (800, 600) for c in rig)
    single = folder / sorted(files)[0]
    assert calibration_format(single) == fmt


def test_pose2sim_tables_in_a_file_named_calibration_toml(tmp_path):
    text = calib_text().replace("[cam_01]", "[int_cam01_img]").replace("[cam_02]", "[int_cam02_img]")
    path = make(tmp_path / "calibration", {"calibration.toml": text}) / "calibration.toml"
    assert calibration_format(path) == "pose2sim"
    assert load_calibration(path).names == ("cam_01", "cam_02")


def test_loading_never_writes(tmp_path):
    folders = [make(tmp_path / str(i), files) for i, files in enumerate(
        [{"Calib.toml": calib_text()}, {"intri.yml": INTRI, "extri.yml": EXTRI}, {"c.xml": XML, "board.xml": BOARD}])]

    def snapshot():
        return sorted((str(p), p.stat().st_mtime_ns, p.is_file() and p.read_bytes()) for p in tmp_path.rglob("*"))

    before = snapshot()
    for folder in folders:
        load_calibration(folder)
        calibration_format(folder)
    assert snapshot() == before


def test_toml_wins_over_xml_and_says_so(tmp_path, caplog):
    folder = make(tmp_path / "calibration", {"Calib.toml": calib_text(), "intri.yml": INTRI, "extri.yml": EXTRI})
    with caplog.at_level(logging.INFO, logger="tracker_core.calibration"):
        assert load_calibration(folder).names == ("cam_01", "cam_02")
    assert "using Calib.toml; also present and ignored: intri.yml" in caplog.text


@pytest.mark.parametrize(
    "files, match",
    [
        ({}, r"calibration: empty folder, expected Calib\.toml, calibration\.toml, intri\.yml"),
        ({"readme.txt": "hello", "board.xml": BOARD}, r"calibration: no recognised calibration among board\.xml, readme\.txt"),
        ({"cam1.xml": XML, "cam2.xml": XML[:-20]}, r"calibration/cam2\.xml: not a valid OpenCV FileStorage file"),
        ({"Calib_a.toml": calib_text(), "Calib_b.toml": calib_text()},
         r"calibration: several TOML calibrations \(Calib_a\.toml, Calib_b\.toml\), expected one"),
        ({"extri.yml": EXTRI}, r"calibration/intri\.yml: file not found, expected intri\.yml next to extri\.yml"),
        ({"Calib.toml": "[cam_01\n"}, r"calibration/Calib\.toml: not valid TOML"),
    ],
)
def test_folder_errors(tmp_path, files, match):
    folder = make(tmp_path / "calibration", files)
    with pytest.raises(CalibrationError, match=match):
        load_calibration(folder)


def test_path_errors(tmp_path):
    with pytest.raises(CalibrationError, match=r"nowhere: not found, expected a calibration file or folder"):
        load_calibration(tmp_path / "nowhere")
    (tmp_path / "cams.json").write_text("{}")
    with pytest.raises(CalibrationError, match=r"cams\.json: unrecognised calibration file type '\.json'"):
        calibration_format(tmp_path / "cams.json")
    with pytest.raises(CalibrationError, match=r"image_sizes: a list, expected a mapping"):
        load_calibration(tmp_path, image_sizes=[(640, 480)])


def test_flip_up_auto_turns_an_upside_down_world(tmp_path, caplog):
    flip = np.diag([1.0, -1.0, -1.0])  # world' = 180 degrees about X: centres below the floor
    text = calib_text(R_a=R1 @ flip, R_b=R2 @ flip, c_a=flip @ C1, c_b=flip @ C2)
    path = make(tmp_path / "calibration", {"Calib.toml": text}) / "Calib.toml"
    as_stored = load_calibration(path)
    assert all(c.centre_in_world[2] < 0 for c in as_stored)
    with caplog.at_level(logging.INFO, logger="tracker_core.calibration"):
        rig = load_calibration(path, flip_up="auto")
    assert "world up is -Z" in caplog.text
    np.testing.assert_allclose(rig["cam_01"].centre_in_world, C1, atol=1e-12)
    np.testing.assert_allclose(rig["cam_02"].rotation, R2, atol=1e-12)
    upright = make(tmp_path / "upright", {"Calib.toml": calib_text()})
    np.testing.assert_allclose(load_calibration(upright, flip_up="auto")["cam_01"].centre_in_world, C1, atol=1e-12)
