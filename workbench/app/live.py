"""``fieldtrack serve --live``: the workbench on live frames as they are tracked.

The workbench is built around a recording; live, the "recording" is the last ``keep``
tracked frames. :class:`LiveRecording` is what the workbench reads of a recording (rig,
frame rate, persons, ``frames.frame(i)``, plates) for those frames: frame ``i`` of the
workbench is *slot* ``i``, and live frame ``k`` goes to slot ``k % keep``, like the sweep of
a monitor: the timeline fills from the left, and once full the newest frame overwrites the
oldest, so the last ``keep`` frames stay scrubbable and the residual plot grows as the
frames come. A slot not filled yet shows the empty-scene plates.

:class:`LiveFeed` is a job of the server's :class:`~workbench.app.worker.JobRunner` (the
same path as "Track from here": "Stop" ends it and the status says "live tracking"). It
opens the sources, runs a :class:`~tracker_core.live.track.LiveTracker` and, per tracked
frame, hands the images to the display cache and the observation to the engine, and
records the result in the :class:`~workbench.app.state.WorkbenchState` under the server's
lock; the server's loop redraws the frustum images, the body and the plot. The live
tracker keeps the configuration it started with.

Slots keep their images JPEG-encoded (quality :data:`JPEG_QUALITY`: ~50 kB instead of
0.9 MB for a 640x480 view), so a silhouette re-computed for an older slot in the
workbench may differ by a few pixels from the one the tracker used; the last frames'
observations are the tracker's own.
"""

from __future__ import annotations

import threading
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

import cv2
import numpy as np

from tracker_core.body import Pose
from tracker_core.errors import InputError
from tracker_core.live.setup import LiveSetup
from tracker_core.live.sources import LiveFrames
from tracker_core.live.track import LiveResult, LiveSummary, LiveTracker
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.observe import Observer

__all__ = ["DEFAULT_KEEP", "JPEG_QUALITY", "LiveFeed", "LiveRecording", "LiveSlots"]

DEFAULT_KEEP = 600
"""Live frames kept scrubbable by default (20 s at 30 fps)."""
JPEG_QUALITY = 95


class LiveSlots:
    """The images of the last ``keep`` live frames, one slot each (thread-safe).

    Parameters
    ----------
    setup : LiveSetup
        Rig (image sizes) and plates (what an empty slot shows; black without a plate).
    keep : int
        Number of slots (>= 1).
    """

    def __init__(self, setup: LiveSetup, keep: int) -> None:
        if keep < 1:
            raise InputError("--keep", None, f"{keep}", "at least 1 frame")
        self.keep = int(keep)
        empty = []
        for cam in setup.rig:
            plate = setup.plates.get(cam.name)
            empty.append(plate if plate is not None else np.zeros((cam.height, cam.width, 3), np.uint8))
        self._empty = tuple(empty)
        self._slots: list[tuple[bytes, ...] | None] = [None] * self.keep
        self._index = [-1] * self.keep
        self._lock = threading.Lock()

    @property
    def n_frames(self) -> int:
        return self.keep

    def slot(self, index: int) -> int:
        """The slot of live frame ``index``."""
        return int(index) % self.keep

    def put(self, index: int, images: Sequence[np.ndarray]) -> int:
        """Keep live frame ``index``'s RGB images; returns its slot."""
        encoded = []
        for image in images:
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            if not ok:
                raise InputError("live frame", f"{index}", "JPEG encoding failed", "an RGB image")
            encoded.append(buf.tobytes())
        slot = self.slot(index)
        with self._lock:
            self._slots[slot] = tuple(encoded)
            self._index[slot] = int(index)
        return slot

    def index_at(self, slot: int) -> int:
        """The live index shown in ``slot`` (-1: none yet)."""
        with self._lock:
            return self._index[slot]

    def frame(self, slot: int) -> tuple[np.ndarray, ...]:
        """Slot ``slot``'s images, (H, W, 3) uint8 RGB, rig order (plates while empty)."""
        if not 0 <= slot < self.keep:
            raise IndexError(f"frame {slot} out of range, expected 0 <= frame < {self.keep}")
        with self._lock:
            encoded = self._slots[slot]
        if encoded is None:
            return self._empty
        return tuple(cv2.cvtColor(cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR),
                                  cv2.COLOR_BGR2RGB) for b in encoded)


