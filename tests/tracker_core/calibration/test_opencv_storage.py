"""Per-camera OpenCV FileStorage files (.xml / .yml): known values, aliases, sizes, errors."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.calibration import calibration_format, load_calibration, read_opencv_camera, read_opencv_folder
from tracker_core.errors import CalibrationError

K_A = [[800.0, 0.0, 319.5], [0.0, 805.0, 239.5], [0.0, 0.0, 1.0]]
DIST_A = [-0.3, 0.12, 0.001, -0.0005, -0.02]
RVEC_A = [1.9, 0.2, -0.4]
TVEC_A = [120.0, 850.0, 3900.0]  # millimetres, like uu-sitting


def num(v):
    """A number as OpenCV writes it (NaN and inf are .Nan / .Inf)."""
    v = float(v)
    return ".Nan" if np.isnan(v) else (".Inf" if v == np.inf else ("-.Inf" if v == -np.inf else repr(v)))


def xml_mat(tag, rows, cols, values):
    data = " ".join(num(v) for v in np.ravel(values))
    return (f'<{tag} type_id="opencv-matrix">\n  <rows>{rows}</rows>\n  <cols>{cols}</cols>\n  <dt>d</dt>\n'
            f"  <data>\n    {data}</data></{tag}>\n")


def xml_camera(K=K_A, dist=DIST_A, rvec=RVEC_A, tvec=TVEC_A, extra=""):
    """The layout of uu-sitting's camN.xml (OpenCV XML FileStorage)."""
    K, rvec = np.asarray(K), np.asarray(rvec)
    rvec = rvec if rvec.ndim == 2 else rvec.reshape(-1, 1)
    return ('<?xml version="1.0"?>\n<opencv_storage>\n' + xml_mat("CameraMatrix", *K.shape, K)
            + xml_mat("DistortionCoeffs", len(dist), 1, dist) + xml_mat("RotationValues", *rvec.shape, rvec)
            + xml_mat("TranslationValues", 3, 1, tvec) + extra + "</opencv_storage>\n")


CHECKERBOARD = ('<?xml version="1.0"?>\n<opencv_storage>\n<CheckerBoardWidth>8</CheckerBoardWidth>\n'
                "<CheckerBoardHeight>6</CheckerBoardHeight>\n<CheckerBoardSquareSize>115</CheckerBoardSquareSize>\n"
                "</opencv_storage>\n")

R_B = Rotation.from_euler("xyz", [-100.0, 5.0, 30.0], degrees=True).as_matrix()
# ROS / OpenCV-sample style YAML with aliases, a 3x3 rotation and the image size.
YAML_B = f"""%YAML:1.0
---
image_width: 1280
image_height: 720
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1000., 0., 640.5, 0., 1000., 360.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 4
   dt: d
   data: [ 0.01, -0.002, 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ {", ".join(num(v) for v in R_B.ravel())} ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 400., -300., 2500. ]
"""


def write(folder, name, text):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(text)
    return folder / name


def test_xml_known_camera_as_stored(tmp_path, caplog):
    path = write(tmp_path / "calibration", "camA.xml", xml_camera())
    with caplog.at_level(logging.WARNING, logger="tracker_core.calibration"):
        cam = read_opencv_camera(path)
    assert cam.name == "camA"
    np.testing.assert_array_equal(cam.K, K_A)
    np.testing.assert_array_equal(cam.dist, DIST_A)
    np.testing.assert_allclose(cam.rotation, Rotation.from_rotvec(RVEC_A).as_matrix(), atol=1e-12)
    np.testing.assert_array_equal(cam.translation, TVEC_A)
    assert cam.size == (640, 480)  # estimated: (2 cx + 1, 2 cy + 1)
    assert "camera 'camA': image size unknown; estimated 640x480" in caplog.text


def test_yaml_aliases_rotation_matrix_and_size(tmp_path):
    cam = read_opencv_camera(write(tmp_path, "side.yml", YAML_B))
    assert (cam.name, cam.size) == ("side", (1280, 720))
    np.testing.assert_array_equal(cam.K, [[1000.0, 0, 640.5], [0, 1000.0, 360.5], [0, 0, 1]])
    np.testing.assert_array_equal(cam.dist, [0.01, -0.002, 0.0, 0.0])
    np.testing.assert_allclose(cam.rotation, R_B, atol=1e-12)
    np.testing.assert_allclose(cam.centre_in_world, -R_B.T @ [400.0, -300.0, 2500.0], atol=1e-9)


