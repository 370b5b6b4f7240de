"""A whole recording tracked offline: :class:`RecordingTracker`.

It observes every frame in order and runs :func:`~tracker_core.tracking.tracker.track_step`
on it; before the first frame it starts the track (:mod:`~tracker_core.tracking.start`):
from given poses, or automatically with the direction of travel looked up a few frames
ahead, the alternative starts tracked over the first frames and the best kept, and the
segment lengths calibrated over the first second.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Callable, Iterator, Sequence

import numpy as np

from tracker_core.body import Pose, Skeleton
from tracker_core.errors import InputError
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.initialise import initialise
from tracker_core.tracking.locate import locate_people
from tracker_core.tracking.observe import FrameObservation, Observer, sample_indices
from tracker_core.tracking.proportions import (
    LengthCalibration,
    SampledFrame,
    calibrate_lengths,
    frames_score,
)
from tracker_core.tracking.start import (
    alternative_states,
    hypotheses_apply,
    length_calibration_applies,
    recording_travel_headings,
    scouting_config,
    start_note,
    state_from_poses,
)
from tracker_core.tracking.tracker import FrameResult, TrackState, expected_masks, initial_state, track_step

__all__ = ["RecordingTracker"]


class RecordingTracker:
    """Track a whole recording (or frames ``[start, stop)`` of it), frame by frame.

    Construction builds the :class:`~tracker_core.tracking.observe.Observer` (plates,
    adaptive models, static clutter) and initialises every person on frame ``start``, from
    ``init_poses`` or automatically; iterating yields one :class:`FrameResult` per frame.

    Parameters
    ----------
    recording : Recording
    config : TrackerConfig
    start, stop : int, keyword-only
        Frame range, 0-based, ``stop`` exclusive (None: to the end).
    n_persons : int, keyword-only, optional
        People to track; default the recording's ``persons`` (or the number of init poses).
    init_poses : sequence of Pose, keyword-only, optional
        Starting poses (``--init POSE.json``), one per person; automatic otherwise.
    on_frame : callable, keyword-only, optional
        Per-frame hook ``on_frame(result, observation, images)`` (e.g. a Rerun sink), called
        before each result is yielded, with ``result.records`` filled (the fit's iterations)
        and ``images`` the frame's RGB images in rig order. The yielded results drop the
        records again (memory stays bounded); the track is the same with or without a hook,
        and without one nothing is recorded.

    Attributes
    ----------
    bodies : tuple of BodyModel
    init : InitResult or None
        The automatic initialisation (None with ``init_poses``).
    camera_names : tuple of str
        Every camera of the rig.
    on_frame : callable or None
        The hook; may be set after construction (it is read before every frame).
    """

    def __init__(self, recording, config: TrackerConfig, *, start: int = 0, stop: int | None = None,
                 n_persons: int | None = None, init_poses: Sequence[Pose] | None = None,
                 skeleton: Skeleton | None = None,
                 on_frame: Callable[[FrameResult, FrameObservation, Sequence[np.ndarray]], None]
                 | None = None) -> None:
        from tracker_core.body import DEFAULT_SKELETON

        self.recording = recording
        self.config = config
        self.on_frame = on_frame
        self.skeleton = skeleton or DEFAULT_SKELETON
        n = recording.n_frames
        stop = n if stop is None else int(stop)
        if not (0 <= start < stop <= n):
            raise InputError("--frames", None, f"{start}:{stop}",
                             f"A:B with 0 <= A < B <= {n} (the recording has {n} frames)")
        self.start, self.stop = int(start), stop
        if n_persons is None:
            n_persons = len(init_poses) if init_poses is not None else max(1, recording.persons)
        if n_persons < 1:
            raise InputError("--persons", None, f"{n_persons}", "at least 1")
        self.n_persons = int(n_persons)
        self.camera_names = recording.rig.names
        self.observer = Observer.for_recording(recording, config)
        t0 = time.perf_counter()
        images = recording.frames.frame(self.start)
        first = self.observer.observe(self.start, images)
        self.init = None
        if init_poses is not None:
            if len(init_poses) < self.n_persons:
                raise InputError("--init", None, f"{len(init_poses)} poses",
                                 f"at least {self.n_persons} (one per person)")
            poses = tuple(init_poses[: self.n_persons])
            self.state = state_from_poses(self.skeleton, first, poses, config, frame=self.start,
                                          fps=recording.fps)
        else:
            located = locate_people(first.used_views, self.n_persons,
                                    min_component_fraction=config.init.min_component_fraction)
            headings = recording_travel_headings(self.skeleton, self.observer, recording,
                                                 self.start, self.stop, located, config)
            hints = [p.centroid for p in located]
            self.init = initialise(self.skeleton, first, self.n_persons, config,
                                   hints=hints, heading_hints=headings)
            self.state = initial_state(self.skeleton, self.init.bodies, self.init.poses,
                                       frame=self.start, fitted=True, fps=recording.fps)
        self.lengths: LengthCalibration | None = None
        self.hypothesis_scores: tuple[float, ...] = ()
        """Per start tried over the first frames (the chosen first frame's, then each
        alternative's; ``InitConfig.hypothesis_frames``), the score they ended with, px."""
        self.hypothesis: int = 0
        """Index into ``hypothesis_scores`` of the start tracked (0: the first frame's choice)."""
        sampled = None
        if self.init is not None and hypotheses_apply(config, self.observer, self.init,
                                                      self.stop - self.start):
            sampled = self._choose_start()
        if length_calibration_applies(config, self.observer, self.stop - self.start):
            self._calibrate_lengths(sampled)
        self.init_seconds = time.perf_counter() - t0
        self.bodies = self.state.bodies

    @property
    def start_note(self) -> str:
        """What the start-up decided beyond the first frame, for the first frame's
        ``event``: the start kept among the alternatives, and the calibrated lengths."""
        parts = []
        if len(self.hypothesis_scores) > 1:
            parts.append(start_note(self.hypothesis_scores, self.hypothesis,
                                    self.config.init.hypothesis_frames))
        if self.lengths is not None:
            changed = [f"{g} {f:.2f}" for fs in self.lengths.factors for g, f in fs.items()
                       if abs(f - 1.0) > 1e-9]
            parts.append("lengths: " + (", ".join(changed) if changed else "standard")
                         + f" (score {self.lengths.start_score_px:.2f} -> "
                           f"{self.lengths.score_px:.2f} px)")
        return "; ".join(parts)

    def _scout(self, state: TrackState, span: int, picks,
               config: TrackerConfig | None = None) -> list[SampledFrame]:
        """Track frames ``[start, span)`` from ``state`` with ``config`` (default the
        tracker's); nothing is kept but the frames in ``picks``, with their observations and
        poses."""
        rec, observer = self.recording, self.observer
        cfg = self.config if config is None else config
        cameras = [rec.rig[n] for n in observer.camera_names]
        sampled = []
        for i in range(self.start, span):
            keep = expected_masks(state, cameras, cfg) if observer.static_masks else None
            obs = observer.observe(i, rec.frames.frame(i), keep_masks=keep)
            state, result = track_step(state, obs, cfg)
            if i in picks:
                sampled.append(SampledFrame(obs, tuple(result.poses)))
        return sampled

    def _picks(self, span: int, count: int) -> set[int]:
        return {int(i) for i in sample_indices(self.start, span, count)} | {self.start}

    def _choose_start(self) -> list[SampledFrame]:
        """Track the first frame's choice and every alternative start
        (``InitResult.alternatives``) over ``init.hypothesis_frames`` frames; keep the one
        whose sampled frames match the silhouettes best (:func:`frames_score`). Returns the
        kept start's sampled frames: those scored and those the length calibration samples
        (:meth:`_length_picks`), so that it calibrates on the frames it would have tracked
        itself, whichever start is kept.

        The starts are tracked without re-detection (:func:`scouting_config`).
        """
        cfg = self.config
        scout = scouting_config(cfg)
        span = min(self.stop, self.start + cfg.init.hypothesis_frames)
        scored = self._picks(span, max(3, cfg.body.length_frames))
        states = alternative_states(self.skeleton, self.state, self.init, self.recording.fps)
        picks = scored | self._length_picks()
        runs = [self._scout(s, span, picks, scout) for s in states]
        scores = [frames_score(self.skeleton, s.bodies,
                               [f for f in run if f.observation.frame in scored], cfg)
                  for s, run in zip(states, runs)]
        scores = [sc if math.isfinite(sc) else math.inf for sc in scores]
        best = int(np.argmin(scores))
        self.hypothesis_scores, self.hypothesis = tuple(float(x) for x in scores), best
        self.state = states[best]
        return runs[best]

    def _length_picks(self) -> set[int]:
        """The frames the length calibration samples (``body.length_*``)."""
        bc = self.config.body
        return self._picks(min(self.stop, self.start + bc.length_span_frames), bc.length_frames)

    def _calibrate_lengths(self, sampled: list[SampledFrame] | None = None) -> None:
        """Track the first ``body.length_span_frames`` frames with the starting models
        (or take ``sampled``, already tracked), calibrate the segment lengths on
        ``body.length_frames`` of them
        (:func:`~tracker_core.tracking.proportions.calibrate_lengths`), and restart the track
        on the first frame with the calibrated models (their girths are those calibrated at
        the initialisation)."""
        bc = self.config.body
        span = min(self.stop, self.start + bc.length_span_frames)
        picks = self._length_picks()
        if sampled is not None:  # the start race's frames, when its span covered these
            sampled = [f for f in sampled if f.observation.frame in picks]
            if {f.observation.frame for f in sampled} != picks:
                sampled = None
        if sampled is None:
            sampled = self._scout(self.state, span, picks)
        if not sampled or sampled[0].observation.frame != self.start \
                or not sampled[0].observation.used_views:
            return
        cal = calibrate_lengths(self.skeleton, self.state.bodies, sampled, self.config)
        self.lengths = cal
        self.state = initial_state(self.skeleton, cal.bodies, cal.poses[0], frame=self.start,
                                   fitted=True, fps=self.recording.fps)

    def __len__(self) -> int:
        return self.stop - self.start

    def __iter__(self) -> Iterator[FrameResult]:
        rec, observer, cfg = self.recording, self.observer, self.config
        cameras = [rec.rig[n] for n in observer.camera_names]
        first = True
        for i in range(self.start, self.stop):
            t0 = time.perf_counter()
            images = rec.frames.frame(i)
            decode = time.perf_counter() - t0
            keep = expected_masks(self.state, cameras, cfg) if observer.static_masks else None
            obs = observer.observe(i, images, decode_secs=decode, keep_masks=keep)
            hook = self.on_frame
            self.state, result = track_step(self.state, obs, cfg, record=hook is not None)
            if first:
                note = self.start_note
                event = "; ".join(e for e in (note, result.event) if e)
                result = replace(result, event=event, seconds={
                    **result.seconds, "init": result.seconds.get("init", 0.0) + self.init_seconds})
                first = False
            if hook is not None:
                hook(result, obs, images)
                result = replace(result, records=())
            yield result
