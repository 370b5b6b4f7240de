"""Write a tracking run to a Rerun recording file (``.rrd``) with a dedicated stream.

Logging is a sink at the edge: the tracker returns its per-frame and per-iteration
diagnostics, :func:`~workbench.rerun_frames.frame_log` turns them into plain arrays, and
:class:`RerunSink` logs them. Without a sink nothing is logged or computed.

Entity paths and timelines: :mod:`workbench.rerun_blueprint`. Constants (cameras, the
config, colours, each link's piece of the body mesh) are logged once with ``static=True``;
the stream goes to a temporary file next to ``path`` while the run goes on and is renamed
to ``path`` by :meth:`RerunSink.close`, so ``path`` is always a complete recording.

What is heavy is kept small: camera images are JPEG; the silhouette is a uint8 class image
(the person; static clutter taken out of the plate subtraction; where the view was unsure and
the fit took no force: :meth:`~workbench.rerun_frames.CameraFrameLog.classes`) at
1 / ``mask_downsample`` resolution (the file's LZ4 shrinks it to a few KB); the distance
field is ``|T|`` at 1 / ``field_downsample`` resolution in 0.1 px steps (uint16); the body
mesh is static per link, so a pose costs one Transform3D per link (15 x 12 floats) instead
of the vertices; every ``contour_stride``-th model contour point and the force of every
``force_stride``-th of those are logged. Both downsampled images carry a static Transform3D
scale, so they overlay the camera image pixel for pixel.

Memory stays flat: the file is written as the run goes (Rerun's batcher holds at most
:data:`BATCH_SECS` / :data:`BATCH_BYTES` of rows), the per-iteration rows of
:data:`SEND_EVERY_FRAMES` frames are sent together, and every :data:`FLUSH_EVERY_FRAMES`
frames the sink waits for the writer, so a fast run cannot build a backlog. What grows is
the footer's chunk manifest, about 10 KB per frame.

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

from tracker_core.body import MARKER_NAMES, Pose, Skeleton, forward_kinematics, joint_axes_world
from tracker_core.errors import FieldtrackError, InputError
from tracker_core.geometry.rig import CameraRig
from workbench.rerun_blueprint import (
    CONFIG, EVENTS, FIT, FRAME_TIMELINE, ITERATION_TIMELINE, PERSON_COLOURS, RESIDUAL, TIMING,
    CameraPaths, PersonPaths, colour_by_T, default_blueprint,
)
from workbench.rerun_columns import ColumnBatch
from workbench.rerun_frames import (
    CLASS_BACKGROUND,
    CLASS_CLUTTER,
    CLASS_PERSON,
    CLASS_UNSURE,
    CameraFrameLog,
    FrameLog,
    IterationLog,
    frame_log,
)

__all__ = ["BONES", "RerunSink"]

#: Stick-figure bones between markers (:data:`~tracker_core.body.MARKER_NAMES`).
BONES = (("Hip", "RHip"), ("RHip", "RKnee"), ("RKnee", "RAnkle"), ("Hip", "LHip"),
         ("LHip", "LKnee"), ("LKnee", "LAnkle"), ("Hip", "Neck"), ("Neck", "Head"),
         ("Neck", "RShoulder"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"),
         ("Neck", "LShoulder"), ("LShoulder", "LElbow"), ("LElbow", "LWrist"))
_BONE_INDEX = np.array([[MARKER_NAMES.index(a), MARKER_NAMES.index(b)] for a, b in BONES])

BATCH_SECS = 1.0
BATCH_BYTES = 2 * 1024 * 1024
"""Rerun's batcher gathers rows into chunks for this long or this many bytes, whichever
comes first: fewer, larger chunks (each carries its Arrow schema) with bounded memory."""

SEND_EVERY_FRAMES = 10
"""The per-iteration rows (contours, forces, skeleton, mesh poses...) of this many frames are
sent together, one ``send_columns`` per entity (:mod:`workbench.rerun_columns`)."""

FLUSH_EVERY_FRAMES = 30
"""Every this many frames :meth:`RerunSink.log_frame` waits until Rerun has written what was
logged: a run that logs faster than the file is written (a fast machine, a slow disk) keeps
at most this many frames in memory instead of a growing backlog."""

RERUN_PX_OFFSET = 0.5
"""fieldtrack's pixel (u, v) = (0, 0) is the centre of the top-left pixel (OpenCV's); Rerun
draws that pixel over [0, 1] x [0, 1]. Converted here, at the boundary: 2D points and the
Pinhole's principal point are logged 0.5 px further right and down."""

