"""What ``fieldtrack track`` writes: markers (TRC), every DOF (JSON), diagnostics (CSV).

::

    OUT/
      joints.trc          the 15 markers of every frame (joints_P1.trc, joints_P2.trc... for
                          several persons); Frame# = recording frame index + 1, as
                          ground_truth/joints.trc numbers them
      poses.json          {"fps", "dof_names", "dimensions": [per person],
                           "frames": [{"frame": i, "persons": [Pose.to_dict()]}]}
                          the same frames layout as ground_truth/poses.json
      diagnostics.csv     one row per frame (columns below)
      tracker.toml        the configuration of the run

``diagnostics.csv`` columns: ``frame`` (0-based index), ``iterations``, ``residual_px``
(mean ``|T|`` over the model contour points of every used camera), ``residual_px_<cam>``
for each camera, ``secs_decode``, ``secs_segmentation``, ``secs_contour``, ``secs_field``,
``secs_skin``, ``secs_fit``, ``secs_init`` (seconds), ``reinitialised`` (0/1), ``event``
(why: divergence test, no camera...), ``n_cameras`` and ``cameras`` (names of the used
cameras, ``;``-separated). A value that does not exist (the residual of a camera that was
left out) is an empty cell: no file ever holds NaN. Every file is written atomically.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from tracker_core.body import MARKER_NAMES, BodyDimensions, Skeleton, forward_kinematics
from tracker_core.errors import InputError
from tracker_core.io import trc_paths_for_persons, write_text_atomic, write_trc
from tracker_core.tracking.config import TrackerConfig, save_tracker_config
from tracker_core.tracking.tracker import FrameResult

__all__ = [
    "DIAGNOSTIC_STAGES",
    "OutputPaths",
    "diagnostics_rows",
    "marker_tracks",
    "poses_document",
    "write_outputs",
]

DIAGNOSTIC_STAGES = ("decode", "segmentation", "contour", "field", "skin", "fit", "init")


@dataclass(frozen=True)
class OutputPaths:
    """Files written by :func:`write_outputs`."""

    trc: tuple[Path, ...]
    poses: Path
    diagnostics: Path
    config: Path | None


def _check_results(results: Sequence[FrameResult]) -> int:
    if not results:
        raise InputError("tracking outputs", "results", "no frames", "at least one tracked frame")
    n = len(results[0].poses)
    frames = [r.frame for r in results]
    if any(b != a + 1 for a, b in zip(frames, frames[1:])):
        raise InputError("tracking outputs", "results", f"frames {frames[:5]}...",
                         "consecutive frame indices")
    for r in results:
        if len(r.poses) != n:
            raise InputError("tracking outputs", f"frame {r.frame}", f"{len(r.poses)} persons",
                             f"{n} like the first frame")
    return n


def marker_tracks(skeleton: Skeleton, dims: Sequence[BodyDimensions],
                  results: Sequence[FrameResult]) -> list[np.ndarray]:
    """Marker positions per person.

    Returns
    -------
    list (P) of ndarray of shape (T, 15, 3), float64, metres, world
        In :data:`~tracker_core.body.MARKER_NAMES` order.
    """
    n = _check_results(results)
    if len(dims) != n:
        raise InputError("tracking outputs", "dims", f"{len(dims)} persons", f"{n}")
    out = [np.empty((len(results), len(MARKER_NAMES), 3)) for _ in range(n)]
    for t, r in enumerate(results):
        for p, pose in enumerate(r.poses):
            out[p][t] = forward_kinematics(skeleton, dims[p], pose).markers
    return out


def poses_document(skeleton: Skeleton, dims: Sequence[BodyDimensions], fps: float,
                   results: Sequence[FrameResult]) -> dict:
    """The ``poses.json`` document (module docstring); every DOF by name, per frame and person."""
    _check_results(results)
    return {
        "fps": float(fps),
        "dof_names": list(skeleton.dof_names),
        "dimensions": [asdict(d) for d in dims],
        "frames": [{"frame": int(r.frame), "persons": [p.to_dict(skeleton) for p in r.poses]}
                   for r in results],
    }


def _cell(value: float, digits: int) -> str:
    if value is None or not math.isfinite(value):
        return ""
    return f"{value:.{digits}f}"


def diagnostics_rows(results: Sequence[FrameResult],
                     camera_names: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of ``diagnostics.csv`` (module docstring), as strings, no NaN."""
    _check_results(results)
    header = (["frame", "iterations", "residual_px"]
              + [f"residual_px_{c}" for c in camera_names]
              + [f"secs_{s}" for s in DIAGNOSTIC_STAGES]
              + ["reinitialised", "event", "n_cameras", "cameras"])
    rows = []
    for r in results:
        rows.append(
            [str(r.frame), str(int(r.iterations)), _cell(r.residual_px, 4)]
            + [_cell(r.residual_per_camera.get(c, math.nan), 4) for c in camera_names]
            + [_cell(r.seconds.get(s, 0.0), 6) for s in DIAGNOSTIC_STAGES]
            + [str(int(r.reinitialised)), r.event, str(len(r.cameras_used)),
               ";".join(r.cameras_used)]
        )
    return header, rows


def write_outputs(out_dir: str | Path, *, skeleton: Skeleton, dims: Sequence[BodyDimensions],
                  results: Sequence[FrameResult], fps: float, camera_names: Sequence[str],
                  config: TrackerConfig | None = None) -> OutputPaths:
    """Write the files of the module docstring into ``out_dir`` (created if missing).

    Parameters
    ----------
    out_dir : str or Path
    skeleton : Skeleton, keyword-only
    dims : sequence of BodyDimensions, keyword-only
        The tracked model of each person.
    results : sequence of FrameResult, keyword-only
        Consecutive frames, the same number of persons in each.
    fps : float, keyword-only
        Frame rate of the recording.
    camera_names : sequence of str, keyword-only
        Every camera of the rig, in the order of the per-camera columns.
    config : TrackerConfig, optional
        Written as ``tracker.toml`` when given.

    Returns
    -------
    OutputPaths
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tracks = marker_tracks(skeleton, dims, results)
    trc_paths = trc_paths_for_persons(out, len(tracks))
    start = int(results[0].frame) + 1
    for path, track in zip(trc_paths, tracks):
        write_trc(path, MARKER_NAMES, track, fps, start_frame=start)
    poses_path = out / "poses.json"
    # allow_nan=False: a NaN that slipped through raises here instead of reaching the file.
    write_text_atomic(poses_path, json.dumps(poses_document(skeleton, dims, fps, results),
                                             indent=1, allow_nan=False) + "\n")
    header, rows = diagnostics_rows(results, camera_names)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    diag_path = out / "diagnostics.csv"
    write_text_atomic(diag_path, buf.getvalue())
    config_path = None
    if config is not None:
        config_path = out / "tracker.toml"
        save_tracker_config(config_path, config)
    return OutputPaths(trc_paths, poses_path, diag_path, config_path)
