"""The workbench's controls in viser: built in one function, returned as a dataclass of handles.

:func:`build_gui` adds every control; :func:`connect` attaches the callbacks, each of which
only forwards the new value to one method of the app (:class:`Actions`, implemented by
:class:`~workbench.app.server.WorkbenchServer`), which changes the
:class:`~workbench.app.state.WorkbenchState` and marks what needs redrawing. The app's loop
writes state back into the controls (``handle.value = ...``) inside ``with handles.sync():``,
and every callback ignores those writes.

The tracking controls are bound to :class:`~tracker_core.tracking.config.TrackerConfig`
fields by dotted path (:data:`CONFIG_CONTROLS`); the pose controls are one slider per DOF of
the skeleton, of which only the chosen joint's are shown.
"""

from __future__ import annotations

import contextlib
import threading
from dataclasses import dataclass, field, fields
from typing import Any, Iterator, Protocol, Sequence

import numpy as np
import viser
import viser.uplot

from tracker_core.body import Skeleton
from tracker_core.field import BACKENDS
from tracker_core.fitting import UPDATE_METHODS, GroupGains
from tracker_core.tracking.config import TrackerConfig
from workbench.app.posing import ROOT
from workbench.app.state import VIEWS, config_value

__all__ = ["CONFIG_CONTROLS", "Actions", "ConfigControl", "GuiHandles", "build_gui", "connect",
           "residual_scales"]


@dataclass(frozen=True)
class ConfigControl:
    """A GUI control bound to one TrackerConfig field.

    ``kind``: ``"slider"`` (``low``, ``high``, ``step``), ``"dropdown"`` (``options``) or
    ``"checkbox"``.
    """

    path: str
    label: str
    kind: str
    low: float = 0.0
    high: float = 1.0
    step: float = 0.01
    options: tuple[str, ...] = ()
    folder: str = "Tracking"


CONFIG_CONTROLS: tuple[ConfigControl, ...] = (
    *(ConfigControl(f"fit.gains.{g.name}", f"gain {g.name.replace('_', ' ')}", "slider", 0.0, 2.0, 0.05,
                    folder="Gains per DOF group") for g in fields(GroupGains)),
    ConfigControl("fit.max_iterations", "iterations", "slider", 1, 100, 1),
    ConfigControl("fit.update", "update", "dropdown", options=UPDATE_METHODS),
    ConfigControl("field.backend", "field backend", "dropdown", options=BACKENDS),
    ConfigControl("field.band_px", "band width (px)", "slider", 1.0, 20.0, 0.5),
    ConfigControl("field.coarse_factor", "coarse factor", "slider", 2, 16, 1),
    ConfigControl("segmentation.chroma_threshold", "chroma threshold", "slider", 0.01, 0.3, 0.005,
                  folder="Segmentation"),
    ConfigControl("segmentation.shadow_min_ratio", "shadow min ratio", "slider", 0.05, 0.95, 0.05,
                  folder="Segmentation"),
    ConfigControl("segmentation.noise_floor", "noise floor", "slider", 0.0, 60.0, 1.0,
                  folder="Segmentation"),
    ConfigControl("segmentation.chroma_floor", "chroma floor", "slider", 0.0, 40.0, 0.5,
                  folder="Segmentation"),
    ConfigControl("fit.enable_skin", "skin pulls", "checkbox", folder="Segmentation"),
    ConfigControl("skin.model", "skin model", "dropdown", options=("ycrcb", "hsv"), folder="Segmentation"),
)
"""Every config-bound control: dotted TrackerConfig path, label, widget."""


class Actions(Protocol):
    """What the GUI asks of the app; every method is quick (it sets state or queues a job)."""

    def set_frame(self, frame: int) -> None: ...
    def step_frame(self, delta: int) -> None: ...
    def set_playing(self, playing: bool) -> None: ...
    def set_speed(self, speed: float) -> None: ...
    def goto_worst(self, label: str | None = None) -> None: ...
    def set_camera(self, name: str) -> None: ...
    def set_view(self, view: str) -> None: ...
    def set_flag(self, name: str, value: bool) -> None: ...
    def set_config_value(self, path: str, value: Any, client: Any = None) -> None: ...
    def track_from_here(self) -> None: ...
    def track_this_frame(self) -> None: ...
    def step_iteration(self) -> None: ...
    def reset(self) -> None: ...
    def stop_tracking(self) -> None: ...
    def set_person(self, person: int) -> None: ...
    def set_joint(self, joint: str) -> None: ...
    def set_angle(self, dof: str, value: float) -> None: ...
    def set_root(self, position: Sequence[float] | None = None, rotvec: Sequence[float] | None = None) -> None: ...
    def fit_from_here(self) -> None: ...
    def save_pose(self, path: str) -> None: ...
    def load_pose(self, path: str) -> None: ...
    def save_track(self, path: str) -> None: ...
    def save_rerun(self, path: str, first: int, last: int) -> None: ...


