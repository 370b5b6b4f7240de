"""Forward kinematics: pose -> world transforms of the links, joint and marker positions.

The root link's world transform is ``(R(root_rotvec), root_position)``; every other link's is

    world_from_child = world_from_parent @ [I | offset] @ [R_joint | 0]

with ``offset`` the joint's position in the parent frame (:func:`rest_joint_offsets`) and
``R_joint`` the product of its DOF rotations. Everything that depends only on the skeleton and
the dimensions is compiled once and cached; a call then costs a few dozen small numpy
operations (links of one tree depth are handled together).

:func:`joint_axes_world` gives each DOF's world axis ``s`` and pivot, the quantities of the
paper's Jacobian-transpose update ``dphi = s . M`` (METHOD.md, Eq. 6-11): a small rotation
``dq`` of DOF ``d`` moves every point ``p`` below it by ``dq * s_d x (p - pivot_d)``.
:func:`forward_kinematics_with_axes` returns both from one evaluation of the tree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from tracker_core.body.dimensions import BodyDimensions, rest_joint_offsets
from tracker_core.body.markers import marker_offsets
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import BodyModelError

_EYE = np.eye(3)


@dataclass(frozen=True, eq=False)
class Kinematics:
    """Result of :func:`forward_kinematics`.

    Attributes
    ----------
    world_from_link : ndarray of shape (L, 4, 4), float64
        Link frames in ``skeleton.links`` order (translation in metres).
    joint_positions : ndarray of shape (J, 3), float64, metres, world
        In ``skeleton.joints`` order.
    markers : ndarray of shape (15, 3), float64, metres, world
        In :data:`~tracker_core.body.markers.MARKER_NAMES` order.
    """

    world_from_link: np.ndarray
    joint_positions: np.ndarray
    markers: np.ndarray


@dataclass(frozen=True, eq=False)
class _Compiled:
    n_dofs: int
    cross: np.ndarray      # (D + 1, 3, 3) [axis]x, last row: padding (identity rotation)
    outer: np.ndarray      # (D + 1, 3, 3) axis axis^T
    axes: np.ndarray       # (D, 3)
    joint_slots: np.ndarray  # (K, J) DOF index per joint and slot, D = padding
    offsets: np.ndarray    # (J, 3, 1)
    levels: tuple          # ((joints, parents, children), ...) by tree depth
    joint_child: np.ndarray
    dof_joint: np.ndarray
    dof_slot: np.ndarray
    dof_parent: np.ndarray
    dof_child: np.ndarray
    marker_link: np.ndarray
    marker_offsets: np.ndarray  # (M, 3, 1)


@lru_cache(maxsize=64)
def _compile(skeleton: Skeleton, dims: BodyDimensions) -> _Compiled:
    n_dofs, n_joints = skeleton.n_dofs, skeleton.n_joints
    axes = skeleton.axes
    padded = np.vstack([axes, np.zeros((1, 3))])
    cross = np.zeros((n_dofs + 1, 3, 3))
    x, y, z = padded.T
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -z, y, -x
    cross -= cross.transpose(0, 2, 1)
    outer = padded[:, :, None] * padded[:, None, :]
    per_joint = [[d for d in range(n_dofs) if skeleton.dof_joint[d] == j] for j in range(n_joints)]
    n_slots = max([len(p) for p in per_joint] + [1])
    slots = np.full((n_slots, n_joints), n_dofs, dtype=np.intp)
    dof_slot = np.zeros(n_dofs, dtype=np.intp)
    for j, dofs in enumerate(per_joint):
        for k, d in enumerate(dofs):
            slots[k, j] = d
            dof_slot[d] = k
    depth = np.zeros(skeleton.n_links, dtype=np.intp)
    for j in range(n_joints):  # parents come first
        depth[skeleton.joint_child[j]] = depth[skeleton.joint_parent[j]] + 1
    child_depth = depth[skeleton.joint_child]
    levels = []
    for level in range(1, int(depth.max(initial=0)) + 1):
        js = np.flatnonzero(child_depth == level)
        levels.append((js, skeleton.joint_parent[js], skeleton.joint_child[js]))
    m_link, m_off = marker_offsets(skeleton, dims)
    return _Compiled(
        n_dofs=n_dofs, cross=cross, outer=outer, axes=axes, joint_slots=slots,
        offsets=rest_joint_offsets(skeleton, dims)[:, :, None], levels=tuple(levels),
        joint_child=skeleton.joint_child, dof_joint=skeleton.dof_joint, dof_slot=dof_slot,
        dof_parent=skeleton.joint_parent[skeleton.dof_joint],
        dof_child=skeleton.joint_child[skeleton.dof_joint],
        marker_link=m_link, marker_offsets=m_off[:, :, None],
    )


def _root_matrix(rotvec: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a rotation vector (Rodrigues), with scalar maths for speed."""
    x, y, z = float(rotvec[0]), float(rotvec[1]), float(rotvec[2])
    theta = math.sqrt(x * x + y * y + z * z)
    if theta < 1e-12:
        return np.array([[1.0, -z, y], [z, 1.0, -x], [-y, x, 1.0]])
    x, y, z = x / theta, y / theta, z / theta
    c, s = math.cos(theta), math.sin(theta)
    t = 1.0 - c
    return np.array([
        [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
        [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
        [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
    ])


def _solve(c: _Compiled, pose: Pose, n_links: int, want_prefix: bool):
    angles = pose.angles
    if angles.shape[0] != c.n_dofs:
        raise BodyModelError("Pose", "angles", f"{angles.shape[0]} values",
                             f"{c.n_dofs} (one per skeleton DOF)")
    q = np.empty(c.n_dofs + 1)
    q[:-1] = angles
    q[-1] = 0.0
    cos = np.cos(q)[:, None, None]
    dof_rot = cos * _EYE + np.sin(q)[:, None, None] * c.cross + (1.0 - cos) * c.outer
    prefixes = []
    joint_rot = dof_rot[c.joint_slots[0]]
    for k in range(1, c.joint_slots.shape[0]):
        if want_prefix:
            prefixes.append(joint_rot)
        joint_rot = joint_rot @ dof_rot[c.joint_slots[k]]
    rot = np.empty((n_links, 3, 3))
    pos = np.empty((n_links, 3, 1))
    rot[0] = _root_matrix(pose.root_rotvec)
    pos[0, :, 0] = pose.root_position
    for joints, parents, children in c.levels:
        parent_rot = rot[parents]
        pos[children] = pos[parents] + parent_rot @ c.offsets[joints]
        rot[children] = parent_rot @ joint_rot[joints]
    return rot, pos, prefixes


def forward_kinematics(skeleton: Skeleton, dims: BodyDimensions, pose: Pose) -> Kinematics:
    """World transforms of all links, and world joint and marker positions.

    Parameters
    ----------
    skeleton : Skeleton
    dims : BodyDimensions
    pose : Pose
        ``pose.angles`` of shape (skeleton.n_dofs,).

    Returns
    -------
    Kinematics
    """
    c = _compile(skeleton, dims)
    rot, pos, _ = _solve(c, pose, skeleton.n_links, want_prefix=False)
    return _kinematics(c, skeleton, rot, pos)


def forward_kinematics_with_axes(skeleton: Skeleton, dims: BodyDimensions,
                                 pose: Pose) -> tuple[Kinematics, np.ndarray, np.ndarray]:
    """:func:`forward_kinematics` and :func:`joint_axes_world` from one evaluation of the tree.

    Returns
    -------
    kinematics : Kinematics
    axes_in_world, pivots_in_world : ndarray of shape (D, 3)
        As :func:`joint_axes_world` returns them (the same values).
    """
    c = _compile(skeleton, dims)
    rot, pos, prefixes = _solve(c, pose, skeleton.n_links, want_prefix=True)
    return _kinematics(c, skeleton, rot, pos), *_axes(c, skeleton, rot, pos, prefixes)


def _kinematics(c: _Compiled, skeleton: Skeleton, rot: np.ndarray, pos: np.ndarray) -> Kinematics:
    world_from_link = np.zeros((skeleton.n_links, 4, 4))
    world_from_link[:, :3, :3] = rot
    world_from_link[:, :3, 3:] = pos
    world_from_link[:, 3, 3] = 1.0
    markers = (rot[c.marker_link] @ c.marker_offsets + pos[c.marker_link])[:, :, 0]
    return Kinematics(world_from_link, pos[c.joint_child, :, 0], markers)


def _axes(c: _Compiled, skeleton: Skeleton, rot: np.ndarray, pos: np.ndarray,
          prefixes: list) -> tuple[np.ndarray, np.ndarray]:
    frames = rot[c.dof_parent]
    if prefixes:
        stack = np.concatenate([np.broadcast_to(np.eye(3), (1, skeleton.n_joints, 3, 3)),
                                np.stack(prefixes)])
        frames = frames @ stack[c.dof_slot, c.dof_joint]
    axes = (frames @ c.axes[:, :, None])[:, :, 0]
    return axes, pos[c.dof_child, :, 0]


def joint_axes_world(skeleton: Skeleton, dims: BodyDimensions,
                     pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Each DOF's rotation axis and pivot in the world, at ``pose``.

    Returns
    -------
    axes_in_world : ndarray of shape (D, 3), float64, unit vectors, world
        ``s_d``: increasing angle ``d`` by ``dq`` rotates everything below its joint by
        ``dq`` radians about ``s_d`` (right-handed).
    pivots_in_world : ndarray of shape (D, 3), float64, metres, world
        The position of the DOF's joint.
    """
    c = _compile(skeleton, dims)
    rot, pos, prefixes = _solve(c, pose, skeleton.n_links, want_prefix=True)
    return _axes(c, skeleton, rot, pos, prefixes)
