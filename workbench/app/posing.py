"""Pose editing for the workbench: gizmo frames <-> poses, marker bones, viser's quaternions.

Pure numpy/scipy on top of :mod:`tracker_core.body`; no viser. The scene places a transform
gizmo at :func:`gizmo_frame` and, when someone drags it, turns the gizmo's new world transform
back into a pose with :func:`pose_from_root_gizmo` or :func:`pose_from_joint_gizmo`.

Gizmo frames (``world_from_gizmo``, (4, 4) float64, metres):

- the root gizmo is the root link frame: origin at the pelvis centre, axes those of
  ``world_from_body``;
- a joint gizmo is the frame of the joint's child link: origin at the joint centre, axes the
  child link's (parallel to the body frame at rest).

Turning a joint gizmo asks for a world rotation of the child link; the joint can only follow
it within its DOFs (one axis for an elbow, three for a shoulder) and limits, so
:func:`pose_from_joint_gizmo` finds the angles whose rotation is closest (Frobenius norm) to
the asked one, inside the limits.

viser wants unit quaternions ``(w, x, y, z)``; :func:`wxyz_from_matrix` and
:func:`matrix_from_wxyz` are the only conversions, used at the viser edge.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from tracker_core.body import MARKER_NAMES, BodyDimensions, Pose, Skeleton, forward_kinematics
from tracker_core.errors import InputError
from tracker_core.geometry.rotation import matrix_about_axis, rotvec_from_matrix, transform_from

__all__ = [
    "BONE_INDEX",
    "MARKER_BONES",
    "ROOT",
    "bone_segments",
    "gizmo_frame",
    "joint_rotation",
    "matrix_from_wxyz",
    "pose_from_joint_gizmo",
    "pose_from_root_gizmo",
    "root_gizmo_transform",
    "wxyz_from_matrix",
]

ROOT = "root"
"""Name of the root "joint" in the workbench's joint list (the root's 6 DOF)."""

MARKER_BONES: tuple[tuple[str, str], ...] = (
    ("Hip", "RHip"), ("RHip", "RKnee"), ("RKnee", "RAnkle"),
    ("Hip", "LHip"), ("LHip", "LKnee"), ("LKnee", "LAnkle"),
    ("Hip", "Neck"), ("Neck", "Head"),
    ("Neck", "RShoulder"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"),
    ("Neck", "LShoulder"), ("LShoulder", "LElbow"), ("LElbow", "LWrist"),
)
"""The stick figure drawn through the 15 markers (tracked and ground truth alike)."""

BONE_INDEX: np.ndarray = np.array([[MARKER_NAMES.index(a), MARKER_NAMES.index(b)]
                                   for a, b in MARKER_BONES], dtype=np.intp)
"""(B, 2) marker indices of :data:`MARKER_BONES`."""
BONE_INDEX.setflags(write=False)


def bone_segments(markers: np.ndarray) -> np.ndarray:
    """The skeleton's line segments through ``markers``.

    Parameters
    ----------
    markers : ndarray of shape (15, D), float
        Marker positions in :data:`~tracker_core.body.MARKER_NAMES` order: (15, 3) metres in
        the world, or (15, 2) pixels.

    Returns
    -------
    ndarray of shape (B, 2, D), float64
        Segment end points; bones with a NaN end (a marker the TRC left empty) are left out,
        so B <= 14.
    """
    m = np.asarray(markers, dtype=np.float64)
    if m.ndim != 2 or m.shape[0] != len(MARKER_NAMES):
        raise InputError("bone_segments", "markers", f"shape {m.shape}",
                         f"({len(MARKER_NAMES)}, 2 or 3) in MARKER_NAMES order")
    seg = m[BONE_INDEX]
    return seg[np.isfinite(seg).all(axis=(1, 2))]


def wxyz_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z), viser's order, of a (3, 3) rotation matrix."""
    x, y, z, w = Rotation.from_matrix(np.asarray(rotation, dtype=np.float64)).as_quat()
    return np.array([w, x, y, z])