@dataclass(eq=False)
class GuiHandles:
    """Every control of the workbench."""

    status: viser.GuiMarkdownHandle
    # playback
    frame: viser.GuiSliderHandle
    playing: viser.GuiCheckboxHandle
    speed: viser.GuiSliderHandle
    step: viser.GuiButtonGroupHandle
    worst: viser.GuiDropdownHandle
    next_worst: viser.GuiButtonHandle
    residual_plot: viser.GuiUplotHandle
    # view
    camera: viser.GuiDropdownHandle
    view: viser.GuiDropdownHandle
    show_mesh: viser.GuiCheckboxHandle
    show_ground_truth: viser.GuiCheckboxHandle
    show_forces: viser.GuiCheckboxHandle
    follow: viser.GuiCheckboxHandle
    camera_image: viser.GuiImageHandle
    # tracking
    config: dict[str, Any]
    track_from_here: viser.GuiButtonHandle
    track_this_frame: viser.GuiButtonHandle
    step_iteration: viser.GuiButtonHandle
    reset: viser.GuiButtonHandle
    stop: viser.GuiButtonHandle
    # pose
    person: viser.GuiDropdownHandle
    joint: viser.GuiDropdownHandle
    gizmos: viser.GuiCheckboxHandle
    root_position: viser.GuiVector3Handle
    root_rotvec: viser.GuiVector3Handle
    angles: dict[str, viser.GuiSliderHandle]
    fit_from_here: viser.GuiButtonHandle
    pose_path: viser.GuiTextHandle
    save_pose: viser.GuiButtonHandle
    load_pose: viser.GuiButtonHandle
    # export
    track_path: viser.GuiTextHandle
    save_track: viser.GuiButtonHandle
    rerun_frames: viser.GuiMultiSliderHandle
    rerun_path: viser.GuiTextHandle
    save_rerun: viser.GuiButtonHandle
    panel: viser.PanelHandle | None = None
    _local: threading.local = field(default_factory=threading.local, repr=False)

    @property
    def syncing(self) -> bool:
        """True inside :meth:`sync` on this thread: the app is writing, not a user."""
        return getattr(self._local, "syncing", False)

    @contextlib.contextmanager
    def sync(self) -> Iterator[None]:
        """Write state into the controls without their callbacks acting on it.

        viser runs a control's callbacks synchronously in the thread that assigns its
        value, so a thread-local flag tells the app's own writes from a user's (which arrive
        on viser's thread pool, or from a test assigning ``value`` in another thread).
        """
        before = self.syncing
        self._local.syncing = True
        try:
            yield
        finally:
            self._local.syncing = before


def residual_scales(last_frame: int, max_px: float) -> dict[str, viser.uplot.Scale]:
    """Fixed x (frames) and y (px) ranges: uPlot's auto-range breaks on the NaN of untracked
    frames, so the app sets the y range from the residuals it has."""
    return {"x": viser.uplot.Scale(time=False, auto=False, range=(0, max(int(last_frame), 1))),
            "y": viser.uplot.Scale(auto=False, range=(0.0, float(max_px)))}


def _residual_series() -> tuple[viser.uplot.Series, ...]:
    return (
        viser.uplot.Series(label="frame"),
        viser.uplot.Series(label="residual (px)", stroke="#1c7ed6", width=1.5, spanGaps=False),
        viser.uplot.Series(label="current", stroke="#e03131", width=0,
                           points=viser.uplot.Series_Points(show=True, size=9, fill="#e03131")),
    )


def _config_controls(gui: viser.GuiApi, controls: Sequence[ConfigControl],
                     config: TrackerConfig) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for c in controls:
        value = config_value(config, c.path)
        if c.kind == "slider":
            out[c.path] = gui.add_slider(c.label, min=c.low, max=c.high, step=c.step,
                                         initial_value=value, hint=c.path)
        elif c.kind == "dropdown":
            out[c.path] = gui.add_dropdown(c.label, c.options, initial_value=value, hint=c.path)
        else:
            out[c.path] = gui.add_checkbox(c.label, bool(value), hint=c.path)
    return out


