"""Outputs: TRC, poses.json and diagnostics.csv parse back with the right shapes, never NaN."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import MARKER_NAMES, BodyDimensions, Pose, forward_kinematics
from tracker_core.errors import InputError
from tracker_core.io import read_trc
from tracker_core.tracking import FrameResult, TrackerConfig, load_tracker_config, write_outputs

CAMS = ("cam01", "cam02", "cam03")
DIMS = (BodyDimensions(), BodyDimensions.from_height(1.6))


def results(n_persons: int, n_frames: int = 4, start: int = 10) -> list[FrameResult]:
    out = []
    for t in range(n_frames):
        poses = tuple(Pose.rest(SK, (0.1 * t + p, -p, 0.93)).with_angles(SK, r_knee_flexion=0.1 * t)
                      for p in range(n_persons))
        if t == 2:  # nobody seen: no residual at all
            out.append(FrameResult(start + t, poses, 0, math.nan, {}, (), False,
                                   "no camera sees anybody", {"decode": 0.01}))
        else:
            out.append(FrameResult(start + t, poses, 5 + t, 1.5 + t, {"cam01": 1.2, "cam03": 2.0},
                                   ("cam01", "cam03"), t == 3, "re-initialised: x" if t == 3 else "",
                                   {"decode": 0.01, "segmentation": 0.02, "fit": 0.1}))
    return out


def test_one_person_writes_three_files_that_parse_back(tmp_path):
    res = results(1)
    paths = write_outputs(tmp_path / "out", skeleton=SK, dims=DIMS[:1], results=res, fps=25.0,
                          camera_names=CAMS, config=TrackerConfig())
    assert [p.name for p in paths.trc] == ["joints.trc"]
    trc = read_trc(paths.trc[0])
    assert trc.marker_names == MARKER_NAMES
    assert trc.positions_in_world.shape == (4, 15, 3)
    np.testing.assert_array_equal(trc.frame_numbers, [11, 12, 13, 14])  # index + 1
    assert trc.fps == 25.0
    expected = forward_kinematics(SK, DIMS[0], res[3].poses[0]).markers
    np.testing.assert_allclose(trc.positions_in_world[3], expected, atol=1e-6)

    doc = json.loads(paths.poses.read_text())
    assert doc["dof_names"] == list(SK.dof_names) and doc["fps"] == 25.0
    assert [f["frame"] for f in doc["frames"]] == [10, 11, 12, 13]
    assert set(doc["frames"][1]["persons"][0]["angles"]) == set(SK.dof_names)
    back = Pose.from_dict(SK, doc["frames"][1]["persons"][0])
    np.testing.assert_allclose(back.angles, res[1].poses[0].angles)
    assert doc["dimensions"][0]["height"] == DIMS[0].height

    with paths.diagnostics.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    assert rows[0]["residual_px_cam01"] == "1.2000" and rows[0]["residual_px_cam02"] == ""
    assert rows[2]["residual_px"] == "" and rows[2]["n_cameras"] == "0"
    assert rows[2]["event"] == "no camera sees anybody"
    assert rows[3]["reinitialised"] == "1" and rows[0]["reinitialised"] == "0"
    assert rows[1]["cameras"] == "cam01;cam03" and rows[1]["iterations"] == "6"
    assert float(rows[1]["secs_fit"]) == pytest.approx(0.1)
    for name in ("secs_decode", "secs_segmentation", "secs_contour", "secs_field", "secs_fit"):
        assert name in rows[0]
    assert load_tracker_config(paths.config) == TrackerConfig()


def test_no_file_holds_nan(tmp_path):
    paths = write_outputs(tmp_path, skeleton=SK, dims=DIMS[:1], results=results(1), fps=30.0,
                          camera_names=CAMS)
    for path in (*paths.trc, paths.poses, paths.diagnostics):
        assert "nan" not in path.read_text().lower(), path
    assert paths.config is None


def test_several_persons_get_one_trc_each(tmp_path):
    paths = write_outputs(tmp_path, skeleton=SK, dims=DIMS, results=results(2), fps=30.0,
                          camera_names=CAMS)
    assert [p.name for p in paths.trc] == ["joints_P1.trc", "joints_P2.trc"]
    p2 = read_trc(paths.trc[1]).positions_in_world
    assert p2.shape == (4, 15, 3)
    assert p2[0, 0, 0] == pytest.approx(1.0)  # person 2's pelvis at x = 1 in frame 0
    doc = json.loads(paths.poses.read_text())
    assert all(len(f["persons"]) == 2 for f in doc["frames"])


def test_inconsistent_results_are_refused(tmp_path):
    res = results(1)
    with pytest.raises(InputError, match="consecutive"):
        write_outputs(tmp_path, skeleton=SK, dims=DIMS[:1], results=[res[0], res[2]], fps=30.0,
                      camera_names=CAMS)
    with pytest.raises(InputError, match="at least one"):
        write_outputs(tmp_path, skeleton=SK, dims=DIMS[:1], results=[], fps=30.0, camera_names=CAMS)
    with pytest.raises(InputError, match="persons"):
        write_outputs(tmp_path, skeleton=SK, dims=DIMS, results=res, fps=30.0, camera_names=CAMS)
