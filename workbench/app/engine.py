"""The tracking side of the workbench: observe, fit, step and track frames of one recording.

:class:`Engine` wraps the core's pipeline (:mod:`tracker_core.tracking`) for a user who jumps
between frames and changes the configuration as they go. It keeps

- one :class:`~tracker_core.tracking.observe.Observer` per segmentation setting (plates,
  adaptive models, static clutter: seconds to build), re-wrapped cheaply when only the
  contour, field or skin settings change;
- the last observations, per frame and observation setting (an LRU of ``cache_frames``);
- one :class:`~tracker_core.fitting.BodyModel` per body dimensions (the mesh and topology).

Every method blocks; the server calls them from its worker threads. Observing is serialised
by a lock (an online background model must see frames one at a time); everything else is
pure given its arguments. Automatic initialisation is the core's own
:class:`~tracker_core.tracking.recording_tracker.RecordingTracker` (the same as ``fieldtrack track``);
tracking on from poses the workbench already has is :func:`track_step` frame by frame.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from typing import Callable, Iterator, Mapping, Sequence

import numpy as np

from tracker_core.body import DEFAULT_SKELETON, BodyDimensions, Pose, Skeleton, forward_kinematics
from tracker_core.errors import InputError
from tracker_core.fitting import (
    BodyModel,
    ContourForces,
    IterationRecord,
    ModelContour,
    contour_forces,
    fit_iteration,
    project_model_contour,
)
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.observe import FrameObservation, Observer
from tracker_core.tracking.recording_tracker import RecordingTracker
from tracker_core.tracking.tracker import (
    FrameResult,
    TrackState,
    anchor_masks,
    expected_masks,
    track_step,
)
from workbench.app.state import StartPoint

__all__ = ["Engine", "observation_key", "observer_key"]


def _same_track(a: FrameResult, b: FrameResult, *, atol: float = 1e-9) -> bool:
    """Whether two results of one frame have the same poses (metres, radians) and iterations."""
    if (a.frame, a.iterations, a.reinitialised, len(a.poses)) != (b.frame, b.iterations,
                                                                  b.reinitialised, len(b.poses)):
        return False
    return all(np.allclose(getattr(p, k), getattr(q, k), rtol=0.0, atol=atol)
               for p, q in zip(a.poses, b.poses) for k in ("root_position", "root_rotvec", "angles"))


def observer_key(config: TrackerConfig) -> tuple:
    """The settings an :class:`Observer`'s segmenters depend on (a rebuild when they change)."""
    return (config.segmentation, config.adaptive, config.clutter, config.observe)


def observation_key(config: TrackerConfig) -> tuple:
    """The settings a :class:`FrameObservation` depends on."""
    return (*observer_key(config), config.contour, config.field, config.skin, config.fit.enable_skin)


