"""The paper's Jacobian-transpose update against hand-computed moments and steps."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose, forward_kinematics, joint_axes_world
from tracker_core.fitting import (
    N_ROOT,
    FitConfig,
    ForcePoints,
    GroupGains,
    apply_increment,
    joint_moments,
    paper_increment,
    paper_step,
    point_jacobian,
)

DIMS = BodyDimensions()
REST = Pose.rest(SK, root_position=(0.0, 0.0, DIMS.hip_height))
ELBOW = N_ROOT + SK.dof_index("r_elbow_flexion")


def joint(pose, name):
    return forward_kinematics(SK, DIMS, pose).joint_positions[SK.joint_index(name)]


def test_moments_by_hand():
    x = joint(REST, "r_elbow") + np.array([0.0, 0.0, -0.2])      # 20 cm down the forearm
    f = np.array([[0.01, 0.0, 0.0]])                              # pushed forward 1 cm
    kin = forward_kinematics(SK, DIMS, REST)
    m = joint_moments(SK, kin.joint_positions, x[None], np.array([SK.link_index("r_forearm")]),
                      f, np.ones(1))
    np.testing.assert_allclose(m[SK.joint_index("r_elbow")], [0.0, -0.002, 0.0], atol=1e-15)
    lever = DIMS.upper_arm_length + 0.2                           # (r_se + r_ch) of Eq. 8
    np.testing.assert_allclose(m[SK.joint_index("r_shoulder")], [0.0, -0.01 * lever, 0.0], atol=1e-12)
    for other in ("l_elbow", "l_shoulder", "r_knee", "r_wrist", "neck"):
        np.testing.assert_array_equal(m[SK.joint_index(other)], 0.0)
    # the elbow axis at rest is -y: s . M > 0, flexion, which brings the forearm forward
    axes, _ = joint_axes_world(SK, DIMS, REST)
    assert axes[SK.dof_index("r_elbow_flexion")] @ m[SK.joint_index("r_elbow")] > 0


def forearm_points(pose, n=60, seed=0):
    rng = np.random.default_rng(seed)
    kin = forward_kinematics(SK, DIMS, pose)
    frame = kin.world_from_link[SK.link_index("r_forearm")]
    local = np.stack([rng.uniform(-0.02, 0.02, n), rng.uniform(-0.02, 0.02, n),
                      rng.uniform(-DIMS.forearm_length, -0.05, n)], axis=1)
    return local @ frame[:3, :3].T + frame[:3, 3], np.full(n, SK.link_index("r_forearm"))


def rotation_forces(pose, x, dof, delta):
    """The (linear) displacement of points under ``delta`` radians of DOF ``dof``."""
    axes, pivots = joint_axes_world(SK, DIMS, pose)
    return delta * np.cross(axes[dof], x - pivots[dof])


@pytest.mark.parametrize("line_search", [True, False])
def test_one_dof_step_is_the_rotation_that_made_the_forces(line_search):
    pose = REST.with_angles(SK, r_elbow_flexion=0.5)
    x, link = forearm_points(pose)
    f3 = rotation_forces(pose, x, SK.dof_index("r_elbow_flexion"), 0.05)
    d3 = f3 / np.linalg.norm(f3, axis=1, keepdims=True)
    pts = ForcePoints(x, link, f3, d3, np.ones(len(x)))
    cfg = FitConfig(active_groups=("elbow",), paper_line_search=line_search)
    inc = paper_increment(SK, DIMS, pose, pts, None, cfg)
    assert inc.dq[ELBOW] == pytest.approx(0.05, rel=1e-9)
    assert np.count_nonzero(inc.dq) == 1
    assert inc.support[ELBOW] == len(x) and inc.support[N_ROOT + SK.dof_index("l_elbow_flexion")] == 0


def test_line_search_never_overshoots_the_linear_error():
    """Every paper DOF and the root answer one elbow rotation: the full Jacobi step overshoots."""
    pose = REST.with_angles(SK, r_elbow_flexion=0.5, r_shoulder_roll=0.3)
    x, link = forearm_points(pose)
    f3 = rotation_forces(pose, x, SK.dof_index("r_elbow_flexion"), 0.05)
    d3 = f3 / np.linalg.norm(f3, axis=1, keepdims=True)
    pts = ForcePoints(x, link, f3, d3, np.ones(len(x)))
    jac = point_jacobian(SK, DIMS, pose, x, link)

    def remaining(dq):   # |error - predicted motion|^2 along the observed directions
        moved = np.einsum("nkc,k->nc", jac, dq)
        return float((np.einsum("nc,nc->n", d3, f3 - moved) ** 2).sum())

    uncapped = dict(max_step_rad=1.0, max_step_m=1.0)
    free = paper_increment(SK, DIMS, pose, pts, None, FitConfig(paper_line_search=False, **uncapped))
    searched = paper_increment(SK, DIMS, pose, pts, None, FitConfig(**uncapped))
    start = remaining(np.zeros(N_ROOT + SK.n_dofs))
    assert remaining(free.dq) > start          # the uncoordinated full steps overshoot
    assert remaining(searched.dq) < 0.8 * start
    assert searched.dq[ELBOW] > 0


def test_uniform_force_translates_the_root():
    x, link = forearm_points(REST)
    f3 = np.tile([0.01, 0.0, 0.0], (len(x), 1))
    d3 = np.tile([1.0, 0.0, 0.0], (len(x), 1))
    inc = paper_increment(SK, DIMS, REST, ForcePoints(x, link, f3, d3, np.ones(len(x))), None,
                          FitConfig(active_groups=("root_translation",)))
    np.testing.assert_allclose(inc.dq[:3], [0.01, 0.0, 0.0], atol=1e-12)
    assert not inc.dq[3:].any()
    np.testing.assert_allclose(inc.force_sum, [0.01 * len(x), 0.0, 0.0])


def test_caps_limits_gains_and_nothing():
    pose = REST.with_angles(SK, r_elbow_flexion=2.5)
    x, link = forearm_points(pose)
    f3 = rotation_forces(pose, x, SK.dof_index("r_elbow_flexion"), 5.0)     # absurdly large
    pts = ForcePoints(x, link, f3, f3 / np.linalg.norm(f3, axis=1, keepdims=True), np.ones(len(x)))
    cfg = FitConfig(max_step_rad=0.1, max_step_m=0.02)
    inc = paper_increment(SK, DIMS, pose, pts, None, cfg)
    assert np.abs(inc.dq[N_ROOT:]).max() <= 0.1 + 1e-12
    assert np.linalg.norm(inc.dq[:3]) <= 0.02 + 1e-12 and np.linalg.norm(inc.dq[3:6]) <= 0.1 + 1e-12
    stepped = paper_step(SK, DIMS, pose, pts, None, cfg)
    assert stepped.angle(SK, "r_elbow_flexion") == pytest.approx(2.6)           # the joint limit
    frozen = paper_increment(SK, DIMS, pose, pts, None, FitConfig(gains=GroupGains(elbow=0.0)))
    assert frozen.dq[ELBOW] == 0.0
    none = paper_increment(SK, DIMS, pose, ForcePoints.empty(), None, cfg)
    assert not none.dq.any() and none.moments.shape == (SK.n_joints, 3)


def test_skin_rows_move_only_their_columns():
    pose = REST.with_angles(SK, r_elbow_flexion=1.0)
    hand = forward_kinematics(SK, DIMS, pose).joint_positions[SK.joint_index("r_wrist")]
    cols = np.zeros((2, N_ROOT + SK.n_dofs), bool)
    cols[:, ELBOW] = True
    axes = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    f3 = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.03]])   # the hand should go up 3 cm
    skin = ForcePoints(np.stack([hand, hand]), np.full(2, SK.link_index("r_hand")), f3, axes,
                       np.ones(2), columns=cols)
    inc = paper_increment(SK, DIMS, pose, ForcePoints.empty(), skin, FitConfig())
    assert inc.dq[ELBOW] > 0 and np.count_nonzero(inc.dq) == 1
    # one-DOF Newton step: the hand's vertical motion per radian is the forearm's horizontal reach
    _, pivots = joint_axes_world(SK, DIMS, pose)
    reach = np.hypot(*(hand - pivots[SK.dof_index("r_elbow_flexion")])[:2])
    assert inc.dq[ELBOW] == pytest.approx(0.03 / reach, rel=0.02)


def test_apply_increment_composes_the_root_rotation():
    dq = np.zeros(N_ROOT + SK.n_dofs)
    dq[5] = 0.3
    p = apply_increment(SK, REST.with_root(rotvec=(0.0, 0.0, 0.2)), dq)
    np.testing.assert_allclose(p.root_rotvec, [0.0, 0.0, 0.5], atol=1e-12)