class LiveRecording:
    """What the workbench reads of a recording (module docstring), for live frames.

    Parameters
    ----------
    setup : LiveSetup
    keep : int, keyword-only
        Live frames kept scrubbable (the workbench's frame count).
    fps : float, keyword-only, optional
        Frame rate shown (default ``recording.toml``'s, else 30), frames per second.
    persons : int, keyword-only, optional
        Default the setup's.
    """

    ground_truth_trc: tuple[Path, ...] = ()
    """Live frames have no ground truth."""

    def __init__(self, setup: LiveSetup, *, keep: int = DEFAULT_KEEP, fps: float | None = None,
                 persons: int | None = None) -> None:
        self.setup = setup
        self.root = setup.root
        self.rig = setup.rig
        self.fps = float(fps or setup.fps or 30.0)
        self.persons = int(persons or setup.persons)
        self.frames = LiveSlots(setup, keep)

    @property
    def name(self) -> str:
        return f"{self.setup.name} (live)"

    @property
    def n_frames(self) -> int:
        return self.frames.n_frames

    def background(self, camera: str) -> np.ndarray | None:
        """Camera ``camera``'s plate, or None."""
        if camera not in self.rig.names:
            raise KeyError(f"camera {camera!r} not in recording {list(self.rig.names)}")
        return self.setup.plates.get(camera)


class LiveFeed:
    """Live tracking into a running workbench (module docstring).

    Parameters
    ----------
    app : WorkbenchServer
        Built on ``recording``.
    recording : LiveRecording
    open_frames : callable
        ``open_frames() -> LiveFrames``, one source per rig camera (opened when the job
        starts, so that no frame passes before the tracker is ready).
    observer : Observer
    config : TrackerConfig
    n_persons : int, keyword-only, optional
    init_poses : sequence of Pose, keyword-only, optional
    source_fps : float, keyword-only, optional
        Rate of the sources' scene time (:class:`~tracker_core.live.track.LiveTracker`).
    max_seconds : float, keyword-only, optional

    Attributes
    ----------
    summary : LiveSummary or None
        After the run.
    """

    def __init__(self, app, recording: LiveRecording, open_frames: Callable[[], LiveFrames],
                 observer: Observer, config: TrackerConfig, *, n_persons: int | None = None,
                 init_poses: Sequence[Pose] | None = None, source_fps: float | None = None,
                 max_seconds: float | None = None) -> None:
        self.app = app
        self.recording = recording
        self.open_frames = open_frames
        self.observer = observer
        self.config = config
        self.n_persons = int(n_persons or recording.persons)
        self.init_poses = init_poses
        self.source_fps = source_fps
        self.max_seconds = max_seconds
        self.summary: LiveSummary | None = None
        app.engine.adopt_observer(observer, config)

    def start(self) -> bool:
        """Submit the job; False when the server is busy with another."""
        return self.app.jobs.submit("live tracking", self.run)

    def run(self, should_stop: Callable[[], bool]) -> None:
        """The job: track until the sources end, ``max_seconds`` pass or Stop is pressed."""
        app = self.app
        with self.open_frames() as frames:
            tracker = LiveTracker(frames, self.observer, self.config, n_persons=self.n_persons,
                                  init_poses=self.init_poses, source_fps=self.source_fps,
                                  max_seconds=self.max_seconds, should_stop=should_stop)
            try:
                for live in tracker:
                    self.show(live, tracker)
            finally:
                self.summary = tracker.summary()
        with app.lock:
            app.state.set_status(f"live tracking {'stopped' if should_stop() else 'ended'}: "
                                 f"{self.summary.format()}")
        app.wake()

    def show(self, live: LiveResult, tracker: LiveTracker) -> None:
        """Put one tracked live frame into the workbench."""
        app, slots = self.app, self.recording.frames
        slot = slots.put(live.index, live.images)
        app.frames.replace(slot, live.images)
        if live.observation is not None:
            app.engine.replace_observation(slot, live.observation, self.config)
        result = replace(live.result, frame=slot)
        summary = tracker.summary()
        with app.lock:
            state = app.state
            if live.index == 0:
                state.dims = [b.dims for b in tracker.bodies]
                state.mark("frame")
            state.record(result)
            if state.follow_tracking:
                state.set_frame(slot)
            state.set_status(f"live frame {live.index} (slot {slot}): residual "
                             f"{live.result.residual_px:.2f} px, {summary.dropped_frames} dropped, "
                             f"{summary.tracking_fps:.1f} frames/s")
        app.wake()
