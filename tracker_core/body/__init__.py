"""The articulated body model: skeleton (data), dimensions, pose, kinematics, mesh, markers.

Conventions (CONTRACTS.md): metres, radians, body frame x forward / y left / z up with its
origin at the pelvis centre; transforms ``a_from_b`` (4, 4). The paper's 14-link, 21-DOF body
is :data:`DEFAULT_SKELETON` with its torso split into ``pelvis`` + ``chest`` by a ``spine``
joint whose DOFs are inactive by default (see :mod:`tracker_core.body.skeleton`).
"""

from tracker_core.body.dimensions import (
    DEFAULT_HEIGHT,
    FIELD_NAMES,
    BodyDimensions,
    load_dimensions,
    rest_joint_offsets,
    rest_landmarks,
    rest_link_origins,
    save_dimensions,
)
from tracker_core.body.kinematics import Kinematics, forward_kinematics, joint_axes_world
from tracker_core.body.markers import MARKER_NAMES, MARKER_SPECS, MarkerSpec, marker_offsets
from tracker_core.body.mesh import BodyMesh, build_body_mesh
from tracker_core.body.pose import Pose, load_poses_json, save_poses_json
from tracker_core.body.symmetry import front_back_mirror, sagittal_mirror_angles
from tracker_core.body.skeleton import (
    DEFAULT_SKELETON,
    DOF_KINDS,
    PAPER_DOFS,
    PAPER_JOINTS,
    PAPER_LINKS,
    DofSpec,
    JointSpec,
    LinkSpec,
    Skeleton,
)

__all__ = [
    "DEFAULT_HEIGHT", "DEFAULT_SKELETON", "DOF_KINDS", "FIELD_NAMES", "MARKER_NAMES",
    "MARKER_SPECS", "PAPER_DOFS", "PAPER_JOINTS", "PAPER_LINKS", "BodyDimensions", "BodyMesh",
    "DofSpec", "JointSpec", "Kinematics", "LinkSpec", "MarkerSpec", "Pose", "Skeleton",
    "build_body_mesh", "forward_kinematics", "front_back_mirror", "joint_axes_world", "load_dimensions",
    "load_poses_json", "marker_offsets", "rest_joint_offsets", "rest_landmarks",
    "rest_link_origins", "sagittal_mirror_angles", "save_dimensions", "save_poses_json",
]