FIELD_UNITS_PER_PX = 10.0
"""The field image stores ``|T|`` in 0.1 px steps; Rerun's ``meter`` = this, so the viewer's
"m" reads as px."""


def _eye(rig: CameraRig) -> dict:
    """A 3D eye above and outside the rig, looking at its middle at 1 m (metres, world)."""
    centres = np.array([c.centre_in_world for c in rig])
    target = np.array([*centres[:, :2].mean(axis=0), 1.0])
    radius = max(float(np.linalg.norm(centres[:, :2] - target[:2], axis=1).max()), 1.0)
    eye = target + np.array([1.5 * radius, -1.5 * radius, 1.2 * radius])
    return {"eye_in_world": eye, "look_at_in_world": target}


def _downsample(a: np.ndarray, k: int, interpolation: int) -> np.ndarray:
    if k == 1:
        return a
    h, w = a.shape[:2]
    return cv2.resize(a, (max(1, w // k), max(1, h // k)), interpolation=interpolation)


class RerunSink:
    """Logs :class:`~workbench.rerun_frames.FrameLog` values into a ``.rrd`` file.

    Parameters
    ----------
    path : str or Path
        The recording to write (``.rrd``); replaced on :meth:`close`.
    rig : CameraRig
        The recording's cameras (views of a subset of them are fine).
    skeleton : Skeleton
    config_text : str
        The run's configuration (TOML text), logged as a text document.
    bodies : sequence of BodyModel, keyword-only
        Each person's model (``.dims``, ``.mesh``); may also be given to :meth:`log_static`.
    log_iterations : bool, keyword-only
        Log every fit iteration; False logs only each frame's last iteration and its result.
    mesh_every : int, keyword-only
        Pose the mesh at every this many iterations (always the first and the result); the
        skeleton, moments and updates are logged at every iteration.
    mask_downsample, field_downsample : int, keyword-only
        The silhouette and the distance field are logged at 1 / this resolution.
    contour_stride : int, keyword-only
        Log every this many points of the projected model contour (sampled every 2 px).
    force_stride : int, keyword-only
        Draw the force of every this many kept points of the logged contour.
    jpeg_quality : int, keyword-only
    moment_scale_m : float, keyword-only
        Length of a moment arrow per unit of moment (m per m^2).
    update_scale_m : float, keyword-only
        Length of a joint-update arrow per radian (m per rad).

    Use as a context manager, or call :meth:`close`::

        with RerunSink("run.rrd", rig, DEFAULT_SKELETON, toml_text, bodies=bodies) as sink:
            for ...:
                sink.on_frame(result, observation, images, records=fit.records)
    """

    def __init__(self, path: str | Path, rig: CameraRig, skeleton: Skeleton, config_text: str = "",
                 *, bodies: Sequence = (), log_iterations: bool = True, mesh_every: int = 1,
                 mask_downsample: int = 2, field_downsample: int = 4, contour_stride: int = 2,
                 force_stride: int = 2,
                 jpeg_quality: int = 75, moment_scale_m: float = 0.2, update_scale_m: float = 1.0,
                 application_id: str = "fieldtrack") -> None:
        for name, value, high in (("mesh_every", mesh_every, 10**6), ("mask_downsample", mask_downsample, 16),
                                  ("field_downsample", field_downsample, 16),
                                  ("contour_stride", contour_stride, 10**6),
                                  ("force_stride", force_stride, 10**6), ("jpeg_quality", jpeg_quality, 100)):
            if isinstance(value, bool) or int(value) != value or not 1 <= value <= high:
                raise InputError("RerunSink", name, f"got {value!r}", f"an integer in [1, {high}]")
        if not isinstance(rig, CameraRig) or not len(rig):
            raise InputError("RerunSink", "rig", f"a {type(rig).__name__}", "a non-empty CameraRig")
        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise InputError(str(self.path), None, "its folder does not exist",
                             "a path in an existing folder")
        self.rig, self.skeleton, self.config_text = rig, skeleton, str(config_text)
        self.bodies = tuple(bodies)
        self.log_iterations, self.mesh_every = bool(log_iterations), int(mesh_every)
        self.mask_downsample, self.field_downsample = int(mask_downsample), int(field_downsample)
        self.contour_stride, self.force_stride = int(contour_stride), int(force_stride)
        self.jpeg_quality = int(jpeg_quality)
        self.moment_scale_m, self.update_scale_m = float(moment_scale_m), float(update_scale_m)
        self._link_names = tuple(link.name for link in skeleton.links)
        self._joint_names = [j.name for j in skeleton.joints]
        self._tick = 0
        self._frames = 0
        self._batch = ColumnBatch(FRAME_TIMELINE, ITERATION_TIMELINE)
        self._static_done = False
        self._closed = False
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
        batching = rr.ChunkBatcherConfig(flush_tick=BATCH_SECS, flush_num_bytes=BATCH_BYTES)
        self._stream = rr.RecordingStream(application_id, recording_id=uuid.uuid4(),
                                          batcher_config=batching)
        if not self._stream.is_enabled():
            raise FieldtrackError(f"{self.path}: Rerun logging is disabled (RERUN=off in the "
                                  "environment?), expected it enabled to write a recording")
        # The footer (a chunk manifest, for random access) is kept in memory until close:
        # about 2 KB per chunk, and ColumnBatch keeps the chunks to ~5 per frame.
        self._stream.save(self._tmp, default_blueprint=default_blueprint(rig.names, **_eye(rig)))
        self._stream.send_recording_name(self.path.stem)

    # ----- life cycle ------------------------------------------------------------------------

    def __enter__(self) -> RerunSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> Path:
        """Flush, finish the file and move it to ``path``; idempotent. Returns ``path``.

        A run that stopped with an error still leaves a complete recording of the frames
        logged before it.
        """
        if not self._closed:
            self._closed = True
            self.log_static()
            self._batch.send(self._stream)
            self._stream.flush()
            self._stream.disconnect()
            os.replace(self._tmp, self.path)
        return self.path

    # ----- static ------------------------------------------------------------------------------

    def log_static(self, bodies: Sequence | None = None) -> None:
        """Log what never changes: world axes, cameras, config, colours, mesh pieces.

        Called by the first :meth:`log_frame` if not before; ``bodies`` (BodyModel, one per
        person) replaces the constructor's. Only the first call logs.
        """
        if bodies is not None and not self._static_done:
            self.bodies = tuple(bodies)
        if self._static_done:
            return
        self._static_done = True
        s = self._stream
        s.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        s.log("/", rr.AnnotationContext([(CLASS_BACKGROUND, "background", (0, 0, 0, 0)),
                                         (CLASS_PERSON, "person", (255, 140, 0, 110)),
                                         (CLASS_CLUTTER, "static clutter", (0, 160, 255, 90)),
                                         (CLASS_UNSURE, "unsure: no force", (255, 0, 200, 110))]),
              static=True)
        for cam in self.rig:
            p = CameraPaths(cam.name)
            wfc = cam.world_from_camera
            s.log(p.root, rr.Transform3D(translation=wfc[:3, 3], mat3x3=wfc[:3, :3]), static=True)
            K = np.array(cam.K, np.float64)
            K[:2, 2] += RERUN_PX_OFFSET
            s.log(p.image, rr.Pinhole(image_from_camera=K, width=cam.width, height=cam.height,
                                      camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.4),
                  static=True)
            for path, k in ((p.silhouette, self.mask_downsample), (p.field, self.field_downsample)):
                s.log(path, rr.Transform3D(scale=[float(k), float(k), 1.0]), static=True)
            # Styles are static; a temporal Clear (a left-out camera) keeps them.
            s.log(p.contour, rr.LineStrips2D.from_fields(colors=[(255, 255, 0)], radii=[1.0]),
                  static=True)
            s.log(p.model_contour, rr.Points2D.from_fields(radii=[1.5]), static=True)
            s.log(p.forces, rr.Arrows2D.from_fields(colors=[(0, 255, 255)], radii=[0.5]), static=True)
        if self.config_text:
            s.log(CONFIG, rr.TextDocument(f"```toml\n{self.config_text}\n```",
                                          media_type=rr.MediaType.MARKDOWN), static=True)
        for i, body in enumerate(self.bodies):
            pp, colour = PersonPaths(i), PERSON_COLOURS[i % len(PERSON_COLOURS)]
            mesh = body.mesh
            for link in np.unique(mesh.face_link):  # every face lies in one link's frame
                verts, local = np.unique(mesh.faces[mesh.face_link == link], return_inverse=True)
                s.log(pp.link(self._link_names[link]), rr.Mesh3D(
                    vertex_positions=mesh.vertices_in_link[verts].astype(np.float32),
                    vertex_normals=mesh.normals_in_link[verts].astype(np.float32),
                    triangle_indices=local.reshape(-1, 3).astype(np.uint32),
                    albedo_factor=(*colour, 255)), static=True)
            s.log(pp.skeleton, rr.LineStrips3D.from_fields(colors=[colour], radii=[0.01]), static=True)
            s.log(pp.joints, rr.Points3D.from_fields(labels=list(MARKER_NAMES), colors=[colour],
                                                     radii=[0.02], show_labels=False), static=True)
            s.log(pp.moments, rr.Arrows3D.from_fields(colors=[(255, 0, 255)], radii=[0.006],
                                                      labels=self._joint_names, show_labels=False),
                  static=True)
            s.log(pp.updates, rr.Arrows3D.from_fields(colors=[(0, 220, 120)], radii=[0.005],
                                                      labels=list(self.skeleton.dof_names),
                                                      show_labels=False), static=True)

    # ----- per frame ---------------------------------------------------------------------------

    def on_frame(self, result, observation=None, images: Sequence[np.ndarray] | None = None, *,
                 records: Sequence = ()) -> None:
        """The track loop's per-frame hook: adapt the core's types, then :meth:`log_frame`.

        Parameters
        ----------
        result : FrameResult
        observation : FrameObservation, optional
        images : sequence of ndarray (H, W, 3) uint8, optional
            The frame's RGB images in rig order (as given to ``Observer.observe``).
        records : sequence of IterationRecord, keyword-only
            The fit's ``FitResult.records`` when it kept them.
        """
        named = None if images is None else dict(zip(self.rig.names, images))
        self.log_frame(frame_log(result, observation=observation, images=named, records=records))

    __call__ = on_frame

    def log_frame(self, frame: FrameLog) -> None:
        """Log one frame: its observations, then each fit iteration, then its result."""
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
        f, batch = frame.frame, self._batch
        for k, step in enumerate(steps):
            self._add_step(batch, f, self._tick + k, step, with_mesh=k % self.mesh_every == 0)
        self._tick += len(steps)
        for i, pose in enumerate(frame.poses):
            self._add_body(batch, f, self._tick, i, pose, with_mesh=True)
        s.set_time(ITERATION_TIMELINE, sequence=self._tick)
        self._log_result(frame)
        self._tick += 1
        self._frames += 1
        if self._frames % SEND_EVERY_FRAMES == 0:
            batch.send(s)
        if self._frames % FLUSH_EVERY_FRAMES == 0:
            s.flush()

    def _log_camera(self, cam: CameraFrameLog) -> None:
        s, p = self._stream, CameraPaths(cam.name)
        if cam.image is not None:
            ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(cam.image, cv2.COLOR_RGB2BGR),
                                    [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            if ok:
                s.log(p.image, rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"))
        classes = cam.classes()
        if classes is not None:
            mask = _downsample(classes, self.mask_downsample, cv2.INTER_NEAREST)
            s.log(p.silhouette, rr.SegmentationImage(mask))
        if not cam.used:  # left out of this frame: its contours and forces would be stale
            for path in (p.contour, p.field, p.model_contour, p.forces):
                s.log(path, rr.Clear(recursive=False))
            return
        if cam.contour:
            s.log(p.contour, rr.LineStrips2D([np.vstack([c, c[:1]]) + RERUN_PX_OFFSET
                                              for c in cam.contour]))
        if cam.field is not None:
            a = _downsample(np.abs(np.asarray(cam.field, np.float32)), self.field_downsample,
                            cv2.INTER_AREA)
            q = np.clip(np.rint(a * FIELD_UNITS_PER_PX), 0, 65535).astype(np.uint16)
            top = max(float(np.percentile(a, 99)), 1.0)
            s.log(p.field, rr.DepthImage(q, meter=FIELD_UNITS_PER_PX, colormap="turbo",
                                         depth_range=[0.0, top], magnification_filter="linear"))

    def _add_step(self, batch: ColumnBatch, f: int, tick: int, step: IterationLog, *,
                  with_mesh: bool) -> None:
        batch.add(f"{FIT}/residual_px", rr.Scalars, f, tick, scalars=[step.residual_px])
        for cam in step.cameras:
            p = CameraPaths(cam.name)
            every = slice(None, None, self.contour_stride)
            px, kept = cam.pixels[every] + RERUN_PX_OFFSET, cam.kept[every]
            batch.add(p.model_contour, rr.Points2D, f, tick, positions=px,
                      colors=colour_by_T(cam.T[every], kept))
            sel = np.flatnonzero(kept)[::self.force_stride]
            batch.add(p.forces, rr.Arrows2D, f, tick, origins=px[sel], vectors=cam.forces[every][sel])
        for i, pose in enumerate(step.poses):
            kin = self._add_body(batch, f, tick, i, pose, with_mesh=with_mesh)
            if kin is None:
                continue
            pp = PersonPaths(i)
            if i < len(step.moments):
                m = np.asarray(step.moments[i], np.float64) * self.moment_scale_m
                batch.add(pp.moments, rr.Arrows3D, f, tick, origins=kin.joint_positions, vectors=m)
            if i < len(step.dphi):
                dphi = np.asarray(step.dphi[i], np.float64)
                axes, pivots = joint_axes_world(self.skeleton, self.bodies[i].dims, pose)
                batch.add(pp.updates, rr.Arrows3D, f, tick, origins=pivots,
                          vectors=axes * (dphi * self.update_scale_m)[:, None])
                self._stream.set_time(ITERATION_TIMELINE, sequence=tick)
                self._stream.log(pp.dphi, rr.BarChart(dphi))

    def _add_body(self, batch: ColumnBatch, f: int, tick: int, i: int, pose: Pose, *,
                  with_mesh: bool):
        """Skeleton, markers and (optionally) the mesh pose of person ``i``; its Kinematics."""
        if i >= len(self.bodies):
            return None
        pp = PersonPaths(i)
        kin = forward_kinematics(self.skeleton, self.bodies[i].dims, pose)
        if not np.isfinite(kin.world_from_link).all():
            return None
        batch.add(pp.skeleton, rr.LineStrips3D, f, tick, strips=kin.markers[_BONE_INDEX])
        batch.add(pp.joints, rr.Points3D, f, tick, positions=kin.markers)
        if with_mesh:
            for link, name in enumerate(self._link_names):
                wfl = kin.world_from_link[link]
                batch.add(pp.link(name), rr.Transform3D, f, tick, translation=wfl[None, :3, 3],
                          mat3x3=wfl[None, :3, :3])
        return kin

    def _log_result(self, frame: FrameLog) -> None:
        s = self._stream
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
