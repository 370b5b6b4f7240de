"""Unit detection (mm -> m) and the world up-axis flip, on rigs built in memory."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.calibration import MM_THRESHOLD, detect_units, flip_world_up, rig_in_metres, rig_with_up_axis
from tracker_core.errors import CalibrationError
from tracker_core.geometry import Camera, CameraRig

# camera_from_world rotation of a camera looking along world +Y, image down = world -Z (Z up).
R_LEVEL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def camera(name, centre, R=R_LEVEL, scale=1.0):
    K = [[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]]
    t = -R @ (np.asarray(centre, dtype=float) * scale)
    rvec = Rotation.from_matrix(R).as_rotvec()
    return Camera.from_rvec_tvec(name, 640, 480, K, [0.05, -0.01, 0.0, 0.0, 0.0], rvec, t)


def rig_at(centres, scale=1.0):
    return CameraRig(tuple(camera(f"c{i}", c, scale=scale) for i, c in enumerate(centres)))


CENTRES = [(0.0, -3.0, 1.5), (2.0, -4.0, 2.0), (-2.5, -3.5, 1.2)]


def test_detect_units_threshold():
    assert detect_units(rig_at(CENTRES)) == "m"
    assert detect_units(rig_at(CENTRES, scale=1000.0)) == "mm"
    # median distance just below / above the threshold
    assert detect_units(rig_at([(0, -MM_THRESHOLD * 0.99, 0)] * 3)) == "m"
    assert detect_units(rig_at([(0, -MM_THRESHOLD * 1.01, 0)] * 3)) == "mm"
    # the median, not the mean: one far outlier in metres does not make it millimetres
    assert detect_units(rig_at([(0, -3, 1), (0, -4, 1), (0, -5000, 1)])) == "m"


def test_millimetre_rig_projects_like_the_metre_rig(caplog):
    rng = np.random.default_rng(3)
    points_m = rng.uniform([-1, 0, 0], [1, 2, 2], size=(20, 3))
    metres = rig_at(CENTRES)
    with caplog.at_level(logging.INFO, logger="tracker_core.calibration"):
        converted = rig_in_metres(rig_at(CENTRES, scale=1000.0), source="x/Calib.toml")
    assert "x/Calib.toml: median camera distance from the origin is" in caplog.text
    for a, b in zip(metres, converted):
        np.testing.assert_allclose(b.centre_in_world, a.centre_in_world, atol=1e-12)
        np.testing.assert_allclose(b.project(points_m), a.project(points_m), atol=1e-9)


def test_flip_world_up_keeps_every_view():
    rng = np.random.default_rng(5)
    rig = rig_at(CENTRES)
    flipped = flip_world_up(rig)
    points_old = rng.uniform([-1, -1, 0], [1, 1, 2], size=(30, 3))
    points_new = points_old * [1.0, -1.0, -1.0]  # 180 degrees about X
    for a, b in zip(rig, flipped):
        np.testing.assert_allclose(b.centre_in_world, a.centre_in_world * [1, -1, -1], atol=1e-12)
        np.testing.assert_allclose(b.project(points_new), a.project(points_old), atol=1e-9)
        assert np.isclose(np.linalg.det(b.rotation), 1.0)
    for a, b in zip(rig, flip_world_up(flipped)):
        np.testing.assert_allclose(b.camera_from_world, a.camera_from_world, atol=1e-12)


def test_auto_flip_when_most_centres_are_below_the_floor(caplog):
    upside_down = flip_world_up(rig_at(CENTRES))
    assert all(c.centre_in_world[2] < 0 for c in upside_down)
    with caplog.at_level(logging.INFO, logger="tracker_core.calibration"):
        fixed = rig_with_up_axis(upside_down, "auto", source="calibration")
    assert "3 of 3 camera centres are below z = 0, so world up is -Z" in caplog.text
    np.testing.assert_allclose([c.centre_in_world for c in fixed], CENTRES, atol=1e-12)
    # one of three below: the majority is above, keep the world
    mixed = rig_at([(0, -3, 1.5), (1, -3, 2.0), (0, -3, -0.5)])
    assert rig_with_up_axis(mixed, "auto") is mixed
    assert rig_with_up_axis(upside_down, False) is upside_down
    forced = rig_with_up_axis(rig_at(CENTRES), True)
    assert all(c.centre_in_world[2] < 0 for c in forced)


def test_bad_options():
    with pytest.raises(CalibrationError, match=r"cal\.toml: flip_up: 'yes', expected True, False or 'auto'"):
        rig_with_up_axis(rig_at(CENTRES), "yes", source="cal.toml")
    with pytest.raises(CalibrationError, match=r"cal\.toml: units: 'inch', expected 'auto', 'm' or 'mm'"):
        rig_in_metres(rig_at(CENTRES), "inch", source="cal.toml")
