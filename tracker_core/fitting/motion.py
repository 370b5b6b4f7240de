"""How points fixed on the links move when the pose parameters ``q`` change.

A person's ``q`` (see :mod:`tracker_core.fitting.config`) is the root translation ``t``, the
root rotation ``w`` (a world rotation vector applied about the root, ``R <- exp(w) R``) and the
joint angles. A small change ``dq_k`` moves a point ``X`` fixed on link ``l`` by
``dq_k J_k(X)`` (metres), with

    translation    J = e_k
    root rotation  J = e_k x (X - root)
    DOF d          J = s_d x (X - pivot_d)     on the links below its joint, else 0

(``s_d``, ``pivot_d`` from :func:`~tracker_core.body.kinematics.joint_axes_world`).
:func:`point_jacobian` forms these as a dense (N, 6 + D, 3) array, for checks and small sets.

The updates only ever need the motion *along a direction* ``n_i`` per point,
``a_ik = n_i . J_k(X_i)``, and sums over points of products of those. Each ``a_i`` is linear
in the 6-vector ``psi_i = [n_i, X_i x n_i]`` with a matrix that depends on the link only:

    a_i = B[l_i] @ psi_i,     B[l] of shape (6 + D, 6),

since ``(s x (X - P)) . n = s . (X x n) - (s x P) . n``. So the normal matrix
``sum_i w_i a_i a_i^T = sum_l B[l] (sum_{i on l} w_i psi_i psi_i^T) B[l]^T`` needs only
one 6 x 6 second moment per link: :class:`MotionBasis` computes it without forming the
(N, 6 + D) matrix, in time linear in N with no large matrix product (multi-threaded BLAS on
a busy machine turned a 2000 x 22 normal matrix into 10 ms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import joint_axes_world
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.fitting.config import N_ROOT

__all__ = ["point_jacobian", "MotionBasis"]

_EYE = np.eye(3)


def _skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def point_jacobian(skeleton: Skeleton, dims: BodyDimensions, pose: Pose,
                   points_in_world: np.ndarray, link: np.ndarray) -> np.ndarray:
    """Dense motion of points fixed on their links per unit change of each entry of ``q``.

    Parameters
    ----------
    skeleton, dims, pose
    points_in_world : ndarray of shape (N, 3), metres
    link : ndarray of shape (N,), intp

    Returns
    -------
    J : ndarray of shape (N, 6 + D, 3), float64
        ``J[i, k]`` = dX_i / dq_k (metres per metre or per radian), world.
    """
    x = np.asarray(points_in_world, dtype=np.float64).reshape(-1, 3)
    axes, pivots = joint_axes_world(skeleton, dims, pose)
    jac = np.zeros((x.shape[0], N_ROOT + skeleton.n_dofs, 3))
    jac[:, 0:3, :] = _EYE
    jac[:, 3:6, :] = np.cross(_EYE[None], (x - pose.root_position)[:, None, :])
    moved = skeleton.below[skeleton.dof_joint][:, np.asarray(link, dtype=np.intp)].T   # (N, D)
    jac[:, N_ROOT:, :] = np.cross(axes[None], x[:, None, :] - pivots[None]) * moved[..., None]
    return jac


def _psi(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(N, 6) ``[n, X x n]``."""
    return np.concatenate([directions, np.cross(points, directions)], axis=1)


