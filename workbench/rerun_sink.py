"""Write a tracking run to a Rerun recording file (``.rrd``) with a dedicated stream.

Logging is a sink at the edge: the tracker returns its per-frame and per-iteration
diagnostics, :func:`~workbench.rerun_frames.frame_log` turns them into plain arrays, and
:class:`RerunSink` logs them. Without a sink nothing is logged or computed.

Entity paths and timelines: :mod:`workbench.rerun_blueprint`. Constants (cameras, the
config, the mesh faces, colours) are logged once with ``static=True``; the stream is
written to a temporary file next to ``path`` while the run goes on and renamed to ``path``
by :meth:`RerunSink.close`, so ``path`` is always a complete recording.

What is heavy is kept small: camera images are JPEG, the distance field is downsampled
(``field_downsample``) and logged as ``|T|`` in 0.1 px steps (uint16), the mesh is logged
every ``mesh_every``-th iteration (and the first, the last and the result), and the
silhouette as a uint8 class image, which the file's LZ4 compression shrinks to a few KB.

Open a recording with ``rerun FILE.rrd`` (or ``rerun --web-viewer FILE.rrd``).
"""

from __future__ import annotations

import math
import os
import uuid
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import rerun as rr

from tracker_core.body import MARKER_NAMES, Skeleton, forward_kinematics, joint_axes_world
from tracker_core.errors import FieldtrackError, InputError
from tracker_core.geometry.rig import CameraRig
from workbench.rerun_blueprint import (
    CONFIG, EVENTS, FIT, FRAME_TIMELINE, ITERATION_TIMELINE, RESIDUAL, TIMING,
    CameraPaths, PersonPaths, default_blueprint,
)
from workbench.rerun_frames import CameraFrameLog, FrameLog, IterationLog, frame_log

__all__ = ["BONES", "PERSON_COLOURS", "RerunSink", "colour_by_T"]

