"""What the workbench's buttons and controls do (:class:`~workbench.app.gui.Actions`).

:class:`ActionsMixin` is the half of :class:`~workbench.app.server.WorkbenchServer` that
answers the GUI. Every method returns at once: it changes the
:class:`~workbench.app.state.WorkbenchState` under the server's lock, or hands a job to the
server's :class:`~workbench.app.worker.JobRunner` ("Track from here", "Track this frame",
"Step one iteration", "Fit from here", Rerun export), and wakes the loop. Tests call these
methods directly, exactly as the callbacks do.

- "Track from here": track from the current frame to the end, starting from the frame's own
  (edited or tracked) poses, else the previous frame's, else an automatic initialisation.
- "Track this frame": the same for the current frame only.
- "Step one iteration": one fit iteration of the current frame's poses, kept as an edit, so
  the forces can be watched acting step by step.
- "Reset": drop the current frame's edits and steps (back to its tracked pose).
- "Fit from here": fit the current frame from the hand-set pose and re-track forward (later
  results are dropped first: they followed the uncorrected pose).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any, Sequence

import tomli_w

from tracker_core.body import load_poses_json, save_poses_json
from tracker_core.errors import FieldtrackError, InputError
from tracker_core.tracking.config import tracker_config_to_dict
from workbench.app.posing import (
    matrix_from_wxyz,
    pose_from_joint_gizmo,
    pose_from_root_gizmo,
    root_gizmo_transform,
)
from workbench.app.track_files import save_track

__all__ = ["ActionsMixin", "rerun_available"]


def rerun_available() -> bool:
    """Whether the Rerun sink (``workbench/rerun_sink.py``) and ``rerun`` are importable."""
    return (importlib.util.find_spec("rerun") is not None
            and importlib.util.find_spec("workbench.rerun_sink") is not None)


class ActionsMixin:
    """GUI actions of :class:`~workbench.app.server.WorkbenchServer` (module docstring)."""

    # ----- helpers --------------------------------------------------------------------------
    def _change(self, fn, *args, client: Any = None, **kwargs) -> bool:
        """Run a state method under the lock; an input error is reported, not raised."""
        try:
            with self.lock:
                fn(*args, **kwargs)
            return True
        except FieldtrackError as exc:
            self._report(str(exc))
            if client is not None:
                client.add_notification("fieldtrack", str(exc), color="red", auto_close_seconds=6.0)
            return False
        finally:
            self.wake()

    def _submit(self, name: str, job) -> bool:
        if not self.jobs.submit(name, job):
            self._report(f"busy with {self.jobs.busy}: press Stop first")
            return False
        self._report(f"{name}...")
        return True

    # ----- playback and view -------------------------------------------------------------------
    def set_frame(self, frame: int) -> None:
        self._change(self.state.set_frame, frame)
        self.prefetcher.poke()

    def step_frame(self, delta: int) -> None:
        self._change(self.state.step_frame, delta)

    def set_playing(self, playing: bool) -> None:
        self._change(self.state.set_playing, playing)

    def set_speed(self, speed: float) -> None:
        self._change(self.state.set_speed, speed)

    def goto_worst(self, label: str | None = None) -> None:
        """Jump to the frame of a "frame N: ..." label, or to the next worst frame."""
        with self.lock:
            if label and label.startswith("frame "):
                frame: int | None = int(label.split()[1].rstrip(":"))
            else:
                frame = self.state.next_worst()
        if frame is None:
            self._report("nothing tracked yet: no worst frames")
            return
        self._change(self.state.set_frame, frame)

    def set_camera(self, name: str) -> None:
        self._change(self.state.set_camera, name)

    def set_view(self, view: str) -> None:
        self._change(self.state.set_view, view)

    def set_flag(self, name: str, value: bool) -> None:
        self._change(self.state.set_flag, name, value)

    def set_config_value(self, path: str, value: Any, client: Any = None) -> None:
        if not self._change(self.state.set_config_value, path, value, client=client):
            with self.lock:
                self.state.mark("config")  # put the control back to the config's value

    # ----- tracking --------------------------------------------------------------------------
    def _track_job(self, start, stop: int | None, save_to: Path | None = None):
        with self.lock:
            config, dims, n = self.state.config, list(self.state.dims), self.state.n_persons

        def set_dims(found) -> None:
            with self.lock:
                self.state.dims = list(found)
                self.state.mark("frame")

        def job(should_stop) -> None:
            count, last = 0, None
            for result in self.engine.track(start, config, dims, n, stop=stop,
                                            should_stop=should_stop, on_dims=set_dims):
                with self.lock:
                    self.state.record(result)
                    if self.state.follow_tracking:
                        self.state.set_frame(result.frame)
                    self.state.set_status(f"tracked frame {result.frame}: residual "
                                          f"{result.residual_px:.2f} px")
                count, last = count + 1, result.frame
                self.wake()
            word = "stopped" if should_stop() else "done"
            self._report(f"tracking {word}: {count} frame(s)" + (f", last {last}" if last is not None else ""))
            if save_to is not None and not should_stop():
                self.save_track(str(save_to))
        return job

    def track_range(self, first: int, stop: int | None = None) -> bool:
        """Track frames ``first .. stop - 1`` (default: to the end) in the background, starting
        as "Track from here" would at ``first``; False when a job is already running."""
        with self.lock:
            start = self.state.start_point(int(first))
        return self._submit("track", self._track_job(start, stop))

    def track_recording(self, save_to: str | Path | None = None) -> bool:
        """Track the whole recording from frame 0 in the background (``fieldtrack demo``),
        then save the track to ``save_to``; False when a job is already running."""
        with self.lock:
            start = self.state.start_point(0)
        return self._submit("track the recording",
                            self._track_job(start, None, Path(save_to) if save_to is not None else None))

    def track_from_here(self) -> None:
        with self.lock:
            start = self.state.start_point(self.state.frame)
        self._submit("track from here", self._track_job(start, None))

    def track_this_frame(self) -> None:
        with self.lock:
            start = self.state.start_point(self.state.frame)
        self._submit("track this frame", self._track_job(start, start.frame + 1))

    def fit_from_here(self) -> None:
        with self.lock:
            f = self.state.frame
            if f not in self.state.edits:
                self.state.set_edit(f, self.state.editable_poses(f))
            self.state.drop_results_after(f)
            start = self.state.start_point(f)
        self._submit("fit from here", self._track_job(start, None))

    def step_iteration(self) -> None:
        with self.lock:
            f = self.state.frame
            poses = self.state.editable_poses(f)
            config, dims = self.state.config, list(self.state.dims)

        def job(should_stop) -> None:
            record = self.engine.step(f, config, dims, poses)
            with self.lock:
                self.state.record_step(f, record.next_poses, record.residual_px)
                k = self.state.steps[f][0]
            self._report(f"step {k} at frame {f}: residual {record.residual_px:.2f} px before it")
        self._submit("step one iteration", job)

    def reset(self) -> None:
        self._change(self.state.reset_frame)

    def stop_tracking(self) -> None:
        self.jobs.cancel()

    # ----- pose editing -------------------------------------------------------------------------
    def set_person(self, person: int) -> None:
        self._change(self.state.set_person, person)

    def set_joint(self, joint: str) -> None:
        self._change(self.state.set_joint, joint)

    def set_angle(self, dof: str, value: float) -> None:
        with self.lock:
            p = self.state.person
        self._change(self.state.set_angle, p, dof, value)

    def set_root(self, position: Sequence[float] | None = None,
                 rotvec: Sequence[float] | None = None) -> None:
        with self.lock:
            p = self.state.person
        self._change(self.state.set_root, p, position=position, rotvec=rotvec)

    def on_gizmo(self, which: str, position: Sequence[float], wxyz: Sequence[float],
                 phase: str = "update") -> None:
        """A gizmo moved to ``position`` (metres, world) and ``wxyz``: set the chosen person's
        root (``which == "root"``) or chosen joint from it."""
        with self.lock:
            s = self.state
            p = s.person
            pose = s.editable_poses()[p]
            if which == "root":
                new = pose_from_root_gizmo(pose, root_gizmo_transform(position, wxyz))
            elif s.joint != "root":
                new = pose_from_joint_gizmo(s.skeleton, s.dims[p], pose, s.joint, matrix_from_wxyz(wxyz))
            else:
                return
            self._dragging = "" if phase == "end" else which
            s.edit_person(p, new)
            if phase == "end":
                s.mark("pose")
        self.wake()

    def save_pose(self, path: str) -> None:
        """Write the current frame's poses as the JSON ``fieldtrack track --init`` reads."""
        target = Path(path).expanduser()
        try:
            with self.lock:
                poses = self.state.editable_poses()
                f = self.state.frame
            target.parent.mkdir(parents=True, exist_ok=True)
            save_poses_json(target, self.skeleton, poses)
            self._report(f"saved the poses of frame {f} to {target}")
        except (FieldtrackError, OSError) as exc:
            self._report(f"could not save the pose: {exc}")

    def load_pose(self, path: str) -> None:
        """Read poses (``--init`` JSON) into the current frame as an edit."""
        target = Path(path).expanduser()
        try:
            poses = load_poses_json(target, self.skeleton)
            with self.lock:
                n = self.state.n_persons
                if len(poses) < n:
                    raise InputError(target, "persons", f"{len(poses)} poses", f"at least {n}")
                self.state.set_edit(self.state.frame, poses[:n])
            self._report(f"loaded {n} pose(s) from {target}")
        except FieldtrackError as exc:
            self._report(f"could not load the pose: {exc}")

    # ----- export ------------------------------------------------------------------------------
    def save_track(self, path: str) -> None:
        """Write the longest run of consecutive tracked frames as ``fieldtrack track`` does."""
        target = Path(path).expanduser()
        with self.lock:
            results = self.state.contiguous_results()
            dims, config, total = list(self.state.dims), self.state.config, len(self.state.results)
        try:
            save_track(target, skeleton=self.skeleton, dims=dims, results=results,
                       fps=self.recording.fps, camera_names=self.recording.rig.names, config=config)
        except (FieldtrackError, OSError) as exc:
            self._report(f"could not save the track: {exc}")
            return
        left = total - len(results)
        self._report(f"saved frames {results[0].frame}-{results[-1].frame} to {target}"
                     + (f" ({left} tracked frame(s) outside that run not saved)" if left else ""))

    def save_rerun(self, path: str, first: int, last: int) -> None:
        """Write tracked frames ``first..last`` with their observations and fit iterations to a
        ``.rrd`` file, in the background.

        The results do not keep their fit's iterations, so each frame is tracked again from
        the state before it (:meth:`~workbench.app.engine.Engine.replay`: the core's step is
        pure) with the iterations recorded; this costs about as much as tracking the frames.
        A frame whose start state cannot be re-created exactly is logged without its
        iterations (its observation and result only): the first frame of each tracked run
        (it started from an automatic initialisation or a hand-set pose, which are not
        kept), and any frame whose replay does not give its stored result again (e.g. the
        configuration or the body dimensions changed since it was tracked). The status line
        says how many.
        """
        if not rerun_available():
            self._report("Rerun export needs workbench/rerun_sink.py and rerun-sdk")
            return
        target = Path(path).expanduser()
        with self.lock:
            tracked = dict(self.state.results)
            config, dims = self.state.config, list(self.state.dims)
        results = [tracked[f] for f in range(int(first), int(last) + 1) if f in tracked]
        if not results:
            self._report(f"frames {first}-{last} are not tracked: nothing to save")
            return

        def job(should_stop) -> None:
            from workbench.rerun_sink import RerunSink

            target.parent.mkdir(parents=True, exist_ok=True)
            text = tomli_w.dumps(tracker_config_to_dict(config))
            without = 0
            with RerunSink(target, self.recording.rig, self.skeleton, text,
                           bodies=self.engine.bodies(dims)) as sink:
                for r in results:
                    if should_stop():
                        break
                    replayed = self.engine.replay(r.frame, tracked, config, dims)
                    without += replayed is None
                    obs = self.engine.observe(r.frame, config)
                    images, _ = self.engine.decode(r.frame)
                    sink.on_frame(r, obs, images,
                                  records=replayed.records if replayed is not None else ())
            note = f", {without} of them without fit iterations (start state not known)" if without else ""
            self._report(f"saved {len(results)} frame(s) ({results[0].frame}-{results[-1].frame}) "
                         f"to {target}{note}")
        self._submit("save rerun recording", job)