@dataclass(frozen=True, eq=False)
class MotionBasis:
    """The per-link matrices ``B`` of one person at one pose (see the module docstring).

    Attributes
    ----------
    basis : ndarray of shape (L, 6 + D, 6), float64
    moved : ndarray of shape (L, D), bool
        Which DOFs move each link.
    n_links, n_params : int
    root : ndarray of shape (3,), the root position, metres
    axes, pivots : ndarray of shape (D, 3)
        :func:`~tracker_core.body.kinematics.joint_axes_world` at the pose.
    """

    basis: np.ndarray
    moved: np.ndarray
    n_links: int
    n_params: int
    root: np.ndarray
    axes: np.ndarray
    pivots: np.ndarray

    @classmethod
    def at(cls, skeleton: Skeleton, dims: BodyDimensions, pose: Pose) -> MotionBasis:
        """The basis of ``skeleton`` with ``dims`` at ``pose``."""
        axes, pivots = joint_axes_world(skeleton, dims, pose)
        moved = skeleton.below[skeleton.dof_joint].T.copy()                     # (L, D)
        n_links, n_params = skeleton.n_links, N_ROOT + skeleton.n_dofs
        b = np.zeros((n_links, n_params, 6))
        b[:, 0:3, 0:3] = _EYE
        b[:, 3:6, 0:3] = -_skew(pose.root_position)
        b[:, 3:6, 3:6] = _EYE
        mf = moved[:, :, None].astype(np.float64)
        b[:, N_ROOT:, 0:3] = -mf * np.cross(axes, pivots)[None]
        b[:, N_ROOT:, 3:6] = mf * axes[None]
        return cls(b, moved, n_links, n_params, np.array(pose.root_position, dtype=np.float64),
                   axes, pivots)

    # ----- per point --------------------------------------------------------------------
    def along(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """``a[i, k] = directions[i] . J_k(X_i)``, (N, 6 + D) (dense; for small N and tests)."""
        return np.einsum("nkj,nj->nk", self.basis[link], _psi(points, directions))

    def motion_along(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                     dq: np.ndarray) -> np.ndarray:
        """``directions[i] . (sum_k dq_k J_k(X_i))``: each point's motion under ``dq``, (N,)."""
        per_link = np.einsum("lkj,k->lj", self.basis, dq)                      # (L, 6)
        return np.einsum("nj,nj->n", per_link[link], _psi(points, directions))

    # ----- sums over points ---------------------------------------------------------------
    def _link_sums(self, link: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Sum ``values`` (N, ...) per link -> (L, ...)."""
        out = np.zeros((self.n_links,) + values.shape[1:])
        if len(link):
            flat = values.reshape(len(link), -1)
            order = np.argsort(link, kind="stable")
            sorted_link = link[order]
            starts = np.flatnonzero(np.r_[True, sorted_link[1:] != sorted_link[:-1]])
            out.reshape(self.n_links, -1)[sorted_link[starts]] = np.add.reduceat(flat[order], starts)
        return out

    def normal_matrix(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                      weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i a_i a_i^T``, (6 + D, 6 + D)."""
        psi = _psi(points, directions)
        second = self._link_sums(link, (weights[:, None, None] * psi[:, :, None]) * psi[:, None, :])
        return np.matmul(self.basis @ second, self.basis.transpose(0, 2, 1)).sum(axis=0)

    def normal_diagonal(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                        weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i a_ik^2``, (6 + D,)."""
        psi = _psi(points, directions)
        second = self._link_sums(link, (weights[:, None, None] * psi[:, :, None]) * psi[:, None, :])
        return ((self.basis @ second) * self.basis).sum(axis=(0, 2))

    def gradient(self, points: np.ndarray, link: np.ndarray, directions: np.ndarray,
                 weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i a_i``, (6 + D,) (pass ``w_i r_i`` for a residual-weighted sum)."""
        first = self._link_sums(link, weights[:, None] * _psi(points, directions))
        return np.einsum("lkj,lj->k", self.basis, first)

    def squared_norms(self, points: np.ndarray, link: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i |J_k(X_i)|^2``, (6 + D,), from per-link moments of the points.

        ``|s x (X - P)|^2 = |X - P|^2 - (s . (X - P))^2`` summed over a link needs only
        ``sum w``, ``sum w X`` and ``sum w X X^T`` of its points.
        """
        x = np.asarray(points, dtype=np.float64)
        moments = self._link_sums(link, np.concatenate(
            [weights[:, None], weights[:, None] * x,
             (weights[:, None, None] * x[:, :, None] * x[:, None, :]).reshape(-1, 9)], axis=1))
        total_w, total_x, total_xx = moments[:, 0].sum(), moments[:, 1:4].sum(0), \
            moments[:, 4:].sum(0).reshape(3, 3)
        out = np.empty(self.n_params)
        out[0:3] = total_w
        root = self.root
        rr = np.diag(total_xx) - 2.0 * root * total_x + root * root * total_w   # sum w r_k^2
        out[3:6] = rr.sum() - rr
        mf = self.moved.astype(np.float64).T                                      # (D, L)
        c, b, a = mf @ moments[:, 0], mf @ moments[:, 1:4], (mf @ moments[:, 4:]).reshape(-1, 3, 3)
        s, p = self.axes, self.pivots
        dist2 = np.trace(a, axis1=1, axis2=2) - 2.0 * np.einsum("dc,dc->d", p, b) \
            + np.einsum("dc,dc->d", p, p) * c
        sp = np.einsum("dc,dc->d", s, p)
        along2 = np.einsum("di,dij,dj->d", s, a, s) - 2.0 * sp * np.einsum("dc,dc->d", s, b) \
            + sp * sp * c
        out[N_ROOT:] = np.maximum(dist2 - along2, 0.0)
        return out

    def support(self, link: np.ndarray) -> np.ndarray:
        """Number of points each entry of ``q`` moves, (6 + D,) intp."""
        counts = np.bincount(link, minlength=self.n_links)
        out = np.empty(self.n_params, dtype=np.intp)
        out[:N_ROOT] = len(link)
        out[N_ROOT:] = counts @ self.moved
        return out
