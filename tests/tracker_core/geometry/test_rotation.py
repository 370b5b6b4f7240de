"""Rotation helpers against scipy's Rotation (an independent implementation) and known values."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracker_core.geometry import (
    apply_transform,
    invert_transform,
    matrix_about_axis,
    matrix_from_rotvec,
    rotvec_from_matrix,
    transform_from,
)


def test_matrix_from_rotvec_matches_scipy():
    r = np.random.default_rng(0).normal(size=(50, 3))
    np.testing.assert_allclose(matrix_from_rotvec(r), Rotation.from_rotvec(r).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(matrix_from_rotvec(r[0]), Rotation.from_rotvec(r[0]).as_matrix(), atol=1e-12)


def test_small_and_zero_angles():
    r = np.array([[0.0, 0.0, 0.0], [1e-10, -2e-10, 3e-10]])
    np.testing.assert_allclose(matrix_from_rotvec(r), Rotation.from_rotvec(r).as_matrix(), atol=1e-15)


def test_quarter_turn_about_z_known_value():
    np.testing.assert_allclose(matrix_about_axis([0, 0, 1], np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    batch = matrix_about_axis([0, 0, 2.0], np.array([0.0, np.pi]))
    np.testing.assert_allclose(batch[1] @ [1, 0, 0], [-1, 0, 0], atol=1e-12)


def test_rotvec_round_trip():
    r = np.random.default_rng(1).normal(size=(20, 3))
    r = r / np.linalg.norm(r, axis=1, keepdims=True) * np.random.default_rng(2).uniform(0, 3.0, (20, 1))
    np.testing.assert_allclose(rotvec_from_matrix(matrix_from_rotvec(r)), r, atol=1e-9)


def test_transform_inverse_and_apply():
    T = transform_from(matrix_from_rotvec([0.3, -0.2, 0.9]), [1.0, 2.0, -3.0])
    p = np.random.default_rng(3).normal(size=(10, 3))
    np.testing.assert_allclose(apply_transform(invert_transform(T), apply_transform(T, p)), p, atol=1e-12)
    np.testing.assert_allclose(invert_transform(T), np.linalg.inv(T), atol=1e-12)


def test_bad_shape_message():
    with pytest.raises(ValueError, match=r"rotvec: shape \(4,\)"):
        matrix_from_rotvec(np.zeros(4))
