"""TRC marker trajectories, in the layout Pose2Sim writes and OpenSim reads.

A file looks like this (tabs shown as ``→``)::

    PathFileType→4→(X/Y/Z)→joints.trc
    DataRate→CameraRate→NumFrames→NumMarkers→Units→OrigDataRate→OrigDataStartFrame→OrigNumFrames
    30→30→2→15→m→30→1→2
    Frame#→Time→Hip→→→RHip→→→ ... →LWrist→→
    →→X1→Y1→Z1→X2→Y2→Z2 ...
    (blank line)
    1→0.033333→x→y→z→...

Axes: TRC files are Y-up, so ``(X, Y, Z)_trc = (y, z, x)_world`` (Pose2Sim's ``zup2yup``);
this module converts, and callers only ever see world coordinates (metres, Z up). The time
column follows Pose2Sim: ``time = frame / fps`` seconds, frames counted from ``start_frame``
(1 by default). Pose2Sim writes no blank line before the data; OpenSim's own files do, and
both read either. The reader accepts either, empty cells (read as NaN) and units m, cm, mm.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from tracker_core.errors import BodyModelError
from tracker_core.io import write_text_atomic  # defined before tracker_core.io imports us

HEADER_FIELDS = ("DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate",
                 "OrigDataStartFrame", "OrigNumFrames")
_UNIT_TO_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_WORLD_TO_TRC = [1, 2, 0]   # trc[..., k] = world[..., _WORLD_TO_TRC[k]]
_TRC_TO_WORLD = [2, 0, 1]   # world[..., k] = trc[..., _TRC_TO_WORLD[k]]


@dataclass(frozen=True, eq=False)
class TrcData:
    """The content of a TRC file, in world coordinates.

    Attributes
    ----------
    marker_names : tuple of str, length M
    fps : float
        ``DataRate``, frames per second.
    frame_numbers : ndarray of shape (T,), int
    times : ndarray of shape (T,), float64, seconds
    positions_in_world : ndarray of shape (T, M, 3), float64, metres, world (Z up);
        NaN where the file had empty cells.
    """

    marker_names: tuple[str, ...]
    fps: float
    frame_numbers: np.ndarray
    times: np.ndarray
    positions_in_world: np.ndarray


def _format_rate(fps: float) -> str:
    return str(int(fps)) if float(fps).is_integer() else repr(float(fps))


def trc_text(path_name: str, marker_names: Sequence[str], positions_in_world: np.ndarray,
             fps: float, *, start_frame: int = 1) -> str:
    """The text :func:`write_trc` writes (see there); ``path_name`` goes on line 1."""
    names = tuple(marker_names)
    pos = np.asarray(positions_in_world, dtype=np.float64)
    src = path_name
    if pos.ndim != 3 or pos.shape[1:] != (len(names), 3):
        raise BodyModelError(src, "positions_in_world", f"shape {pos.shape}",
                             f"(T, {len(names)}, 3) for {len(names)} marker names")
    for name in names:
        if not name or name != name.strip() or any(c in name for c in "\t\r\n"):
            raise BodyModelError(src, "marker_names", f"{name!r}",
                                 "non-empty names without tabs, line breaks or edge spaces")
    if not np.isfinite(fps) or fps <= 0:
        raise BodyModelError(src, "fps", f"{fps}", "a frame rate > 0")
    if isinstance(start_frame, bool) or not isinstance(start_frame, (int, np.integer)) \
            or start_frame < 0:
        raise BodyModelError(src, "start_frame", f"{start_frame!r}", "an integer >= 0")
    bad = np.argwhere(~np.isfinite(pos))
    if bad.size:
        t, m, _ = bad[0]
        raise BodyModelError(src, f"frame {start_frame + t}, marker {names[m]}",
                             f"position {pos[t, m].tolist()} is not finite",
                             "finite positions (Pose2Sim files have no gaps: interpolate first)")
    n_frames, n_markers = pos.shape[:2]
    rate = _format_rate(fps)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{path_name}",
        "\t".join(HEADER_FIELDS),
        "\t".join([rate, rate, str(n_frames), str(n_markers), "m", rate, str(start_frame),
                   str(n_frames)]),
        "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, n_markers + 1)),
        "",
    ]
    trc = pos[:, :, _WORLD_TO_TRC].reshape(n_frames, -1)
    for t in range(n_frames):
        frame = start_frame + t
        cells = "\t".join(f"{v:.6f}" for v in trc[t])
        lines.append(f"{frame}\t{frame / fps:.6f}\t{cells}")
    return "\n".join(lines) + "\n"


def write_trc(path: str | Path, marker_names: Sequence[str], positions_in_world: np.ndarray,
              fps: float, *, start_frame: int = 1) -> None:
    """Write marker trajectories as a Pose2Sim-style TRC file, atomically.

    Parameters
    ----------
    path : str or Path
        Output file; its name (not the folder) goes on line 1, as Pose2Sim does.
    marker_names : sequence of M str
    positions_in_world : ndarray of shape (T, M, 3), metres, world (Z up)
        Written with 1 micrometre resolution, converted to TRC's Y-up axes.
    fps : float
        Frames per second (DataRate, CameraRate and OrigDataRate).
    start_frame : int, keyword-only
        Number of the first frame (``OrigDataStartFrame``).

    Raises
    ------
    BodyModelError
        On NaN or infinite positions (naming the frame and marker), bad shapes or names.
    """
    path = Path(path)
    write_text_atomic(path, trc_text(path.name, marker_names, positions_in_world, fps,
                                     start_frame=start_frame))


def _number(src: str, where: str, text: str, kind: type = float) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise BodyModelError(src, where, f"{text!r} is not a number",
                             "an integer" if kind is int else "a number") from None
    return value


def read_trc(path: str | Path) -> TrcData:
    """Read a TRC file (Pose2Sim's, OpenSim's or :func:`write_trc`'s) into world coordinates.

    Raises
    ------
    BodyModelError
        Naming the file, the line and the field that is malformed.
    """
    path = Path(path)
    src = str(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise BodyModelError(src, None, f"cannot be read ({exc})", "a UTF-8 TRC file") from None
    if len(lines) < 5:
        raise BodyModelError(src, None, f"{len(lines)} lines", "a 5-line header then data rows")
    if lines[0].split("\t")[0].strip() != "PathFileType":
        raise BodyModelError(src, "line 1", f"starts {lines[0][:30]!r}", "'PathFileType\\t4...'")
    keys = [k.strip() for k in lines[1].split("\t")]
    values = [v.strip() for v in lines[2].split("\t")]
    header = dict(zip(keys, values))
    for key in ("DataRate", "NumFrames", "NumMarkers", "Units"):
        if key not in header or not header[key]:
            raise BodyModelError(src, f"line 3, {key}", "missing", f"header fields {HEADER_FIELDS}")
    fps = _number(src, "line 3, DataRate", header["DataRate"])
    if not np.isfinite(fps) or fps <= 0:
        raise BodyModelError(src, "line 3, DataRate", header["DataRate"], "a frame rate > 0")
    n_frames = _number(src, "line 3, NumFrames", header["NumFrames"], int)
    n_markers = _number(src, "line 3, NumMarkers", header["NumMarkers"], int)
    unit = header["Units"]
    if unit not in _UNIT_TO_METRES:
        raise BodyModelError(src, "line 3, Units", f"{unit!r}", "'m', 'cm' or 'mm'")
    names = tuple(t.strip() for t in lines[3].split("\t")[2:] if t.strip())
    if len(names) != n_markers:
        raise BodyModelError(src, "line 4, marker names", f"{len(names)} names",
                             f"NumMarkers = {n_markers}")
    labels = [f"{axis}{i} ({name})" for i, name in enumerate(names, 1) for axis in "XYZ"]
    frames, times, rows = [], [], []
    for number, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = line.split("\t")
        data = cells[2:]
        if len(cells) < 2 or len(data) < 3 * n_markers or any(
                c.strip() for c in data[3 * n_markers:]):
            raise BodyModelError(src, f"line {number}", f"{len(cells)} columns",
                                 f"Frame#, Time and {3 * n_markers} coordinates")
        frames.append(_number(src, f"line {number}, Frame#", cells[0].strip(), int))
        times.append(_number(src, f"line {number}, Time", cells[1].strip()))
        rows.append([_number(src, f"line {number}, {labels[k]}", c.strip()) if c.strip()
                     else np.nan for k, c in enumerate(data[:3 * n_markers])])
    if len(rows) != n_frames:
        raise BodyModelError(src, "line 3, NumFrames", f"{n_frames} but {len(rows)} data rows",
                             "one row per frame")
    trc = np.array(rows, dtype=np.float64).reshape(n_frames, n_markers, 3)
    positions = trc[:, :, _TRC_TO_WORLD] * _UNIT_TO_METRES[unit]
    return TrcData(names, float(fps), np.array(frames, dtype=np.int64),
                   np.array(times, dtype=np.float64), positions)


def trc_paths_for_persons(out_dir: str | Path, n_persons: int, stem: str = "joints") -> tuple[Path, ...]:
    """Output paths: ``stem.trc`` for one person, ``stem_P1.trc, stem_P2.trc, ...`` for several.

    Parameters
    ----------
    out_dir : str or Path
    n_persons : int, >= 1
    stem : str

    Returns
    -------
    tuple of Path, length ``n_persons``
    """
    if isinstance(n_persons, bool) or not isinstance(n_persons, (int, np.integer)) or n_persons < 1:
        raise BodyModelError(None, "n_persons", f"{n_persons!r}", "an integer >= 1")
    out = Path(out_dir)
    if n_persons == 1:
        return (out / f"{stem}.trc",)
    return tuple(out / f"{stem}_P{i}.trc" for i in range(1, n_persons + 1))
