"""Find the calibration in a file or a recording's ``calibration/`` folder and load it.

Formats (names returned by :func:`calibration_format`):

- ``"pose2sim"``: ``Calib*.toml`` (Pose2Sim), one table per camera plus ``[metadata]``;
- ``"anipose"``: ``calibration.toml`` (anipose / aniposelib / FreeMoCap), ``[cam_0]``, ``[cam_1]``...;
- ``"easymocap"``: ``intri.yml`` + ``extri.yml`` (EasyMocap);
- ``"opencv"``: one OpenCV FileStorage ``<cam>.xml|.yml|.yaml`` per camera.

A folder is searched in that order: a TOML file with camera tables, then intri.yml, then
per-camera FileStorage files (looked for only when neither exists); the first found wins,
and a TOML file shadowing an intri.yml is named in an INFO log line. A ``.toml`` file not named ``Calib*`` or ``calibration.toml`` is
anipose when its tables are exactly ``cam_0 .. cam_{N-1}``, Pose2Sim otherwise (the camera
fields are the same, so the distinction only labels the file). Loading only ever reads.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from tracker_core.calibration import _fields as f
from tracker_core.calibration.anipose_toml import camera_tables, is_anipose_layout, read_anipose_toml
from tracker_core.calibration.easymocap_yml import EXTRI, INTRI, read_easymocap
from tracker_core.calibration.opencv_storage import SUFFIXES, camera_files, read_opencv_camera, read_opencv_folder
from tracker_core.calibration.pose2sim_toml import METADATA, read_calib_toml, read_toml
from tracker_core.calibration.units import FlipUp, Units, rig_in_metres, rig_with_up_axis
from tracker_core.errors import CalibrationError
from tracker_core.geometry.rig import CameraRig

FORMATS = ("pose2sim", "anipose", "easymocap", "opencv")
_EXPECTED = "Calib.toml, calibration.toml, intri.yml + extri.yml or one <cam>.xml|.yml per camera"


def _toml_format(path: Path) -> str:
    name = path.name.lower()
    if name.startswith("calib") and name != "calibration.toml":
        return "pose2sim"
    data = read_toml(path)
    if name == "calibration.toml":  # anipose's name, unless it holds no [cam_N] table at all
        return "anipose" if camera_tables(data) else "pose2sim"
    return "anipose" if is_anipose_layout(data) else "pose2sim"


def _has_camera_tables(path: Path) -> bool:
    data = read_toml(path)
    return any(isinstance(v, Mapping) and "matrix" in v for k, v in data.items() if k != METADATA)


def _locate_file(path: Path) -> tuple[str, Path]:
    suffix = path.suffix.lower()
    if suffix == ".toml":
        return _toml_format(path), path
    if path.name.lower() == INTRI:
        return "easymocap", path
    if path.name.lower() == EXTRI:
        return "easymocap", path.with_name(INTRI)
    if suffix in SUFFIXES:
        return "opencv", path
    raise CalibrationError(path, None, f"unrecognised calibration file type {suffix or '(none)'!r}", _EXPECTED)


def _locate_folder(folder: Path) -> tuple[str, Path]:
    files = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))
    if not files:
        raise CalibrationError(folder, None, "empty folder", _EXPECTED)
    found: list[tuple[str, Path]] = []
    tomls = [p for p in files if p.suffix.lower() == ".toml" and _has_camera_tables(p)]
    if len(tomls) > 1:
        raise CalibrationError(
            folder, None, f"several TOML calibrations ({', '.join(p.name for p in tomls)})", "one (or pass the file)"
        )
    found += [(_toml_format(p), p) for p in tomls]
    by_name = {p.name.lower(): p for p in files}
    if INTRI in by_name:
        found.append(("easymocap", by_name[INTRI]))
    elif EXTRI in by_name:
        raise CalibrationError(folder / INTRI, None, "file not found", f"{INTRI} next to {EXTRI}")
    if not found:
        per_camera = camera_files(folder, log_skipped=False)
        if per_camera:
            found.append(("opencv", folder))
    if not found:
        listing = ", ".join(p.name for p in files[:10]) + (", ..." if len(files) > 10 else "")
        raise CalibrationError(folder, None, f"no recognised calibration among {listing}", _EXPECTED)
    if len(found) > 1:
        f.log.info("%s: using %s; also present and ignored: %s", folder, found[0][1].name,
                   ", ".join(p.name for _, p in found[1:]))
    return found[0]


def _locate(path: str | Path) -> tuple[str, Path]:
    path = Path(path)
    if path.is_dir():
        return _locate_folder(path)
    if path.is_file():
        return _locate_file(path)
    raise CalibrationError(path, None, "not found", f"a calibration file or folder ({_EXPECTED})")


def calibration_format(path: str | Path) -> str:
    """The format of a calibration file or folder: one of :data:`FORMATS`."""
    return _locate(path)[0]


def load_calibration(
    path: str | Path,
    *,
    image_sizes: Mapping[str, tuple[int, int]] | None = None,
    units: Units = "auto",
    flip_up: FlipUp = False,
) -> CameraRig:
    """Load a calibration file or folder as a rig in fieldtrack's world (metres).

    Parameters
    ----------
    path : str or Path
        A file (``Calib.toml``, ``calibration.toml``, ``intri.yml``, ``<cam>.xml|.yml``) or a
        folder holding one of those (a recording's ``calibration/``).
    image_sizes : mapping of camera name to (width, height), optional
        Image sizes in pixels for formats that may not store them (per-camera FileStorage,
        EasyMocap), e.g. read from the videos. Without it a missing size is estimated from
        the principal point, with a warning. A stored size is kept; a mismatch is a warning.
    units : {"auto", "m", "mm"}
        Unit of the stored translations; "auto" decides millimetres when the median camera
        distance from the origin exceeds 50. Conversions are logged at INFO.
    flip_up : bool or "auto"
        Rotate the world 180 degrees about X so that Z is up (floor stays z = 0): True, False
        or "auto" (flip when most camera centres are below z = 0). Logged at INFO.

    Returns
    -------
    CameraRig
        Cameras sorted by name (``cam2`` before ``cam10``), poses ``camera_from_world`` in metres.

    Raises
    ------
    CalibrationError
        Naming the file, the field and what was expected.
    """
    if image_sizes is not None and not isinstance(image_sizes, Mapping):
        raise CalibrationError("image_sizes", None, f"a {type(image_sizes).__name__}", "a mapping name -> (w, h)")
    fmt, where = _locate(path)
    if fmt == "pose2sim":
        rig = read_calib_toml(where, image_sizes=image_sizes)
    elif fmt == "anipose":
        rig = read_anipose_toml(where, image_sizes=image_sizes)
    elif fmt == "easymocap":
        rig = read_easymocap(where, image_sizes=image_sizes)
    elif where.is_dir():
        rig = read_opencv_folder(where, image_sizes=image_sizes)
    else:
        rig = CameraRig((read_opencv_camera(where, image_sizes=image_sizes),))
    rig = rig_in_metres(rig, units, source=where)
    rig = rig_with_up_axis(rig, flip_up, source=where)
    rig = CameraRig(tuple(sorted(rig, key=lambda c: f.natural_key(c.name))))
    f.log.info("%s: %s calibration, %d cameras: %s", where, fmt, len(rig), ", ".join(rig.names))
    return rig