class Engine:
    """Observation, fitting and tracking on one recording (module docstring).

    Parameters
    ----------
    recording : Recording
    skeleton : Skeleton, keyword-only
    cache_frames : int, keyword-only
        Observations kept (each holds a field per camera: ~5 MB per 640x480 camera).
    on_images : callable, keyword-only, optional
        ``on_images(frame, images)`` for every frame the engine decodes (the display cache).
    """

    def __init__(self, recording, *, skeleton: Skeleton = DEFAULT_SKELETON, cache_frames: int = 8,
                 on_images: Callable[[int, Sequence[np.ndarray]], None] | None = None) -> None:
        self.recording = recording
        self.skeleton = skeleton
        self.cache_frames = int(cache_frames)
        self._on_images = on_images
        self._observers: dict[tuple, Observer] = {}
        self._observations: OrderedDict[tuple, FrameObservation] = OrderedDict()
        self._bodies: dict[BodyDimensions, BodyModel] = {}
        self._lock = threading.RLock()          # caches
        self._observe_lock = threading.Lock()   # the observer itself
        self._build_lock = threading.Lock()     # one observer build at a time

    # ----- observation ----------------------------------------------------------------------
    def observer(self, config: TrackerConfig) -> Observer:
        """The observer for ``config`` (built on first use: reads plates, learns clutter)."""
        base_key = observer_key(config)
        with self._lock:
            exact = self._observers.get(observation_key(config))
            if exact is not None:
                return exact
            base = self._observers.get(base_key)
        if base is None:
            with self._build_lock:
                with self._lock:
                    base = self._observers.get(base_key)
                if base is None:
                    base = Observer.for_recording(self.recording, config)
                    with self._lock:
                        self._observers[base_key] = base
        observer = Observer(self.recording.rig, config, base.segmenters, clutter=base.clutter,
                            background_kinds=base.background_kinds)
        with self._lock:
            self._observers[observation_key(config)] = observer
        return observer

    def adopt_observer(self, observer: Observer, config: TrackerConfig) -> None:
        """Reuse an observer built elsewhere (a :class:`RecordingTracker`'s) for ``config``."""
        with self._lock:
            self._observers.setdefault(observer_key(config), observer)

    def cached_observation(self, frame: int, config: TrackerConfig) -> FrameObservation | None:
        """Frame ``frame``'s observation under ``config`` if it was computed lately."""
        key = (int(frame), observation_key(config))
        with self._lock:
            obs = self._observations.get(key)
            if obs is not None:
                self._observations.move_to_end(key)
            return obs

    def _keep(self, frame: int, obs: FrameObservation, config: TrackerConfig) -> None:
        key = (int(frame), observation_key(config))
        with self._lock:
            self._observations[key] = obs
            self._observations.move_to_end(key)
            while len(self._observations) > self.cache_frames:
                self._observations.popitem(last=False)

    def replace_observation(self, frame: int, obs: FrameObservation, config: TrackerConfig) -> None:
        """Forget every cached observation of ``frame`` and keep ``obs`` (made under ``config``)
        instead: the frame's images changed (a live frame reusing a slot, ``serve --live``)."""
        with self._lock:
            for key in [k for k in self._observations if k[0] == int(frame)]:
                del self._observations[key]
        self._keep(frame, obs, config)

    def decode(self, frame: int) -> tuple[tuple[np.ndarray, ...], float]:
        """Frame ``frame``'s full-resolution images and the seconds the decode took."""
        t0 = time.perf_counter()
        images = self.recording.frames.frame(int(frame))
        secs = time.perf_counter() - t0
        if self._on_images is not None:
            self._on_images(int(frame), images)
        return images, secs

    def observe(self, frame: int, config: TrackerConfig, *,
                keep_masks: dict[str, np.ndarray] | None = None) -> FrameObservation:
        """Observe frame ``frame`` (or return the cached observation)."""
        cached = self.cached_observation(frame, config)
        if cached is not None:
            return cached
        observer = self.observer(config)
        images, secs = self.decode(frame)
        with self._observe_lock:
            obs = observer.observe(int(frame), images, decode_secs=secs, keep_masks=keep_masks)
        self._keep(frame, obs, config)
        return obs

    # ----- bodies ---------------------------------------------------------------------------
    def bodies(self, dims: Sequence[BodyDimensions]) -> tuple[BodyModel, ...]:
        """The body model of each person's dimensions (built once per dimensions)."""
        out = []
        for d in dims:
            with self._lock:
                body = self._bodies.get(d)
            if body is None:
                body = BodyModel.build(self.skeleton, d)
                with self._lock:
                    self._bodies[d] = body
            out.append(body)
        return tuple(out)

    # ----- fitting --------------------------------------------------------------------------
    def _state(self, start: StartPoint, dims: Sequence[BodyDimensions]) -> TrackState:
        if start.poses is None:
            raise InputError("track", f"frame {start.frame}", "no start poses", "poses to start from")
        bodies = self.bodies(dims)
        fps = self.recording.fps  # the travel-direction hints of a re-initialisation use it
        if start.fitted_here:
            return TrackState(self.skeleton, bodies, tuple(start.poses), start.previous,
                              tuple(start.history), start.frame, True, fps)
        return TrackState(self.skeleton, bodies, tuple(start.poses), start.previous,
                          tuple(start.history), start.frame - 1, False, fps)

    def _track_from(self, state: TrackState, frames: range, config: TrackerConfig,
                    should_stop: Callable[[], bool]) -> Iterator[FrameResult]:
        cameras = [self.recording.rig[n] for n in self.observer(config).camera_names]
        for i in frames:
            if should_stop():
                return
            keep = None
            if self.observer(config).static_masks:
                keep = expected_masks(state, cameras, config)
            obs = self.observe(i, config, keep_masks=keep)
            state, result = track_step(state, obs, config)
            yield result

    def track(self, start: StartPoint, config: TrackerConfig, dims: Sequence[BodyDimensions],
              n_persons: int, *, stop: int | None = None,
              should_stop: Callable[[], bool] = lambda: False,
              on_dims: Callable[[tuple[BodyDimensions, ...]], None] | None = None) -> Iterator[FrameResult]:
        """Track frames ``start.frame .. stop - 1``, yielding one result per frame.

        Without start poses, ``n_persons`` are initialised automatically on ``start.frame``
        (the core's :class:`RecordingTracker`), and ``on_dims`` is told the chosen body
        dimensions before the first result. ``should_stop()`` is asked before every frame.
        """
        n = self.recording.n_frames
        stop = n if stop is None else min(int(stop), n)
        if not 0 <= start.frame < stop:
            raise InputError("track", "frames", f"{start.frame}:{stop}", f"a range inside 0:{n}")
        if start.poses is not None:
            yield from self._track_from(self._state(start, dims), range(start.frame, stop), config,
                                        should_stop)
            return
        # The runner's observer samples frames over its range for plate-less cameras and the
        # clutter mask, so it always gets the rest of the recording, even for one frame.
        runner = RecordingTracker(self.recording, config, start=start.frame, stop=n,
                                  n_persons=n_persons, skeleton=self.skeleton)
        if start.frame == 0:
            self.adopt_observer(runner.observer, config)
        found = tuple(b.dims for b in runner.bodies)
        with self._lock:
            for b in runner.bodies:
                self._bodies.setdefault(b.dims, b)
        if on_dims is not None:
            on_dims(found)
        for result in runner:
            yield result
            if result.frame >= stop - 1 or should_stop():
                return

    def fit(self, start: StartPoint, config: TrackerConfig,
            dims: Sequence[BodyDimensions], n_persons: int) -> FrameResult:
        """Fit the single frame ``start.frame`` ("Track this frame")."""
        results = list(self.track(start, config, dims, n_persons, stop=start.frame + 1))
        if not results:
            raise InputError("track", f"frame {start.frame}", "nothing tracked", "a frame result")
        return results[-1]

    def step(self, frame: int, config: TrackerConfig, dims: Sequence[BodyDimensions],
             poses: Sequence[Pose]) -> IterationRecord:
        """One fit iteration of every person at ``frame`` from ``poses`` (pure given the frame)."""
        obs = self.observe(frame, config)
        observations = obs.observations()
        if not observations:
            raise InputError("step", f"frame {frame}", "no camera sees anybody",
                             "a frame where some camera has a silhouette")
        return fit_iteration(self.skeleton, self.bodies(dims), observations, tuple(poses), config.fit)

    def replay(self, frame: int, results: Mapping[int, FrameResult], config: TrackerConfig,
               dims: Sequence[BodyDimensions]) -> FrameResult | None:
        """Track frame ``frame`` again with its fit's iterations (``records``), or None.

        :func:`track_step` is pure, so from the state the tracker had after frame
        ``frame - 1``, re-created from ``results``, it gives the stored result again, this
        time with ``record=True``. That state holds frame ``frame - 1``'s poses; the velocity
        from frame ``frame - 2``'s (none after a re-initialisation or when ``frame - 2`` is not
        tracked, zero after a frame no camera saw; a run started at ``frame - 1`` from its own
        poses had none either, so that is tried second); and the residuals of the accepted
        frames before (the divergence test's history).

        Parameters
        ----------
        frame : int
        results : mapping of int to FrameResult
            The tracked frames (``WorkbenchState.results``), at least ``frame - 1`` and
            ``frame``.
        config : TrackerConfig
        dims : sequence of BodyDimensions, one per person

        Returns
        -------
        FrameResult or None
            The replayed result (same poses and iterations as ``results[frame]``, with
            ``records``). None when the start state is not known exactly: frame ``frame - 1``
            is not tracked (the first frame of a run, started from an automatic
            initialisation or a hand-set pose, neither of which is kept), or no re-created
            state gives the stored result again (the configuration or body dimensions changed
            since, a loaded track's rounded poses, an online background model that has seen
            other frames since).
        """
        f = int(frame)
        stored, last = results.get(f), results.get(f - 1)
        if stored is None or last is None:
            return None
        history: list[float] = []
        g = f - 1
        while g in results and len(history) < config.divergence.window_frames:
            r = results[g]
            if r.reinitialised:                 # the history restarts after it
                break
            if r.cameras_used:                  # a frame no camera saw leaves it as it was
                history.append(float(r.residual_px))
            g -= 1
        if last.reinitialised:
            candidates = [None]
        elif not last.cameras_used:             # coasted on the prediction: zero velocity
            candidates = [last.poses]
        else:
            before = results.get(f - 2)
            candidates = [None] if before is None else [before.poses, None]
        observer = self.observer(config)
        cameras = [self.recording.rig[n] for n in observer.camera_names]
        # The track's anchor: the model on the first frame of the stored run (track_step's).
        first = f - 1
        while first - 1 in results:
            first -= 1
        anchor = anchor_masks(self.skeleton, self.bodies(dims), results[first].poses, cameras)
        for previous in candidates:
            state = TrackState(self.skeleton, self.bodies(dims), tuple(last.poses), previous,
                               tuple(reversed(history)), f - 1, False, self.recording.fps, anchor)
            keep = expected_masks(state, cameras, config) if observer.static_masks else None
            obs = self.observe(f, config, keep_masks=keep)
            _, result = track_step(state, obs, config, record=True)
            if _same_track(result, stored):
                return result
        return None

    # ----- what the overlays draw -------------------------------------------------------------
    def model_overlay(self, camera_index: int, config: TrackerConfig, dims: Sequence[BodyDimensions],
                      poses: Sequence[Pose], observation: FrameObservation | None
                      ) -> tuple[ModelContour, ContourForces | None]:
        """The projected model contour of every person in one camera, and its forces when the
        frame's observation (with a field for that camera) is at hand."""
        camera = self.recording.rig[camera_index]
        bodies = self.bodies(dims)
        posed = [b.topology.pose(forward_kinematics(self.skeleton, b.dims, p)) for b, p in zip(bodies, poses)]
        contour = project_model_contour(camera, posed, sample_spacing_px=config.fit.sample_spacing_px,
                                        visibility_offset_px=config.fit.visibility_offset_px)
        forces = None
        if observation is not None:
            view = next((v for v in observation.views if v.name == camera.name), None)
            if view is not None and view.used and view.field is not None:
                forces = contour_forces(camera, view.field, contour,
                                        max_distance_px=config.fit.max_distance_px,
                                        person_margin_px=config.fit.person_margin_px)
        return contour, forces
