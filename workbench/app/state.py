"""The workbench's model: the current frame and view, the track, manual edits and the config.

:class:`WorkbenchState` is plain Python: no viser, no threads. GUI callbacks and the tracking
worker change it only through its methods (the server holds one lock around every call), and
every method records what it changed in ``changes`` so that the server's loop redraws only
that part (viser's example style: callbacks set a flag, one loop recomputes):

========== ===========================================================================
change     meaning
========== ===========================================================================
frame      what the current frame shows changed (frame index, poses, view, overlays)
track      tracked results changed (residual plot, worst-frame list)
config     the tracker configuration changed (GUI controls bound to it)
pose       the pose controls must show other values (frame, person or joint changed)
status     the status text changed
========== ===========================================================================

Poses per frame come from two places: ``results`` (what the tracker produced, one
:class:`~tracker_core.tracking.tracker.FrameResult` per tracked frame) and ``edits`` (poses
set by hand or by "Step one iteration", which take precedence until the frame is tracked
again or reset). The configuration is one frozen
:class:`~tracker_core.tracking.config.TrackerConfig`; a GUI tweak makes a changed copy with
:func:`config_with` and a dotted path (``"fit.gains.knee"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, is_dataclass, replace
from typing import Any, Sequence

import numpy as np

from tracker_core.body import DEFAULT_SKELETON, BodyDimensions, Pose, Skeleton
from tracker_core.errors import InputError
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.tracker import FrameResult
from workbench.app.posing import ROOT

__all__ = ["CHANGE_KINDS", "FLAGS", "VIEWS", "StartPoint", "WorkbenchState", "config_value", "config_with"]

CHANGE_KINDS = ("frame", "track", "config", "pose", "status")
VIEWS = ("image", "silhouette", "field")
"""What a camera shows: the raw image, the silhouette, or the distance field as a heat map."""

FLAGS = ("show_mesh", "show_ground_truth", "show_forces", "show_gizmos", "follow_tracking")
"""Boolean view settings (:meth:`WorkbenchState.set_flag`)."""
DEFAULT_HEIGHT_M = 1.75


def config_value(config: Any, path: str) -> Any:
    """The field at dotted ``path`` of a (nested) config dataclass, e.g. ``"fit.gains.knee"``."""
    value = config
    for part in path.split("."):
        if not is_dataclass(value) or part not in {f.name for f in fields(value)}:
            raise InputError("config", path, f"no field {part!r}",
                             "a dotted path of TrackerConfig fields, e.g. fit.gains.knee")
        value = getattr(value, part)
    return value


def config_with(config: Any, path: str, value: Any) -> Any:
    """A copy of ``config`` with the field at dotted ``path`` replaced by ``value``.

    The sub-configs validate the new value as usual (an :class:`InputError` names the field).
    An ``int`` is converted to ``float`` for a float field and vice versa for an integral
    float given to an int field (GUI number inputs do not keep the type).
    """
    head, _, rest = path.partition(".")
    config_value(config, path)  # checks the path
    if rest:
        return replace(config, **{head: config_with(getattr(config, head), rest, value)})
    current = getattr(config, head)
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    elif isinstance(current, int) and not isinstance(current, bool) and isinstance(value, float) \
            and value.is_integer():
        value = int(value)
    return replace(config, **{head: value})


@dataclass(frozen=True)
class StartPoint:
    """Where tracking from a frame starts (:meth:`WorkbenchState.start_point`).

    Attributes
    ----------
    frame : int
        The first frame to track.
    poses : tuple of Pose or None
        Start poses: the frame's own (edited or tracked) poses when it has them
        (``fitted_here``), else the previous frame's tracked poses, else None (initialise).
    previous : tuple of Pose or None
        The poses one frame before ``poses`` (for the constant-velocity prediction).
    fitted_here : bool
        ``poses`` belong to ``frame`` itself (fit the frame from them, no prediction).
    history : tuple of float
        Residuals of the tracked frames just before ``frame`` (for the divergence test), px.
    """

    frame: int
    poses: tuple[Pose, ...] | None
    previous: tuple[Pose, ...] | None
    fitted_here: bool
    history: tuple[float, ...] = ()


class WorkbenchState:
    """Everything the workbench shows and edits (module docstring).

    Parameters
    ----------
    n_frames : int
        Frames in the recording (>= 1).
    camera_names : sequence of str
        Rig order.
    n_persons : int
    fps : float
        Frame rate of the recording, frames per second.
    skeleton : Skeleton, keyword-only
    config : TrackerConfig, keyword-only
    dims : sequence of BodyDimensions, keyword-only, optional
        Per person; default: standard proportions of ``config.body.height_m`` (or 1.75 m).
    """

    def __init__(self, n_frames: int, camera_names: Sequence[str], n_persons: int, fps: float, *,
                 skeleton: Skeleton = DEFAULT_SKELETON, config: TrackerConfig = TrackerConfig(),
                 dims: Sequence[BodyDimensions] | None = None) -> None:
        if n_frames < 1 or not camera_names or n_persons < 1 or not fps > 0:
            raise InputError("WorkbenchState", None,
                             f"{n_frames} frames, cameras {list(camera_names)}, {n_persons} persons, {fps} fps",
                             ">= 1 frame, >= 1 camera, >= 1 person, fps > 0")
        self.n_frames = int(n_frames)
        self.camera_names = tuple(camera_names)
        self.n_persons = int(n_persons)
        self.fps = float(fps)
        self.skeleton = skeleton
        self.config = config
        height = config.body.height_m or DEFAULT_HEIGHT_M
        self.dims: list[BodyDimensions] = (list(dims) if dims is not None
                                           else [BodyDimensions.from_height(height)] * self.n_persons)
        self.frame = 0
        self.playing = False
        self.speed = 1.0
        self.camera = self.camera_names[0]
        self.view = "image"
        self.show_mesh = True
        self.show_ground_truth = True
        self.show_forces = True
        self.follow_tracking = True
        self.show_gizmos = True
        self.busy = ""
        """Name of the running job ("" when idle)."""
        self.person = 0
        self.joint = ROOT
        self.results: dict[int, FrameResult] = {}
        self.edits: dict[int, tuple[Pose, ...]] = {}
        self.steps: dict[int, tuple[int, float]] = {}
        """Frame -> (iterations stepped by hand, residual before the last step, px)."""
        self.status = ""
        self.changes: set[str] = set(CHANGE_KINDS)
        self._play_frames = 0.0

    # ----- changes ------------------------------------------------------------------------
    def mark(self, *kinds: str) -> None:
        unknown = [k for k in kinds if k not in CHANGE_KINDS]
        if unknown:
            raise InputError("WorkbenchState.mark", "kinds", f"{unknown}", f"among {CHANGE_KINDS}")
        self.changes.update(kinds)

    def take_changes(self) -> set[str]:
        """What changed since the last call (and forget it)."""
        out, self.changes = self.changes, set()
        return out

    def set_busy(self, job: str) -> None:
        """Name the running job ("" when idle)."""
        if job != self.busy:
            self.busy = job
            self.mark("status")

    def set_status(self, text: str) -> None:
        if text != self.status:
            self.status = text
            self.mark("status")

    # ----- playback -----------------------------------------------------------------------
    def set_frame(self, frame: int) -> bool:
        """Go to ``frame`` (clamped to the recording); True when the frame changed."""
        f = int(min(max(int(frame), 0), self.n_frames - 1))
        if f == self.frame:
            return False
        self.frame = f
        self._play_frames = 0.0
        self.mark("frame", "pose")
        return True

    def step_frame(self, delta: int) -> bool:
        """Move ``delta`` frames (clamped)."""
        return self.set_frame(self.frame + int(delta))

    def set_playing(self, playing: bool) -> None:
        self.playing = bool(playing)
        self._play_frames = 0.0
        self.mark("status")

    def set_speed(self, speed: float) -> None:
        """Playback speed as a multiple of the recording's fps (> 0)."""
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > 0):
            raise InputError("playback", "speed", f"{speed!r}", "a multiple of the fps > 0")
        self.speed = float(speed)

    def advance(self, dt_secs: float) -> bool:
        """Playback: move on by ``dt_secs`` of recording time times ``speed``, looping at the
        end; True when the frame changed."""
        if not self.playing or dt_secs <= 0:
            return False
        self._play_frames += dt_secs * self.fps * self.speed
        whole = int(self._play_frames)
        if whole < 1:
            return False
        self._play_frames -= whole
        self.frame = (self.frame + whole) % self.n_frames
        self.mark("frame", "pose")
        return True

    # ----- view ---------------------------------------------------------------------------
    def set_camera(self, name: str) -> None:
        if name not in self.camera_names:
            raise InputError("view", "camera", f"{name!r}", f"one of {list(self.camera_names)}")
        if name != self.camera:
            self.camera = name
            self.mark("frame")

    def set_view(self, view: str) -> None:
        if view not in VIEWS:
            raise InputError("view", "view", f"{view!r}", f"one of {VIEWS}")
        if view != self.view:
            self.view = view
            self.mark("frame")

    def set_flag(self, name: str, value: bool) -> None:
        """One of :data:`FLAGS` (what is drawn, and whether the frame follows the tracker)."""
        if name not in FLAGS:
            raise InputError("view", name, "unknown flag", f"one of {', '.join(FLAGS)}")
        if getattr(self, name) != bool(value):
            setattr(self, name, bool(value))
            self.mark("frame")

    def set_person(self, person: int) -> None:
        if not 0 <= int(person) < self.n_persons:
            raise InputError("pose", "person", f"{person}", f"0 .. {self.n_persons - 1}")
        if int(person) != self.person:
            self.person = int(person)
            self.mark("pose", "frame")

    def set_joint(self, joint: str) -> None:
        if joint != ROOT and joint not in self.skeleton.joint_names:
            raise InputError("pose", "joint", f"{joint!r}", f"'root' or one of {self.skeleton.joint_names}")
        if joint != self.joint:
            self.joint = joint
            self.mark("pose", "frame")

    # ----- config -------------------------------------------------------------------------
    def set_config(self, config: TrackerConfig) -> None:
        if not isinstance(config, TrackerConfig):
            raise InputError("config", None, f"a {type(config).__name__}", "a TrackerConfig")
        if config != self.config:
            self.config = config
            self.mark("config", "frame")

    def set_config_value(self, path: str, value: Any) -> None:
        """Replace one field (dotted ``path``) of the config; raises InputError if invalid."""
        self.set_config(config_with(self.config, path, value))

    # ----- track --------------------------------------------------------------------------
    def record(self, result: FrameResult) -> None:
        """Store a tracked frame (its edits and stepping are superseded)."""
        f = int(result.frame)
        if not 0 <= f < self.n_frames:
            raise InputError("track", "frame", f"{f}", f"0 .. {self.n_frames - 1}")
        if len(result.poses) != self.n_persons:
            raise InputError("track", f"frame {f}", f"{len(result.poses)} persons", f"{self.n_persons}")
        self.results[f] = result
        self.edits.pop(f, None)
        self.steps.pop(f, None)
        self.mark("track")
        if f == self.frame:
            self.mark("frame", "pose")

    def drop_results_after(self, frame: int) -> None:
        """Forget tracked results after ``frame`` (a corrected frame re-tracks forward)."""
        late = [f for f in self.results if f > frame]
        for f in late:
            del self.results[f]
        if late:
            self.mark("track", "frame")

    def clear_track(self) -> None:
        self.results.clear()
        self.edits.clear()
        self.steps.clear()
        self.mark("track", "frame", "pose")

    def load_track(self, dims: Sequence[BodyDimensions], results: Sequence[FrameResult]) -> None:
        """Replace the track by a loaded one (``fieldtrack track``'s files)."""
        if len(dims) != self.n_persons:
            raise InputError("track", "dimensions", f"{len(dims)} persons", f"{self.n_persons}")
        self.clear_track()
        self.dims = list(dims)
        for r in results:
            self.record(r)

    def residuals(self) -> np.ndarray:
        """(n_frames,) float64 residual per frame, px; NaN where not tracked."""
        out = np.full(self.n_frames, np.nan)
        for f, r in self.results.items():
            out[f] = r.residual_px
        return out

    def worst_frames(self, count: int = 10) -> list[int]:
        """Up to ``count`` tracked frames with the largest residuals, worst first."""
        res = self.residuals()
        ok = np.flatnonzero(np.isfinite(res))
        order = ok[np.argsort(-res[ok], kind="stable")]
        return [int(f) for f in order[:count]]

    def next_worst(self, count: int = 10) -> int | None:
        """The worst frame after the current one in :meth:`worst_frames` order (cycling)."""
        worst = self.worst_frames(count)
        if not worst:
            return None
        if self.frame in worst:
            return worst[(worst.index(self.frame) + 1) % len(worst)]
        return worst[0]

    def contiguous_results(self) -> list[FrameResult]:
        """The longest run of consecutive tracked frames (the earliest among equals)."""
        best: list[int] = []
        run: list[int] = []
        for f in sorted(self.results):
            run = run + [f] if run and f == run[-1] + 1 else [f]
            if len(run) > len(best):
                best = run
        return [self.results[f] for f in best]

    # ----- poses --------------------------------------------------------------------------
    def poses_at(self, frame: int) -> tuple[Pose, ...] | None:
        """The poses shown at ``frame``: its edit, else its tracked result, else None."""
        if frame in self.edits:
            return self.edits[frame]
        r = self.results.get(frame)
        return r.poses if r is not None else None

    def default_pose(self, person: int) -> Pose:
        """Rest pose standing on the floor at the origin (persons 0.8 m apart along y)."""
        y = 0.8 * (person - (self.n_persons - 1) / 2.0)
        return Pose.rest(self.skeleton, root_position=(0.0, y, self.dims[person].hip_height))

    def editable_poses(self, frame: int | None = None) -> tuple[Pose, ...]:
        """The poses at ``frame`` (default: current) to start an edit from (defaults if none)."""
        f = self.frame if frame is None else frame
        poses = self.poses_at(f)
        if poses is None and f - 1 in self.results:
            poses = self.results[f - 1].poses
        return tuple(poses) if poses is not None else tuple(self.default_pose(p) for p in range(self.n_persons))

    def set_edit(self, frame: int, poses: Sequence[Pose]) -> None:
        """Show ``poses`` at ``frame`` until it is tracked again or reset."""
        if len(poses) != self.n_persons:
            raise InputError("pose", f"frame {frame}", f"{len(poses)} poses", f"{self.n_persons}")
        self.edits[int(frame)] = tuple(poses)
        if frame == self.frame:
            self.mark("frame", "pose")

    def edit_person(self, person: int, pose: Pose) -> None:
        """Replace one person's pose in the current frame's edit."""
        poses = list(self.editable_poses())
        poses[person] = pose
        self.set_edit(self.frame, poses)

    def set_angle(self, person: int, dof: str, value: float) -> None:
        """Set one joint angle (radians, clipped to its limits) of ``person`` at this frame."""
        d = self.skeleton.dofs[self.skeleton.dof_index(dof)]
        pose = self.editable_poses()[person]
        v = float(np.clip(value, d.lower, d.upper))
        if pose.angle(self.skeleton, dof) != v:
            self.edit_person(person, pose.with_angle(self.skeleton, dof, v))

    def set_root(self, person: int, *, position: Sequence[float] | None = None,
                 rotvec: Sequence[float] | None = None) -> None:
        """Move ``person``'s root (metres, world; rotation vector, radians) at this frame."""
        pose = self.editable_poses()[person]
        new = pose.with_root(position=position, rotvec=rotvec)
        if not (np.array_equal(new.root_position, pose.root_position)
                and np.array_equal(new.root_rotvec, pose.root_rotvec)):
            self.edit_person(person, new)

    def record_step(self, frame: int, poses: Sequence[Pose], residual_px: float) -> None:
        """"Step one iteration" moved ``frame`` to ``poses`` from a residual of ``residual_px``."""
        count = self.steps.get(frame, (0, math.nan))[0] + 1
        self.set_edit(frame, poses)
        self.steps[frame] = (count, float(residual_px))
        self.mark("status")

    def reset_frame(self, frame: int | None = None) -> None:
        """Drop the edits and stepping of ``frame`` (default: current): back to its track."""
        f = self.frame if frame is None else frame
        changed = self.edits.pop(f, None) is not None
        changed |= self.steps.pop(f, None) is not None
        if changed and f == self.frame:
            self.mark("frame", "pose", "status")

    def start_point(self, frame: int) -> StartPoint:
        """How tracking from ``frame`` starts (see :class:`StartPoint`).

        A hand-edited frame starts from its edit. Otherwise, when the frame before is
        tracked, the frame is predicted from it (and the one before that: the constant
        velocity carries on, as in an uninterrupted track). Otherwise a tracked frame starts
        from its own result, and an untracked one is initialised.
        """
        edit = self.edits.get(frame)
        prev = self.results.get(frame - 1)
        if edit is not None:
            return StartPoint(frame, edit, prev.poses if prev is not None else None, True,
                              self._history(frame))
        if prev is not None:
            before = self.results.get(frame - 2)
            return StartPoint(frame, prev.poses, before.poses if before is not None else None,
                              False, self._history(frame))
        own = self.results.get(frame)
        if own is not None:
            return StartPoint(frame, own.poses, None, True)
        return StartPoint(frame, None, None, False)

    def _history(self, frame: int, window: int | None = None) -> tuple[float, ...]:
        n = window or self.config.divergence.window_frames
        out = []
        f = frame - 1
        while f in self.results and len(out) < n:
            r = self.results[f].residual_px
            if r is None or not math.isfinite(r) or self.results[f].reinitialised:
                break
            out.append(float(r))
            f -= 1
        return tuple(reversed(out))