def build_gui(server: viser.ViserServer, *, n_frames: int, fps: float, camera_names: Sequence[str],
              n_persons: int, skeleton: Skeleton, config: TrackerConfig, camera_image: np.ndarray,
              track_path: str, pose_path: str, rerun_path: str, rerun_available: bool) -> GuiHandles:
    """Add every control (module docstring); returns their handles."""
    gui = server.gui
    gui.configure_theme(control_width="large", dark_mode=False, show_logo=False)
    status = gui.add_markdown("**fieldtrack** workbench")
    last = max(n_frames - 1, 1)
    with gui.add_folder("Playback"):
        frame = gui.add_slider("frame", min=0, max=last, step=1, initial_value=0,
                               disabled=n_frames < 2)
        step = gui.add_button_group("step", ("-1", "+1"))
        playing = gui.add_checkbox("Playing", False)
        speed = gui.add_slider("speed (x fps)", min=0.1, max=4.0, step=0.1, initial_value=1.0,
                               hint=f"multiple of the recording's {fps:g} fps")
        worst = gui.add_dropdown("worst frames", ("(not tracked yet)",))
        next_worst = gui.add_button("Jump to next worst frame")
        x = np.arange(n_frames, dtype=np.float64)
        nan = np.full(n_frames, np.nan)
        residual_plot = gui.add_uplot((x, nan, nan.copy()), _residual_series(), title="residual per frame (px)",
                                      aspect=2.0, scales=residual_scales(last, 1.0))
    with gui.add_folder("View"):
        camera = gui.add_dropdown("camera", tuple(camera_names))
        view = gui.add_dropdown("show", VIEWS, initial_value="image")
        show_mesh = gui.add_checkbox("body mesh", True)
        show_ground_truth = gui.add_checkbox("ground truth", True)
        show_forces = gui.add_checkbox("forces", True)
        follow = gui.add_checkbox("follow tracking", True)
    config_handles: dict[str, Any] = {}
    with gui.add_folder("Tracking"):
        track_from_here = gui.add_button("Track from here", color="blue")
        track_this_frame = gui.add_button("Track this frame")
        step_iteration = gui.add_button("Step one iteration")
        reset = gui.add_button("Reset", hint="drop this frame's edits and steps: back to its track")
        stop = gui.add_button("Stop", color="red", disabled=True)
        for folder in dict.fromkeys(c.folder for c in CONFIG_CONTROLS):
            controls = [c for c in CONFIG_CONTROLS if c.folder == folder]
            if folder == "Tracking":
                config_handles.update(_config_controls(gui, controls, config))
            else:
                with gui.add_folder(folder, expand_by_default=False):
                    config_handles.update(_config_controls(gui, controls, config))
    with gui.add_folder("Pose", expand_by_default=False):
        person = gui.add_dropdown("person", tuple(f"P{p + 1}" for p in range(n_persons)))
        joint = gui.add_dropdown("joint", (ROOT, *skeleton.joint_names))
        gizmos = gui.add_checkbox("gizmos", True, hint="drag the root and joint in the 3D view")
        root_position = gui.add_vector3("root position (m)", (0.0, 0.0, 0.0), step=0.01)
        root_rotvec = gui.add_vector3("root rotation (rad)", (0.0, 0.0, 0.0), step=0.01,
                                      hint="rotation vector of world_from_body")
        angles = {d.name: gui.add_slider(d.name, min=float(d.lower), max=float(d.upper), step=0.01,
                                         initial_value=0.0, visible=False)
                  for d in skeleton.dofs}
        fit_from_here = gui.add_button("Fit from here", color="blue",
                                       hint="fit this frame from the pose, then re-track forward")
        pose_path = gui.add_text("pose file", pose_path)
        save_pose = gui.add_button("Save pose")
        load_pose = gui.add_button("Load pose")
    with gui.add_folder("Export", expand_by_default=False):
        track_path_h = gui.add_text("track folder", track_path)
        save_track = gui.add_button("Save track", hint="joints.trc, poses.json, diagnostics.csv, tracker.toml")
        rerun_frames = gui.add_multi_slider("frames A-B", min=0, max=last, step=1,
                                            initial_value=(0, last))
        rerun_path_h = gui.add_text("rerun file", rerun_path)
        save_rerun = gui.add_button("Save Rerun recording of frames A-B", disabled=not rerun_available)
    gui.main_panel.dock_left()
    panel = gui.add_panel()
    with panel.add_tab("Camera"):
        camera_image_h = gui.add_image(camera_image, label=None, format="jpeg", jpeg_quality=80)
    panel.dock_right()
    panel.set_width(max(360, camera_image.shape[1] + 40))
    return GuiHandles(
        status=status, frame=frame, playing=playing, speed=speed, step=step, worst=worst,
        next_worst=next_worst, residual_plot=residual_plot, camera=camera, view=view,
        show_mesh=show_mesh, show_ground_truth=show_ground_truth, show_forces=show_forces,
        follow=follow, camera_image=camera_image_h, config=config_handles,
        track_from_here=track_from_here, track_this_frame=track_this_frame,
        step_iteration=step_iteration, reset=reset, stop=stop, person=person, joint=joint,
        gizmos=gizmos, root_position=root_position, root_rotvec=root_rotvec, angles=angles,
        fit_from_here=fit_from_here, pose_path=pose_path, save_pose=save_pose, load_pose=load_pose,
        track_path=track_path_h, save_track=save_track, rerun_frames=rerun_frames,
        rerun_path=rerun_path_h, save_rerun=save_rerun, panel=panel,
    )