@pytest.mark.parametrize("size_text", ["<ImageSize>\n  1920 1080</ImageSize>\n", "<size>1920 1080</size>\n",
                                       "<image_width>1920</image_width><image_height>1080</image_height>\n"])
def test_size_entries(tmp_path, size_text):
    assert read_opencv_camera(write(tmp_path, "c.xml", xml_camera(extra=size_text))).size == (1920, 1080)


def test_image_sizes_fill_unknown_size(tmp_path):
    path = write(tmp_path, "camA.xml", xml_camera())
    assert read_opencv_camera(path, image_sizes={"camA": (644, 486)}).size == (644, 486)


def test_aliases_K_dist_rvec_tvec_and_no_distortion(tmp_path, caplog):
    text = (xml_camera().replace("CameraMatrix", "K").replace("RotationValues", "rvec")
            .replace("TranslationValues", "tvec"))
    text = text[: text.index('<DistortionCoeffs')] + text[text.index("</DistortionCoeffs>") + 20:]
    with caplog.at_level(logging.INFO, logger="tracker_core.calibration"):
        cam = read_opencv_camera(write(tmp_path, "k.xml", text))
    np.testing.assert_array_equal(cam.K, K_A)
    assert cam.dist.size == 0 and "no distortion coefficients" in caplog.text


def test_folder_skips_non_cameras_and_converts_mm(tmp_path, caplog):
    folder = tmp_path / "calibration"
    write(folder, "cam2.xml", xml_camera(tvec=[-500.0, 900.0, 3700.0]))
    write(folder, "cam10.xml", xml_camera(rvec=[1.5, -0.3, 0.2]))
    write(folder, "checkerboard.xml", CHECKERBOARD)
    write(folder, "notes.txt", "not a calibration")
    assert calibration_format(folder) == "opencv"
    with caplog.at_level(logging.DEBUG, logger="tracker_core.calibration"):
        rig = load_calibration(folder, image_sizes={"cam2": (640, 480), "cam10": (640, 480)})
    assert rig.names == ("cam2", "cam10")
    np.testing.assert_allclose(rig["cam2"].translation, [-0.5, 0.9, 3.7], rtol=1e-15)
    skipped = [r for r in caplog.records if "checkerboard.xml" in r.message]
    assert len(skipped) == 1 and skipped[0].levelno == logging.DEBUG and "not a camera" in skipped[0].message
    assert any("as millimetres" in r.message and r.levelno == logging.INFO for r in caplog.records)


def test_folder_duplicate_stems(tmp_path):
    folder = tmp_path / "calibration"
    write(folder, "cam1.xml", xml_camera())
    write(folder, "cam1.yml", YAML_B)
    with pytest.raises(CalibrationError, match=r"calibration: camera files: duplicate camera names \['cam1'\]"):
        read_opencv_folder(folder)


@pytest.mark.parametrize(
    "text, match",
    [
        (xml_camera(K=np.zeros((3, 4)) + np.eye(3, 4)), r"cam\.xml: CameraMatrix: shape \(3, 4\), expected \(3, 3\)"),
        (xml_camera(tvec=[1.0, float("nan"), 2.0]), r"cam\.xml: TranslationValues: contains NaN or inf"),
        (xml_camera(dist=[0.1] * 6), r"cam\.xml: DistortionCoeffs: 6 values, expected 0 to 5, 8, 12 or 14"),
        (xml_camera(rvec=np.eye(3) * 2), r"cam\.xml: RotationValues: 3x3 matrix is not a rotation"),
        (xml_camera(rvec=[1.0, 2.0, 3.0, 4.0]), r"cam\.xml: RotationValues: shape \(4, 1\), expected a Rodrigues"),
        (xml_camera().replace("TranslationValues", "Other"), r"cam\.xml: TranslationValues: missing, expected one of "
                                                              r"TranslationValues, tvec, T"),
        (CHECKERBOARD, r"cam\.xml: CameraMatrix: missing, expected one of CameraMatrix"),
        (xml_camera().replace("</opencv_storage>", ""), r"cam\.xml: not a valid OpenCV FileStorage file"),
        (xml_camera(extra="<image_width>640</image_width>"), r"cam\.xml: image_height: missing"),
        (xml_camera(extra="<ImageSize>640 -480</ImageSize>"), r"cam\.xml: ImageSize: \[640\.0, -480\.0\], expected two"),
    ],
)
def test_bad_input_names_file_and_field(tmp_path, text, match):
    path = write(tmp_path / "calibration", "cam.xml", text)
    with pytest.raises(CalibrationError, match="calibration/" + match):
        load_calibration(path, image_sizes={"cam": (640, 480)})
