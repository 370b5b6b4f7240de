"""The real uu-sitting calibration (four OpenCV XML files in millimetres), checked independently.

Expected values come from parsing the XML with ``xml.etree`` (not cv2.FileStorage), scipy's
Rotation and OpenCV's own ``cv2.projectPoints`` / ``cv2.undistortPoints``.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.calibration import calibration_format, load_calibration

DATA = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "uu-sitting"
CALIB = DATA / "calibration"
NAMES = ("cam1", "cam2", "cam3", "cam4")
SIZE = (644, 486)  # the videos' frame size (data README)
SQUARE_M, CORNERS = 0.115, (8, 6)  # checkerboard.xml: 8x6 inner corners, 115 mm squares

pytestmark = pytest.mark.skipif(not CALIB.is_dir(), reason=f"real data not present at {DATA}")


def parse_xml(path: Path) -> dict[str, np.ndarray]:
    """Every opencv-matrix of a FileStorage XML file, read with xml.etree."""
    out = {}
    for node in ET.parse(path).getroot():
        if node.get("type_id") == "opencv-matrix":
            rows, cols = int(node.findtext("rows")), int(node.findtext("cols"))
            out[node.tag] = np.array(node.findtext("data").split(), dtype=float).reshape(rows, cols)
    return out


@pytest.fixture(scope="module")
def reference():
    return {n: parse_xml(CALIB / f"{n}.xml") for n in NAMES}


@pytest.fixture(scope="module")
def rig():
    return load_calibration(CALIB, image_sizes={n: SIZE for n in NAMES})


def test_four_cameras_in_metres(rig, reference):
    assert calibration_format(CALIB) == "opencv"
    assert rig.names == NAMES
    for cam in rig:
        ref = reference[cam.name]
        np.testing.assert_allclose(cam.K, ref["CameraMatrix"], rtol=1e-6)  # file dt is float32
        np.testing.assert_allclose(cam.dist, ref["DistortionCoeffs"].ravel(), rtol=1e-6, atol=1e-9)
        assert cam.size == SIZE
        R = Rotation.from_rotvec(ref["RotationValues"].ravel()).as_matrix()
        centre_m = -R.T @ ref["TranslationValues"].ravel() / 1000.0
        np.testing.assert_allclose(cam.centre_in_world, centre_m, atol=1e-5)
        np.testing.assert_allclose(cam.translation, ref["TranslationValues"].ravel() / 1000.0, atol=1e-6)
        assert 2.0 < np.linalg.norm(cam.centre_in_world) < 6.0  # a room, in metres


def test_mm_logged_and_size_estimated_without_videos(caplog):
    with caplog.at_level(logging.INFO, logger="tracker_core.calibration"):
        rig = load_calibration(CALIB)
    assert "as millimetres and converting to metres" in caplog.text
    assert all(c.size == (645, 487) for c in rig)  # (2 cx + 1, 2 cy + 1) with cx, cy = 322, 243
    assert caplog.text.count("image size unknown") == 4


def test_cameras_above_the_floor_so_no_flip(rig):
    z = np.array([c.centre_in_world[2] for c in rig])
    assert np.all((z > 1.0) & (z < 2.0)), z  # about 1.3-1.5 m: world up is +Z already
    auto = load_calibration(CALIB, image_sizes={n: SIZE for n in NAMES}, flip_up="auto")
    for a, b in zip(rig, auto):
        np.testing.assert_array_equal(a.camera_from_world, b.camera_from_world)


def test_floor_projects_where_the_floor_is(rig, reference):
    gx, gy = np.meshgrid(np.arange(CORNERS[0]) * SQUARE_M, np.arange(CORNERS[1]) * SQUARE_M)
    floor = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)  # the board's corners, z = 0
    for cam in rig:
        ref = reference[cam.name]
        rvec, tvec = ref["RotationValues"].ravel(), ref["TranslationValues"].ravel() / 1000.0
        K, dist = ref["CameraMatrix"], ref["DistortionCoeffs"].ravel()
        expected, _ = cv2.projectPoints(floor.reshape(-1, 1, 3), rvec, tvec, K, dist)
        uv, depth = cam.project_with_depth(floor)
        np.testing.assert_allclose(uv, expected.reshape(-1, 2), atol=1e-3)
        assert np.all(depth > 0)
        assert np.all((uv >= 0) & (uv <= np.array(SIZE) - 1)), cam.name
        # below the horizon: the ray through each floor pixel goes down in the world
        ideal = cv2.undistortPoints(expected, K, dist).reshape(-1, 2)
        rays_world = np.c_[ideal, np.ones(len(ideal))] @ Rotation.from_rotvec(rvec).as_matrix()
        assert np.all(rays_world[:, 2] < 0), cam.name
        # world up at the board origin points up in the image (v decreases)
        up, _ = cv2.projectPoints(np.array([[0.0, 0, 0], [0, 0, 0.1]]).reshape(-1, 1, 3), rvec, tvec, K, dist)
        mine = cam.project(np.array([[0.0, 0, 0], [0, 0, 0.1]]))
        np.testing.assert_allclose(mine, up.reshape(-1, 2), atol=1e-3)
        assert up[1, 0, 1] < up[0, 0, 1] - 5.0, cam.name
