"""Evaluation: joint errors, lost frames, person matching and silhouette IoU, on known values."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose, build_body_mesh, forward_kinematics, rest_landmarks
from tracker_core.errors import InputError
from tracker_core.geometry import Camera
from tracker_core.tracking import (
    accuracy_report,
    joint_errors_mm,
    match_persons,
    model_silhouette,
    silhouette_iou,
)


def track(offset_mm, n_frames: int = 5, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.uniform(-1, 1, (n_frames, 15, 3))
    return base + np.asarray(offset_mm) / 1000.0


def test_joint_error_is_euclidean_in_millimetres():
    truth = track((0, 0, 0))
    tracked = track((3, 4, 0))  # a 3-4-5 triangle
    np.testing.assert_allclose(joint_errors_mm(tracked, truth), 5.0)
    with pytest.raises(InputError, match="shape"):
        joint_errors_mm(tracked[:, :3], truth)


def test_report_mean_percentile_and_lost_frames():
    truth = track((0, 0, 0), n_frames=10)
    tracked = truth.copy()
    tracked[:, :, 0] += 0.010          # 10 mm everywhere
    tracked[7, :, 2] += 0.2            # frame 7 off by 200 mm: lost
    report = accuracy_report([tracked], [truth])
    errors = joint_errors_mm(tracked, truth)
    assert report.mean_mm == pytest.approx(errors.mean())
    assert report.p95_mm == pytest.approx(np.percentile(errors, 95))
    assert report.lost_frames == 1 and report.n_frames == 10
    assert report.per_frame_mm.shape == (1, 10)
    assert report.per_frame_mm[0, 7] == pytest.approx(np.hypot(10, 200))


def test_persons_are_matched_by_least_total_error():
    a, b = track((0, 0, 0), seed=1), track((0, 0, 0), seed=2)
    tracked = [b + 0.005, a + 0.002]     # in the other order
    assert match_persons(tracked, [a, b]) == (1, 0)
    report = accuracy_report(tracked, [a, b])
    assert report.matching == (1, 0)
    assert report.per_person_mean_mm == pytest.approx((np.sqrt(3) * 5, np.sqrt(3) * 2))
    # A person tracked as the other one half-way through shows up as large errors.
    swapped = [np.concatenate([a[:3], b[3:]]), np.concatenate([b[:3], a[3:]])]
    assert accuracy_report(swapped, [a, b]).lost_frames >= 4


def test_iou_known_values():
    a = np.zeros((10, 10), bool)
    b = np.zeros((10, 10), bool)
    a[:, :6] = True
    b[:, 4:] = True
    assert silhouette_iou(a, b) == pytest.approx(20 / 100)
    assert silhouette_iou(a, a) == 1.0
    assert silhouette_iou(np.zeros((4, 4), bool), np.zeros((4, 4), bool)) == 1.0
    with pytest.raises(InputError):
        silhouette_iou(a, b[:5])


def test_model_silhouette_has_the_projected_height_of_the_body():
    dims = BodyDimensions()
    pose = Pose.rest(SK, (0.0, 0.0, dims.hip_height))
    mesh = build_body_mesh(SK, dims)
    f, depth = 300.0, 5.0
    cam = Camera.look_at("cam", 320, 480, centre_in_world=(depth, 0.0, 0.9),
                         target_in_world=(0.0, 0.0, 0.9), focal_px=f)
    mask = model_silhouette(cam, [mesh], [forward_kinematics(SK, dims, pose)])
    rows = np.flatnonzero(mask.any(axis=1))
    top = rest_landmarks(dims)["head_top"][2] + dims.hip_height
    # Pinhole: the head top (z = top) and the soles (z = 0) at the person's depth (5 m give or
    # take the body's half depth, which changes the scale by a few percent).
    expected = f * top / depth
    assert rows[-1] - rows[0] == pytest.approx(expected, rel=0.05)
