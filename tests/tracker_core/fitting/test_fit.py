"""One frame's fit on synthetic silhouettes of the body at a known pose."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.errors import InputError
from tracker_core.field import DistanceField
from tracker_core.fitting import (
    N_ROOT,
    BodyModel,
    CameraObservation,
    FitConfig,
    fit_frame,
    fit_iteration,
    measure_residual,
)


@pytest.fixture(scope="module")
def truth(synth):
    """A step with the right arm reaching forward; four cameras on a ring, 320 x 240."""
    pose = synth.STAND.with_angles(
        SK, r_shoulder_pitch=0.8, r_shoulder_roll=0.3, r_elbow_flexion=0.7, l_shoulder_roll=0.3,
        l_elbow_flexion=0.3, r_knee_flexion=0.5, r_hip_pitch=0.4, l_knee_flexion=0.1)
    cams = synth.ring(4)
    return pose, synth.observe(cams, [pose])


def test_true_pose_sits_on_the_silhouettes(body, truth):
    pose, obs = truth
    residual, per_cam, counts = measure_residual(SK, (body,), obs, (pose,))
    assert 0.15 < residual < 0.3          # half-pixel binary silhouettes: ~0.24 px
    assert np.all(counts > 300) and per_cam.shape == (4,)


CASES = [
    ("paper", "r_knee_flexion", 0.4, 0.08),
    ("paper", "l_hip_roll", 0.2, 0.05),
    ("gauss_newton", "r_elbow_flexion", 0.4, 0.03),
    ("gauss_newton", "l_elbow_flexion", 0.25, 0.03),
    ("gauss_newton", "r_knee_flexion", 0.25, 0.03),
    ("levenberg_marquardt", "r_shoulder_roll", 0.25, 0.03),
    ("levenberg_marquardt", "l_hip_roll", 0.2, 0.03),
]


@pytest.mark.parametrize("update, dof, delta, tol", CASES)
def test_single_perturbed_dof_is_recovered(body, truth, update, dof, delta, tol):
    pose, obs = truth
    start = pose.with_angle(SK, dof, pose.angle(SK, dof) + delta)
    res = fit_frame(SK, (body,), obs, (start,), FitConfig(update=update, max_iterations=40))
    err = res.poses[0].angles - pose.angles
    k = SK.dof_index(dof)
    assert abs(err[k]) < tol, f"{dof} off by {err[k]:+.3f} rad after {res.iterations} steps"
    assert np.abs(np.delete(err, k)).max() < 0.07
    assert np.linalg.norm(res.poses[0].root_position - pose.root_position) < 0.01
    assert res.residual_px < res.history[0]


@pytest.mark.parametrize("update, limit_m", [("paper", 0.01), ("gauss_newton", 0.003),
                                             ("levenberg_marquardt", 0.005)])
@pytest.mark.parametrize("axis", [0, 1])
def test_root_offset_of_5_cm_is_recovered(body, truth, update, limit_m, axis):
    pose, obs = truth
    start = pose.with_root(position=pose.root_position + 0.05 * np.eye(3)[axis])
    res = fit_frame(SK, (body,), obs, (start,), FitConfig(update=update))
    assert np.linalg.norm(res.poses[0].root_position - pose.root_position) < limit_m
    assert np.abs(res.poses[0].angles - pose.angles).max() < 0.05


@pytest.fixture(scope="module")
def two_views(truth, synth):
    """The same pose seen by only two cameras 90 degrees apart."""
    pose, _ = truth
    return pose, synth.observe(synth.ring(4)[:2], [pose])


@pytest.mark.parametrize("update, dof, delta, tol", [
    ("paper", "r_knee_flexion", 0.3, 0.06),
    ("gauss_newton", "l_elbow_flexion", 0.3, 0.03),
    ("levenberg_marquardt", "r_knee_flexion", 0.3, 0.03),
])
def test_two_cameras_recover_a_dof(body, two_views, update, dof, delta, tol):
    pose, obs = two_views
    start = pose.with_angle(SK, dof, pose.angle(SK, dof) + delta)
    res = fit_frame(SK, (body,), obs, (start,), FitConfig(update=update, max_iterations=40))
    err = res.poses[0].angles - pose.angles
    assert abs(err[SK.dof_index(dof)]) < tol
    assert np.abs(err).max() < 0.07


@pytest.mark.parametrize("update, limit_m", [("paper", 0.01), ("levenberg_marquardt", 0.005)])
def test_two_cameras_recover_the_root(body, two_views, update, limit_m):
    pose, obs = two_views
    start = pose.with_root(position=pose.root_position + (0.05, 0.0, 0.0))
    res = fit_frame(SK, (body,), obs, (start,), FitConfig(update=update))
    assert np.linalg.norm(res.poses[0].root_position - pose.root_position) < limit_m


@pytest.fixture(scope="module")
def pair(synth):
    cams = synth.ring(3, radius=4.5, focal_px=300.0, height=1.3, target=(0.0, 0.0, 0.9))
    a = synth.STAND.with_root(position=(0.0, -0.45, synth.DIMS.hip_height)).with_angles(
        SK, r_elbow_flexion=0.5, l_shoulder_roll=0.3, r_knee_flexion=0.3)
    b = synth.STAND.with_root(position=(0.0, 0.45, synth.DIMS.hip_height),
                              rotvec=(0.0, 0.0, 0.5)).with_angles(
        SK, l_elbow_flexion=0.7, r_shoulder_roll=0.4, l_knee_flexion=0.4)
    return (a, b), synth.observe(cams, [a, b])


@pytest.mark.parametrize("update", ["paper", "levenberg_marquardt"])
def test_two_people_side_by_side_are_not_swapped(body, pair, update):
    (a, b), obs = pair
    toward = np.array([0.0, 0.1, 0.0])          # each starts 10 cm towards the other
    start = (a.with_root(position=a.root_position + toward).with_angles(SK, r_elbow_flexion=0.7),
             b.with_root(position=b.root_position - toward).with_angles(SK, l_knee_flexion=0.6))
    res = fit_frame(SK, (body, body), obs, start, FitConfig(update=update))
    for fitted, own, other in zip(res.poses, (a, b), (b, a)):
        err = np.linalg.norm(fitted.root_position - own.root_position)
        assert err < 0.025
        assert np.linalg.norm(fitted.root_position - other.root_position) > 0.8
    assert abs(res.poses[0].angle(SK, "r_elbow_flexion") - 0.5) < 0.1
    assert abs(res.poses[1].angle(SK, "l_knee_flexion") - 0.4) < 0.1


def test_fit_frame_is_the_loop_of_fit_iteration(body, truth):
    pose, obs = truth
    start = pose.with_angle(SK, "r_knee_flexion", 0.7)
    cfg = FitConfig(max_iterations=4)
    res = fit_frame(SK, (body,), obs, (start,), cfg, record=True)
    poses, history = (start,), []
    for _ in range(cfg.max_iterations):
        rec = fit_iteration(SK, (body,), obs, poses, cfg)
        history.append(rec.residual_px)
        poses = rec.next_poses
    history.append(measure_residual(SK, (body,), obs, poses, cfg)[0])
    if res.converged:
        assert len(res.history) < len(history)
    np.testing.assert_array_equal(res.history, history[:len(res.history)])
    assert res.iterations == len(res.history) - 1 == len(res.records)
    for k, rec in enumerate(res.records):
        assert rec.residual_px == history[k]
    best = int(np.argmin(res.history))
    assert res.residual_px == res.history[best]
    if best < len(res.records):
        np.testing.assert_array_equal(res.poses[0].angles, res.records[best].poses[0].angles)
    else:
        np.testing.assert_array_equal(res.poses[0].angles, poses[0].angles)


def test_records_carry_the_diagnostics(body, truth):
    pose, obs = truth
    res = fit_frame(SK, (body,), obs, (pose.with_angle(SK, "r_knee_flexion", 0.7),),
                    FitConfig(max_iterations=2), record=True)
    rec = res.records[0]
    assert len(rec.cameras) == 4 and len(rec.persons) == 1
    for cam in rec.cameras:
        assert cam.forces.forces_2d.shape == (len(cam.contour), 2)
        assert cam.n_points == int(cam.forces.kept.sum())
    step = rec.persons[0]
    assert step.moments.shape == (SK.n_joints, 3) and step.dphi.shape == (SK.n_dofs,)
    assert step.dphi[SK.dof_index("r_knee_flexion")] < 0       # back towards 0.5
    np.testing.assert_array_equal(rec.next_poses[0].angles,
                                  np.clip(pose.with_angle(SK, "r_knee_flexion", 0.7).angles
                                          + step.dphi, SK.lower, SK.upper))


def finite(res):
    values = [res.residual_px, res.history, res.residual_per_camera]
    for p in res.poses:
        values += [p.root_position, p.root_rotvec, p.angles]
    for rec in res.records:
        for cam in rec.cameras:
            if cam is not None:
                values += [cam.forces.forces_2d, cam.forces.forces_3d, cam.forces.T]
        for step in rec.persons:
            values += [step.increment.dq, step.moments]
    return all(np.all(np.isfinite(v)) for v in values)


def test_degenerate_inputs_leave_the_pose_unchanged(body, synth, truth):
    pose, obs = truth
    start = pose.with_angle(SK, "r_knee_flexion", 0.7)
    cams = [o.camera for o in obs]
    cases = {
        "no fields": tuple(CameraObservation(c, None) for c in cams),
        "empty fields": tuple(CameraObservation(c, DistanceField.empty((c.height, c.width))) for c in cams),
        "no cameras": (),
    }
    for name, observations in cases.items():
        res = fit_frame(SK, (body,), observations, (start,), FitConfig(), record=True)
        assert res.residual_px == 0.0 and finite(res), name
        np.testing.assert_array_equal(res.poses[0].angles, start.angles)
        np.testing.assert_array_equal(res.poses[0].root_position, start.root_position)
    # the body far outside every view: no contour points, and skin blobs with nobody near
    away = start.with_root(position=(40.0, 40.0, 1.0))
    blobs = tuple(CameraObservation(o.camera, o.field, ((10.0, 10.0),)) for o in obs)
    res = fit_frame(SK, (body,), blobs, (away,), FitConfig(), record=True)
    assert finite(res) and res.points_per_camera.sum() == 0
    np.testing.assert_array_equal(res.poses[0].root_position, away.root_position)
    # nobody at all
    none = fit_frame(SK, (), obs, (), FitConfig())
    assert none.poses == () and none.residual_px == 0.0


def test_errors_name_the_input(body, truth, synth):
    pose, obs = truth
    with pytest.raises(InputError, match="2 poses for 1 bodies"):
        fit_frame(SK, (body,), obs, (pose, pose))
    with pytest.raises(InputError, match=r"camera 'cam0': field: shape \(240, 320\), expected \(120, 160\)"):
        CameraObservation(obs[0].camera.scaled(0.5), obs[0].field)
    with pytest.raises(InputError, match="a FitConfig"):
        fit_iteration(SK, (body,), obs, (pose,), {"update": "paper"})
    with pytest.raises(InputError, match="skin_blobs"):
        CameraObservation(obs[0].camera, obs[0].field, ((1.0, float("nan")),))
    assert isinstance(body, BodyModel) and N_ROOT == 6


def test_a_person_missing_from_the_images_is_not_pulled_onto_the_other(body, pair, synth):
    """Only B is seen; A is still modelled (it left, or the silhouette missed it). Every image
    contour near A is B's: A must stay put instead of being dragged onto B."""
    (a, b), obs = pair
    only_b = synth.observe([o.camera for o in obs], [b])
    for update in ("paper", "levenberg_marquardt"):
        res = fit_frame(SK, (body, body), only_b, (a, b), FitConfig(update=update))
        assert np.linalg.norm(res.poses[0].root_position - a.root_position) < 0.01, update
        assert np.linalg.norm(res.poses[1].root_position - b.root_position) < 0.01, update
