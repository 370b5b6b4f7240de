"""Point motion per pose parameter: the dense Jacobian against finite differences of the
forward kinematics, and the per-link sums against the dense sums."""

from __future__ import annotations

import numpy as np

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose, forward_kinematics
from tracker_core.fitting import N_ROOT, MotionBasis, apply_increment, point_jacobian

DIMS = BodyDimensions()


def _pose(rng):
    return Pose(np.array([0.1, 0.2, 0.9]), np.array([0.1, -0.2, 0.3]),
                rng.uniform(0.0, 0.4, SK.n_dofs)).clipped(SK)


def _points_on_links(pose, local):
    kin = forward_kinematics(SK, DIMS, pose)
    return np.einsum("lij,lj->li", kin.world_from_link[:, :3, :3], local) + kin.world_from_link[:, :3, 3]


def test_point_jacobian_matches_finite_differences_of_the_kinematics():
    rng = np.random.default_rng(3)
    pose = _pose(rng)
    local = rng.normal(0.0, 0.1, (SK.n_links, 3))   # one point fixed in every link frame
    links = np.arange(SK.n_links)
    x = _points_on_links(pose, local)
    jac = point_jacobian(SK, DIMS, pose, x, links)
    eps = 1e-6
    for k in range(N_ROOT + SK.n_dofs):
        dq = np.zeros(N_ROOT + SK.n_dofs)
        dq[k] = eps
        moved = _points_on_links(apply_increment(SK, pose, dq), local)
        np.testing.assert_allclose((moved - x) / eps, jac[:, k], atol=2e-5, err_msg=f"entry {k}")


def test_dof_moves_only_links_below_its_joint():
    pose = Pose.rest(SK, (0.0, 0.0, 1.0))
    links = np.array([SK.link_index("r_forearm"), SK.link_index("l_forearm"), SK.link_index("chest")])
    jac = point_jacobian(SK, DIMS, pose, np.ones((3, 3)), links)
    elbow = N_ROOT + SK.dof_index("r_elbow_flexion")
    assert np.any(jac[0, elbow] != 0) and np.all(jac[1:, elbow] == 0)


def test_basis_sums_equal_the_dense_sums():
    rng = np.random.default_rng(4)
    pose = _pose(rng)
    n = 400
    x = rng.normal(0.0, 0.5, (n, 3))
    link = rng.integers(0, SK.n_links, n)
    d = rng.normal(size=(n, 3))
    w = rng.random(n)
    jac = point_jacobian(SK, DIMS, pose, x, link)
    a = np.einsum("nkc,nc->nk", jac, d)
    basis = MotionBasis.at(SK, DIMS, pose)
    np.testing.assert_allclose(basis.along(x, link, d), a, atol=1e-12)
    np.testing.assert_allclose(basis.normal_matrix(x, link, d, w), a.T @ (a * w[:, None]), atol=1e-10)
    np.testing.assert_allclose(basis.normal_diagonal(x, link, d, w), w @ (a * a), atol=1e-10)
    np.testing.assert_allclose(basis.gradient(x, link, d, w), w @ a, atol=1e-10)
    np.testing.assert_allclose(basis.squared_norms(x, link, w), w @ (jac * jac).sum(axis=2), atol=1e-10)
    u = rng.normal(size=a.shape[1])
    np.testing.assert_allclose(basis.motion_along(x, link, d, u), a @ u, atol=1e-12)
    np.testing.assert_array_equal(basis.support(link), (np.abs(jac).sum(axis=2) > 0).sum(axis=0))


def test_basis_of_no_points_is_zero():
    basis = MotionBasis.at(SK, DIMS, Pose.rest(SK))
    z3, zi, z = np.zeros((0, 3)), np.zeros(0, np.intp), np.zeros(0)
    assert not basis.normal_matrix(z3, zi, z3, z).any()
    assert not basis.squared_norms(z3, zi, z).any()
    assert not basis.support(zi).any()
