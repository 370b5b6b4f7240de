"""How a track starts: given poses or the automatic initialisation, rival starts, headings.

Shared by the offline :class:`~tracker_core.tracking.recording_tracker.RecordingTracker` and
the live :class:`~tracker_core.live.track.LiveTracker`:

- :func:`state_from_poses` (``--init POSE.json``: the models sized from the silhouettes and
  their girths calibrated) and :func:`travel_headings` (a walker's direction of travel, from
  two located frames, for the initialisation's candidate yaws);
- the alternative starts of an initialisation (the front/back mirror among them) tracked
  against the chosen one: :func:`alternative_states`, tracked with :func:`scouting_config`,
  and what the first frame's ``event`` says of them (:func:`start_note`);
- when the offline tracker compares starts and calibrates segment lengths
  (:func:`hypotheses_apply`, :func:`length_calibration_applies`).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

import numpy as np

from tracker_core.body import Pose, Skeleton
from tracker_core.errors import InputError
from tracker_core.fitting import BodyModel
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.girths import body_model, calibrate_girths
from tracker_core.tracking.initialise import model_dimensions
from tracker_core.tracking.locate import locate_people
from tracker_core.tracking.observe import FrameObservation, Observer
from tracker_core.tracking.tracker import TrackState, initial_state

__all__ = ["alternative_states", "file_body", "hypotheses_apply", "length_calibration_applies",
           "recording_travel_headings", "scouting_config", "start_note", "state_from_poses",
           "travel_headings"]


def hypotheses_apply(config: TrackerConfig, observer: Observer, init, n_frames: int) -> bool:
    """Whether :class:`RecordingTracker` tries the alternative starts of ``init`` (an
    :class:`~tracker_core.tracking.initialise.InitResult`) over the first frames: any
    alternative, ``init.hypothesis_frames`` > 0, frames that can be observed twice, at
    least two frames."""
    return (config.init.hypothesis_frames > 0 and any(init.alternatives)
            and observer.repeatable and min(n_frames, config.init.hypothesis_frames) >= 2)


def length_calibration_applies(config: TrackerConfig, observer: Observer, n_frames: int) -> bool:
    """Whether :class:`RecordingTracker` calibrates segment lengths (``BodyConfig.length_*``):
    asked for, no dimensions file, at least ``length_min_cameras`` cameras, frames that can
    be observed twice, and at least two frames to sample."""
    bc = config.body
    return (bc.length_frames > 0 and not bc.dimensions_file and observer.repeatable
            and len(observer.camera_names) >= bc.length_min_cameras
            and min(n_frames, bc.length_span_frames) >= 2)


def alternative_states(skeleton: Skeleton, state: TrackState, init, fps: float) -> list[TrackState]:
    """The chosen start ``state`` then one state per alternative of ``init`` (an
    :class:`~tracker_core.tracking.initialise.InitResult`): that person's alternative pose
    and model, every other person as chosen."""
    states = [state]
    base_bodies, base_poses = state.bodies, state.poses
    for p, options in enumerate(init.alternatives):
        for pose, model in options:
            bodies = base_bodies[:p] + (model,) + base_bodies[p + 1:]
            poses = base_poses[:p] + (pose,) + base_poses[p + 1:]
            states.append(initial_state(skeleton, bodies, poses, fps=fps))
    return states


def scouting_config(config: TrackerConfig) -> TrackerConfig:
    """``config`` without re-detection, for tracking rival starts against each other: a
    start facing the wrong way would be turned round part way and then score as well as the
    right one over the frames after (the sitting clip's third rendering did)."""
    return replace(config, divergence=replace(config.divergence, redetect_factor=0.0))


def start_note(scores: Sequence[float], kept: int, frames: int) -> str:
    """What ``FrameResult.event`` says of the starts compared (``scores`` px, the chosen
    start's first) and the one ``kept``."""
    which = "the first frame's choice" if kept == 0 else f"alternative {kept}"
    return (f"start: {which} kept over {frames} frames (scores "
            + ", ".join(f"{s:.2f}" for s in scores) + " px)")


def travel_headings(first: Sequence, then: Sequence, seconds: float,
                    config: TrackerConfig) -> list[float | None]:
    """Direction of travel (yaw, radians) of each person located in ``first`` and, ``seconds``
    later, in ``then`` (``PersonLocation`` each); None for a person slower than
    ``init.motion_min_speed_m_s``."""
    out: list[float | None] = []
    for a, b in zip(first, then):
        d = (b.centroid - a.centroid)[:2]
        speed = float(np.linalg.norm(d)) / seconds
        out.append(math.atan2(d[1], d[0]) if speed >= config.init.motion_min_speed_m_s else None)
    return out


def file_body(skeleton: Skeleton, observation: FrameObservation, pose: Pose,
              config: TrackerConfig) -> BodyModel:
    """The model of a person whose pose is given (``--init POSE.json``): sized from their
    silhouettes' head top when the config gives neither a dimensions file nor a height."""
    head = math.nan
    if not config.body.dimensions_file and config.body.height_m == 0:
        try:
            located = locate_people(observation.used_views, 1, hints=[pose.root_position],
                                    min_component_fraction=config.init.min_component_fraction)
            head = located[0].head_top_z
        except InputError:
            pass
    return body_model(skeleton, model_dimensions(skeleton, pose, head, config))


def state_from_poses(skeleton: Skeleton, observation: FrameObservation, poses: Sequence[Pose],
                     config: TrackerConfig, *, frame: int, fps: float) -> TrackState:
    """The state to track from given poses on ``frame``: bodies sized by :func:`file_body`
    and, when the config asks for it, girths calibrated (the poses then fitted to ``frame``)."""
    poses = tuple(poses)
    bodies = tuple(file_body(skeleton, observation, pose, config) for pose in poses)
    if config.body.girth_rounds > 0 and not config.body.dimensions_file and observation.used_views:
        bodies, poses, _, _ = calibrate_girths(skeleton, bodies, observation.observations(),
                                               poses, config)
        return initial_state(skeleton, bodies, poses, frame=frame, fitted=True, fps=fps)
    return initial_state(skeleton, bodies, poses, fps=fps)


def recording_travel_headings(skeleton: Skeleton, observer: Observer, recording, start: int,
                              stop: int, first: Sequence,
                              config: TrackerConfig) -> list[float | None] | None:
    """Direction of travel of each located person over the first ``motion_frames`` frames."""
    ic = config.init
    later = min(start + ic.motion_frames, stop - 1)
    if ic.motion_frames <= 0 or later <= start:
        return None
    obs = observer.observe(later, recording.frames.frame(later))
    try:
        then = locate_people(obs.used_views, len(first), hints=[f.centroid for f in first],
                             min_component_fraction=ic.min_component_fraction)
    except InputError:
        return None
    return travel_headings(first, then, (later - start) / recording.fps, config)
