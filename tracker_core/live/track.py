"""Online tracking (the paper's live mode): track the newest frame, drop what came meanwhile.

:class:`LiveTracker` runs the offline frame loop (:func:`~tracker_core.tracking.tracker.track_step`)
on :class:`~tracker_core.live.sources.LiveFrames` instead of a recording:

1. Wait for the first multi-view frame, check its image sizes against the rig and
   **initialise**: on it from given poses (``--init POSE.json``), or automatically
   (:func:`~tracker_core.tracking.initialise.initialise`). Automatically, the people are
   located in it and again ``InitConfig.motion_frames`` source frames later, and the tracker
   initialises on that later frame with each person's direction of travel, as the offline
   tracker does (a silhouette alone hardly tells front from back: without it the demo walk
   starts facing backwards). While nobody can be located, the frame is *skipped* and the next
   one tried.
   **Front or back.** When the initialisation kept alternative starts (a person who does
   not walk off: ``InitResult.alternatives``, the front/back mirror among them), each is
   tracked beside the chosen one, on the same frames and without re-detection, for
   ``InitConfig.hypothesis_frames`` source frames; every third of those frames is scored
   (:func:`~tracker_core.tracking.proportions.frames_score`, the offline tracker's test).
   The results meanwhile are the chosen start's; at the end the best-scoring start goes
   on, and that frame's ``event`` says which (``start: alternative 1 kept over 60 frames
   (scores ...)``): a live track cannot go back, so the switch is a jump. It costs one
   more fit per alternative per frame while it lasts, paid in dropped frames.
2. Then, frame after frame: take the newest frame of every source, observe it and
   ``track_step`` it. Frames that arrive while the tracker is busy (initialising included)
   are overwritten by newer ones in :class:`~tracker_core.live.sources.LiveSource` and
   counted as *dropped*, per source: the tracker never falls behind.
3. Stop when a source ends (a video file played to its end), after ``max_seconds``, when
   ``should_stop()`` says so, or when no frame came for ``timeout_secs``.

Frame numbers. The tracked frames are numbered 0, 1, 2... in the order they are tracked
(``FrameResult.frame``, the *live index*; it equals ``LiveFrame.index`` for a fresh
:class:`LiveFrames`), so the offline outputs, the workbench and the constant-velocity
prediction see consecutive frames. Each :class:`LiveResult` also carries every source's own
frame number (``source_frames``, 0-based: the frame of the video file, for ground truth) and
the frames it dropped since the previous tracked frame. ``TrackState.fps`` is set to the
rate of the tracked frames (the source rate over the source frames advanced), since the
prediction's one-frame step spans that much time. ``source_fps`` is the rate of the scene
time: a camera's, or a video file's own rate even when the file is played slower.

Accounting, per source (:class:`LiveSummary`): ``produced = tracked + skipped + dropped +
unused``, where ``dropped`` are the frames the source overwrote before anyone took them,
``skipped`` the frames taken but not tracked (while initialising) and ``unused`` a frame read
after the last tracked one that nobody took (at the end of a file, the one that arrived once
another source had ended the run). Per tracked frame,
:attr:`LiveResult.dropped` counts the source frames since the previous tracked one that were
not tracked (dropped or skipped), so that the per-frame counts add up to the source's frame
numbers.

:func:`write_live_outputs` writes what ``fieldtrack track`` writes (TRC, JSON, CSV,
``tracker.toml``, :mod:`~tracker_core.tracking.outputs`) with the live columns added to
``diagnostics.csv``.
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from tracker_core.body import BodyDimensions, Pose, Skeleton
from tracker_core.errors import InputError
from tracker_core.io import write_text_atomic
from tracker_core.live.sources import LiveFrame, LiveFrames
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.initialise import InitResult, initialise
from tracker_core.tracking.locate import locate_people
from tracker_core.tracking.observe import FrameObservation, Observer
from tracker_core.tracking.outputs import OutputPaths, diagnostics_rows, write_outputs
from tracker_core.tracking.proportions import SampledFrame, frames_score
from tracker_core.tracking.start import (
    alternative_states,
    scouting_config,
    start_note,
    state_from_poses,
    travel_headings,
)
from tracker_core.tracking.tracker import FrameResult, TrackState, expected_masks, initial_state, track_step

__all__ = ["LIVE_COLUMNS", "LiveResult", "LiveSummary", "LiveTracker", "live_diagnostics",
           "tracked_rate", "write_live_outputs"]

LIVE_COLUMNS = ("dropped", "dropped_<cam>", "source_frame_<cam>", "skew_secs")
"""Columns :func:`write_live_outputs` appends to ``diagnostics.csv``: ``dropped`` (multi-view
frames not tracked since the previous row: the most over the sources), ``dropped_<cam>``
(that source's, :attr:`LiveResult.dropped`), ``source_frame_<cam>`` (the 0-based frame of
that source that was tracked) and ``skew_secs`` (spread of the sources' arrival times,
seconds)."""

_POLL_SECS = 0.1


@dataclass(frozen=True, eq=False)
class LiveResult:
    """One tracked live frame.

    Attributes
    ----------
    result : FrameResult
        ``frame`` is the live index (0-based, consecutive).
    sequences : tuple of int
        Per source (rig order), the 1-based number of the source frame tracked.
    dropped : tuple of int
        Per source, its frames since the previous tracked one (since the start for the first)
        that were not tracked: dropped by the source, or skipped while initialising.
    stamps : tuple of float
        Per source, when the frame arrived, ``time.monotonic()`` seconds.
    wait_secs : float
        Time spent waiting for this frame (the first: and for the look-ahead frame), seconds.
    busy_secs : float
        Time spent observing, initialising and tracking it, seconds.
    images : tuple of ndarray of shape (H, W, 3) and dtype uint8
        The frame's images, RGB, rig order (empty after :meth:`light`).
    observation : FrameObservation or None
        The frame's observation (None after :meth:`light`).
    """

    result: FrameResult
    sequences: tuple[int, ...]
    dropped: tuple[int, ...]
    stamps: tuple[float, ...]
    wait_secs: float
    busy_secs: float
    images: tuple[np.ndarray, ...] = ()
    observation: FrameObservation | None = None

    @property
    def index(self) -> int:
        """The live index (``result.frame``)."""
        return int(self.result.frame)

    @property
    def source_frames(self) -> tuple[int, ...]:
        """Per source, the 0-based frame tracked (a video file's frame index)."""
        return tuple(s - 1 for s in self.sequences)

    @property
    def dropped_frames(self) -> int:
        """Multi-view frames dropped before this one: the most over the sources."""
        return max(self.dropped, default=0)

    @property
    def skew_secs(self) -> float:
        """Spread of the arrival times over the sources, seconds."""
        return float(max(self.stamps) - min(self.stamps)) if self.stamps else 0.0

    def light(self) -> LiveResult:
        """This result without its images and observation (to keep many)."""
        return replace(self, images=(), observation=None)


@dataclass(frozen=True)
class LiveSummary:
    """What a live run did, per source (rig order).

    Attributes
    ----------
    names : tuple of str
    tracked : int
        Multi-view frames tracked.
    skipped : int
        Multi-view frames taken but not tracked: before everybody was in view, and the first
        of the two frames of the automatic initialisation.
    produced, dropped, unused : tuple of int
        Per source: frames read, dropped (overwritten before anyone took them), and read
        after the last tracked frame but never taken
        (``produced = tracked + skipped + dropped + unused``).
    source_fps : tuple of float
        Per source, its frame rate (a file's pace), frames per second.
    wall_secs : float
        From the start of the run to its end, seconds.
    busy_secs : float
        Spent observing, initialising and tracking, seconds.
    """

    names: tuple[str, ...]
    tracked: int
    skipped: int
    produced: tuple[int, ...]
    dropped: tuple[int, ...]
    unused: tuple[int, ...]
    source_fps: tuple[float, ...]
    wall_secs: float
    busy_secs: float

    @property
    def dropped_frames(self) -> int:
        """Multi-view frames dropped: the most over the sources."""
        return max(self.dropped, default=0)

    @property
    def tracking_fps(self) -> float:
        """Tracked frames per second of the run (what a viewer sees), frames per second."""
        return self.tracked / self.wall_secs if self.wall_secs > 0 else math.nan

    @property
    def busy_fps(self) -> float:
        """Tracked frames per second of tracking work alone (initialisation included)."""
        return self.tracked / self.busy_secs if self.busy_secs > 0 else math.nan

    def format(self) -> str:
        """E.g. ``"tracked 41 frames in 6.2 s (6.6 frames/s, busy 7.1 frames/s); dropped 139
        (cam01 139, cam02 138); sources at 30 fps"``."""
        per = ", ".join(f"{n} {d}" for n, d in zip(self.names, self.dropped))
        rates = sorted(set(round(f, 2) for f in self.source_fps))
        text = (f"tracked {self.tracked} frames in {self.wall_secs:.1f} s "
                f"({self.tracking_fps:.1f} frames/s, busy {self.busy_fps:.1f} frames/s); "
                f"dropped {self.dropped_frames} ({per}); "
                f"sources at {'/'.join(f'{r:g}' for r in rates)} fps")
        if self.skipped:
            text += f"; {self.skipped} skipped while initialising"
        return text


class LiveTracker:
    """Track live frames as they arrive (module docstring); iterate for :class:`LiveResult`.

    Parameters
    ----------
    frames : LiveFrames
        One source per rig camera, rig order (the caller opens and closes it).
    observer : Observer
        For the rig (:func:`~tracker_core.live.setup.live_observer`).
    config : TrackerConfig
    n_persons : int, keyword-only
        People to track (default 1, or the number of ``init_poses``).
    init_poses : sequence of Pose, keyword-only, optional
        Starting poses of the first frame, one per person; automatic otherwise.
    skeleton : Skeleton, keyword-only, optional
    source_fps : float, keyword-only, optional
        Rate of the sources' scene time, frames per second: a video file's own rate even when
        it is played slower (default the first source's pace).
    max_seconds : float, keyword-only, optional
        Stop after this long, seconds (default: until a source ends).
    should_stop : callable, keyword-only
        Asked before every frame and while waiting; True stops the run.
    timeout_secs : float, keyword-only
        Stop when no new frame came for this long, seconds.

    Attributes
    ----------
    bodies : tuple of BodyModel
        After the initialisation (empty before).
    init : InitResult or None
        The automatic initialisation (None with ``init_poses`` or before it ran).
    init_seconds : float
        Time the initialisation computed, seconds (waiting for the look-ahead frame left out).
    hypothesis_scores : tuple of float
        Once the starts have been compared (module docstring), the score of each (the
        chosen one's first), px; empty when there was nothing to compare.
    hypothesis : int
        Index into ``hypothesis_scores`` of the start that went on.
    """

    def __init__(self, frames: LiveFrames, observer: Observer, config: TrackerConfig, *,
                 n_persons: int | None = None, init_poses: Sequence[Pose] | None = None,
                 skeleton: Skeleton | None = None, source_fps: float | None = None,
                 max_seconds: float | None = None, should_stop: Callable[[], bool] = lambda: False,
                 timeout_secs: float = 5.0) -> None:
        from tracker_core.body import DEFAULT_SKELETON

        rig = observer.rig
        if len(frames.sources) != len(rig):
            raise InputError("live sources", None,
                             f"{len(frames.sources)} source(s) for {len(rig)} calibrated camera(s)",
                             f"one source per camera, in rig order ({', '.join(rig.names)})")
        if n_persons is None:
            n_persons = len(init_poses) if init_poses is not None else 1
        if n_persons < 1:
            raise InputError("--persons", None, f"{n_persons}", "at least 1")
        if init_poses is not None and len(init_poses) < n_persons:
            raise InputError("--init", None, f"{len(init_poses)} poses",
                             f"at least {n_persons} (one per person)")
        if max_seconds is not None and not max_seconds > 0:
            raise InputError("--seconds", None, f"{max_seconds!r}", "a duration > 0 s")
        fps = float(source_fps) if source_fps else float(frames.sources[0].fps)
        if not (math.isfinite(fps) and fps > 0):
            raise InputError("live sources", "fps", f"{fps!r}", "a frame rate > 0")
        self.frames = frames
        self.observer = observer
        self.config = config
        self.n_persons = int(n_persons)
        self.init_poses = tuple(init_poses[: self.n_persons]) if init_poses is not None else None
        self.skeleton = skeleton or DEFAULT_SKELETON
        self.source_fps = fps
        self.max_seconds = max_seconds
        self.should_stop = should_stop
        self.timeout_secs = float(timeout_secs)
        self.init: InitResult | None = None
        self.init_seconds = 0.0
        self.bodies: tuple = ()
        self.tracked = 0
        self.skipped = 0
        self.busy_secs = 0.0
        self._t_start: float | None = None
        self._t_end: float | None = None
        self._waited = 0.0  # seconds of the current frame spent waiting for the look-ahead frame
        self.hypothesis_scores: tuple[float, ...] = ()
        self.hypothesis = 0

    # ----- taking frames ----------------------------------------------------------------------
    def _out_of_time(self) -> bool:
        return (self.max_seconds is not None and self._t_start is not None
                and time.monotonic() - self._t_start >= self.max_seconds)

    def _next(self) -> LiveFrame | None:
        """The next frame, waiting in short slices so that a stop request is seen promptly."""
        waited = 0.0
        while waited < self.timeout_secs:
            if self.should_stop() or self._out_of_time():
                return None
            frame = self.frames.next(timeout=min(_POLL_SECS, self.timeout_secs - waited))
            if frame is not None:
                return frame
            if self.frames.ended:
                return None
            waited += _POLL_SECS
        return None

    def _check_sizes(self, frame: LiveFrame) -> None:
        for source, cam, image in zip(self.frames.sources, self.observer.rig, frame.images):
            h, w = image.shape[:2]
            if (w, h) != tuple(cam.size):
                raise InputError(f"live source {source.spec!r}", cam.name, f"{w}x{h} px frames",
                                 f"{cam.width}x{cam.height} px, the size of camera {cam.name!r} "
                                 "in the calibration")

    # ----- initialisation ---------------------------------------------------------------------
    def _look_ahead(self, frame: LiveFrame) -> LiveFrame | None:
        """The newest frame once every source is ``InitConfig.motion_frames`` past ``frame``
        (or has ended); None when stopped or out of frames."""
        waited = 0.0
        for source, seq in zip(self.frames.sources, frame.sequences):
            target = seq + self.config.init.motion_frames
            while not source.wait_newer(target - 1, _POLL_SECS):
                waited += _POLL_SECS
                if source.ended or self.should_stop() or self._out_of_time() or waited >= self.timeout_secs:
                    break
        return self._next()

    def _start(self, frame: LiveFrame, obs: FrameObservation
               ) -> tuple[TrackState, LiveFrame, FrameObservation] | None:
        """The state to track from, and the frame and observation it starts on; None when
        nobody can be located in ``frame`` yet.

        Automatically, the people are located in ``frame`` and, ``InitConfig.motion_frames``
        source frames later, in the newest frame (the frames between are dropped, ``frame``
        itself is skipped); the tracker initialises on that later frame with each person's
        direction of travel, like the offline tracker (a walker faces the way they go, and a
        silhouette alone hardly tells front from back).
        """
        cfg, sk, ic = self.config, self.skeleton, self.config.init
        if self.init_poses is not None:
            return (state_from_poses(sk, obs, self.init_poses, cfg, frame=0, fps=self.source_fps),
                    frame, obs)
        try:
            located = locate_people(obs.used_views, self.n_persons,
                                    min_component_fraction=ic.min_component_fraction)
        except InputError:
            return None
        headings = None
        t0 = time.perf_counter()
        later = self._look_ahead(frame) if ic.motion_frames > 0 else None
        self._waited += time.perf_counter() - t0
        if later is not None:
            self.skipped += 1      # one of the two frames is not tracked: ``frame`` if all goes well
            later_obs = self._observe(0, later, None)
            try:
                then = locate_people(later_obs.used_views, self.n_persons,
                                     hints=[p.centroid for p in located],
                                     min_component_fraction=ic.min_component_fraction)
            except InputError:     # nobody in the later frame: start on ``frame``, direction unknown
                then = None
            if then is not None:
                secs = max(1, later.sequences[0] - frame.sequences[0]) / self.source_fps
                headings = travel_headings(located, then, secs, cfg)
                frame, obs, located = later, later_obs, then
        self.init = initialise(sk, obs, self.n_persons, cfg, hints=[p.centroid for p in located],
                               heading_hints=headings)
        state = initial_state(sk, self.init.bodies, self.init.poses, frame=0, fitted=True,
                              fps=self.source_fps)
        return state, frame, obs

    # ----- front or back -----------------------------------------------------------------------
    def _rivals(self, state: TrackState) -> list[TrackState]:
        """The alternative starts to track beside ``state`` (module docstring), or none.

        They keep ``state``'s models (calibrated on the chosen start): the frames tracked
        before a switch are already out, and one model per person keeps their markers
        consistent in the outputs."""
        ic = self.config.init
        if (self.init is None or ic.hypothesis_frames < 2 or not any(self.init.alternatives)
                or (self.observer.static_masks and not self.observer.repeatable)):
            return []
        return [replace(s, bodies=state.bodies)
                for s in alternative_states(self.skeleton, state, self.init, self.source_fps)[1:]]

    def _race(self, race: dict, index: int, frame: LiveFrame, obs: FrameObservation,
              state: TrackState, result: FrameResult) -> tuple[TrackState, FrameResult]:
        """Step the rival starts of ``race`` on this frame, score every third frame, and at
        the end of the window go on with the best start; returns the state and result to
        go on with (the result's ``event`` notes the outcome)."""
        cfg = race["config"]
        samples = race["samples"]
        scored = race["frames"] % 3 == 0
        race["frames"] += 1
        rivals, rival_results = [], []
        for k, rival in enumerate(race["rivals"]):
            rival = replace(rival, fps=state.fps)
            # Each start's own static-clutter masks; without clutter the views are the same.
            seen = self._observe(index, frame, rival) if self.observer.static_masks else obs
            rival, rival_result = track_step(rival, seen, cfg)
            rivals.append(rival)
            rival_results.append(rival_result)
            if scored:
                samples[k + 1].append(frames_score(self.skeleton, rival.bodies,
                                                   [SampledFrame(seen, rival_result.poses)],
                                                   self.config))
        race["rivals"] = rivals
        if scored:
            samples[0].append(frames_score(self.skeleton, state.bodies,
                                           [SampledFrame(obs, result.poses)], self.config))
        span = frame.sequences[0] - race["start"] + 1
        if span < self.config.init.hypothesis_frames:
            return state, result
        scores = [float(np.nanmean(v)) if v and np.isfinite(v).any() else math.inf
                  for v in samples]
        best = int(np.argmin(scores))
        self.hypothesis_scores, self.hypothesis = tuple(scores), best
        race.clear()
        note = start_note(scores, best, span)
        if best > 0:
            state, theirs = rivals[best - 1], rival_results[best - 1]
            result = replace(result, poses=theirs.poses, iterations=theirs.iterations,
                             residual_px=theirs.residual_px,
                             residual_per_camera=theirs.residual_per_camera,
                             reinitialised=theirs.reinitialised, event=theirs.event)
        return state, replace(result, event="; ".join(e for e in (note, result.event) if e))

    # ----- the loop ---------------------------------------------------------------------------
    def _observe(self, index: int, frame: LiveFrame, state: TrackState | None) -> FrameObservation:
        keep = None
        if state is not None and self.observer.static_masks:
            cameras = [self.observer.rig[n] for n in self.observer.camera_names]
            keep = expected_masks(state, cameras, self.config)
        return self.observer.observe(index, frame.images, keep_masks=keep)

    def __iter__(self) -> Iterator[LiveResult]:
        self._t_start = time.monotonic()
        self._t_end = None
        try:
            yield from self._run()
        finally:
            self._t_end = time.monotonic()

    def _run(self) -> Iterator[LiveResult]:
        state: TrackState | None = None
        last_seq = (0,) * len(self.frames.sources)
        index = 0
        race: dict = {}
        while True:
            t0 = time.perf_counter()
            frame = self._next()
            if frame is None:
                if state is None and self.frames.ended and not self.skipped:
                    raise InputError("live sources", None, "ended before their first frame",
                                     "sources that deliver frames")
                return
            t1 = time.perf_counter()
            init_secs = 0.0
            self._waited = 0.0
            if state is None:
                self._check_sizes(frame)
                obs = self._observe(index, frame, None)
                started = self._start(frame, obs)
                if started is None:          # nobody in view yet: try the next frame
                    self.skipped += 1
                    self.busy_secs += time.perf_counter() - t1
                    continue
                state, frame, obs = started
                self.bodies = state.bodies
                rivals = self._rivals(state)
                if rivals:
                    race = {"rivals": rivals, "start": frame.sequences[0], "frames": 0,
                            "samples": [[] for _ in range(len(rivals) + 1)],
                            "config": scouting_config(self.config)}
                init_secs = self.init_seconds = time.perf_counter() - t1 - self._waited
            else:
                obs = self._observe(index, frame, state)
            if index > 0:  # the tracked frames' own rate, for speeds and headings
                state = replace(state, fps=self.source_fps / max(1, frame.sequences[0] - last_seq[0]))
            state, result = track_step(state, obs, self.config)
            if race:
                state, result = self._race(race, index, frame, obs, state, result)
            if init_secs:
                result = replace(result, seconds={**result.seconds,
                                                  "init": result.seconds.get("init", 0.0) + init_secs})
            busy = time.perf_counter() - t1 - self._waited
            self.busy_secs += busy
            self.tracked += 1
            dropped = tuple(s - p - 1 for s, p in zip(frame.sequences, last_seq))
            last_seq = frame.sequences
            index += 1
            yield LiveResult(result, frame.sequences, dropped, frame.stamps, t1 - t0 + self._waited,
                             busy, frame.images, obs)

    def summary(self) -> LiveSummary:
        """The counts so far (module docstring)."""
        sources = self.frames.sources
        produced = tuple(s.produced for s in sources)
        dropped = tuple(s.dropped for s in sources)
        taken = self.tracked + self.skipped
        unused = tuple(max(0, p - taken - d) for p, d in zip(produced, dropped))
        end = self._t_end if self._t_end is not None else time.monotonic()
        wall = end - self._t_start if self._t_start is not None else 0.0
        return LiveSummary(tuple(s.name for s in sources), self.tracked, self.skipped, produced,
                           dropped, unused, tuple(float(s.fps) for s in sources), wall,
                           self.busy_secs)


# ----- outputs -----------------------------------------------------------------------------

def live_diagnostics(results: Sequence[LiveResult],
                     camera_names: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a live ``diagnostics.csv``: the offline columns, then
    :data:`LIVE_COLUMNS` (as strings, no NaN)."""
    header, rows = diagnostics_rows([r.result for r in results], camera_names)
    header = (header + ["dropped"] + [f"dropped_{c}" for c in camera_names]
              + [f"source_frame_{c}" for c in camera_names] + ["skew_secs"])
    out = []
    for row, r in zip(rows, results):
        out.append(row + [str(r.dropped_frames)] + [str(d) for d in r.dropped]
                   + [str(f) for f in r.source_frames] + [f"{r.skew_secs:.6f}"])
    return header, out


def tracked_rate(results: Sequence[LiveResult], source_fps: float) -> float:
    """Mean rate of the tracked frames in source time, frames per second: the source rate
    over the mean number of source frames between two tracked ones."""
    if len(results) < 2:
        return float(source_fps)
    span = results[-1].sequences[0] - results[0].sequences[0]
    return float(source_fps) * (len(results) - 1) / span if span > 0 else float(source_fps)


def write_live_outputs(out_dir: str | Path, *, skeleton: Skeleton, dims: Sequence[BodyDimensions],
                       results: Sequence[LiveResult], source_fps: float,
                       camera_names: Sequence[str], config: TrackerConfig | None = None) -> OutputPaths:
    """Write ``fieldtrack track``'s files for a live run (module docstring).

    Parameters
    ----------
    out_dir : str or Path
    skeleton : Skeleton, keyword-only
    dims : sequence of BodyDimensions, keyword-only
        The tracked model of each person.
    results : sequence of LiveResult, keyword-only
        Every tracked frame, in order (:meth:`LiveResult.light` copies do).
    source_fps : float, keyword-only
        The sources' frame rate, frames per second. The files' frame rate is that of the
        tracked frames (:func:`tracked_rate`): their frame numbers are live indices.
    camera_names : sequence of str, keyword-only
        Rig order.
    config : TrackerConfig, keyword-only, optional
        Written as ``tracker.toml``.

    Returns
    -------
    OutputPaths
    """
    paths = write_outputs(out_dir, skeleton=skeleton, dims=dims, results=[r.result for r in results],
                          fps=tracked_rate(results, source_fps), camera_names=camera_names,
                          config=config)
    header, rows = live_diagnostics(results, camera_names)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    write_text_atomic(paths.diagnostics, buf.getvalue())
    return paths
