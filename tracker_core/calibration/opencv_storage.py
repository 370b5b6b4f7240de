"""OpenCV FileStorage calibrations: one ``<cam>.xml|.yml|.yaml`` file per camera.

This is also the one module that talks to ``cv2.FileStorage`` (EasyMocap's reader uses
``open_storage`` / ``node_value`` from here), smoothing over its quirks: a missing node is
``isNone()`` rather than an error, ``mat()`` on a sequence raises, a malformed file raises
``SystemError`` from the constructor, and scalars, sequences and ``opencv-matrix`` maps are
read differently.

Per-camera layout (the names in brackets are accepted aliases)::

    CameraMatrix       (camera_matrix, cameraMatrix, K)       3x3, pixels
    DistortionCoeffs   (distortion_coefficients, dist, D)     n x 1 or 1 x n, OpenCV order
    RotationValues     (rvec, R)                              3x1 Rodrigues or 3x3, world -> camera
    TranslationValues  (tvec, T)                              3x1, world -> camera, file units
    image_width + image_height | ImageSize | size             optional, pixels

The camera's name is the file stem. Files without a camera matrix (``checkerboard.xml``)
are not cameras and are skipped by ``read_opencv_folder``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import cv2
import numpy as np

from tracker_core.calibration import _fields as f
from tracker_core.errors import CalibrationError
from tracker_core.geometry.camera import Camera
from tracker_core.geometry.rig import CameraRig

SUFFIXES = (".xml", ".yml", ".yaml")
K_KEYS = ("CameraMatrix", "camera_matrix", "cameraMatrix", "K")
DIST_KEYS = ("DistortionCoeffs", "distortion_coefficients", "distCoeffs", "dist", "D")
ROT_KEYS = ("RotationValues", "rvec", "R")
TRANS_KEYS = ("TranslationValues", "tvec", "T")
SIZE_KEYS = ("ImageSize", "imageSize", "image_size", "size")


def open_storage(path: str | Path) -> cv2.FileStorage:
    """Open an OpenCV FileStorage file for reading; errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(path, None, "file not found", "an OpenCV FileStorage .xml/.yml file")
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        detail = str(exc.__cause__ or exc).strip().splitlines()[-1]
        where = re.search(r"in function '(.+)'$", detail)  # "<file>(<line>): <what>"
        detail = where.group(1) if where else detail
        raise CalibrationError(path, None, f"not a valid OpenCV FileStorage file ({detail})", "XML or YAML") from exc
    if not fs.isOpened():
        raise CalibrationError(path, None, "cannot be opened by cv2.FileStorage", "an XML or YAML file")
    return fs


def _read_node(node: cv2.FileNode, source: Path, field: str) -> object:
    if node.isSeq():
        return [_read_node(node.at(i), source, field) for i in range(node.size())]
    if node.isMap():
        try:
            m = node.mat()
        except cv2.error as exc:
            raise CalibrationError(source, field, "unreadable matrix", "an opencv-matrix") from exc
        if m is None:
            raise CalibrationError(source, field, f"a map with keys {list(node.keys())}", "an opencv-matrix")
        return np.asarray(m, dtype=np.float64)
    if node.isInt() or node.isReal():
        return float(node.real())
    if node.isString():
        return node.string()
    raise CalibrationError(source, field, "empty value", "a number, sequence or opencv-matrix")


def node_value(fs: cv2.FileStorage, key: str, source: str | Path) -> object | None:
    """The value at top-level ``key``: ndarray (matrix), list (sequence), float, str; None if absent."""
    node = fs.getNode(key)
    if node.isNone():
        return None
    return _read_node(node, Path(source), key)


def node_strings(fs: cv2.FileStorage, key: str, source: str | Path) -> list[str] | None:
    """A sequence of names; numbers (``- 1``) become their integer text. None if absent."""
    node = fs.getNode(key)
    if node.isNone():
        return None
    if not node.isSeq():
        raise CalibrationError(source, key, "not a sequence", "a list of camera names")
    out = []
    for i in range(node.size()):
        item = node.at(i)
        if item.isString():
            out.append(item.string())
        elif item.isInt() or item.isReal():
            out.append(str(int(item.real())) if float(item.real()).is_integer() else str(item.real()))
        else:
            raise CalibrationError(source, f"{key}[{i}]", "not a name", "a string or a number")
    return out


