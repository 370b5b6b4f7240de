"""Segment lengths calibrated on several frames, and the girth bounds they rely on."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose, forward_kinematics
from tracker_core.contour import contour_from_silhouette
from tracker_core.errors import BodyModelError, InputError
from tracker_core.field import compute_distance_field
from tracker_core.geometry import Camera
from tracker_core.synth.raster import rasterize
from tracker_core.tracking import TrackerConfig
from tracker_core.tracking.girths import GIRTH_GROUPS, _group_radius, body_model, scaled_girths
from tracker_core.tracking.observe import CameraView, FrameObservation
from tracker_core.tracking.proportions import SampledFrame, calibrate_lengths, scaled_lengths

STANDARD = BodyDimensions.from_height(1.75)


def test_scaled_lengths_scales_each_group_and_the_neck_takes_up_the_torso():
    d = scaled_lengths(STANDARD, {"torso": 0.9, "shoulders": 0.85, "thighs": 1.1})
    assert d.torso_length == pytest.approx(0.9 * STANDARD.torso_length)
    assert d.lumbar_height == pytest.approx(0.9 * STANDARD.lumbar_height)
    assert d.shoulder_drop == pytest.approx(0.9 * STANDARD.shoulder_drop)
    # The head stays where it was over the pelvis: torso + neck is unchanged.
    assert d.torso_length + d.neck_length == pytest.approx(STANDARD.torso_length + STANDARD.neck_length)
    assert d.shoulder_width == pytest.approx(0.85 * STANDARD.shoulder_width)
    assert d.thigh_length == pytest.approx(1.1 * STANDARD.thigh_length)
    for name in ("shank_length", "upper_arm_length", "forearm_length", "chest_width", "height",
                 "hip_width"):
        assert getattr(d, name) == getattr(STANDARD, name)
    assert scaled_lengths(STANDARD, {}) == STANDARD


def test_a_torso_that_leaves_no_neck_or_an_unknown_group_is_refused():
    with pytest.raises(BodyModelError, match="neck_length"):
        scaled_lengths(STANDARD, {"torso": 1.5})
    with pytest.raises(InputError, match="hips"):
        scaled_lengths(STANDARD, {"hips": 0.9})


def test_girth_bounds_hold_against_the_reference_not_the_current_model():
    thin = scaled_girths(STANDARD, {g: -1.0 for g in GIRTH_GROUPS}, low=0.7, high=1.9)
    again = scaled_girths(thin, {g: -1.0 for g in GIRTH_GROUPS}, low=0.7, high=1.9,
                          reference=STANDARD)
    for _, names in GIRTH_GROUPS.values():
        assert _group_radius(again, names) == pytest.approx(0.7 * _group_radius(STANDARD, names))


def test_the_torso_breadth_stays_near_its_depth():
    r_w = _group_radius(STANDARD, GIRTH_GROUPS["torso_width"][1])
    r_d = _group_radius(STANDARD, GIRTH_GROUPS["torso_depth"][1])
    # Breadth measured at half, depth at 1.3 times the model's (arms hiding the breadth).
    offsets = {"torso_width": -0.5 * r_w, "torso_depth": 0.3 * r_d}
    free = scaled_girths(STANDARD, offsets, low=0.3, high=1.9)
    held = scaled_girths(STANDARD, offsets, low=0.3, high=1.9, max_torso_ratio=1.25)
    assert _group_radius(free, GIRTH_GROUPS["torso_width"][1]) == pytest.approx(0.5 * r_w)
    assert _group_radius(held, GIRTH_GROUPS["torso_width"][1]) == pytest.approx(1.3 / 1.25 * r_w)
    assert _group_radius(held, GIRTH_GROUPS["torso_depth"][1]) == pytest.approx(1.3 * r_d)


# ----- calibration on rendered frames --------------------------------------------------------

def _cameras(n=4, size=(320, 240), radius=4.0, target=(0.0, 0.0, 0.95)):
    cams = []
    for k in range(n):
        a = 0.4 + 2 * np.pi * k / n
        centre = (radius * np.cos(a), radius * np.sin(a), 1.4)
        cams.append(Camera.look_at(f"cam{k}", *size, centre_in_world=centre,
                                   target_in_world=target, focal_px=330.0))
    return cams


def _view(camera, mask, config: TrackerConfig) -> CameraView:
    contour = contour_from_silhouette(mask, config.contour)
    field = compute_distance_field(contour.phi, config.field)
    return CameraView(camera, mask, mask, contour, field, (), True)


def _render(body, pose, cameras, config) -> FrameObservation:
    verts = body.mesh.vertices(forward_kinematics(SK, body.dims, pose))
    views = tuple(_view(c, rasterize(c, verts, body.mesh.faces)[0] >= 0, config) for c in cameras)
    return FrameObservation(0, views, {})


def _poses(dims: BodyDimensions) -> list[Pose]:
    """A few postures of a walk-like swing (limbs apart, so the lengths show)."""
    rest = Pose.rest(SK, root_position=(0.0, 0.0, dims.hip_height))
    out = []
    for s in (-1.0, -0.5, 0.0, 0.5, 1.0):
        out.append(rest.with_angles(
            SK, r_hip_pitch=0.45 * s, l_hip_pitch=-0.45 * s, r_knee_flexion=0.3 + 0.3 * max(s, 0),
            l_knee_flexion=0.3 + 0.3 * max(-s, 0), r_shoulder_pitch=-0.4 * s,
            l_shoulder_pitch=0.4 * s, r_shoulder_roll=0.25, l_shoulder_roll=0.25,
            r_elbow_flexion=0.4, l_elbow_flexion=0.4))
    return out


@pytest.mark.slow
def test_torso_and_thigh_lengths_are_recovered_from_rendered_frames():
    config = TrackerConfig()
    true_dims = scaled_lengths(STANDARD, {"torso": 0.9, "thighs": 1.1})
    actor = body_model(SK, true_dims)
    cameras = _cameras()
    poses = _poses(true_dims)
    frames = [SampledFrame(_render(actor, p, cameras, config), (p,)) for p in poses]
    # Start from standard proportions, at the true poses (the fit moves the root).
    cal = calibrate_lengths(SK, (body_model(SK, STANDARD),), frames, config)
    f = cal.factors[0]
    assert f["torso"] == pytest.approx(0.9, abs=0.06)
    assert f["thighs"] == pytest.approx(1.1, abs=0.06)
    for group in ("shanks", "shoulders"):
        assert f[group] == pytest.approx(1.0, abs=0.06)
    assert cal.score_px < cal.start_score_px
    assert len(cal.poses) == len(frames)
    assert cal.bodies[0].dims.thigh_length == pytest.approx(STANDARD.thigh_length * f["thighs"])


def test_no_frames_calibrate_nothing():
    body = body_model(SK, STANDARD)
    cal = calibrate_lengths(SK, (body,), [], TrackerConfig())
    assert cal.bodies == (body,) and cal.evaluations == 0


def test_length_config_is_checked():
    from tracker_core.tracking.config import BodyConfig
    with pytest.raises(InputError, match="length_steps"):
        BodyConfig(length_steps=(0.1, 1.5))
    with pytest.raises(InputError, match="length_frames"):
        BodyConfig(length_frames=40, length_span_frames=30)
    with pytest.raises(InputError, match="min_length_factor"):
        BodyConfig(min_length_factor=1.2)
    assert replace(BodyConfig(), length_frames=0).length_frames == 0