#: Stick-figure bones between markers (:data:`~tracker_core.body.MARKER_NAMES`).
BONES = (("Hip", "RHip"), ("RHip", "RKnee"), ("RKnee", "RAnkle"), ("Hip", "LHip"),
         ("LHip", "LKnee"), ("LKnee", "LAnkle"), ("Hip", "Neck"), ("Neck", "Head"),
         ("Neck", "RShoulder"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"),
         ("Neck", "LShoulder"), ("LShoulder", "LElbow"), ("LElbow", "LWrist"))
_BONE_INDEX = np.array([[MARKER_NAMES.index(a), MARKER_NAMES.index(b)] for a, b in BONES])

#: RGB per person (cycled).
PERSON_COLOURS = ((255, 140, 0), (0, 160, 255), (80, 200, 80), (220, 60, 200))

_GREY = np.array([128, 128, 128], np.uint8)
_FIELD_METER = 10.0  # DepthImage units per px: |T| is stored in 0.1 px steps


def colour_by_T(T: np.ndarray, kept: np.ndarray, *, scale_px: float = 10.0) -> np.ndarray:
    """Diverging colours of signed field values: blue inside (T < 0), white on, red outside.

    Parameters
    ----------
    T : ndarray of shape (N,), px
    kept : ndarray of shape (N,), bool
        Dropped points are grey.
    scale_px : float, keyword-only
        ``|T|`` at which the colour saturates.

    Returns
    -------
    ndarray of shape (N, 3), uint8 RGB
    """
    t = np.clip(np.asarray(T, np.float64) / scale_px, -1.0, 1.0)[:, None]
    white = np.array([240.0, 240.0, 240.0])
    blue, red = np.array([30.0, 90.0, 255.0]), np.array([255.0, 40.0, 20.0])
    rgb = np.where(t < 0, white + (-t) * (blue - white), white + t * (red - white))
    out = rgb.round().astype(np.uint8)
    out[~np.asarray(kept, bool)] = _GREY
    return out


class RerunSink:
    """Logs :class:`~workbench.rerun_frames.FrameLog` values into a ``.rrd`` file.

    Parameters
    ----------
    path : str or Path
        The recording to write (``.rrd``); replaced on :meth:`close`.
    rig : CameraRig
        The recording's cameras (all of them; views of a subset are fine).
    skeleton : Skeleton
    config_text : str
        The run's configuration (TOML text), logged as a text document.
    bodies : sequence of BodyModel, keyword-only
        Each person's model (``.dims``, ``.mesh``); may also be given to :meth:`log_static`.
    log_iterations : bool, keyword-only
        Log every fit iteration (contours, forces, skeleton, moments); False logs only
        each frame's last iteration and its result.
    mesh_every : int, keyword-only
        Log the per-iteration mesh every this many iterations (and the first and last).
    field_downsample : int, keyword-only
        The distance field is logged at 1 / this resolution.
    jpeg_quality : int, keyword-only
    moment_scale_m : float, keyword-only
        Length of a moment arrow per unit of moment (m per m^2).
    update_scale_m : float, keyword-only
        Length of a joint-update arrow per radian (m per rad).

    Use as a context manager, or call :meth:`close`::

        with RerunSink("run.rrd", rig, DEFAULT_SKELETON, toml_text, bodies=bodies) as sink:
            for ...:
                sink.log_frame(frame_log(result, observation=obs, images=images))
    """

    def __init__(self, path: str | Path, rig: CameraRig, skeleton: Skeleton, config_text: str = "",
                 *, bodies: Sequence = (), log_iterations: bool = True, mesh_every: int = 5,
                 field_downsample: int = 4, jpeg_quality: int = 75, moment_scale_m: float = 0.5,
                 update_scale_m: float = 2.0, application_id: str = "fieldtrack") -> None:
        for name, value, low in (("mesh_every", mesh_every, 1), ("field_downsample", field_downsample, 1),
                                 ("jpeg_quality", jpeg_quality, 1)):
            if int(value) != value or value < low:
                raise InputError("RerunSink", name, f"got {value!r}", f"an integer >= {low}")
        if not isinstance(rig, CameraRig) or not len(rig):
            raise InputError("RerunSink", "rig", f"a {type(rig).__name__}", "a non-empty CameraRig")
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise InputError(str(self.path), None, "its folder does not exist",
                             "a path in an existing folder")
        self.rig, self.skeleton, self.config_text = rig, skeleton, str(config_text)
        self.bodies = tuple(bodies)
        self.log_iterations, self.mesh_every = bool(log_iterations), int(mesh_every)
        self.field_downsample, self.jpeg_quality = int(field_downsample), int(jpeg_quality)
        self.moment_scale_m, self.update_scale_m = float(moment_scale_m), float(update_scale_m)
        self._tick = 0
        self._static_done = False
        self._closed = False
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
        self._stream = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        if not self._stream.is_enabled():
            raise FieldtrackError(f"{self.path}: Rerun logging is disabled (RERUN=off in the "
                                  "environment?), expected it enabled to write a recording")
        self._stream.save(self._tmp, default_blueprint=default_blueprint(rig.names))
        self._stream.send_recording_name(self.path.stem)

    # ----- life cycle ------------------------------------------------------------------------

    def __enter__(self) -> RerunSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> Path:
        """Flush, finish the file and move it to ``path``; idempotent. Returns ``path``.

        A run that stopped with an error still leaves a complete recording of the frames
        logged before it.
        """
        if not self._closed:
            self._closed = True
            self._stream.flush()
            self._stream.disconnect()
            os.replace(self._tmp, self.path)
        return self.path

    # ----- static ------------------------------------------------------------------------------

    def log_static(self, bodies: Sequence | None = None) -> None:
        """Log what never changes: world axes, cameras, config, colours, mesh faces.

        Called by the first :meth:`log_frame` if not before; ``bodies`` (BodyModel, one per
        person) replaces the constructor's.
        """
        if bodies is not None:
            self.bodies = tuple(bodies)
        if self._static_done:
            return
        self._static_done = True
        s = self._stream
        s.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        s.log("/", rr.AnnotationContext([(0, "background", (0, 0, 0, 0)),
                                         (1, "person", (255, 140, 0, 110))]), static=True)
        for cam in self.rig:
            p = CameraPaths(cam.name)
            wfc = cam.world_from_camera
            s.log(p.root, rr.Transform3D(translation=wfc[:3, 3], mat3x3=wfc[:3, :3]), static=True)
            s.log(p.image, rr.Pinhole(image_from_camera=cam.K, width=cam.width, height=cam.height,
                                      camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.4),
                  static=True)
            k = float(self.field_downsample)
            s.log(p.field, rr.Transform3D(scale=[k, k, 1.0]), static=True)
        if self.config_text:
            s.log(CONFIG, rr.TextDocument(f"```toml\n{self.config_text}\n```",
                                          media_type=rr.MediaType.MARKDOWN), static=True)
        for i, body in enumerate(self.bodies):
            pp, colour = PersonPaths(i), PERSON_COLOURS[i % len(PERSON_COLOURS)]
            s.log(pp.mesh, rr.Mesh3D.from_fields(triangle_indices=np.asarray(body.mesh.faces, np.uint32),
                                                 albedo_factor=(*colour, 255)), static=True)
            s.log(pp.skeleton, rr.LineStrips3D.from_fields(colors=[colour], radii=[0.01]), static=True)
            s.log(pp.joints, rr.Points3D.from_fields(labels=list(MARKER_NAMES), colors=[colour],
                                                     radii=[0.02], show_labels=False), static=True)

    # ----- per frame ---------------------------------------------------------------------------

    def on_frame(self, result, observation=None, images: Sequence[np.ndarray] | None = None, *,
                 records: Sequence = ()) -> None:
        """The track loop's per-frame hook: adapt the core's types and :meth:`log_frame`.

        ``images`` are the frame's RGB images in rig order (as the observer took them);
        ``records`` the fit's ``IterationRecord`` values when it kept them.
        """
        named = None if images is None else dict(zip(self.rig.names, images))
        self.log_frame(frame_log(result, observation=observation, images=named, records=records))

    __call__ = on_frame

    def log_frame(self, frame: FrameLog) -> None:
        """Log one frame: observations, then each iteration, then the result."""
        if self._closed:
            raise InputError(str(self.path), None, "log_frame after close", "log before close()")
        if not isinstance(frame, FrameLog):
            raise InputError("RerunSink.log_frame", "frame", f"a {type(frame).__name__}",
                             "a FrameLog (workbench.rerun_frames.frame_log)")
        self.log_static()
        s = self._stream
        s.set_time(FRAME_TIMELINE, sequence=frame.frame)
        s.set_time(ITERATION_TIMELINE, sequence=self._tick)
        for cam in frame.cameras:
            self._log_camera(cam)
        steps = frame.steps if self.log_iterations else frame.steps[-1:]
        for k, step in enumerate(steps):
            s.set_time(ITERATION_TIMELINE, sequence=self._tick + k)
            mesh = k == 0 or k == len(steps) - 1 or k % self.mesh_every == 0
            self._log_step(step, with_mesh=mesh)
        self._tick += len(steps)
        s.set_time(ITERATION_TIMELINE, sequence=self._tick)
        self._log_result(frame)
        self._tick += 1

    def _log_camera(self, cam: CameraFrameLog) -> None:
        s, p = self._stream, CameraPaths(cam.name)
        if cam.image is not None:
            ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(cam.image, cv2.COLOR_RGB2BGR),
                                    [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            if ok:
                s.log(p.image, rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"))
        if cam.silhouette is not None:
            s.log(p.silhouette, rr.SegmentationImage(np.asarray(cam.silhouette, np.uint8)))
        if not cam.used:  # left out: its contours and forces are stale
            for path in (p.contour, p.field, p.model_contour, p.forces):
                s.log(path, rr.Clear(recursive=False))
            return
        if cam.contour:
            s.log(p.contour, rr.LineStrips2D([np.vstack([c, c[:1]]) for c in cam.contour],
                                             colors=[(255, 255, 0)], radii=[1.0]))
        if cam.field is not None:
            s.log(p.field, self._field_image(cam.field))

    def _field_image(self, T: np.ndarray) -> rr.DepthImage:
        a = np.abs(np.asarray(T, np.float32))
        k = self.field_downsample
        if k > 1:
            h, w = a.shape
            a = cv2.resize(a, (max(1, w // k), max(1, h // k)), interpolation=cv2.INTER_AREA)
        q = np.clip(np.rint(a * _FIELD_METER), 0, 65535).astype(np.uint16)
        top = float(np.percentile(a, 99)) if a.size else 1.0
        return rr.DepthImage(q, meter=_FIELD_METER, colormap="turbo",
                             depth_range=[0.0, max(top, 1.0)], magnification_filter="linear")

    def _log_step(self, step: IterationLog, *, with_mesh: bool) -> None:
        s = self._stream
        s.log(f"{FIT}/residual_px", rr.Scalars(step.residual_px))
        for cam in step.cameras:
            p = CameraPaths(cam.name)
            s.log(p.model_contour, rr.Points2D(cam.pixels, colors=colour_by_T(cam.T, cam.kept),
                                               radii=[1.5]))
            kept = cam.kept
            s.log(p.forces, rr.Arrows2D(origins=cam.pixels[kept], vectors=cam.forces[kept],
                                        colors=[(0, 255, 255)], radii=[0.5]))
        for i, pose in enumerate(step.poses):
            kin = self._log_body(i, pose, with_mesh=with_mesh)
            if kin is None:
                continue
            pp = PersonPaths(i)
            if i < len(step.moments):
                m = np.asarray(step.moments[i], np.float64)
                s.log(pp.moments, rr.Arrows3D(origins=kin.joint_positions, vectors=m * self.moment_scale_m,
                                              colors=[(255, 0, 255)], radii=[0.006],
                                              labels=[j.name for j in self.skeleton.joints],
                                              show_labels=False))
            if i < len(step.dphi):
                dphi = np.asarray(step.dphi[i], np.float64)
                axes, pivots = joint_axes_world(self.skeleton, self.bodies[i].dims, pose)
                s.log(pp.updates, rr.Arrows3D(origins=pivots, vectors=axes * (dphi * self.update_scale_m)[:, None],
                                              colors=[(0, 220, 120)], radii=[0.005],
                                              labels=list(self.skeleton.dof_names), show_labels=False))
                s.log(pp.dphi, rr.BarChart(dphi, abscissa=np.arange(len(dphi), dtype=np.float64)))

    def _log_body(self, i: int, pose, *, with_mesh: bool):
        """Skeleton, markers and (optionally) the mesh of person ``i``; its Kinematics."""
        if i >= len(self.bodies):
            return None
        body, pp, s = self.bodies[i], PersonPaths(i), self._stream
        kin = forward_kinematics(self.skeleton, body.dims, pose)
        if not np.isfinite(kin.markers).all():
            return None
        s.log(pp.skeleton, rr.LineStrips3D.from_fields(strips=kin.markers[_BONE_INDEX]))
        s.log(pp.joints, rr.Points3D.from_fields(positions=kin.markers))
        if with_mesh:
            s.log(pp.mesh, rr.Mesh3D.from_fields(vertex_positions=body.mesh.vertices(kin).astype(np.float32),
                                                 vertex_normals=body.mesh.normals(kin).astype(np.float32)))
        return kin

    def _log_result(self, frame: FrameLog) -> None:
        s = self._stream
        for i, pose in enumerate(frame.poses):
            self._log_body(i, pose, with_mesh=True)
        if math.isfinite(frame.residual_px):
            s.log(f"{RESIDUAL}/all", rr.Scalars(frame.residual_px))
        for name, value in frame.residual_per_camera.items():
            if math.isfinite(value):
                s.log(CameraPaths(name).residual, rr.Scalars(float(value)))
        s.log(f"{FIT}/iterations", rr.Scalars(float(frame.iterations)))
        for stage, secs in frame.seconds.items():
            s.log(f"{TIMING}/{stage}", rr.Scalars(float(secs)))
        if frame.event:
            s.log(EVENTS, rr.TextLog(frame.event, level=rr.TextLogLevel.WARN))
