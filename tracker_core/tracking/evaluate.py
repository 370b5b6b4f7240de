"""Accuracy of a track: joint errors against ground truth, and silhouette overlap.

Joint error is the Euclidean distance between a tracked and a true marker, over the 15
markers of :data:`~tracker_core.body.MARKER_NAMES`, per frame. A frame is *lost* when its mean
error over the markers exceeds ``lost_threshold_mm`` (100 mm by default). With several
persons, tracks are matched to true persons by the assignment of least total error over the
whole clip (a swap inside the clip is therefore *not* hidden: it shows as large errors).

Silhouette overlap is the intersection over union of the projected model (all persons) and
the segmented silhouette, per camera.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from tracker_core.body import BodyMesh, Kinematics
from tracker_core.errors import InputError
from tracker_core.fitting.model_contour import MeshTopology, project_model_mask
from tracker_core.geometry.camera import Camera

__all__ = [
    "LOST_THRESHOLD_MM",
    "AccuracyReport",
    "accuracy_report",
    "joint_errors_mm",
    "match_persons",
    "model_silhouette",
    "silhouette_iou",
]

LOST_THRESHOLD_MM = 100.0
"""A frame whose mean joint error exceeds this is lost, millimetres."""


def _check_tracks(name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 3 or a.shape[2] != 3:
        raise InputError("evaluate", name, f"shape {a.shape}", "(T, M, 3) metres, world")
    return a


def joint_errors_mm(tracked: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per frame and marker distance between two marker tracks.

    Parameters
    ----------
    tracked, truth : ndarray of shape (T, M, 3), float64, metres, world

    Returns
    -------
    ndarray of shape (T, M), float64, millimetres
        NaN where either input is NaN.
    """
    tracked, truth = _check_tracks("tracked", tracked), _check_tracks("truth", truth)
    if tracked.shape != truth.shape:
        raise InputError("evaluate", "tracked", f"shape {tracked.shape}",
                         f"{truth.shape} like the ground truth")
    return 1000.0 * np.linalg.norm(tracked - truth, axis=2)


def match_persons(tracked: Sequence[np.ndarray], truth: Sequence[np.ndarray]) -> tuple[int, ...]:
    """Which true person each tracked person is, by least total mean joint error.

    Parameters
    ----------
    tracked : sequence (P) of ndarray of shape (T, M, 3), metres
    truth : sequence (Q >= P) of ndarray of shape (T, M, 3), metres

    Returns
    -------
    tuple of int, length P
        ``truth`` index of each tracked person (distinct).
    """
    if len(tracked) > len(truth) or not tracked:
        raise InputError("match_persons", "tracked", f"{len(tracked)} persons",
                         f"1 to {len(truth)} (no more than the ground truth has)")
    cost = np.array([[np.nanmean(joint_errors_mm(a, b)) for b in truth] for a in tracked])
    cost = np.where(np.isfinite(cost), cost, 1e12)
    rows, cols = linear_sum_assignment(cost)
    order = np.empty(len(tracked), dtype=int)
    order[rows] = cols
    return tuple(int(c) for c in order)


@dataclass(frozen=True)
class AccuracyReport:
    """Joint-error statistics of a track against ground truth.

    Attributes
    ----------
    mean_mm : float
        Mean over frames, markers and persons, millimetres.
    p95_mm : float
        95th percentile of the per-marker errors, millimetres.
    max_mm : float
        Largest per-marker error, millimetres.
    lost_frames : int
        Person-frames whose mean error exceeds ``lost_threshold_mm``.
    n_frames : int
        Frames compared.
    n_persons : int
    per_person_mean_mm : tuple of float
    matching : tuple of int
        Ground-truth index of each tracked person.
    per_frame_mm : ndarray of shape (P, T), float64
        Mean error per person and frame, millimetres.
    lost_threshold_mm : float
    """

    mean_mm: float
    p95_mm: float
    max_mm: float
    lost_frames: int
    n_frames: int
    n_persons: int
    per_person_mean_mm: tuple[float, ...]
    matching: tuple[int, ...]
    per_frame_mm: np.ndarray
    lost_threshold_mm: float = LOST_THRESHOLD_MM


def accuracy_report(tracked: Sequence[np.ndarray], truth: Sequence[np.ndarray], *,
                    lost_threshold_mm: float = LOST_THRESHOLD_MM) -> AccuracyReport:
    """Compare tracked marker trajectories with the true ones.

    Parameters
    ----------
    tracked : sequence (P) of ndarray of shape (T, M, 3), metres, world
        One track per tracked person, the same frames as ``truth``.
    truth : sequence (Q >= P) of ndarray of shape (T, M, 3), metres, world
    lost_threshold_mm : float, keyword-only

    Returns
    -------
    AccuracyReport
    """
    matching = match_persons(tracked, truth)
    errors = np.stack([joint_errors_mm(tracked[p], truth[q]) for p, q in enumerate(matching)])
    finite = errors[np.isfinite(errors)]
    if finite.size == 0:
        raise InputError("accuracy_report", "tracked", "no finite marker to compare",
                         "tracks with finite positions")
    per_frame = np.nanmean(errors, axis=2)
    return AccuracyReport(
        mean_mm=float(finite.mean()),
        p95_mm=float(np.percentile(finite, 95)),
        max_mm=float(finite.max()),
        lost_frames=int(np.count_nonzero(~(per_frame <= lost_threshold_mm))),
        n_frames=int(errors.shape[1]),
        n_persons=len(matching),
        per_person_mean_mm=tuple(float(np.nanmean(e)) for e in errors),
        matching=matching,
        per_frame_mm=per_frame,
        lost_threshold_mm=float(lost_threshold_mm),
    )


def model_silhouette(camera: Camera, meshes: Sequence[BodyMesh | MeshTopology],
                     kinematics: Sequence[Kinematics]) -> np.ndarray:
    """The projected body model(s) as a mask in ``camera``.

    Parameters
    ----------
    camera : Camera
    meshes : sequence of BodyMesh or MeshTopology, one per person
    kinematics : sequence of Kinematics, one per person (the posed link frames)

    Returns
    -------
    ndarray of shape (H, W) and dtype bool
        Union of every person's projection (each closed mesh component drawn as the convex
        hull of its projected vertices, exact for the model's convex capsules).
    """
    if len(meshes) != len(kinematics):
        raise InputError("model_silhouette", "kinematics", f"{len(kinematics)} poses",
                         f"{len(meshes)} (one per mesh)")
    posed = []
    for mesh, kin in zip(meshes, kinematics):
        topo = mesh if isinstance(mesh, MeshTopology) else MeshTopology.from_mesh(mesh)
        posed.append(topo.pose(kin))
    return project_model_mask(camera, posed)


def silhouette_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two (H, W) bool masks; 1.0 when both are empty."""
    a, b = np.asarray(a, dtype=bool), np.asarray(b, dtype=bool)
    if a.shape != b.shape:
        raise InputError("silhouette_iou", "b", f"shape {b.shape}", f"{a.shape} like a")
    union = np.count_nonzero(a | b)
    if union == 0:
        return 1.0
    return float(np.count_nonzero(a & b)) / float(union)
