"""What the Rerun sink logs per frame: plain arrays in small frozen dataclasses.

The core returns its own result types (:class:`~tracker_core.tracking.tracker.FrameResult`,
:class:`~tracker_core.tracking.observe.FrameObservation`,
:class:`~tracker_core.fitting.IterationRecord`); :class:`~workbench.rerun_sink.RerunSink`
takes the :class:`FrameLog` made from them by :func:`frame_log`, so the sink depends on a
few arrays and not on how the core happens to hold them. Nothing here imports Rerun.

Shapes and units (README conventions): pixels ``(u, v)``, images ``(H, W, 3) uint8 RGB``,
masks ``(H, W) bool``, fields ``(H, W)`` float px, signed (negative inside the silhouette).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from tracker_core.body import Pose
from tracker_core.errors import InputError

__all__ = [
    "CameraFrameLog",
    "CameraIterationLog",
    "FrameLog",
    "IterationLog",
    "camera_frame_log",
    "frame_log",
    "iteration_log",
]


def _array(source: str, name: str, value, shape_tail: tuple, dtype) -> np.ndarray:
    arr = np.asarray(value, dtype=dtype)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail:
        want = ", ".join(["N", *map(str, shape_tail)])
        raise InputError(source, name, f"shape {arr.shape}", f"({want})")
    return arr


CLASS_BACKGROUND, CLASS_PERSON, CLASS_CLUTTER, CLASS_UNSURE = 0, 1, 2, 3
"""Class ids of the logged silhouette image (:meth:`CameraFrameLog.classes`)."""


@dataclass(frozen=True, eq=False)
class CameraFrameLog:
    """One camera's observation products of one frame.

    Attributes
    ----------
    name : str
        Camera name (as in the rig).
    image : ndarray of shape (H, W, 3) and dtype uint8, RGB, or None
    silhouette : ndarray of shape (H, W) and dtype bool, or None
    contour : tuple of ndarray of shape (N, 2), float px
        Closed polylines of the observed contour.
    field : ndarray of shape (H, W), float px, or None
        Signed distance field ``T`` (negative inside the silhouette).
    used : bool
        False: the camera was left out of this frame (``reason`` says why).
    reason : str
    raw_silhouette : ndarray of shape (H, W) and dtype bool, or None
        The plate subtraction alone, static clutter and all (None: the same as
        ``silhouette``).
    unsure : ndarray of shape (H, W) and dtype bool, or None
        Where the fit took no force (the view could not tell clutter from the person).
    """

    name: str
    image: np.ndarray | None = None
    silhouette: np.ndarray | None = None
    contour: tuple[np.ndarray, ...] = ()
    field: np.ndarray | None = None
    used: bool = True
    reason: str = ""
    raw_silhouette: np.ndarray | None = None
    unsure: np.ndarray | None = None

    def classes(self) -> np.ndarray | None:
        """The silhouette as a class image, (H, W) uint8: :data:`CLASS_BACKGROUND`,
        :data:`CLASS_PERSON`, :data:`CLASS_CLUTTER` (foreground against the plate, taken out
        as static clutter) and :data:`CLASS_UNSURE` (outside the silhouette, no force);
        None without a silhouette."""
        if self.silhouette is None:
            return None
        sil = np.asarray(self.silhouette, bool)
        out = np.where(sil, CLASS_PERSON, CLASS_BACKGROUND).astype(np.uint8)
        if self.raw_silhouette is not None:
            out[np.asarray(self.raw_silhouette, bool) & ~sil] = CLASS_CLUTTER
        if self.unsure is not None:
            out[np.asarray(self.unsure, bool) & ~sil] = CLASS_UNSURE
        return out

    def __post_init__(self) -> None:
        src = f"camera {self.name!r}"
        if self.image is not None:
            img = np.asarray(self.image)
            if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
                raise InputError(src, "image", f"shape {img.shape} {img.dtype}", "(H, W, 3) uint8 RGB")
        for name in ("silhouette", "field", "raw_silhouette", "unsure"):
            a = getattr(self, name)
            if a is not None and np.ndim(a) != 2:
                raise InputError(src, name, f"shape {np.shape(a)}", "(H, W)")
        object.__setattr__(self, "contour", tuple(
            _array(src, f"contour[{k}]", p, (2,), np.float64) for k, p in enumerate(self.contour)))


@dataclass(frozen=True, eq=False)
class CameraIterationLog:
    """The projected model contour of one camera in one fit iteration.

    Attributes
    ----------
    name : str
    pixels : ndarray of shape (N, 2), float64, px
    T : ndarray of shape (N,), float64, px
        Signed field value at each point (0 where the point was dropped).
    kept : ndarray of shape (N,), bool
    forces : ndarray of shape (N, 2), float64, px
        The 2D force on each point, towards the image contour (0 where dropped).
    person : ndarray of shape (N,), intp
    residual_px : float
        Mean ``|T|`` over the kept points.
    """

    name: str
    pixels: np.ndarray
    T: np.ndarray
    kept: np.ndarray
    forces: np.ndarray
    person: np.ndarray
    residual_px: float

    def __post_init__(self) -> None:
        src = f"camera {self.name!r} iteration"
        px = _array(src, "pixels", self.pixels, (2,), np.float64)
        n = len(px)
        object.__setattr__(self, "pixels", px)
        for name, tail, dtype in (("T", (), np.float64), ("kept", (), bool),
                                  ("forces", (2,), np.float64), ("person", (), np.intp)):
            a = _array(src, name, getattr(self, name), tail, dtype)
            if len(a) != n:
                raise InputError(src, name, f"{len(a)} rows", f"{n} like pixels")
            object.__setattr__(self, name, a)


@dataclass(frozen=True, eq=False)
class IterationLog:
    """One fit iteration.

    Attributes
    ----------
    poses : tuple of Pose
        The poses the iteration started from (where ``residual_px`` was measured).
    residual_px : float
    cameras : tuple of CameraIterationLog
        The cameras the fit used.
    moments : tuple of ndarray of shape (J, 3), one per person
        Per-joint moments ``M_j`` (m^2, world), ``skeleton.joints`` order.
    dphi : tuple of ndarray of shape (D,), one per person
        The step's change of each joint angle, radians, ``skeleton.dofs`` order.
    """

    poses: tuple[Pose, ...]
    residual_px: float
    cameras: tuple[CameraIterationLog, ...] = ()
    moments: tuple[np.ndarray, ...] = ()
    dphi: tuple[np.ndarray, ...] = ()


@dataclass(frozen=True, eq=False)
class FrameLog:
    """One tracked frame, as the sink logs it.

    Attributes
    ----------
    frame : int
        0-based index in the recording.
    poses : tuple of Pose
        The frame's result, one per person.
    residual_px : float
        NaN when no camera saw anybody.
    residual_per_camera : mapping of str to float, px
        Only the cameras that were used.
    iterations : int
    seconds : mapping of str to float
        Seconds per stage (``"segmentation"``, ``"fit"``...).
    event : str
        Why the frame is special (re-initialisation...), empty if not.
    cameras : tuple of CameraFrameLog
    steps : tuple of IterationLog
        The fit's iterations, in order (empty when not recorded).
    """

    frame: int
    poses: tuple[Pose, ...]
    residual_px: float
    residual_per_camera: Mapping[str, float] = field(default_factory=dict)
    iterations: int = 0
    seconds: Mapping[str, float] = field(default_factory=dict)
    event: str = ""
    cameras: tuple[CameraFrameLog, ...] = ()
    steps: tuple[IterationLog, ...] = ()

    def __post_init__(self) -> None:
        if int(self.frame) != self.frame or self.frame < 0:
            raise InputError("FrameLog", "frame", f"got {self.frame!r}", "an index >= 0")
        object.__setattr__(self, "poses", tuple(self.poses))
        object.__setattr__(self, "cameras", tuple(self.cameras))
        object.__setattr__(self, "steps", tuple(self.steps))


# ----- adapters from the core's result types --------------------------------------------------

def camera_frame_log(view, image: np.ndarray | None = None) -> CameraFrameLog:
    """A :class:`CameraFrameLog` of one :class:`~tracker_core.tracking.observe.CameraView`."""
    contour = view.contour.polylines if view.contour is not None else ()
    dfield = view.field.T if view.field is not None else None
    raw = getattr(view, "raw_silhouette", None)
    return CameraFrameLog(view.name, image, view.silhouette, contour, dfield, view.used,
                          view.reason, None if raw is view.silhouette else raw,
                          getattr(view, "unsure", None))


def iteration_log(record, camera_names: Sequence[str]) -> IterationLog:
    """An :class:`IterationLog` of one :class:`~tracker_core.fitting.IterationRecord`.

    ``camera_names`` name ``record.cameras`` in order (the used cameras of the frame,
    ``FrameObservation.cameras_used``); skipped cameras (None) are left out.
    """
    if len(camera_names) != len(record.cameras):
        raise InputError("iteration_log", "camera_names", f"{len(camera_names)} names",
                         f"{len(record.cameras)}, one per camera of the record")
    cams = []
    for name, rec in zip(camera_names, record.cameras):
        if rec is None:
            continue
        c, f = rec.contour, rec.forces
        cams.append(CameraIterationLog(name, c.pixels, f.T, f.kept, f.forces_2d, c.person,
                                       float(rec.residual_px)))
    return IterationLog(tuple(record.poses), float(record.residual_px), tuple(cams),
                        tuple(p.moments for p in record.persons),
                        tuple(p.dphi for p in record.persons))


def frame_log(result, *, observation=None, images: Mapping[str, np.ndarray] | None = None,
              records: Sequence = ()) -> FrameLog:
    """The :class:`FrameLog` of one tracked frame.

    Parameters
    ----------
    result : FrameResult
        ``tracker_core.tracking.tracker.FrameResult`` (or anything with its attributes).
    observation : FrameObservation, keyword-only, optional
        The frame's views (silhouette, contour, field per camera).
    images : mapping of str to ndarray (H, W, 3) uint8, keyword-only, optional
        Camera name -> the frame's RGB image (e.g. ``dict(zip(rig.names, images))``);
        cameras missing from it are logged without an image.
    records : sequence of IterationRecord, keyword-only
        ``FitResult.records`` of the frame's fit (``fit_frame(..., record=True)``).
    """
    cameras: tuple[CameraFrameLog, ...] = ()
    used: Sequence[str] = tuple(result.cameras_used)
    if observation is not None:
        images = images or {}
        cameras = tuple(camera_frame_log(v, images.get(v.name)) for v in observation.views)
        used = observation.cameras_used
    residual = float(result.residual_px)
    return FrameLog(
        frame=int(result.frame), poses=tuple(result.poses),
        residual_px=residual if math.isfinite(residual) else math.nan,
        residual_per_camera=dict(result.residual_per_camera), iterations=int(result.iterations),
        seconds=dict(result.seconds), event=str(result.event), cameras=cameras,
        steps=tuple(iteration_log(r, used) for r in records),
    )
