"""Segment lengths of the body model matched to several frames of silhouettes.

Standard proportions scaled by stature (:meth:`~tracker_core.body.BodyDimensions.from_height`)
are an average person's; a real one's arms, torso, neck or hips can be 15-40% off (the CMU
subject of ``fieldtrack bench accuracy``: forearms 0.83, neck 1.44 and hips 0.83 times the
standard ones), and a model whose arm is 5 cm too long puts the elbow and the wrist wrong in
every frame whatever the fit does.

Lengths are observable only through the outline of a moving body, so they are calibrated on
a few frames at once (:func:`calibrate_lengths`): a coordinate search over the length groups
of :data:`LENGTH_GROUPS`, each a factor on some :class:`~tracker_core.body.BodyDimensions`
fields. A candidate factor is judged by refitting every sampled frame from its current poses
with the candidate model and summing the persons' :func:`symmetric_score` (model outline to
image contour and back: a limb too short leaves silhouette unexplained, one too long sticks
out of it). Girths (:mod:`~tracker_core.tracking.girths`) are matched afterwards, on the
model with its calibrated lengths.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple, Sequence

import numpy as np

from tracker_core.body import FIELD_NAMES, BodyDimensions, Pose, Skeleton
from tracker_core.errors import BodyModelError, InputError
from tracker_core.fitting import BodyModel, fit_frame, fit_iteration
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.girths import body_model
from tracker_core.tracking.initialise import symmetric_score
from tracker_core.tracking.observe import FrameObservation

__all__ = ["LENGTH_GROUPS", "LengthCalibration", "SampledFrame", "calibrate_lengths",
           "frames_score", "scaled_lengths"]

LENGTH_GROUPS: dict[str, tuple[str, ...]] = {
    "thighs": ("thigh_length",),
    "shanks": ("shank_length",),
    "torso": ("torso_length", "lumbar_height", "shoulder_drop"),
    "shoulders": ("shoulder_width",),
}
"""Length group -> the :class:`~tracker_core.body.BodyDimensions` fields it scales together.

