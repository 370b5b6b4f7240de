"""The arm search: a model whose arm hangs down while the person holds it out is found again."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose, forward_kinematics
from tracker_core.contour import contour_from_silhouette
from tracker_core.field import compute_distance_field
from tracker_core.geometry import Camera
from tracker_core.synth.raster import rasterize
from tracker_core.tracking import (
    CameraView,
    FrameObservation,
    TrackerConfig,
    body_model,
    recover_limbs,
    unexplained_fraction,
)
from tracker_core.tracking.recover import model_masks

DIMS = BodyDimensions()


def cameras() -> list[Camera]:
    out = []
    for k in range(3):
        a = 0.4 + 2.0 * np.pi * k / 3
        out.append(Camera.look_at(f"cam{k}", 240, 240, centre_in_world=(4 * np.cos(a), 4 * np.sin(a), 1.3),
                                  target_in_world=(0.0, 0.0, 1.0), focal_px=260.0))
    return out


def observe(pose: Pose, body) -> FrameObservation:
    """Views of the model itself at ``pose``: z-buffer silhouettes, contours, fields."""
    views = []
    verts = body.mesh.vertices(forward_kinematics(SK, DIMS, pose))
    for cam in cameras():
        face_id, _ = rasterize(cam, verts, body.mesh.faces)
        sil = face_id >= 0
        contour = contour_from_silhouette(sil)
        views.append(CameraView(cam, sil, sil, contour, compute_distance_field(contour.phi), (), True))
    return FrameObservation(0, tuple(views))


@pytest.fixture(scope="module")
def body():
    return body_model(SK, DIMS)


STAND = Pose.rest(SK, (0.0, 0.0, DIMS.hip_height)).with_angles(
    SK, r_shoulder_roll=0.1, l_shoulder_roll=0.1, r_elbow_flexion=0.15, l_elbow_flexion=0.15)


def test_an_arm_held_out_is_recovered(body):
    truth = STAND.with_angles(SK, r_shoulder_roll=1.5, r_elbow_flexion=0.2)
    obs = observe(truth, body)
    before = unexplained_fraction(model_masks(SK, [body], [STAND], obs), obs, 3)
    assert before > 0.06  # the arm out to the side is silhouette the hanging arm leaves out
    poses, event = recover_limbs(SK, [body], [STAND], obs, TrackerConfig())
    assert "person 1 r arm" in event
    assert poses[0].angle(SK, "r_shoulder_roll") == pytest.approx(1.5, abs=0.25)
    assert poses[0].angle(SK, "l_shoulder_roll") == pytest.approx(0.1, abs=0.15)
    after = unexplained_fraction(model_masks(SK, [body], poses, obs), obs, 3)
    assert after < 0.5 * before


def test_nothing_changes_when_the_model_explains_the_silhouettes(body):
    obs = observe(STAND, body)
    poses, event = recover_limbs(SK, [body], [STAND], obs, TrackerConfig())
    assert event == "" and poses[0] is STAND
