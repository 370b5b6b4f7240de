"""World-frame normalisation after parsing: length units (mm -> m) and the up axis.

Calibration files store the world -> camera translation in whatever unit the calibration
board was measured in. fieldtrack's world is metres, Z up, floor at z = 0, so ``load_calibration``
passes every rig through :func:`rig_in_metres` and :func:`rig_with_up_axis`.

Units. ``|t|`` of a world -> camera pose is the camera centre's distance from the world origin
(R is orthonormal). Real rigs put their cameras a few metres from the origin, so a median
``|t|`` above :data:`MM_THRESHOLD` (50) is implausible in metres and the file is taken to be
in millimetres (uu-sitting: median |t| about 4100). ``units="m"|"mm"`` overrides the guess.

Up axis. Some calibrations (a checkerboard's frame) have world up = -Z, which shows as camera
centres below the floor. :func:`flip_world_up` rotates the world 180 degrees about X,
``new_from_old = diag(1, -1, -1)``: right-handed, Z becomes up, the floor z = 0 stays z = 0 and
every camera sees exactly what it saw before.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Literal

import numpy as np

from tracker_core.calibration._fields import log
from tracker_core.errors import CalibrationError
from tracker_core.geometry.rig import CameraRig

Units = Literal["auto", "m", "mm"]
FlipUp = bool | Literal["auto"]

#: Median camera distance from the world origin above which "auto" decides millimetres.
MM_THRESHOLD = 50.0
_SCALE_TO_METRES = {"m": 1.0, "mm": 1e-3}
#: The world rotation applied by ``flip_world_up``: 180 degrees about X, (3, 3).
FLIP_X_180 = np.diag([1.0, -1.0, -1.0])


def median_distance(rig: CameraRig) -> float:
    """Median ``|t|`` over the rig's cameras (= distance of the centres from the origin), file units."""
    return float(np.median([np.linalg.norm(c.translation) for c in rig]))


def detect_units(rig: CameraRig) -> Literal["m", "mm"]:
    """``"mm"`` when the median camera distance from the origin exceeds :data:`MM_THRESHOLD`, else ``"m"``."""
    return "mm" if median_distance(rig) > MM_THRESHOLD else "m"


def _map_poses(rig: CameraRig, change: Callable[[np.ndarray], np.ndarray]) -> CameraRig:
    return CameraRig(tuple(c.with_pose(change(c.camera_from_world)) for c in rig))


def scaled_rig(rig: CameraRig, factor: float) -> CameraRig:
    """The rig with every translation multiplied by ``factor`` (a change of length unit)."""

    def change(pose: np.ndarray) -> np.ndarray:
        out = pose.copy()
        out[:3, 3] *= factor
        return out

    return _map_poses(rig, change)


def rig_in_metres(rig: CameraRig, units: Units = "auto", *, source: str | Path = "calibration") -> CameraRig:
    """The rig with translations in metres.

    Parameters
    ----------
    units : {"auto", "m", "mm"}
        The unit of the file's translations; "auto" uses :func:`detect_units`. A conversion
        is logged at INFO on logger ``tracker_core.calibration``.
    """
    if units not in ("auto", "m", "mm"):
        raise CalibrationError(source, "units", f"{units!r}", "'auto', 'm' or 'mm'")
    d = median_distance(rig)
    if units == "auto":
        units = detect_units(rig)
        if units == "mm":
            log.info(
                "%s: median camera distance from the origin is %.1f, implausible in metres (> %g): "
                "reading the calibration as millimetres and converting to metres", source, d, MM_THRESHOLD,
            )
        else:
            log.debug("%s: median camera distance %.3f: calibration is in metres", source, d)
    elif units == "mm":
        log.info("%s: units='mm' given: converting the calibration to metres", source)
    factor = _SCALE_TO_METRES[units]
    return rig if factor == 1.0 else scaled_rig(rig, factor)


def flip_world_up(rig: CameraRig) -> CameraRig:
    """The rig in a world rotated 180 degrees about X (``p_new = diag(1, -1, -1) p_old``).

    ``camera_from_new = camera_from_old @ old_from_new`` with ``old_from_new = diag(1, -1, -1, 1)``
    (the flip is its own inverse). Camera centres go (x, y, z) -> (x, -y, -z).
    """
    old_from_new = np.eye(4)
    old_from_new[:3, :3] = FLIP_X_180
    return _map_poses(rig, lambda pose: pose @ old_from_new)


def centres_below_floor(rig: CameraRig) -> int:
    """How many camera centres have z < 0."""
    return int(sum(c.centre_in_world[2] < 0 for c in rig))


def rig_with_up_axis(rig: CameraRig, flip_up: FlipUp = False, *, source: str | Path = "calibration") -> CameraRig:
    """The rig with world Z up.

    Parameters
    ----------
    flip_up : bool or "auto"
        True: apply :func:`flip_world_up`. False: keep the world as stored. "auto": flip when
        the majority of camera centres are below z = 0 (world up was -Z). Flips are logged at INFO.
    """
    if flip_up not in (True, False, "auto"):
        raise CalibrationError(source, "flip_up", f"{flip_up!r}", "True, False or 'auto'")
    below = centres_below_floor(rig)
    if flip_up == "auto":
        flip_up = below > len(rig) / 2
        if not flip_up:
            log.debug("%s: %d of %d camera centres below z = 0: keeping world up = +Z", source, below, len(rig))
            return rig
        log.info(
            "%s: %d of %d camera centres are below z = 0, so world up is -Z: rotating the world 180 degrees "
            "about X so that Z is up (the floor stays z = 0)", source, below, len(rig),
        )
    elif flip_up:
        log.info("%s: flip_up=True: rotating the world 180 degrees about X (Z up, floor stays z = 0)", source)
    return flip_world_up(rig) if flip_up else rig
