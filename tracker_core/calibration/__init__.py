"""Calibration import (Pose2Sim, anipose/FreeMoCap, EasyMocap, OpenCV FileStorage) and Calib.toml export.

``load_calibration(path)`` detects the format of a file or a recording's ``calibration/``
folder and returns a :class:`~tracker_core.geometry.CameraRig` in fieldtrack's world: metres
(millimetre files are detected and converted), Z up on request (``flip_up``), cameras sorted
by name. Every bad input raises :class:`~tracker_core.errors.CalibrationError` naming the
file, the field and what was expected. The per-format readers return translations in the
file's own units.
"""

from tracker_core.calibration.anipose_toml import read_anipose_toml
from tracker_core.calibration.detect import FORMATS, calibration_format, load_calibration
from tracker_core.calibration.easymocap_yml import read_easymocap
from tracker_core.calibration.opencv_storage import read_opencv_camera, read_opencv_folder
from tracker_core.calibration.pose2sim_toml import calib_toml_dict, read_calib_toml, write_calib_toml
from tracker_core.calibration.units import (
    MM_THRESHOLD,
    detect_units,
    flip_world_up,
    rig_in_metres,
    rig_with_up_axis,
    scaled_rig,
)

__all__ = [
    "FORMATS",
    "MM_THRESHOLD",
    "calib_toml_dict",
    "calibration_format",
    "detect_units",
    "flip_world_up",
    "load_calibration",
    "read_anipose_toml",
    "read_calib_toml",
    "read_easymocap",
    "read_opencv_camera",
    "read_opencv_folder",
    "rig_in_metres",
    "rig_with_up_axis",
    "scaled_rig",
    "write_calib_toml",
]