Both arms (and both legs) share their factors: a person is close to symmetric, and one side
is often hidden. The hip width is left out: the silhouettes of clothed legs pull it in
whatever it is (the benchmark's wave, standard hips, was calibrated to 0.86 of them). The split of an arm between upper arm and forearm, and the hands, are left
at standard proportions: in a walk the silhouettes' score does not change with them beyond
its noise (CMU walk, 5 frames: 2.49 to 2.54 px over factors 0.75 to 1.2). The torso
scales with the heights inside it (the spine joint and the shoulders keep their places along
it) and hands what it loses or gains to the neck (:data:`_NECK_TAKES_UP`): the head stays
where the silhouettes put it and the shoulders move, which a coordinate search over the
torso and the neck apart could only find by crossing a ridge."""

_NECK_TAKES_UP = ("torso",)
"""Groups whose change of ``torso_length`` the neck takes up, so that torso + neck stays."""


@dataclass(frozen=True)
class SampledFrame:
    """One frame the lengths are calibrated on: its observation and the tracked poses."""

    observation: FrameObservation
    poses: tuple[Pose, ...]


class LengthCalibration(NamedTuple):
    """What :func:`calibrate_lengths` returns."""

    bodies: tuple[BodyModel, ...]
    poses: tuple[tuple[Pose, ...], ...]
    """Per sampled frame, the poses refitted with ``bodies``."""
    score_px: float
    """Mean over the frames of the persons' summed :func:`symmetric_score`, px, at the end."""
    start_score_px: float
    """The same with the starting models."""
    factors: tuple[dict[str, float], ...]
    """Per person, group -> factor against the starting model."""
    evaluations: int
    """Candidate models scored (each a refit of every sampled frame)."""


def scaled_lengths(dims: BodyDimensions, factors: dict[str, float]) -> BodyDimensions:
    """``dims`` with every group of ``factors`` (:data:`LENGTH_GROUPS`) scaled by its factor.

    Factors compose in :data:`LENGTH_GROUPS` order.

    Raises
    ------
    BodyModelError
        The result is no body (a neck of length <= 0, the torso's heights outside it).
    InputError
        A group of ``factors`` is not one of :data:`LENGTH_GROUPS`.
    """
    unknown = sorted(set(factors) - set(LENGTH_GROUPS))
    if unknown:
        raise InputError("scaled_lengths", "factors", f"unknown groups {unknown}",
                         f"groups among {', '.join(LENGTH_GROUPS)}")
    values = {f: getattr(dims, f) for f in FIELD_NAMES}
    for group, names in LENGTH_GROUPS.items():
        factor = factors.get(group, 1.0)
        torso = values["torso_length"]
        for n in names:
            values[n] = values[n] * factor
        if group in _NECK_TAKES_UP:
            values["neck_length"] += torso - values["torso_length"]
    return BodyDimensions(**values)


def _per_person_forward(skeleton: Skeleton, bodies, observations, poses, config) -> list[float]:
    """Each person's mean ``|T|`` over their kept model contour points, px (NaN: none)."""
    # Only the contour and its forces are read: no backward matches are needed.
    rec = fit_iteration(skeleton, tuple(bodies), tuple(observations), tuple(poses),
                        replace(config.fit, backward_weight=0.0))
    sums = np.zeros(len(bodies))
    counts = np.zeros(len(bodies))
    for cam in rec.cameras:
        if cam is None:
            continue
        keep = cam.forces.kept
        person = cam.contour.person[keep]
        np.add.at(sums, person, np.abs(cam.forces.T[keep]))
        np.add.at(counts, person, 1)
    return [float(s / c) if c else float("nan") for s, c in zip(sums, counts)]


def frames_score(skeleton: Skeleton, bodies: Sequence[BodyModel],
                 frames: Sequence[SampledFrame], config: TrackerConfig) -> float:
    """How badly ``bodies`` at the frames' own poses match their silhouettes: the mean over
    the frames of the persons' summed :func:`symmetric_score`, px (NaN without frames)."""
    frames = [f for f in frames if f.observation.used_views]
    if not frames:
        return float("nan")
    return _score_frames(skeleton, tuple(bodies), frames, [f.poses for f in frames], config, 0)[0]


def _score_frames(skeleton: Skeleton, bodies: tuple[BodyModel, ...],
                  frames: Sequence[SampledFrame], starts: Sequence[tuple[Pose, ...]],
                  config: TrackerConfig, iterations: int) -> tuple[float, list[tuple[Pose, ...]]]:
    """Refit every frame from ``starts`` with ``bodies`` (``iterations`` 0: score the starts
    as they are); (mean summed score px, the poses)."""
    fit_cfg = replace(config.fit, max_iterations=max(1, iterations))
    total, fitted = 0.0, []
    for frame, start in zip(frames, starts):
        obs = frame.observation.observations()
        poses = tuple(start)
        if iterations > 0:
            poses = tuple(fit_frame(skeleton, bodies, obs, poses, fit_cfg).poses)
        forward = _per_person_forward(skeleton, bodies, obs, poses, config)
        views = frame.observation.used_views
        for body, pose, fwd in zip(bodies, poses, forward):
            if not np.isfinite(fwd):
                fwd = config.fit.max_distance_px
            total += symmetric_score(skeleton, body, pose, views, fwd,
                                     max_distance_px=config.fit.max_distance_px)
        fitted.append(poses)
    return total / max(len(frames), 1), fitted


def calibrate_lengths(skeleton: Skeleton, bodies: Sequence[BodyModel],
                      frames: Sequence[SampledFrame], config: TrackerConfig) -> LengthCalibration:
    """Coordinate search over :data:`LENGTH_GROUPS` per person (module docstring).

    Round ``r`` of ``body.length_steps`` tries every group of every person at factor
    ``1 +- step`` times its current one (kept within ``[body.min_length_factor,
    body.max_length_factor]`` of the starting model) and takes a change when it lowers the
    score by more than ``body.length_min_gain`` of it; each candidate refits every frame with
    ``body.length_fit_iterations`` iterations at most.

    Parameters
    ----------
    skeleton : Skeleton
    bodies : sequence of BodyModel, one per person
        The starting models (girths are left as they are).
    frames : sequence of SampledFrame
        Frames with at least one used view, and the tracked poses on each.
    config : TrackerConfig

    Returns
    -------
    LengthCalibration
    """
    bc = config.body
    bodies = tuple(bodies)
    frames = [f for f in frames if f.observation.used_views]
    if not frames:
        return LengthCalibration(bodies, (), float("nan"), float("nan"),
                                 tuple({} for _ in bodies), 0)
    starts = [tuple(f.poses) for f in frames]
    iters = bc.length_fit_iterations
    score, poses = _score_frames(skeleton, bodies, frames, starts, config, iters)
    start_score = score
    references = [b.dims for b in bodies]
    factors = [dict.fromkeys(LENGTH_GROUPS, 1.0) for _ in bodies]
    evaluations = 1
    for step in bc.length_steps:
        for p in range(len(bodies)):
            for group in LENGTH_GROUPS:
                best = None
                for sign in (1.0, -1.0):
                    trial = dict(factors[p])
                    trial[group] = float(np.clip(factors[p][group] * (1.0 + sign * step),
                                                 bc.min_length_factor, bc.max_length_factor))
                    if trial[group] == factors[p][group]:
                        continue
                    try:
                        candidate = body_model(skeleton, scaled_lengths(references[p], trial))
                    except BodyModelError:
                        continue  # e.g. the torso's heights no longer fit inside it
                    trial_bodies = bodies[:p] + (candidate,) + bodies[p + 1:]
                    s, fitted = _score_frames(skeleton, trial_bodies, frames, poses, config, iters)
                    evaluations += 1
                    if s < score * (1.0 - bc.length_min_gain) and (best is None or s < best[0]):
                        best = (s, trial, trial_bodies, fitted)
                    if best is not None and sign > 0:
                        break  # growing helped: no need to try shrinking
                if best is not None:
                    score, factors[p], bodies, poses = best
    return LengthCalibration(bodies, tuple(poses), float(score), float(start_score),
                             tuple(factors), evaluations)
