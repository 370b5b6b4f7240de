"""The workbench server: viser on one recording, one loop that redraws, workers that track.

:class:`WorkbenchServer` ties the parts together in viser's example style:

- :mod:`~workbench.app.gui` and :mod:`~workbench.app.scene` build every control and node once;
- GUI and gizmo callbacks (on viser's thread pool) call the :class:`~workbench.app.gui.Actions`
  methods here, which change the :class:`~workbench.app.state.WorkbenchState` under one lock
  and mark what changed;
- one loop thread advances playback and, when something changed, redraws only that part
  inside ``with server.atomic():`` (:meth:`WorkbenchServer.redraw`, timed; a new frame's
  large camera view goes out first, in a flush of its own);
- a :class:`~workbench.app.worker.JobRunner` tracks, fits, steps and exports in the
  background, and a :class:`~workbench.app.worker.LatestRequest` thread computes the
  observation (silhouette, contour, field) of the frame being looked at, so the UI never
  waits for them; both belong to the server, so every connected browser sees the same
  workbench and one disconnecting disturbs nothing.

Frames shown are downsized once and cached (:mod:`~workbench.app.frames`); images go out as
JPEG; bodies move by assigning mesh vertices.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import viser

from tracker_core.body import DEFAULT_SKELETON, MARKER_NAMES, forward_kinematics
from tracker_core.errors import FieldtrackError
from tracker_core.io import read_trc
from tracker_core.tracking.config import TrackerConfig
from workbench.app import actions as _actions
from workbench.app.engine import Engine
from workbench.app.frames import DisplayFrames, Prefetcher
from workbench.app.gui import build_gui, connect, residual_scales
from workbench.app.posing import ROOT, gizmo_frame
from workbench.app.render import CameraLayers, compose_camera, project_markers, thumbnails
from workbench.app.scene import build_scene, place_gizmos, update_frustums, update_ghosts, update_persons
from workbench.app.state import WorkbenchState, config_value
from workbench.app.track_files import has_track, load_track
from workbench.app.worker import JobRunner, LatestRequest

__all__ = ["WorkbenchServer", "load_ground_truth"]

log = logging.getLogger(__name__)


def load_ground_truth(recording) -> list[dict[int, np.ndarray]]:
    """Per person: frame index -> (15, 3) markers (metres, world) from ``ground_truth/*.trc``.

    TRC frame numbers are frame index + 1; markers are reordered by name to
    :data:`~tracker_core.body.MARKER_NAMES` (absent names are NaN).
    """
    out = []
    for path in recording.ground_truth_trc:
        trc = read_trc(path)
        order = [trc.marker_names.index(m) if m in trc.marker_names else -1 for m in MARKER_NAMES]
        pos = trc.positions_in_world
        frames = {}
        for row, number in enumerate(trc.frame_numbers):
            m = np.full((len(MARKER_NAMES), 3), np.nan)
            for k, j in enumerate(order):
                if j >= 0:
                    m[k] = pos[row, j]
            frames[int(number) - 1] = m
        out.append(frames)
    return out


class WorkbenchServer(_actions.ActionsMixin):
    """The workbench on one recording (module docstring).

    Parameters
    ----------
    recording : Recording
    track_dir : str or Path, keyword-only, optional
        A track folder (``fieldtrack track``'s output): loaded when it holds one, and the
        default folder of "Save track".
    host, port : keyword-only
        Where viser listens (127.0.0.1 by default: this machine only).
    config : TrackerConfig, keyword-only
        Starting configuration (a loaded track's ``tracker.toml`` wins).
    display_width, frustum_width : int, keyword-only
        Width of the large camera view and of the frustum images, px.
    jpeg_quality : int, keyword-only
    cache_bytes : int, keyword-only
        Memory for downsized frames.
    scene_gap_s : float, keyword-only
        Seconds from sending a new frame's large camera view to sending its 3D scene, when not
        playing (:meth:`redraw`): time for the page to show the view before it draws the 3D
        frame. 0 sends the scene as soon as it is ready.
    """

    def __init__(self, recording, *, track_dir: str | Path | None = None, host: str = "127.0.0.1",
                 port: int = 8080, config: TrackerConfig | None = None, display_width: int = 480,
                 frustum_width: int = 192, jpeg_quality: int = 80, cache_bytes: int = 768 * 2**20,
                 scene_gap_s: float = 0.03) -> None:
        self.recording = recording
        self.skeleton = DEFAULT_SKELETON
        self.track_dir = Path(track_dir) if track_dir is not None else None
        self.frustum_width = int(frustum_width)
        self.scene_gap_s = max(0.0, float(scene_gap_s))
        self.jpeg_quality = int(jpeg_quality)
        loaded = load_track(self.track_dir, self.skeleton) if self.track_dir and has_track(self.track_dir) else None
        cfg = (loaded.config if loaded and loaded.config else None) or config or TrackerConfig()
        n_persons = len(loaded.dims) if loaded else max(1, recording.persons)
        self.state = WorkbenchState(recording.n_frames, recording.rig.names, n_persons, recording.fps,
                                    skeleton=self.skeleton, config=cfg,
                                    dims=loaded.dims if loaded else None)
        if loaded:
            self.state.load_track(loaded.dims, loaded.results)
            if loaded.config_problem:
                self.state.set_status(f"track loaded with the default configuration: "
                                      f"{loaded.config_problem}")
        self.lock = threading.RLock()
        self.frames = DisplayFrames(recording.frames.frame, recording.n_frames, width=display_width,
                                    max_bytes=cache_bytes)
        self.engine = Engine(recording, skeleton=self.skeleton, on_images=self.frames.put)
        self.ground_truth = load_ground_truth(recording)
        self.redraw_secs: collections.deque[float] = collections.deque(maxlen=500)
        self._dragging = ""
        self._plot_top = 1.0
        self._stopping = threading.Event()
        self._wake = threading.Event()
        self._loop_thread: threading.Thread | None = None

        first, _ = self.frames.get(0)
        mesh = self.engine.bodies(self.state.dims[:1])[0].mesh
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.initial_camera.position = (3.5, -5.5, 3.2)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.8)
        self.scene = build_scene(self.server, recording.rig, n_persons=n_persons, faces=mesh.faces,
                                 n_vertices=mesh.n_vertices, n_ghosts=len(self.ground_truth),
                                 thumbnail=thumbnails(first, self.frustum_width))
        default_track = self.track_dir or Path.cwd() / f"{recording.name}-track"
        self.gui = build_gui(
            self.server, n_frames=recording.n_frames, fps=recording.fps,
            camera_names=recording.rig.names, n_persons=n_persons, skeleton=self.skeleton,
            config=cfg, camera_image=first[0], track_path=str(default_track),
            pose_path=str(default_track / "pose.json"), rerun_path=str(default_track / "frames.rrd"),
            rerun_available=_actions.rerun_available())
        self.gui.show_ground_truth.visible = bool(self.ground_truth)
        connect(self.gui, self)
        for which, gizmo in (("root", self.scene.root_gizmo), ("joint", self.scene.joint_gizmo)):
            gizmo.on_update(lambda e, which=which: self.on_gizmo(
                which, e.target.position, e.target.wxyz, getattr(e, "phase", "update")))
        self.jobs = JobRunner(on_busy=self._on_busy, on_error=self._on_job_error)
        self.analysis = LatestRequest(self._analyse, name="fieldtrack-analysis",
                                      on_error=lambda exc: self._report(f"analysis failed: {exc}"))
        self.prefetcher = Prefetcher(self.frames, origin=lambda: self.state.frame,
                                     paused=lambda: bool(self.jobs.busy))

    # ----- life cycle ---------------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.port}"

    def start(self) -> WorkbenchServer:
        """Start the loop and the prefetcher (viser already serves); returns self."""
        if self._loop_thread is None:
            self._loop_thread = threading.Thread(target=self._loop, name="fieldtrack-loop", daemon=True)
            self._loop_thread.start()
            self.prefetcher.start()
        return self

    def stop(self) -> None:
        """Stop everything (a running job is cancelled); idempotent."""
        if self._stopping.is_set():
            return
        self._stopping.set()
        self._wake.set()
        self.jobs.close()
        self.analysis.close()
        self.prefetcher.stop()
        if self._loop_thread is not None:
            self._loop_thread.join(timeout=10.0)
        self.server.stop()

    def serve_forever(self) -> None:
        """Start and block until Ctrl-C (then stop)."""
        self.start()
        try:
            while not self._stopping.wait(0.5):
                pass
        finally:
            self.stop()

    def wake(self) -> None:
        """Ask the loop to look at the state now."""
        self._wake.set()

    def _loop(self) -> None:
        last = time.perf_counter()
        while not self._stopping.is_set():
            self._wake.wait(timeout=1.0 / 60.0)
            self._wake.clear()
            now = time.perf_counter()
            with self.lock:
                self.state.advance(now - last)
                changes = self.state.take_changes()
            last = now
            if changes:
                try:
                    self.redraw(changes)
                except Exception as exc:  # noqa: BLE001 - shown to the user; the loop lives on
                    log.exception("workbench redraw failed")
                    self._report(f"redraw failed: {exc}")

    # ----- background work ----------------------------------------------------------------
    def _on_busy(self, name: str) -> None:
        with self.lock:
            self.state.set_busy(name)
        if not name:
            self.prefetcher.poke()
        self.wake()

    def _on_job_error(self, name: str, exc: BaseException) -> None:
        kind = "" if isinstance(exc, FieldtrackError) else f"{type(exc).__name__}: "
        self._report(f"{name} failed: {kind}{exc}")

    def _report(self, text: str) -> None:
        with self.lock:
            self.state.set_status(text)
        self.wake()

    def _analyse(self, request: tuple[int, TrackerConfig]) -> None:
        frame, config = request
        self.engine.observe(frame, config)
        with self.lock:
            if self.state.frame == frame:
                self.state.mark("frame")
        self.wake()

    # ----- drawing --------------------------------------------------------------------------
    def _snapshot(self) -> dict[str, Any]:
        s = self.state
        with self.lock:
            return dict(
                frame=s.frame, view=s.view, camera=s.camera, config=s.config, dims=list(s.dims),
                poses=s.poses_at(s.frame), result=s.results.get(s.frame), step=s.steps.get(s.frame),
                edited=s.frame in s.edits, show_mesh=s.show_mesh, show_gt=s.show_ground_truth,
                show_forces=s.show_forces, show_gizmos=s.show_gizmos, person=s.person, joint=s.joint,
                residuals=s.residuals(), worst=s.worst_frames(10), busy=s.busy, status=s.status,
                playing=s.playing, speed=s.speed, follow=s.follow_tracking,
                pose_for_controls=s.editable_poses()[s.person],
            )

    def redraw(self, changes: set[str] | None = None) -> float:
        """Bring every browser up to date with the state; returns the seconds it took.

        ``changes`` (kinds of :data:`~workbench.app.state.CHANGE_KINDS`, default all) limits
        the work: a status change alone does not touch images or meshes.

        A new frame goes out in two flushes, each inside ``with server.atomic():``: first the
        large camera view (with the view controls), then -- ``scene_gap_s`` after it unless
        playing -- the 3D scene (frustum images, bodies, gizmos), the plot and the status.
        viser's page applies a batch of GUI messages at once but holds a batch that touches
        the 3D scene until its next WebGL frame, which in software WebGL (no GPU) takes tens
        of milliseconds of the page's main thread; sent together, the large view appeared only
        after that frame (and the one after). Sent first, it is composed before the other
        cameras' pictures, and the gap lets the page paint it before the 3D frame starts.
        Each flush also skips viser's send window (up to 1/60 s waiting for more messages).
        """
        t0 = time.perf_counter()
        changes = set(changes) if changes is not None else {"frame", "track", "config", "pose", "status"}
        snap = self._snapshot()
        draw_frame = bool(changes & {"frame", "config"})
        if draw_frame:
            layers = self._layers(snap)
            shown = self.recording.rig.names.index(snap["camera"])
            pictures: list[np.ndarray | None] = [None] * len(self.recording.rig)
            pictures[shown] = self._compose(snap, layers, shown)
            with self.server.atomic(), self.gui.sync():
                self.gui.camera_image.image = pictures[shown]
                self._sync_view_controls(snap)
            self.server.flush()
            sent = time.perf_counter()
            for c in range(len(pictures)):
                if pictures[c] is None:
                    pictures[c] = self._compose(snap, layers, c)
            thumbs = thumbnails(pictures, self.frustum_width)
            if not snap["playing"]:
                time.sleep(max(0.0, self.scene_gap_s - (time.perf_counter() - sent)))
        with self.server.atomic(), self.gui.sync():
            if draw_frame:
                update_frustums(self.scene, dict(zip(self.recording.rig.names, thumbs)))
                update_persons(self.scene, layers["vertices"], layers["markers"], show_mesh=snap["show_mesh"])
                update_ghosts(self.scene, self._ghost_markers(snap["frame"]), visible=snap["show_gt"])
                self._place_gizmos(snap)
            if changes & {"frame", "track"}:
                self._draw_plot(snap)
            if "config" in changes:
                for path, handle in self.gui.config.items():
                    handle.value = config_value(snap["config"], path)
            if "pose" in changes:
                self._sync_pose_controls(snap)
            self._draw_status(snap)
        self.server.flush()
        secs = time.perf_counter() - t0
        if draw_frame:
            self.redraw_secs.append(secs)
        return secs

    def _layers(self, snap: dict[str, Any]) -> dict[str, Any]:
        """What every camera's picture of the snapshot's frame needs (and the bodies)."""
        frame, config, poses, dims = snap["frame"], snap["config"], snap["poses"], snap["dims"]
        images, scales = self.frames.get(frame)
        obs = self.engine.cached_observation(frame, config)
        needs_obs = snap["view"] != "image"
        if needs_obs and obs is None:
            self.analysis.ask((frame, config))
        vertices: list = [None] * self.state.n_persons
        markers: list = [None] * self.state.n_persons
        if poses is not None:
            bodies = self.engine.bodies(dims)
            for p, (body, pose) in enumerate(zip(bodies, poses)):
                kin = forward_kinematics(self.skeleton, body.dims, pose)
                vertices[p] = body.mesh.vertices(kin)
                markers[p] = kin.markers
        ghosts = self._ghost_markers(frame) if snap["show_gt"] else []
        return dict(images=images, scales=scales, obs=obs, needs_obs=needs_obs, vertices=vertices,
                    markers=markers, ghosts=ghosts)

    def _compose(self, snap: dict[str, Any], layers: dict[str, Any], c: int) -> np.ndarray:
        """Camera ``c``'s picture (:func:`~workbench.app.render.compose_camera`)."""
        cam, config, poses, obs = self.recording.rig[c], snap["config"], snap["poses"], layers["obs"]
        contour = forces = None
        if poses is not None:
            contour, forces = self.engine.model_overlay(c, config, snap["dims"], poses,
                                                        obs if layers["needs_obs"] else None)
        camera_layers = CameraLayers(
            image=layers["images"][c], scale=layers["scales"][c],
            view=next((v for v in obs.views if v.name == cam.name), None) if obs is not None else None,
            contour=contour, forces=forces,
            markers_px=[project_markers(cam, m) for m in layers["markers"] if m is not None],
            ghost_markers_px=[project_markers(cam, g) for g in layers["ghosts"] if g is not None],
            pending=layers["needs_obs"] and obs is None)
        return compose_camera(camera_layers, snap["view"], name=cam.name, frame=snap["frame"],
                              show_forces=snap["show_forces"], show_ghost=snap["show_gt"],
                              clip_px=config.fit.max_distance_px)

    def _ghost_markers(self, frame: int) -> list[np.ndarray | None]:
        return [gt.get(frame) for gt in self.ground_truth]

    def _place_gizmos(self, snap: dict[str, Any]) -> None:
        if not snap["show_gizmos"]:
            place_gizmos(self.scene, None, None)
            return
        p, pose, dims = snap["person"], snap["pose_for_controls"], snap["dims"][snap["person"]]
        root = gizmo_frame(self.skeleton, dims, pose, ROOT)
        joint = None if snap["joint"] == ROOT else gizmo_frame(self.skeleton, dims, pose, snap["joint"])
        # Leave the gizmo being dragged where the user's hand is.
        place_gizmos(self.scene, None if self._dragging == "root" else root,
                     None if self._dragging == "joint" else joint)
        if self._dragging == "root":
            self.scene.root_gizmo.visible = True
        if self._dragging == "joint":
            self.scene.joint_gizmo.visible = True

    def _draw_plot(self, snap: dict[str, Any]) -> None:
        res = snap["residuals"]
        current = np.full_like(res, np.nan)
        current[snap["frame"]] = res[snap["frame"]] if np.isfinite(res[snap["frame"]]) else 0.0
        self.gui.residual_plot.data = (np.arange(len(res), dtype=np.float64), res, current)
        finite = res[np.isfinite(res)]
        top = float(np.ceil(1.15 * finite.max())) if finite.size else 1.0
        if top != self._plot_top:
            self._plot_top = top
            self.gui.residual_plot.scales = residual_scales(len(res) - 1, max(top, 1.0))
        labels = tuple(f"frame {f}: {res[f]:.2f} px" for f in snap["worst"]) or ("(not tracked yet)",)
        if tuple(self.gui.worst.options) != labels:
            self.gui.worst.options = labels

    def _sync_view_controls(self, snap: dict[str, Any]) -> None:
        g = self.gui
        g.frame.value = snap["frame"]
        g.camera.value = snap["camera"]
        g.view.value = snap["view"]
        g.speed.value = snap["speed"]
        g.show_mesh.value = snap["show_mesh"]
        g.show_ground_truth.value = snap["show_gt"]
        g.show_forces.value = snap["show_forces"]
        g.gizmos.value = snap["show_gizmos"]
        g.follow.value = snap["follow"]

    def _sync_pose_controls(self, snap: dict[str, Any]) -> None:
        g, pose, joint = self.gui, snap["pose_for_controls"], snap["joint"]
        g.person.value = f"P{snap['person'] + 1}"
        g.joint.value = joint
        g.root_position.value = tuple(float(v) for v in pose.root_position)
        g.root_rotvec.value = tuple(float(v) for v in pose.root_rotvec)
        g.root_position.visible = g.root_rotvec.visible = joint == ROOT
        shown = set() if joint == ROOT else {self.skeleton.dofs[d].name
                                              for d in self.skeleton.dofs_of_joint(joint)}
        for d, (name, handle) in enumerate(g.angles.items()):
            if name in shown:  # hidden sliders are brought up to date when their joint is chosen
                handle.value = float(pose.angles[d])
            handle.visible = name in shown

    def _draw_status(self, snap: dict[str, Any]) -> None:
        f, r = snap["frame"], snap["result"]
        lines = [f"**frame {f} / {self.recording.n_frames - 1}** ({f / self.recording.fps:.2f} s)"]
        if r is not None and math.isfinite(r.residual_px):
            lines.append(f"residual **{r.residual_px:.2f} px**, {r.iterations} iterations, "
                         f"{len(r.cameras_used)} cameras" + (f" - {r.event}" if r.event else ""))
        elif r is not None:
            lines.append(f"no residual ({r.event or 'no camera'})")
        else:
            lines.append("not tracked")
        if snap["step"] is not None:
            lines.append(f"stepped {snap['step'][0]}x by hand (residual before the last step "
                         f"{snap['step'][1]:.2f} px)")
        elif snap["edited"]:
            lines.append("pose edited by hand")
        lines.append(f"job: {snap['busy']}" if snap["busy"] else "idle")
        if snap["status"]:
            lines.append(snap["status"])
        self.gui.status.content = "  \n".join(lines)
        self.gui.stop.disabled = not snap["busy"]
        self.gui.playing.value = snap["playing"]
