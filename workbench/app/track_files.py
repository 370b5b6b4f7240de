"""A track folder (what ``fieldtrack track`` writes) read back into the workbench, and saved.

The files are those of :mod:`tracker_core.tracking.outputs`: ``poses.json`` (every DOF per
frame and person, and each person's dimensions), ``diagnostics.csv`` (iterations, residuals
per camera, stage timings, events per frame) and ``tracker.toml`` (the configuration).
:func:`load_track` turns them into :class:`~tracker_core.tracking.tracker.FrameResult` rows
again, so a loaded track and a freshly tracked one are the same thing to the workbench;
:func:`save_track` writes the workbench's longest run of consecutive tracked frames with
:func:`~tracker_core.tracking.outputs.write_outputs`.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Sequence

from tracker_core.body import BodyDimensions, Pose, Skeleton
from tracker_core.errors import InputError
from tracker_core.tracking.config import TrackerConfig, load_tracker_config
from tracker_core.tracking.outputs import DIAGNOSTIC_STAGES, OutputPaths, write_outputs
from tracker_core.tracking.tracker import FrameResult

__all__ = ["LoadedTrack", "has_track", "load_track", "save_track"]


@dataclass(frozen=True, eq=False)
class LoadedTrack:
    """A track folder's content.

    Attributes
    ----------
    dims : tuple of BodyDimensions, one per person
    results : tuple of FrameResult, frame order
    config : TrackerConfig or None
        ``tracker.toml`` when present and readable.
    config_problem : str
        Why ``tracker.toml`` could not be used (e.g. written by another version with keys
        this one does not know); empty when it was, or when there is none. The track itself
        is still loaded.
    """

    dims: tuple[BodyDimensions, ...]
    results: tuple[FrameResult, ...]
    config: TrackerConfig | None
    config_problem: str = ""


def has_track(folder: str | Path) -> bool:
    """Whether ``folder`` holds a track (its ``poses.json``)."""
    return (Path(folder) / "poses.json").is_file()


def _float(text: str) -> float:
    return float(text) if text.strip() else math.nan


def _diagnostics(path: Path) -> dict[int, dict[str, str]]:
    if not path.is_file():
        return {}
    with path.open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = {}
    for k, row in enumerate(rows):
        try:
            out[int(row["frame"])] = row
        except (KeyError, ValueError):
            raise InputError(path, f"row {k + 2}", "no integer 'frame' column",
                             "the diagnostics.csv fieldtrack track writes") from None
    return out


def load_track(folder: str | Path, skeleton: Skeleton) -> LoadedTrack:
    """Read a track folder (module docstring).

    Raises
    ------
    InputError
        ``poses.json`` is missing or malformed (naming the file and the entry).
    """
    folder = Path(folder)
    path = folder / "poses.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(path, None, f"cannot be read ({exc.strerror})", "a track folder's poses.json") from None
    except json.JSONDecodeError as exc:
        raise InputError(path, None, f"not valid JSON ({exc})", "the poses.json fieldtrack track writes") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list) or not doc["frames"]:
        raise InputError(path, "frames", "missing or empty", "a list of {frame, persons}")
    known = {f.name for f in fields(BodyDimensions)}
    try:
        dims = tuple(BodyDimensions(**{k: float(v) for k, v in d.items() if k in known})
                     for d in doc.get("dimensions", []))
    except (TypeError, AttributeError, InputError) as exc:
        raise InputError(path, "dimensions", f"malformed ({exc})", "one BodyDimensions table per person") from None
    diag = _diagnostics(folder / "diagnostics.csv")
    results = []
    for k, entry in enumerate(doc["frames"]):
        where = f"frames[{k}]"
        if not isinstance(entry, dict) or not isinstance(entry.get("frame"), int) \
                or not isinstance(entry.get("persons"), list):
            raise InputError(path, where, "malformed", "{\"frame\": int, \"persons\": [...]}")
        poses = tuple(Pose.from_dict(skeleton, p, source=f"{path}: {where}.persons[{i}]")
                      for i, p in enumerate(entry["persons"]))
        frame = entry["frame"]
        row = diag.get(frame, {})
        cams = tuple(c for c in row.get("cameras", "").split(";") if c)
        per_cam = {c: _float(row.get(f"residual_px_{c}", "")) for c in cams}
        results.append(FrameResult(
            frame=frame, poses=poses, iterations=int(_float(row.get("iterations", "0")) or 0),
            residual_px=_float(row.get("residual_px", "")),
            residual_per_camera={c: v for c, v in per_cam.items() if math.isfinite(v)},
            cameras_used=cams, reinitialised=row.get("reinitialised", "0") == "1",
            event=row.get("event", ""),
            seconds={s: _float(row.get(f"secs_{s}", "0")) for s in DIAGNOSTIC_STAGES},
        ))
    n = len(results[0].poses)
    if len(dims) != n:
        raise InputError(path, "dimensions", f"{len(dims)} entries", f"{n} (one per person)")
    config, problem = None, ""
    if (folder / "tracker.toml").is_file():
        try:
            config = load_tracker_config(folder / "tracker.toml")
        except InputError as exc:
            problem = str(exc)
    return LoadedTrack(dims, tuple(sorted(results, key=lambda r: r.frame)), config, problem)


def save_track(folder: str | Path, *, skeleton: Skeleton, dims: Sequence[BodyDimensions],
               results: Sequence[FrameResult], fps: float, camera_names: Sequence[str],
               config: TrackerConfig) -> OutputPaths:
    """Write consecutive ``results`` as ``fieldtrack track`` would (joints.trc, poses.json,
    diagnostics.csv, tracker.toml) into ``folder`` (created if missing)."""
    if not results:
        raise InputError(folder, None, "no tracked frames to save", "track some frames first")
    return write_outputs(folder, skeleton=skeleton, dims=list(dims), results=list(results),
                         fps=fps, camera_names=list(camera_names), config=config)
