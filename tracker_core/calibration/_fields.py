"""Checked conversion of raw calibration fields into arrays, shared by every format reader.

Each function takes the value as parsed from the file (nested lists, numpy arrays), the
``source`` file and the dotted ``field`` name, and either returns a float64 array of the
documented shape or raises :class:`CalibrationError` saying which file, which field and what
was expected. No reader builds a :class:`Camera` before its fields went through here, so no
bare numpy or OpenCV traceback escapes a loader.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from tracker_core.errors import CalibrationError
from tracker_core.geometry.camera import Camera
from tracker_core.geometry.rotation import matrix_from_rotvec, transform_from

log = logging.getLogger("tracker_core.calibration")

#: Pinhole distortion lengths OpenCV accepts; 1-3 values are padded with zeros to 4 (exact).
PINHOLE_DIST_LENGTHS = (0, 1, 2, 3, 4, 5, 8, 12, 14)
_ROTATION_TOL = 1e-4  # orthonormality tolerance for stored 3x3 rotations (float32 files)


def _numeric(value: object, source: Path | str, field: str, expected: str) -> np.ndarray:
    if isinstance(value, str) or value is None:
        raise CalibrationError(source, field, f"not numbers ({value!r})", expected)
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CalibrationError(source, field, f"not a numeric array ({exc})", expected) from exc
    return arr


def _finite(arr: np.ndarray, source: Path | str, field: str) -> np.ndarray:
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(source, field, "contains NaN or inf", "finite numbers")
    return arr


def intrinsic_matrix(value: object, source: Path | str, field: str) -> np.ndarray:
    """(3, 3) float64 intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, pixels."""
    K = _numeric(value, source, field, "(3, 3)")
    if K.shape != (3, 3):
        raise CalibrationError(source, field, f"shape {K.shape}", "(3, 3)")
    _finite(K, source, field)
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], (0.0, 0.0, 1.0)) or K[1, 0] != 0:
        raise CalibrationError(
            source, field, f"{K.tolist()} is not an intrinsic matrix", "[[fx, s, cx], [0, fy, cy], [0, 0, 1]], fx, fy > 0"
        )
    return K


def vector3(value: object, source: Path | str, field: str) -> np.ndarray:
    """(3,) float64 vector; accepts (3,), (3, 1) and (1, 3) storage."""
    v = _numeric(value, source, field, "3 numbers")
    if v.size != 3 or (v.ndim == 2 and 1 not in v.shape) or v.ndim > 2:
        raise CalibrationError(source, field, f"shape {v.shape}", "3 numbers, (3,), (3, 1) or (1, 3)")
    return _finite(v.reshape(3), source, field)


def distortion(value: object, source: Path | str, field: str, *, fisheye: bool) -> np.ndarray:
    """(n,) float64 OpenCV distortion coefficients.

    Pinhole: k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]; 1-3 values are padded with zeros to
    four (zero terms are no distortion, so the padding is exact). Fisheye: k1..k4 (or none).
    """
    d = _numeric(value, source, field, "a list of distortion coefficients")
    if d.ndim > 2 or (d.ndim == 2 and 1 not in d.shape):
        raise CalibrationError(source, field, f"shape {d.shape}", "a vector (n,), (n, 1) or (1, n)")
    d = _finite(d.reshape(-1), source, field)
    if fisheye:
        if d.size not in (0, 4):
            raise CalibrationError(source, field, f"{d.size} values for a fisheye camera", "4 (k1, k2, k3, k4)")
        return d
    if d.size not in PINHOLE_DIST_LENGTHS:
        raise CalibrationError(source, field, f"{d.size} values", "0 to 5, 8, 12 or 14 (k1 k2 p1 p2 k3 ...)")
    if 0 < d.size < 4:
        d = np.concatenate([d, np.zeros(4 - d.size)])
    return d


def rotation(value: object, source: Path | str, field: str) -> np.ndarray:
    """(3, 3) world -> camera rotation from a Rodrigues vector (3 values) or a 3x3 matrix.

    A stored matrix must be orthonormal with determinant +1 (to 1e-4, files often hold float32);
    it is then projected onto the nearest rotation so that the camera pose is exactly rigid.
    """
    r = _numeric(value, source, field, "a Rodrigues vector (3,) or a (3, 3) rotation matrix")
    if r.size == 3:
        return matrix_from_rotvec(vector3(r, source, field))
    if r.shape != (3, 3):
        raise CalibrationError(source, field, f"shape {r.shape}", "a Rodrigues vector (3,) or a (3, 3) rotation matrix")
    _finite(r, source, field)
    if np.abs(r.T @ r - np.eye(3)).max() > _ROTATION_TOL or np.linalg.det(r) < 0:
        raise CalibrationError(source, field, "3x3 matrix is not a rotation", "orthonormal with determinant +1")
    u, _, vt = np.linalg.svd(r)
    return u @ vt


def image_size(value: object, source: Path | str, field: str) -> tuple[int, int]:
    """(width, height) positive integers in pixels; integral floats (``1920.0``) accepted."""
    s = _numeric(value, source, field, "[width, height]").reshape(-1)
    if s.size != 2:
        raise CalibrationError(source, field, f"{s.size} values", "[width, height]")
    _finite(s, source, field)
    if np.any(s <= 0) or np.any(s != np.round(s)):
        raise CalibrationError(source, field, f"{s.tolist()}", "two positive integers [width, height]")
    return int(s[0]), int(s[1])


def require(table: Mapping[str, object], key: str, source: Path | str, prefix: str) -> object:
    """``table[key]``, or a CalibrationError naming ``prefix.key`` as missing."""
    if key not in table:
        raise CalibrationError(source, f"{prefix}.{key}", "missing", f"a '{key}' entry")
    return table[key]


def camera_name(value: object, source: Path | str, field: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise CalibrationError(source, field, f"{value!r}", "a non-empty string")
    return value


def resolve_size(
    name: str,
    stored: tuple[int, int] | None,
    image_sizes: Mapping[str, tuple[int, int]] | None,
    K: np.ndarray,
    source: Path | str,
) -> tuple[int, int]:
    """The image size of camera ``name``: as stored, else from ``image_sizes``, else estimated.

    The estimate is ``(round(2 cx + 1), round(2 cy + 1))`` (the principal point at the image
    centre, pixel-centre convention) and is logged as a warning. A stored size that differs
    from the one in ``image_sizes`` is kept (K belongs to it) and the difference is logged.
    """
    given = None if image_sizes is None else image_sizes.get(name)
    if given is not None:
        given = image_size(given, "image_sizes", name)
    if stored is not None:
        if given is not None and tuple(given) != tuple(stored):
            log.warning("%s: camera %r: calibrated for %dx%d but the images are %dx%d", source, name, *stored, *given)
        return stored
    if given is not None:
        return given
    est = (int(round(2.0 * K[0, 2] + 1.0)), int(round(2.0 * K[1, 2] + 1.0)))
    log.warning(
        "%s: camera %r: image size unknown; estimated %dx%d from the principal point "
        "(pass image_sizes to load_calibration to set it)", source, name, *est,
    )
    return est


def make_camera(
    name: str,
    size: tuple[int, int],
    K: np.ndarray,
    dist: np.ndarray,
    R: np.ndarray,
    t: np.ndarray,
    *,
    fisheye: bool,
    source: Path | str,
    field: str,
) -> Camera:
    """A Camera from checked fields; ``R`` (3, 3) and ``t`` (3,) are world -> camera."""
    try:
        return Camera(name, size[0], size[1], K, dist, transform_from(R, t), fisheye)
    except ValueError as exc:  # belt and braces: the fields were checked above
        raise CalibrationError(source, field, str(exc), "a valid camera") from exc


def check_unique(names: Iterable[str], source: Path | str, field: str) -> None:
    """Raise if a camera name occurs twice."""
    names = list(names)
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise CalibrationError(source, field, f"duplicate camera names {dupes}", "unique names")


def natural_key(name: str) -> tuple:
    """Sort key putting ``cam2`` before ``cam10``."""
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name))
