"""Rigid transforms, rotations and calibrated cameras (OpenCV model)."""

from tracker_core.geometry.camera import Camera
from tracker_core.geometry.rig import CameraRig
from tracker_core.geometry.rotation import (
    apply_transform,
    invert_transform,
    matrix_about_axis,
    matrix_from_rotvec,
    rotvec_from_matrix,
    transform_from,
)

__all__ = [
    "Camera",
    "CameraRig",
    "apply_transform",
    "invert_transform",
    "matrix_about_axis",
    "matrix_from_rotvec",
    "rotvec_from_matrix",
    "transform_from",
]
