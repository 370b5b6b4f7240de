"""Mirror images of a pose: left for right, and front for back.

A silhouette hardly tells a person's front from their back: the body reflected through its
own coronal plane (the vertical plane through the pelvis centre, across the body) has almost
the same outline from every camera. That reflection is not a body (its face would be on its
back), but it is the surface of a valid pose: turn the body half round about its vertical
axis and mirror it left for right. :func:`front_back_mirror` gives that pose, which the
initialisation keeps as the alternative start to a standing person's chosen facing.

The mirror works from the skeleton's axes, not from its names alone. Conjugating a DOF's
rotation by the sagittal reflection ``M = diag(1, -1, 1)`` gives ``R(-M a, q)``: a left
DOF whose axis is ``-M`` times its right partner's takes the partner's angle, one whose axis
is ``+M`` times it the negated angle; a central DOF keeps its angle when ``-M a = a`` (a
pitch about y) and negates it when ``-M a = -a`` (a roll about x or a yaw about z). Links
and dimensions are assumed symmetric (they are: one set of limb dimensions per side).
"""

from __future__ import annotations

import numpy as np

from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import BodyModelError
from tracker_core.geometry.rotation import matrix_from_rotvec, rotvec_from_matrix

__all__ = ["front_back_mirror", "sagittal_mirror_angles"]

_M = np.diag([1.0, -1.0, 1.0])
_HALF_TURN_Z = np.diag([-1.0, -1.0, 1.0])
"""``body_from_turned_body`` of half a turn about the body's own vertical (z) axis."""


def _partner(name: str) -> str | None:
    for a, b in (("r_", "l_"), ("l_", "r_")):
        if name.startswith(a):
            return b + name[len(a):]
    return None


def _mirror_map(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    """(source index, sign) per DOF: mirrored angle ``i`` is ``sign[i] * angles[source[i]]``."""
    axes = np.asarray(skeleton.axes, dtype=np.float64)
    source = np.arange(skeleton.n_dofs)
    sign = np.ones(skeleton.n_dofs)
    for i, dof in enumerate(skeleton.dofs):
        other = _partner(dof.name)
        j = i if other is None else skeleton.dof_index(other) if other in skeleton.dof_names \
            else None
        if j is None:
            raise BodyModelError("Skeleton", dof.name, f"no partner DOF {other!r}",
                                 "a left DOF for every right one, to mirror the pose")
        image = -(_M @ axes[j])
        if np.allclose(image, axes[i], atol=1e-9):
            sign[i] = 1.0
        elif np.allclose(image, -axes[i], atol=1e-9):
            sign[i] = -1.0
        else:
            raise BodyModelError("Skeleton", dof.name, f"axis {axes[i].tolist()}",
                                 "the mirror image (y -> -y) of its partner's axis, up to sign")
        source[i] = j
    return source, sign


def sagittal_mirror_angles(skeleton: Skeleton, angles: np.ndarray) -> np.ndarray:
    """Joint angles of the left-for-right mirror image of a pose, (D,) radians.

    In the body frame, every link of the mirrored pose is the reflection ``y -> -y`` of its
    partner link (itself for pelvis, chest and head) in the original pose.
    """
    source, sign = _mirror_map(skeleton)
    return sign * np.asarray(angles, dtype=np.float64)[source]


def front_back_mirror(skeleton: Skeleton, pose: Pose) -> Pose:
    """The pose whose body surface is ``pose``'s reflected through its coronal plane.

    The root stays where it is and turns half round about the body's vertical axis; the
    angles are the sagittal mirror's (:func:`sagittal_mirror_angles`). Every point ``p`` of
    the original body maps to ``c + R N R^T (p - c)`` with ``c`` the root position, ``R``
    the root rotation and ``N = diag(-1, 1, 1)``; the left and right limbs trade places.
    Angles beyond the limits are not clipped (the limits are symmetric, so none are).
    """
    world_from_body = matrix_from_rotvec(pose.root_rotvec)
    turned = world_from_body @ _HALF_TURN_Z
    return Pose(pose.root_position, rotvec_from_matrix(turned),
                sagittal_mirror_angles(skeleton, pose.angles))