def matrix_from_wxyz(wxyz: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a (w, x, y, z) quaternion (normalised first)."""
    w, x, y, z = (float(v) for v in np.asarray(wxyz, dtype=np.float64).reshape(4))
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def gizmo_frame(skeleton: Skeleton, dims: BodyDimensions, pose: Pose, joint: str) -> np.ndarray:
    """``world_from_gizmo`` (4, 4) of the root (``joint == ROOT``) or of a joint (module doc)."""
    kin = forward_kinematics(skeleton, dims, pose)
    if joint == ROOT:
        return kin.world_from_link[0].copy()
    child = skeleton.joint_child[skeleton.joint_index(joint)]
    return kin.world_from_link[child].copy()


def pose_from_root_gizmo(pose: Pose, world_from_gizmo: np.ndarray) -> Pose:
    """``pose`` with its root moved to the root gizmo's transform (angles unchanged)."""
    t = np.asarray(world_from_gizmo, dtype=np.float64)
    if t.shape != (4, 4):
        raise InputError("pose_from_root_gizmo", "world_from_gizmo", f"shape {t.shape}", "(4, 4)")
    return pose.with_root(position=t[:3, 3], rotvec=rotvec_from_matrix(t[:3, :3]))


def joint_rotation(skeleton: Skeleton, joint: str, angles: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of ``joint`` (child link relative to parent link) at its DOF ``angles``.

    ``angles`` are the joint's own DOFs in rotation order (``skeleton.dofs_of_joint``),
    radians: ``R = R(a_1, q_1) @ R(a_2, q_2) @ ...``.
    """
    dofs = skeleton.dofs_of_joint(joint)
    q = np.asarray(angles, dtype=np.float64).reshape(-1)
    if q.shape[0] != len(dofs):
        raise InputError("joint_rotation", joint, f"{q.shape[0]} angles", f"{len(dofs)} (its DOFs)")
    r = np.eye(3)
    for d, angle in zip(dofs, q):
        r = r @ matrix_about_axis(skeleton.axes[d], angle)
    return r


def pose_from_joint_gizmo(skeleton: Skeleton, dims: BodyDimensions, pose: Pose, joint: str,
                          world_rotation: np.ndarray) -> Pose:
    """``pose`` with ``joint``'s angles set so its child link turns as close as it can to
    ``world_rotation`` ((3, 3), world) within the joint's DOFs and limits.

    The parent link stays where it is; so does every other angle. A joint without DOFs
    returns ``pose`` unchanged.
    """
    if joint == ROOT:
        raise InputError("pose_from_joint_gizmo", "joint", "'root'", "a joint (use pose_from_root_gizmo)")
    dofs = list(skeleton.dofs_of_joint(joint))
    if not dofs:
        return pose
    target_world = np.asarray(world_rotation, dtype=np.float64)
    if target_world.shape != (3, 3):
        raise InputError("pose_from_joint_gizmo", "world_rotation", f"shape {target_world.shape}", "(3, 3)")
    kin = forward_kinematics(skeleton, dims, pose)
    parent = skeleton.joint_parent[skeleton.joint_index(joint)]
    target = kin.world_from_link[parent, :3, :3].T @ target_world  # parent_from_child wanted
    lower, upper = skeleton.lower[dofs], skeleton.upper[dofs]
    span = upper - lower
    x0 = np.clip(pose.angles[dofs], lower + 1e-6 * span, upper - 1e-6 * span)

    def residual(q: np.ndarray) -> np.ndarray:
        return (joint_rotation(skeleton, joint, q) - target).ravel()

    solution = least_squares(residual, x0, bounds=(lower, upper), xtol=1e-12, ftol=1e-12)
    angles = pose.angles.copy()
    angles[dofs] = solution.x
    return Pose(pose.root_position, pose.root_rotvec, angles)


def root_gizmo_transform(position: np.ndarray, wxyz: np.ndarray) -> np.ndarray:
    """(4, 4) ``world_from_gizmo`` from a viser gizmo's position (metres) and wxyz."""
    return transform_from(matrix_from_wxyz(wxyz), np.asarray(position, dtype=np.float64))
