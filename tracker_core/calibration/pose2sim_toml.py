"""Pose2Sim's ``Calib.toml``: reader and (atomic) writer.

Layout (one table per camera, then ``[metadata]``)::

    [cam_01]
    name = "cam_01"
    size = [1920, 1080]                      # width, height, pixels
    matrix = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
    distortions = [k1, k2, p1, p2]           # OpenCV; k1..k4 when fisheye
    rotation = [rx, ry, rz]                  # Rodrigues, world -> camera, radians
    translation = [tx, ty, tz]               # world -> camera, metres
    fisheye = false

    [metadata]
    adjusted = false
    error = 0.0

The table parser here is shared with anipose's ``calibration.toml`` (same camera fields).
Readers return translations in the file's units; ``load_calibration`` converts them.
"""

from __future__ import annotations

import os
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path

import tomli_w

from tracker_core.calibration import _fields as f
from tracker_core.errors import CalibrationError
from tracker_core.geometry.camera import Camera
from tracker_core.geometry.rig import CameraRig

METADATA = "metadata"


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file; any read or syntax error becomes a CalibrationError naming it."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(path, None, f"not valid TOML ({exc})", "a TOML calibration file") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationError(path, None, f"cannot read ({exc})", "a readable TOML file") from exc


def camera_from_table(
    table: Mapping[str, object],
    *,
    key: str,
    source: str | Path,
    image_sizes: Mapping[str, tuple[int, int]] | None = None,
) -> Camera:
    """One camera from a Pose2Sim / anipose camera table (translation in the file's units).

    Parameters
    ----------
    table : mapping
        The parsed ``[key]`` table: ``name``, ``size``, ``matrix``, ``distortions``,
        ``rotation``, ``translation`` and optional ``fisheye`` (default false).
    key : str
        The table's name, used in error messages (``"cam_02.matrix"``).
    """
    if not isinstance(table, Mapping):
        raise CalibrationError(source, key, f"a {type(table).__name__}", "a table of camera fields")
    name = f.camera_name(f.require(table, "name", source, key), source, f"{key}.name")
    fisheye = table.get("fisheye", False)
    if not isinstance(fisheye, bool):
        raise CalibrationError(source, f"{key}.fisheye", f"{fisheye!r}", "true or false")
    size = f.image_size(f.require(table, "size", source, key), source, f"{key}.size")
    K = f.intrinsic_matrix(f.require(table, "matrix", source, key), source, f"{key}.matrix")
    dist = f.distortion(f.require(table, "distortions", source, key), source, f"{key}.distortions", fisheye=fisheye)
    R = f.rotation(f.require(table, "rotation", source, key), source, f"{key}.rotation")
    t = f.vector3(f.require(table, "translation", source, key), source, f"{key}.translation")
    size = f.resolve_size(name, size, image_sizes, K, source)
    return f.make_camera(name, size, K, dist, R, t, fisheye=fisheye, source=source, field=key)


def rig_from_tables(
    tables: list[tuple[str, Mapping[str, object]]],
    *,
    source: str | Path,
    image_sizes: Mapping[str, tuple[int, int]] | None = None,
) -> CameraRig:
    """A rig from ``(table key, table)`` pairs, in that order; names must be unique."""
    if not tables:
        raise CalibrationError(source, None, "no camera tables", "one [cam_XX] table per camera")
    cams = [camera_from_table(t, key=k, source=source, image_sizes=image_sizes) for k, t in tables]
    f.check_unique([c.name for c in cams], source, "name")
    return CameraRig(tuple(cams))


def read_calib_toml(
    path: str | Path, *, image_sizes: Mapping[str, tuple[int, int]] | None = None
) -> CameraRig:
    """Read a Pose2Sim ``Calib.toml``: every top-level table except ``[metadata]`` is a camera.

    Returns the cameras in file order, translation in the file's units (metres for Pose2Sim).
    """
    data = read_toml(path)
    tables = [(k, v) for k, v in data.items() if k != METADATA and isinstance(v, Mapping)]
    stray = [k for k, v in data.items() if k != METADATA and not isinstance(v, Mapping)]
    if stray:
        f.log.debug("%s: ignoring top-level keys that are not camera tables: %s", path, stray)
    return rig_from_tables(tables, source=path, image_sizes=image_sizes)


def calib_toml_dict(rig: CameraRig, *, error_px: float = 0.0) -> dict:
    """The Pose2Sim TOML document for ``rig`` (metres) as a dict, one table per camera name."""
    doc: dict = {}
    for cam in rig:
        doc[cam.name] = {
            "name": cam.name,
            "size": [cam.width, cam.height],
            "matrix": cam.K.tolist(),
            "distortions": cam.dist.tolist(),
            "rotation": cam.rvec.tolist(),
            "translation": cam.translation.tolist(),
            "fisheye": bool(cam.fisheye),
        }
    doc[METADATA] = {"adjusted": False, "error": float(error_px)}
    return doc


def write_calib_toml(path: str | Path, rig: CameraRig, *, error_px: float = 0.0) -> Path:
    """Write ``rig`` (world metres) as a Pose2Sim ``Calib.toml``, atomically.

    The text goes to a temporary file in the target folder, is flushed to disk and then moved
    over ``path`` with ``os.replace``, so a reader never sees a half-written file and a failed
    write leaves any previous file untouched. Floats are written with ``repr`` precision, so
    reading the file back gives the same K, distortions, rvec and tvec bit for bit.

    Returns the path written.
    """
    path = Path(path)
    if not isinstance(rig, CameraRig) or len(rig) == 0:
        raise CalibrationError(path, None, f"nothing to write ({rig!r})", "a CameraRig with at least one camera")
    if METADATA in rig.names:
        raise CalibrationError(path, "name", f"camera named {METADATA!r}", "a name other than the metadata table's")
    text = tomli_w.dumps(calib_toml_dict(rig, error_px=error_px))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise CalibrationError(path, None, f"cannot write ({exc})", "a writable folder") from exc
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise CalibrationError(path, None, f"cannot write ({exc})", "a writable file") from exc
        raise
    return path
