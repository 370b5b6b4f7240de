"""Kinematics and posing shortcuts against the functions they combine."""

from __future__ import annotations

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import forward_kinematics, forward_kinematics_with_axes, joint_axes_world
from tracker_core.body.mesh import build_body_mesh
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import DEFAULT_SKELETON as SK

D = BodyDimensions()


def _pose(seed: int) -> Pose:
    rng = np.random.default_rng(seed)
    return Pose(np.array([0.1, -0.2, 0.9]), rng.normal(0.0, 0.5, 3),
                rng.uniform(-0.4, 0.4, SK.n_dofs)).clipped(SK)


def test_forward_kinematics_with_axes_is_both_functions():
    for seed in range(3):
        pose = _pose(seed)
        kin, axes, pivots = forward_kinematics_with_axes(SK, D, pose)
        ref = forward_kinematics(SK, D, pose)
        ref_axes, ref_pivots = joint_axes_world(SK, D, pose)
        np.testing.assert_array_equal(kin.world_from_link, ref.world_from_link)
        np.testing.assert_array_equal(kin.joint_positions, ref.joint_positions)
        np.testing.assert_array_equal(kin.markers, ref.markers)
        np.testing.assert_array_equal(axes, ref_axes)
        np.testing.assert_array_equal(pivots, ref_pivots)


def test_vertices_one_per_column():
    mesh = build_body_mesh(SK, D)
    kin = forward_kinematics(SK, D, _pose(5))
    v = mesh.vertices(kin)
    np.testing.assert_allclose(mesh.vertices_t(kin).T, v, rtol=0, atol=1e-14)
    h = mesh.vertices_t(kin, homogeneous=True)
    assert h.shape == (4, mesh.n_vertices)
    np.testing.assert_array_equal(h[3], 1.0)
    np.testing.assert_allclose(h[:3].T, v, rtol=0, atol=1e-14)
