"""The paper's pose update (Eq. 5-11): a Jacobian-transpose step from forces and moments.

The motion ``J_k(X)`` of a point under each entry ``q_k`` of the pose parameters is that of
:mod:`tracker_core.fitting.motion` (root translation, root rotation about the root = the
torso centre, which the paper does not estimate, and the joint angles). The paper's update
is the Jacobian transpose applied to the back-projected forces ``f'_i``:

    F = sum_i f'_i                                    translation (Eq. 5)
    M_j = sum_{i below j} (X_i - pivot_j) x f'_i      moment about joint j (Eq. 6, 8)
    g_d = s_d . M_joint(d)                            DOF d (Eq. 7, 9-11)
    g_w = M_root = sum_i (X_i - root) x f'_i          root rotation

Normalisation (the paper gives none). The raw sums grow with the number of contour points
(resolution) and carry units of metres squared. Each is divided by the parameter's
*observed squared lever arm* ``h_k = sum_i (J_k(X_i) . n'_i)^2``, where ``n'_i`` is the
back-projected unit direction in which point ``i`` is observed (its field gradient; for a
skin pull both image axes):

    u_k = gain_k * g_k / max(h_k, floor * sum_i |J_k(X_i)|^2).

``u_k`` is independent of the number of points (numerator and denominator both grow with
it) and of the limb length, and with gain 1 it is the step that cancels the forces if
``q_k`` alone were moving (a one-parameter Gauss-Newton step). The ``floor``
(``FitConfig.paper_floor``) bounds the step of a parameter the forces barely see (a
shoulder yaw about a straight arm).

Step length (the paper gives none). Every parameter takes its own full step at once, so
parameters that answer the same forces (the root translation and the hip rolls both move a
leg sideways; an elbow and a shoulder yaw both swing the forearm in some views) overshoot
together. With ``paper_line_search`` (default) the step is ``dq = alpha u``, with ``alpha``
in [0, 1] the exact line search of the linearised error along ``u``: the error of point
``i`` along ``n'_i`` is ``e_i = n'_i . f'_i`` and ``u`` changes it by ``n'_i . J(X_i) u``.
The direction stays the paper's (each DOF's ``s . M``, scaled per parameter); only its
length is chosen.

Skin-colour pulls (Eq. 12-17) enter as extra weighted points restricted to their limb's
DOFs (:mod:`tracker_core.fitting.skin_forces`). All cameras' points are summed.
Every step is capped (``max_step_rad``, ``max_step_m``) and the angles clipped to the joint
limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import InputError
from tracker_core.fitting.config import N_ROOT, FitConfig
from tracker_core.fitting.motion import MotionBasis, point_jacobian
from tracker_core.geometry.rotation import compose_rotvecs

__all__ = ["ForcePoints", "Increment", "joint_moments", "paper_increment", "paper_step",
           "cap_increment", "apply_increment"]


def _rows(name: str, a, shape_tail: tuple, n: int | None, dtype=np.float64) -> np.ndarray:
    arr = np.asarray(a, dtype=dtype)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail or \
            (n is not None and arr.shape[0] != n):
        want = ", ".join(["N" if n is None else str(n), *map(str, shape_tail)])
        raise InputError("ForcePoints", name, f"shape {arr.shape}", f"({want})")
    return arr


@dataclass(frozen=True, eq=False)
class ForcePoints:
    """Points of one person with their back-projected forces, over all cameras.

    Attributes
    ----------
    points_in_world : ndarray of shape (N, 3), float64, metres
    link : ndarray of shape (N,), intp, skeleton link each point is fixed to
    forces_3d : ndarray of shape (N, 3), float64, metres, world (``f'_i``)
    direction_3d : ndarray of shape (N, 3), float64, unit, world
        Direction in which the point's motion is observed (see the module docstring).
    weight : ndarray of shape (N,), float64, >= 0
    columns : ndarray of shape (N, 6 + D), bool, or None
        Entries of ``q`` each point may move (None: all).
    """

    points_in_world: np.ndarray
    link: np.ndarray
    forces_3d: np.ndarray
    direction_3d: np.ndarray
    weight: np.ndarray
    columns: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = _rows("points_in_world", self.points_in_world, (3,), None)
        n = pts.shape[0]
        object.__setattr__(self, "points_in_world", pts)
        object.__setattr__(self, "link", _rows("link", self.link, (), n, np.intp))
        object.__setattr__(self, "forces_3d", _rows("forces_3d", self.forces_3d, (3,), n))
        object.__setattr__(self, "direction_3d", _rows("direction_3d", self.direction_3d, (3,), n))
        object.__setattr__(self, "weight", _rows("weight", self.weight, (), n))
        if self.columns is not None:
            cols = np.asarray(self.columns, dtype=bool)
            if cols.ndim != 2 or cols.shape[0] != n:
                raise InputError("ForcePoints", "columns", f"shape {cols.shape}", f"({n}, 6 + D)")
            object.__setattr__(self, "columns", cols)

    def __len__(self) -> int:
        return int(self.points_in_world.shape[0])

    @classmethod
    def empty(cls) -> ForcePoints:
        z = np.zeros((0, 3))
        return cls(z, np.zeros(0, np.intp), z, z, np.zeros(0))


@dataclass(frozen=True, eq=False)
class Increment:
    """One person's proposed change of ``q`` and what it came from.

    Attributes
    ----------
    dq : ndarray of shape (6 + D,), float64
        Applied change (after caps): metres, radians (root rotation as a world rotation
        vector), radians.
    moments : ndarray of shape (J, 3), float64, m^2 (metres x metres of force), world
        ``M_j`` of Eq. 6 and 8 for every joint.
    root_moment : ndarray of shape (3,), float64
        Moment about the root.
    force_sum : ndarray of shape (3,), float64, metres
        ``sum_i w_i f'_i`` (Eq. 5, back-projected).
    support : ndarray of shape (6 + D,), intp
        Contour points that move each entry.
    """

    dq: np.ndarray
    moments: np.ndarray
    root_moment: np.ndarray
    force_sum: np.ndarray
    support: np.ndarray

    @classmethod
    def zero(cls, skeleton: Skeleton) -> Increment:
        k = N_ROOT + skeleton.n_dofs
        return cls(np.zeros(k), np.zeros((skeleton.n_joints, 3)), np.zeros(3), np.zeros(3),
                   np.zeros(k, np.intp))


def joint_moments(skeleton: Skeleton, joint_positions: np.ndarray, points_in_world: np.ndarray,
                  link: np.ndarray, forces_3d: np.ndarray, weight: np.ndarray,
                  joint_mask: np.ndarray | None = None) -> np.ndarray:
    """``M_j = sum_{i below j} w_i (X_i - P_j) x f'_i`` for every joint (Eq. 6, 8).

    Parameters
    ----------
    skeleton : Skeleton
    joint_positions : ndarray of shape (J, 3), metres, world
    points_in_world, forces_3d : ndarray of shape (N, 3); link, weight : (N,)
    joint_mask : ndarray of shape (N, J), bool, optional
        Restricts which joints each point contributes to.

    Returns
    -------
    ndarray of shape (J, 3), float64
    """
    below = skeleton.below[:, link]                                            # (J, N)
    if joint_mask is not None:
        below = below & joint_mask.T
    wf = forces_3d * weight[:, None]
    moment_origin = np.cross(points_in_world, wf)                              # about 0
    bf = below.astype(np.float64)
    return bf @ moment_origin - np.cross(joint_positions, bf @ wf)


def cap_increment(skeleton: Skeleton, dq: np.ndarray, config: FitConfig) -> np.ndarray:
    """``dq`` with the per-iteration caps applied (translation and rotation by norm)."""
    out = np.array(dq, dtype=np.float64)
    out[~np.isfinite(out)] = 0.0
    for lo, cap in ((0, config.max_step_m), (3, config.max_step_rad)):
        x, y, z = float(out[lo]), float(out[lo + 1]), float(out[lo + 2])
        norm = math.sqrt(x * x + y * y + z * z)
        if norm > cap:
            out[lo:lo + 3] *= cap / norm
    np.minimum(np.maximum(out[N_ROOT:], -config.max_step_rad), config.max_step_rad,
               out=out[N_ROOT:])
    return out


def apply_increment(skeleton: Skeleton, pose: Pose, dq: np.ndarray) -> Pose:
    """The pose moved by ``dq``: ``root += dq[:3]``, ``R = exp(dq[3:6]) R``, angles clipped."""
    dq = np.asarray(dq, dtype=np.float64)
    if dq.shape != (N_ROOT + skeleton.n_dofs,):
        raise InputError("apply_increment", "dq", f"shape {dq.shape}",
                         f"({N_ROOT + skeleton.n_dofs},)")
    angles = np.clip(pose.angles + dq[N_ROOT:], skeleton.lower, skeleton.upper)
    if not dq[3:6].any():
        # No root rotation (the paper does not estimate it): keep the rotation vector as it
        # is instead of a matrix round trip (exactly the same rotation, and most of the cost).
        return Pose(pose.root_position + dq[:3], np.array(pose.root_rotvec, dtype=np.float64), angles)
    return Pose(pose.root_position + dq[:3], compose_rotvecs(dq[3:6], pose.root_rotvec), angles)


def _joint_columns(skeleton: Skeleton, columns: np.ndarray) -> np.ndarray:
    """(N, J) bool: joints with at least one DOF column allowed."""
    onehot = np.zeros((skeleton.n_dofs, skeleton.n_joints))
    onehot[np.arange(skeleton.n_dofs), skeleton.dof_joint] = 1.0
    return (columns[:, N_ROOT:].astype(np.float64) @ onehot) > 0


def paper_increment(skeleton: Skeleton, dims: BodyDimensions, pose: Pose,
                    contour: ForcePoints, skin: ForcePoints | None,
                    config: FitConfig) -> Increment:
    """The paper's step for one person (see the module docstring), capped.

    Parameters
    ----------
    skeleton, dims, pose
    contour : ForcePoints
        Model-contour points of this person from every camera (``columns`` ignored: a
        contour point may move every entry of ``q``).
    skin : ForcePoints or None
        Skin-colour pulls, with ``columns`` restricting them to their limbs.
    config : FitConfig

    Returns
    -------
    Increment
    """
    n_params = N_ROOT + skeleton.n_dofs
    skin = skin if skin is not None and len(skin) else None
    if len(contour) == 0 and skin is None:
        return Increment.zero(skeleton)
    basis = MotionBasis.at(skeleton, dims, pose)
    xc, lc, wc, dc = contour.points_in_world, contour.link, contour.weight, contour.direction_3d
    h = basis.normal_diagonal(xc, lc, dc, wc)
    total = basis.squared_norms(xc, lc, wc)
    support = basis.support(lc)
    pulled = np.zeros(n_params, dtype=bool)
    parts = [(xc, lc, contour.forces_3d, wc, None)]
    if skin is not None:
        cols = skin.columns if skin.columns is not None else np.ones((len(skin), n_params), bool)
        a_skin = basis.along(skin.points_in_world, skin.link, skin.direction_3d) * cols
        j_skin = point_jacobian(skeleton, dims, pose, skin.points_in_world, skin.link)
        h += skin.weight @ (a_skin * a_skin)
        total += skin.weight @ ((j_skin * j_skin).sum(axis=2) * cols)
        pulled = (a_skin != 0.0).any(axis=0)
        parts.append((skin.points_in_world, skin.link, skin.forces_3d, skin.weight, cols))

    # Numerators in the paper's terms: F, M_root and s_d . M_j, summed over both parts.
    axes, pivots = basis.axes, basis.pivots
    joint_pos = np.zeros((skeleton.n_joints, 3))
    joint_pos[skeleton.dof_joint] = pivots
    moments = np.zeros((skeleton.n_joints, 3))
    force_sum = np.zeros(3)
    root_moment = np.zeros(3)
    for x, link, f3, w, cols in parts:
        mask = None if cols is None else _joint_columns(skeleton, cols)
        moments += joint_moments(skeleton, joint_pos, x, link, f3, w, mask)
        wf = f3 * (w if cols is None else w * cols[:, 0])[:, None]
        force_sum += wf.sum(axis=0)
        root_moment += np.cross(x - pose.root_position, wf).sum(axis=0)
    num = np.concatenate([force_sum, root_moment,
                          np.einsum("dc,dc->d", axes, moments[skeleton.dof_joint])])

    h = np.maximum(h, config.paper_floor * total)
    usable = config.active_parameters(skeleton) & ((support >= config.min_points) | pulled) & (h > 0)
    direction = np.zeros(n_params)
    gains = config.parameter_gains(skeleton)
    direction[usable] = gains[usable] * num[usable] / h[usable]
    scale = 1.0
    if config.paper_line_search:
        # alpha minimises sum_i w_i (e_i - alpha p_i)^2 with e_i = n'_i . f'_i the error and
        # p_i = n'_i . J(X_i) u the change the direction u predicts; at most 1.
        p = basis.motion_along(xc, lc, dc, direction)
        e = np.einsum("nc,nc->n", dc, contour.forces_3d)
        along, denom = float(wc @ (e * p)), float(wc @ (p * p))
        if skin is not None:
            ps = a_skin @ direction
            es = np.einsum("nc,nc->n", skin.direction_3d, skin.forces_3d)
            along += float(skin.weight @ (es * ps))
            denom += float(skin.weight @ (ps * ps))
        scale = min(1.0, max(0.0, along / denom)) if denom > 0 else 0.0
    return Increment(cap_increment(skeleton, scale * direction, config), moments, root_moment,
                     force_sum, support)


def paper_step(skeleton: Skeleton, dims: BodyDimensions, pose: Pose, contour: ForcePoints,
               skin: ForcePoints | None, config: FitConfig) -> Pose:
    """The pose after one paper update (pure; see :func:`paper_increment`)."""
    inc = paper_increment(skeleton, dims, pose, contour, skin, config)
    return apply_increment(skeleton, pose, inc.dq)
