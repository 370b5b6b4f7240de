"""anipose / aniposelib ``calibration.toml`` (also written by FreeMoCap): reader.

Layout (aniposelib's ``CameraGroup.dump``)::

    [cam_0]
    name = "A"
    size = [1280, 1024]                          # width, height, pixels
    matrix = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
    distortions = [k1, k2, p1, p2, k3]           # or fewer; k1..k4 when fisheye
    rotation = [rx, ry, rz]                      # Rodrigues, world -> camera, radians
    translation = [tx, ty, tz]                   # world -> camera, in the board's unit
    fisheye = false                              # optional

    [cam_1]
    ...

    [metadata]                                   # free-form, ignored

anipose measures translations in the unit of the calibration board's square size, which is
very often millimetres; ``load_calibration`` detects that and converts to metres. This reader
returns translations as stored. Cameras come in table index order (``cam_0``, ``cam_1``, ...).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

from tracker_core.calibration import _fields as f
from tracker_core.calibration.pose2sim_toml import METADATA, read_toml, rig_from_tables
from tracker_core.errors import CalibrationError
from tracker_core.geometry.rig import CameraRig

_CAM_TABLE = re.compile(r"^cam_(\d+)$")


def camera_tables(data: Mapping[str, object]) -> list[tuple[str, Mapping[str, object]]]:
    """The ``[cam_N]`` tables of a parsed anipose document, sorted by N."""
    found = []
    for key, value in data.items():
        m = _CAM_TABLE.match(key)
        if m and isinstance(value, Mapping):
            found.append((int(m.group(1)), key, value))
    return [(key, value) for _, key, value in sorted(found, key=lambda x: x[0])]


def is_anipose_layout(data: Mapping[str, object]) -> bool:
    """True when every non-metadata table is ``[cam_N]`` with N = 0, 1, 2, ... (no zero padding)."""
    keys = [k for k, v in data.items() if k != METADATA and isinstance(v, Mapping)]
    indices = []
    for k in keys:
        m = _CAM_TABLE.match(k)
        if not m or (len(m.group(1)) > 1 and m.group(1).startswith("0")):
            return False
        indices.append(int(m.group(1)))
    return bool(indices) and sorted(indices) == list(range(len(indices)))


def read_anipose_toml(
    path: str | Path, *, image_sizes: Mapping[str, tuple[int, int]] | None = None
) -> CameraRig:
    """Read an anipose / FreeMoCap ``calibration.toml`` (translation in the file's units)."""
    data = read_toml(path)
    tables = camera_tables(data)
    if not tables:
        raise CalibrationError(path, None, "no [cam_N] tables", "anipose's [cam_0], [cam_1], ... camera tables")
    others = [k for k in data if k != METADATA and k not in dict(tables)]
    if others:
        f.log.debug("%s: ignoring entries that are not [cam_N] tables: %s", path, others)
    return rig_from_tables(tables, source=path, image_sizes=image_sizes)