def connect(h: GuiHandles, app: Actions) -> None:
    """Attach the callbacks: each forwards one value to ``app`` unless ``h.syncing``."""

    def on(handle, fn, *, click: bool = False) -> None:
        def cb(event: viser.GuiEvent) -> None:
            if not h.syncing:
                fn(event)
        (handle.on_click if click else handle.on_update)(cb)

    on(h.frame, lambda e: app.set_frame(int(h.frame.value)))
    on(h.step, lambda e: app.step_frame(-1 if h.step.value == "-1" else 1), click=True)
    on(h.playing, lambda e: app.set_playing(bool(h.playing.value)))
    on(h.speed, lambda e: app.set_speed(float(h.speed.value)))
    on(h.worst, lambda e: app.goto_worst(h.worst.value))
    on(h.next_worst, lambda e: app.goto_worst(None), click=True)
    on(h.camera, lambda e: app.set_camera(h.camera.value))
    on(h.view, lambda e: app.set_view(h.view.value))
    on(h.show_mesh, lambda e: app.set_flag("show_mesh", h.show_mesh.value))
    on(h.show_ground_truth, lambda e: app.set_flag("show_ground_truth", h.show_ground_truth.value))
    on(h.show_forces, lambda e: app.set_flag("show_forces", h.show_forces.value))
    on(h.follow, lambda e: app.set_flag("follow_tracking", h.follow.value))
    on(h.gizmos, lambda e: app.set_flag("show_gizmos", h.gizmos.value))
    for path, handle in h.config.items():
        on(handle, lambda e, path=path, handle=handle: app.set_config_value(path, handle.value, e.client))
    on(h.track_from_here, lambda e: app.track_from_here(), click=True)
    on(h.track_this_frame, lambda e: app.track_this_frame(), click=True)
    on(h.step_iteration, lambda e: app.step_iteration(), click=True)
    on(h.reset, lambda e: app.reset(), click=True)
    on(h.stop, lambda e: app.stop_tracking(), click=True)
    on(h.person, lambda e: app.set_person(int(h.person.value[1:]) - 1))
    on(h.joint, lambda e: app.set_joint(h.joint.value))
    on(h.root_position, lambda e: app.set_root(position=h.root_position.value))
    on(h.root_rotvec, lambda e: app.set_root(rotvec=h.root_rotvec.value))
    for name, handle in h.angles.items():
        on(handle, lambda e, name=name, handle=handle: app.set_angle(name, float(handle.value)))
    on(h.fit_from_here, lambda e: app.fit_from_here(), click=True)
    on(h.save_pose, lambda e: app.save_pose(h.pose_path.value), click=True)
    on(h.load_pose, lambda e: app.load_pose(h.pose_path.value), click=True)
    on(h.save_track, lambda e: app.save_track(h.track_path.value), click=True)
    on(h.save_rerun, lambda e: app.save_rerun(h.rerun_path.value, int(h.rerun_frames.value[0]),
                                              int(h.rerun_frames.value[-1])), click=True)
