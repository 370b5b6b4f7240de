"""Rotations and rigid transforms.

Rotations are stored as rotation vectors (axis * angle, radians) or (3, 3) matrices; rigid
transforms as (4, 4) float64 matrices named by their frames, ``a_from_b``, so that
``p_a = a_from_b @ p_b``. Rodrigues' formula is written out here (vectorised) rather than
called per point, because the tracker evaluates it for every DOF at every iteration.
"""

from __future__ import annotations

import math

import numpy as np

_EPS = 1e-12


def matrix_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices from rotation vectors (Rodrigues).

    Parameters
    ----------
    rotvec : ndarray of shape (3,) or (N, 3), radians
        Axis times angle.

    Returns
    -------
    ndarray of shape (3, 3) or (N, 3, 3), float64
    """
    r = np.asarray(rotvec, dtype=np.float64)
    if r.shape[-1] != 3:
        raise ValueError(f"rotvec: shape {r.shape}, expected (3,) or (N, 3)")
    single = r.ndim == 1
    r = r.reshape(-1, 3)
    theta = np.linalg.norm(r, axis=1)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    k = r / safe[:, None]
    s = np.where(small, 0.0, np.sin(theta))
    c = np.where(small, 1.0, np.cos(theta))
    kx, ky, kz = k[:, 0], k[:, 1], k[:, 2]
    zero = np.zeros_like(kx)
    kmat = np.stack(
        [np.stack([zero, -kz, ky], -1), np.stack([kz, zero, -kx], -1), np.stack([-ky, kx, zero], -1)],
        axis=1,
    )
    out = np.eye(3) + s[:, None, None] * kmat + (1.0 - c)[:, None, None] * (kmat @ kmat)
    # For tiny angles use the first-order term so that gradients stay exact to O(theta^2).
    if np.any(small):
        rs = r[small]
        skew = np.zeros((rs.shape[0], 3, 3))
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -rs[:, 2], rs[:, 1], -rs[:, 0]
        skew = skew - np.transpose(skew, (0, 2, 1))
        out[small] = np.eye(3) + skew
    return out[0] if single else out


def rotvec_from_matrix(matrix: np.ndarray) -> np.ndarray:
    """Rotation vectors from rotation matrices.

    Parameters
    ----------
    matrix : ndarray of shape (3, 3) or (N, 3, 3)

    Returns
    -------
    ndarray of shape (3,) or (N, 3), radians, angle in [0, pi]
    """
    from scipy.spatial.transform import Rotation

    m = np.asarray(matrix, dtype=np.float64)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"matrix: shape {m.shape}, expected (3, 3) or (N, 3, 3)")
    return Rotation.from_matrix(m).as_rotvec()


def _quaternion(x: float, y: float, z: float) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation vector (scalar maths)."""
    angle = math.sqrt(x * x + y * y + z * z)
    if angle <= 1e-3:  # Taylor series of sin(angle / 2) / angle
        a2 = angle * angle
        scale = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0
    else:
        scale = math.sin(0.5 * angle) / angle
    return scale * x, scale * y, scale * z, math.cos(0.5 * angle)


def compose_rotvecs(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The rotation vector of ``R(first) @ R(second)``, (3,) radians, angle in [0, pi].

    Scalar quaternion maths: the same rotation as
    ``rotvec_from_matrix(matrix_from_rotvec(first) @ matrix_from_rotvec(second))`` (equal up
    to float rounding) at a small fraction of its cost, for the per-iteration pose update.
    """
    x1, y1, z1, w1 = _quaternion(float(first[0]), float(first[1]), float(first[2]))
    x2, y2, z2, w2 = _quaternion(float(second[0]), float(second[1]), float(second[2]))
    # Hamilton product q1 q2 (scalar last): R(q1 q2) = R(q1) R(q2)
    x = w1 * x2 + w2 * x1 + (y1 * z2 - z1 * y2)
    y = w1 * y2 + w2 * y1 + (z1 * x2 - x1 * z2)
    z = w1 * z2 + w2 * z1 + (x1 * y2 - y1 * x2)
    w = w1 * w2 - (x1 * x2 + y1 * y2 + z1 * z2)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if w < 0.0:
        norm = -norm
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    angle = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
    if angle <= 1e-3:  # Taylor series of angle / sin(angle / 2)
        a2 = angle * angle
        scale = 2.0 + a2 / 12.0 + 7.0 * a2 * a2 / 2880.0
    else:
        scale = angle / math.sin(0.5 * angle)
    return np.array([scale * x, scale * y, scale * z])


def matrix_about_axis(axis: np.ndarray, angle: float | np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` (radians, right-handed) about the unit ``axis`` (3,).

    ``angle`` may be an (N,) array, giving (N, 3, 3).
    """
    a = np.asarray(axis, dtype=np.float64)
    a = a / max(np.linalg.norm(a), _EPS)
    ang = np.asarray(angle, dtype=np.float64)
    return matrix_from_rotvec(a * ang[..., None]) if ang.ndim else matrix_from_rotvec(a * float(ang))


def transform_from(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(4, 4) rigid transform from a (3, 3) rotation and a (3,) translation."""
    t = np.eye(4)
    t[:3, :3] = np.asarray(rotation, dtype=np.float64)
    t[:3, 3] = np.asarray(translation, dtype=np.float64).reshape(3)
    return t


def invert_transform(a_from_b: np.ndarray) -> np.ndarray:
    """Inverse of a rigid (4, 4) transform: returns ``b_from_a``."""
    m = np.asarray(a_from_b, dtype=np.float64)
    r = m[..., :3, :3]
    t = m[..., :3, 3]
    out = np.zeros_like(m)
    rt = np.swapaxes(r, -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, t)
    out[..., 3, 3] = 1.0
    return out


def apply_transform(a_from_b: np.ndarray, points_in_b: np.ndarray) -> np.ndarray:
    """Map (N, 3) points from frame b to frame a with a (4, 4) transform ``a_from_b``."""
    p = np.asarray(points_in_b, dtype=np.float64)
    m = np.asarray(a_from_b, dtype=np.float64)
    return p @ m[:3, :3].T + m[:3, 3]