def first_of(fs: cv2.FileStorage, keys: tuple[str, ...], source: str | Path) -> tuple[str | None, object | None]:
    """``(key, value)`` of the first of ``keys`` present in the file, else ``(None, None)``."""
    for key in keys:
        value = node_value(fs, key, source)
        if value is not None:
            return key, value
    return None, None


def has_camera_matrix(path: str | Path) -> bool:
    """Whether the FileStorage file holds a camera matrix under one of ``K_KEYS``."""
    fs = open_storage(path)
    try:
        return any(not fs.getNode(k).isNone() for k in K_KEYS)
    finally:
        fs.release()


def _stored_size(fs: cv2.FileStorage, source: Path) -> tuple[int, int] | None:
    w, h = node_value(fs, "image_width", source), node_value(fs, "image_height", source)
    if (w is None) != (h is None):
        missing = "image_height" if h is None else "image_width"
        raise CalibrationError(source, missing, "missing", "image_width and image_height together")
    if w is not None:
        return f.image_size([w, h], source, "image_width/image_height")
    key, value = first_of(fs, SIZE_KEYS, source)
    return None if key is None else f.image_size(value, source, key)


def _required(fs: cv2.FileStorage, keys: tuple[str, ...], source: Path) -> tuple[str, object]:
    key, value = first_of(fs, keys, source)
    if key is None:
        raise CalibrationError(source, keys[0], "missing", f"one of {', '.join(keys)}")
    return key, value


def read_opencv_camera(
    path: str | Path, *, image_sizes: Mapping[str, tuple[int, int]] | None = None
) -> Camera:
    """One camera from ``<name>.xml|.yml|.yaml`` (translation in the file's units).

    The image size is read from the file, else taken from ``image_sizes[name]``, else
    estimated from the principal point (logged as a warning).
    """
    path = Path(path)
    fs = open_storage(path)
    try:
        k_key, K = _required(fs, K_KEYS, path)
        K = f.intrinsic_matrix(K, path, k_key)
        d_key, dist = first_of(fs, DIST_KEYS, path)
        dist = np.zeros(0) if d_key is None else f.distortion(dist, path, d_key, fisheye=False)
        r_key, rot = _required(fs, ROT_KEYS, path)
        R = f.rotation(rot, path, r_key)
        t_key, t = _required(fs, TRANS_KEYS, path)
        t = f.vector3(t, path, t_key)
        stored = _stored_size(fs, path)
    finally:
        fs.release()
    if d_key is None:
        f.log.info("%s: no distortion coefficients: assuming none", path)
    size = f.resolve_size(path.stem, stored, image_sizes, K, path)
    return f.make_camera(path.stem, size, K, dist, R, t, fisheye=False, source=path, field=k_key)


def camera_files(folder: str | Path, *, log_skipped: bool = True) -> list[Path]:
    """The ``.xml/.yml/.yaml`` files in ``folder`` that hold a camera matrix, sorted by name.

    Other FileStorage files (a checkerboard description) are skipped, with a debug log line
    unless ``log_skipped`` is False (format detection looks before the reader does).
    """
    folder = Path(folder)
    files = []
    for p in sorted(folder.iterdir()):
        if not p.is_file() or p.suffix.lower() not in SUFFIXES:
            continue
        if has_camera_matrix(p):
            files.append(p)
        elif log_skipped:
            f.log.debug("%s: no camera matrix (%s): not a camera, skipped", p, ", ".join(K_KEYS))
    return files


def read_opencv_folder(
    folder: str | Path, *, image_sizes: Mapping[str, tuple[int, int]] | None = None
) -> CameraRig:
    """All per-camera FileStorage files of ``folder`` as a rig (translation in the files' units)."""
    folder = Path(folder)
    files = camera_files(folder)
    if not files:
        raise CalibrationError(folder, None, "no .xml/.yml file with a camera matrix", "one <cam>.xml|.yml per camera")
    cams = [read_opencv_camera(p, image_sizes=image_sizes) for p in files]
    f.check_unique([c.name for c in cams], folder, "camera files")
    return CameraRig(tuple(cams))
