"""The least-squares step: pinhole Jacobian, Huber weights, exact recovery of a linear problem."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose
from tracker_core.fitting import (
    N_ROOT,
    FitConfig,
    MotionBasis,
    ResidualRows,
    huber_weights,
    least_squares_increment,
    least_squares_step,
    pinhole_jacobian,
)
from tracker_core.geometry import Camera

DIMS = BodyDimensions()
POSE = Pose.rest(SK, root_position=(0.0, 0.0, DIMS.hip_height)).with_angles(
    SK, r_elbow_flexion=0.6, l_knee_flexion=0.4, r_shoulder_roll=0.3)


def test_pinhole_jacobian_matches_finite_differences():
    cam = Camera.look_at("c", 320, 240, centre_in_world=(3.0, 1.0, 1.5),
                         target_in_world=(0.0, 0.0, 1.0), focal_px=300.0)
    x = np.random.default_rng(0).normal([0.0, 0.0, 1.0], 0.4, (50, 3))
    jac = pinhole_jacobian(cam, x)
    for c in range(3):
        step = np.zeros(3)
        step[c] = 1e-6
        numeric = (cam.project(x + step) - cam.project(x - step)) / 2e-6
        np.testing.assert_allclose(jac[:, :, c], numeric, rtol=1e-6, atol=1e-6)
    behind = pinhole_jacobian(cam, np.array([[6.0, 2.0, 2.0]]))
    assert not behind.any()


def test_huber_weights():
    np.testing.assert_allclose(huber_weights(np.array([0.0, -2.0, 3.0, -6.0, 30.0]), 3.0),
                               [1.0, 1.0, 1.0, 0.5, 0.1])


def linear_problem(dq_true, n=600, seed=1):
    """Residual rows whose linearisation is exact: r_i = -(g_i . J(X_i) dq_true)."""
    rng = np.random.default_rng(seed)
    link = rng.integers(0, SK.n_links, n)
    x = rng.normal([0.0, 0.0, 1.0], 0.4, (n, 3))
    g = rng.normal(0.0, 300.0, (n, 3))                      # px per metre
    a = MotionBasis.at(SK, DIMS, POSE).along(x, link, g)
    return ResidualRows(x, link, -(a @ dq_true), g, np.ones(n))


def active_vector(config):
    return config.active_parameters(SK)


def test_gauss_newton_solves_an_exact_linear_problem():
    cfg = FitConfig(update="gauss_newton", huber_px=1e6, max_step_rad=1.0, max_step_m=1.0)
    dq_true = np.where(active_vector(cfg), np.random.default_rng(2).normal(0.0, 0.02, N_ROOT + SK.n_dofs), 0.0)
    inc = least_squares_increment(SK, DIMS, POSE, linear_problem(dq_true), None, cfg)
    np.testing.assert_allclose(inc.dq, dq_true, atol=1e-7)


def test_levenberg_marquardt_is_shorter_and_inactive_entries_stay_put():
    cfg = FitConfig(update="levenberg_marquardt", lm_damping=1.0, huber_px=1e6,
                    max_step_rad=1.0, max_step_m=1.0)
    dq_true = np.where(active_vector(cfg), 0.02, 0.0)
    rows = linear_problem(dq_true)
    lm = least_squares_increment(SK, DIMS, POSE, rows, None, cfg)
    gn = least_squares_increment(SK, DIMS, POSE, rows, None,
                                 FitConfig(update="gauss_newton", huber_px=1e6))
    assert np.linalg.norm(lm.dq) < np.linalg.norm(gn.dq)
    assert lm.dq @ dq_true > 0
    assert not lm.dq[~active_vector(cfg)].any()


def test_huber_limits_an_outlier():
    cfg = FitConfig(update="gauss_newton", active_groups=("root_translation",), huber_px=2.0)
    x = np.tile([0.0, 0.0, 1.0], (20, 1))
    g = np.tile([100.0, 0.0, 0.0], (20, 1))   # 100 px per metre along x
    r = np.full(20, 1.0)
    r[0] = 1000.0                              # one wild point
    rows = ResidualRows(x, np.zeros(20, np.intp), r, g, np.ones(20))
    inc = least_squares_increment(SK, DIMS, POSE, rows, None, cfg)
    # weighted mean residual: 19 points of 1 px (weight 1) and one of 1000 px with weight
    # 2/1000, (19 + 2) / (19 + 0.002) px, against 1000 / 20 + 0.95 = 50.95 px unweighted
    assert inc.dq[0] == pytest.approx(-(19.0 + 2.0) / 19.002 / 100.0, rel=1e-6)


def test_no_rows_no_step():
    empty = ResidualRows(np.zeros((0, 3)), np.zeros(0, np.intp), np.zeros(0), np.zeros((0, 3)), np.zeros(0))
    cfg = FitConfig(update="levenberg_marquardt")
    assert not least_squares_increment(SK, DIMS, POSE, empty, None, cfg).dq.any()
    assert least_squares_step(SK, DIMS, POSE, empty, None, cfg).angles.tolist() == POSE.angles.tolist()
