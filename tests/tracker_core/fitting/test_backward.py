"""The backward term: the image contour matched to the model contour, and its rows in the fit."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.field import FieldConfig, compute_distance_field
from tracker_core.fitting import FitConfig, fit_frame, fit_iteration
from tracker_core.fitting.backward import image_contour_points, match_backward

W, H = 160, 120
CENTRE = np.array([80.3, 60.7])
R = 30.0


def disc_field(radius: float = R):
    v, u = np.mgrid[0:H, 0:W]
    inside = np.hypot(u - CENTRE[0], v - CENTRE[1]) <= radius
    return compute_distance_field(np.where(inside, -0.5, 0.5), FieldConfig())


def circle(radius: float, n: int = 720) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return CENTRE + radius * np.column_stack([np.cos(a), np.sin(a)])


def test_image_contour_points_lie_on_the_discs_circle():
    points = image_contour_points(disc_field())
    r = np.hypot(*(points - CENTRE).T)
    # A binary disc's outline is within half a pixel of the circle; the points are moved
    # from the contour pixels' centres onto the field's zero level.
    assert len(points) > 150
    assert np.abs(r - R).max() < 0.8
    assert abs(np.mean(r) - R) < 0.25


def test_image_contour_points_are_cached_and_read_only():
    field = disc_field()
    a, b = image_contour_points(field), image_contour_points(field)
    assert a is b
    with pytest.raises(ValueError):
        a[0, 0] = 0.0


def test_each_image_point_is_matched_to_its_nearest_model_point():
    field = disc_field()
    model = circle(R + 5.0)
    m = match_backward(field, model, np.ones(len(model), bool), max_distance_px=40.0)
    image = image_contour_points(field)
    assert len(m) == len(image)
    # Brute force: every pair of points.
    d_all = np.linalg.norm(image[:, None, :] - model[None, :, :], axis=2)
    np.testing.assert_allclose(m.distance_px, d_all.min(axis=1), atol=1e-9)
    np.testing.assert_allclose(m.distance_px, 5.0, atol=0.8)
    # Directions run from the image point out to the model point: radially outwards here.
    radial = (image - CENTRE) / np.hypot(*(image - CENTRE).T)[:, None]
    assert (np.sum(m.direction * radial, axis=1) > 0.97).all()


def test_far_image_points_and_dropped_model_points_are_left_out():
    field = disc_field()
    model = circle(R + 5.0)
    assert len(match_backward(field, model, np.ones(len(model), bool), max_distance_px=3.0)) == 0
    kept = model[:, 0] > CENTRE[0]  # only the right half of the model takes part
    m = match_backward(field, model, kept, max_distance_px=40.0)
    assert kept[m.point].all()
    assert len(match_backward(field, model, np.zeros(len(model), bool), max_distance_px=40.0)) == 0


def test_stride_takes_every_kth_image_point():
    field = disc_field()
    model = circle(R + 1.0)
    everything = match_backward(field, model, np.ones(len(model), bool), max_distance_px=40.0)
    every_third = match_backward(field, model, np.ones(len(model), bool), max_distance_px=40.0,
                                 stride=3)
    np.testing.assert_array_equal(every_third.point, everything.point[::3])


def test_pixels_without_gradient_are_left_out():
    field = disc_field()
    left = np.zeros((H, W), bool)
    left[:, : int(CENTRE[0])] = True
    points = image_contour_points(field.without_gradient(left))
    assert len(points) > 50
    assert (points[:, 0] > CENTRE[0] - 1.0).all()


@pytest.fixture(scope="module")
def raised(synth):
    pose = synth.STAND.with_angles(SK, r_shoulder_roll=0.5, l_elbow_flexion=0.6)
    cams = synth.ring(4)
    return pose, synth.observe(cams, [pose])


def test_backward_residual_is_the_chamfer_distance_and_least_at_the_true_pose(body, raised):
    pose, obs = raised
    cfg = FitConfig(backward_weight=1.0)

    def backward_mean(p):
        rec = fit_iteration(SK, (body,), obs, (p,), cfg)
        d = np.concatenate([c.backward.distance_px for c in rec.cameras])
        return float(d.mean()), rec

    at_truth, rec = backward_mean(pose)
    # Independent check on every camera: brute-force nearest kept model point per matched
    # image point; the image points left out are inside the projected model.
    for c, o in zip(rec.cameras, obs):
        m = c.backward
        model = c.contour.pixels[c.forces.kept]
        nearest = np.linalg.norm(m.pixels[:, None] - model[None], axis=2).min(axis=1)
        np.testing.assert_allclose(m.distance_px, nearest, atol=1e-9)
        image = image_contour_points(o.field)[:: cfg.backward_stride]
        matched = {tuple(p) for p in m.pixels}
        left_out = np.array([p for p in image if tuple(p) not in matched])
        assert len(left_out) < 0.15 * len(image)
        near_model = cv2.dilate(c.contour.mask.view(np.uint8), np.ones((7, 7), np.uint8))
        u, v = np.rint(left_out).astype(int).T
        assert near_model[v, u].all()
    # About the half pixel of the binary silhouette at the truth, more off it.
    assert at_truth < 1.0
    off, _ = backward_mean(pose.with_angle(SK, "r_shoulder_roll", 0.2))
    assert off > at_truth + 0.3
    assert rec.objective_px == pytest.approx(rec.residual_px + at_truth)


@pytest.mark.parametrize("dof, delta", [("r_shoulder_roll", -0.2), ("l_elbow_flexion", 0.3),
                                        ("r_knee_flexion", 0.3)])
def test_a_perturbed_dof_is_recovered_with_the_backward_term(body, raised, dof, delta):
    pose, obs = raised
    start = pose.with_angle(SK, dof, pose.angle(SK, dof) + delta)
    res = fit_frame(SK, (body,), obs, (start,), FitConfig(backward_weight=0.5, max_iterations=40))
    err = res.poses[0].angles - pose.angles
    assert abs(err[SK.dof_index(dof)]) < 0.04
    assert np.abs(err).max() < 0.07


def test_weight_zero_or_the_paper_update_computes_no_backward_term(body, raised):
    pose, obs = raised
    for cfg in (FitConfig(backward_weight=0.0), FitConfig(update="paper", backward_weight=1.0)):
        rec = fit_iteration(SK, (body,), obs, (pose,), cfg)
        assert all(c.backward is None for c in rec.cameras)
        assert rec.objective_px == rec.residual_px


def test_only_silhouette_components_the_model_is_pulled_to_take_part():
    # Two discs 20 px apart; the model outlines the left one only.
    v, u = np.mgrid[0:H, 0:W]
    left, right = np.array([45.0, 60.0]), np.array([115.0, 60.0])
    inside = (np.hypot(u - left[0], v - left[1]) <= 25) | (np.hypot(u - right[0], v - right[1]) <= 25)
    field = compute_distance_field(np.where(inside, -0.5, 0.5), FieldConfig())
    a = np.linspace(0.0, 2 * np.pi, 360, endpoint=False)
    model = left + 27.0 * np.column_stack([np.cos(a), np.sin(a)])
    s = field.sample(model)
    targets = model - (s.T + 0.5)[:, None] * s.grad
    kept = np.ones(len(model), bool)
    free = match_backward(field, model, kept, max_distance_px=60.0)
    held = match_backward(field, model, kept, max_distance_px=60.0, model_targets=targets)
    assert (free.pixels[:, 0] > 80).any()           # the right disc's outline, within reach
    assert len(held) > 100 and (held.pixels[:, 0] < 80).all()


def test_the_compiled_matching_gives_the_numpy_codes_matches(body, raised):
    from tracker_core.fitting.backward import _image_contour, _match_backward_numpy
    pose, obs = raised
    rec = fit_iteration(SK, (body,), obs, (pose.with_angle(SK, "r_shoulder_roll", 0.2),),
                        FitConfig(backward_weight=1.0))
    for c, o in zip(rec.cameras, obs):
        targets = c.contour.pixels - (c.forces.T + 0.5)[:, None] * c.forces.gradient
        for kw in ({}, {"model_mask": c.contour.mask, "model_targets": targets}):
            fast = match_backward(o.field, c.contour.pixels, c.forces.kept, max_distance_px=40.0,
                                  stride=2, **kw)
            slow = _match_backward_numpy(*_image_contour(o.field), c.contour.pixels, c.forces.kept,
                                         40.0, 2, kw.get("model_mask"), kw.get("model_targets"))
            assert len(fast) == len(slow) > 50
            np.testing.assert_array_equal(fast.pixels, slow.pixels)
            np.testing.assert_array_equal(fast.distance_px, slow.distance_px)  # ties aside,
            same = fast.point == slow.point                                    # the same point
            assert same.mean() > 0.99
            np.testing.assert_allclose(fast.direction[same], slow.direction[same], atol=1e-12)
