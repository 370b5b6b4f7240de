"""The frame loop: predict, fit, detect divergence, re-initialise (method step 7 and beyond).

:func:`track_step` is one frame, a pure function of the state and the frame's observation:

1. **Predict** every person's pose from the last two (:func:`predict_pose`, constant
   velocity: the root moves and turns, and every angle changes, as much as in the last frame).
2. **Fit** the frame from the prediction (:func:`~tracker_core.fitting.fit_frame`), with
   every camera that sees somebody; a frame no camera sees keeps the prediction.
3. **Check** the fit (:func:`divergence_reason`): a pose with NaN, a marker through the floor
   (below ``DivergenceConfig.floor_z_m``), or a residual jump (more than
   ``residual_jump_factor`` times the running median of the accepted residuals and more than
   ``min_residual_px``).
4. On divergence **re-initialise** (:func:`~tracker_core.tracking.initialise.initialise`)
   with the persons' models and last good positions, and say so in the result
   (``reinitialised``, ``event``). The residual history restarts, so a person whose residual
   is legitimately higher now is not re-initialised every frame.
5. Otherwise, when the model leaves part of a silhouette unexplained (an arm raised faster
   than the fit followed), **search arm postures** (:mod:`~tracker_core.tracking.recover`).
6. A slow failure does not jump: when the recent residuals stay above
   ``DivergenceConfig.redetect_factor`` times the track's baseline (its first residuals
   after each start), **search afresh** (:func:`redetect`: every facing and posture, at most
   every ``redetect_every_frames``) and take the fresh poses when they match the silhouettes
   clearly better. A person initialised facing backwards while standing is turned round
   once they sit down (``fieldtrack bench accuracy``, the sitting clip's first variant on 4
   cameras: 310 mm before, 124 mm with it, about 80 mm once turned round at frame 33).

:class:`Tracker` is the thin stateful wrapper the command line and the workbench use; a test
runs both side by side and checks they agree.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence

import numpy as np

from tracker_core.body import Pose, Skeleton, forward_kinematics
from tracker_core.errors import BodyModelError, InputError
from tracker_core.fitting import BodyModel, IterationRecord, fit_frame, measure_residual
from tracker_core.fitting.model_contour import project_model_mask
from tracker_core.geometry.camera import Camera
from tracker_core.geometry.rotation import matrix_from_rotvec, rotvec_from_matrix
from tracker_core.tracking.config import DivergenceConfig, PredictionConfig, TrackerConfig
from tracker_core.tracking.initialise import initialise, symmetric_score
from tracker_core.tracking.observe import FrameObservation
from tracker_core.tracking.recover import recover_limbs

__all__ = [
    "FrameResult",
    "TrackState",
    "Tracker",
    "divergence_reason",
    "anchor_masks",
    "expected_masks",
    "redetect",
    "predicted_poses",
    "initial_state",
    "predict_pose",
    "predict_poses",
    "track_step",
]


def predict_pose(previous: Pose | None, current: Pose, skeleton: Skeleton,
                 config: PredictionConfig = PredictionConfig()) -> Pose:
    """Constant-velocity prediction of the next frame's pose (pure).

    With ``k = config.damping``: ``t' = t + k (t - t_prev)``; ``R' = exp(k log(R R_prev^T)) R``
    (the last frame's turn applied again, world frame); ``q' = q + k (q - q_prev)`` clipped to
    the joint limits.

    Parameters
    ----------
    previous : Pose or None
        The pose one frame before ``current``; None (or ``method="none"``) returns ``current``.
    current : Pose
    skeleton : Skeleton
    config : PredictionConfig

    Returns
    -------
    Pose
    """
    if previous is None or config.method == "none":
        return current
    k = float(config.damping)
    position = current.root_position + k * (current.root_position - previous.root_position)
    r_cur = matrix_from_rotvec(current.root_rotvec)
    turn = rotvec_from_matrix(r_cur @ matrix_from_rotvec(previous.root_rotvec).T)
    rotation = rotvec_from_matrix(matrix_from_rotvec(k * turn) @ r_cur)
    angles = np.clip(current.angles + k * (current.angles - previous.angles),
                     skeleton.lower, skeleton.upper)
    return Pose(position, rotation, angles)


def predict_poses(previous: Sequence[Pose] | None, current: Sequence[Pose], skeleton: Skeleton,
                  config: PredictionConfig = PredictionConfig()) -> tuple[Pose, ...]:
    """:func:`predict_pose` for every person."""
    if previous is None:
        return tuple(current)
    return tuple(predict_pose(a, b, skeleton, config) for a, b in zip(previous, current))


@dataclass(frozen=True, eq=False)
class TrackState:
    """What the tracker carries from one frame to the next.

    Attributes
    ----------
    skeleton : Skeleton
    bodies : tuple of BodyModel, one per person
    poses : tuple of Pose
        The latest estimate (after a frame) or the initial poses (before the first).
    previous : tuple of Pose or None
        The estimate one frame before ``poses`` (for the velocity); None right after an
        initialisation.
    residuals : tuple of float
        Residuals of the last accepted frames, px, oldest first (at most
        ``DivergenceConfig.window_frames``).
    frame : int
        Index of the frame ``poses`` belong to (-1: not yet tracked).
    fitted : bool
        Whether ``poses`` were fitted to frame ``frame`` already (True after
        :func:`~tracker_core.tracking.initialise.initialise` on that frame).
    fps : float
        Frame rate, frames per second (turns frame-to-frame motion into speed).
    anchor : mapping of str to ndarray (H, W) bool, or None
        Camera -> the static pixels (static clutter, :mod:`~tracker_core.tracking.observe`)
        that showed their usual look inside the first tracked frame's fitted model; None
        until a frame has been tracked. :func:`expected_masks` hands it to the observer:
        such a pixel is the person's whenever it shows that look again (feet planted for
        the whole clip, a person who keeps still), however far the model strays later;
        every other static pixel showing it is clutter (the chair behind the first frame's
        legs too).
    baseline_px : float
        Median residual of the first ``DivergenceConfig.window_frames`` accepted frames
        since the track (re)started, px; NaN until then.
    last_redetect : int
        Frame of the last search of :func:`redetect` (a large negative number: none yet).
    """

    skeleton: Skeleton
    bodies: tuple[BodyModel, ...]
    poses: tuple[Pose, ...]
    previous: tuple[Pose, ...] | None = None
    residuals: tuple[float, ...] = ()
    frame: int = -1
    fitted: bool = False
    fps: float = 30.0
    anchor: Mapping[str, np.ndarray] | None = None
    baseline_px: float = math.nan
    last_redetect: int = -(10 ** 9)

    @property
    def n_persons(self) -> int:
        return len(self.bodies)


def initial_state(skeleton: Skeleton, bodies: Sequence[BodyModel], poses: Sequence[Pose], *,
                  frame: int = -1, fitted: bool = False, fps: float = 30.0) -> TrackState:
    """A state to start tracking from (``poses`` are the first frame's starting poses)."""
    bodies, poses = tuple(bodies), tuple(poses)
    if not bodies or len(bodies) != len(poses):
        raise InputError("initial_state", "poses", f"{len(poses)} poses for {len(bodies)} bodies",
                         "one pose per body, at least one")
    if not (math.isfinite(fps) and fps > 0):
        raise InputError("initial_state", "fps", f"{fps!r}", "a frame rate > 0")
    return TrackState(skeleton, bodies, poses, None, (), frame, fitted, float(fps))


@dataclass(frozen=True, eq=False)
class FrameResult:
    """One tracked frame.

    Attributes
    ----------
    frame : int
        0-based index in the recording.
    poses : tuple of Pose, one per person
    iterations : int
        Fit iterations (those of the re-initialisation's refinement when re-initialised).
    residual_px : float
        Mean ``|T|`` at the model contour over the used cameras, px; NaN when no camera saw
        anybody.
    residual_per_camera : mapping of str to float
        Per used camera, px.
    cameras_used : tuple of str
    reinitialised : bool
    event : str
        Why the frame is special (divergence reason, "no camera sees anybody"); empty if not.
    seconds : mapping of str to float
        Per stage (observation stages, ``"fit"``, ``"init"``), seconds.
    records : tuple of IterationRecord
        The fit's iterations (``FitResult.records``) when :func:`track_step` was asked for
        them (``record=True``), else empty. Of a re-initialised frame: the rejected fit's.
        Left out of comparisons and the repr.
    """

    frame: int
    poses: tuple[Pose, ...]
    iterations: int
    residual_px: float
    residual_per_camera: Mapping[str, float]
    cameras_used: tuple[str, ...]
    reinitialised: bool = False
    event: str = ""
    seconds: Mapping[str, float] = field(default_factory=dict)
    records: tuple[IterationRecord, ...] = field(default=(), compare=False, repr=False)


def predicted_poses(state: TrackState, config: TrackerConfig) -> tuple[Pose, ...]:
    """Where :func:`track_step` starts the fit of the frame after ``state`` (pure)."""
    if state.fitted or state.previous is None:
        return state.poses  # fitted to this very frame already, or no velocity known
    return predict_poses(state.previous, state.poses, state.skeleton, config.prediction)


def expected_masks(state: TrackState, cameras: Sequence[Camera],
                   config: TrackerConfig) -> dict[str, np.ndarray]:
    """Camera name -> where the tracked people's static pixels are known to be, (H, W) bool.

    The observer keeps the static-clutter pixels inside these masks (the ``keep_masks`` of
    :meth:`~tracker_core.tracking.observe.Observer.observe`): the state's ``anchor`` once a
    frame has been tracked; before that (the frame after the initialisation), the
    projection of the predicted model(s).
    """
    if state.anchor is not None:
        return {c.name: state.anchor[c.name] for c in cameras if c.name in state.anchor}
    return anchor_masks(state.skeleton, state.bodies, predicted_poses(state, config), cameras)


def anchor_masks(skeleton: Skeleton, bodies: Sequence[BodyModel], poses: Sequence[Pose],
                 cameras: Sequence[Camera]) -> dict[str, np.ndarray]:
    """Camera name -> projection of ``poses`` (every person), (H, W) bool: given the first
    tracked frame's fitted poses, a track's ``TrackState.anchor``."""
    kins = [forward_kinematics(skeleton, b.dims, p) for b, p in zip(bodies, poses)]
    posed = [b.topology.pose(k) for b, k in zip(bodies, kins)]
    return {cam.name: project_model_mask(cam, posed) for cam in cameras}


def _marker_heights(state: TrackState, poses: Sequence[Pose]) -> list[float]:
    return [float(forward_kinematics(state.skeleton, b.dims, p).markers[:, 2].min())
            for b, p in zip(state.bodies, poses)]


def divergence_reason(residual_px: float, lowest_marker_z: Sequence[float],
                      history: Sequence[float], config: DivergenceConfig) -> str:
    """Why a fit counts as lost, or ``""`` when it does not (pure).

    Parameters
    ----------
    residual_px : float
        The frame's fit residual, px.
    lowest_marker_z : sequence of float
        Per person, the height of the lowest marker, metres (NaN for a broken pose).
    history : sequence of float
        Residuals of the recent accepted frames, px.
    config : DivergenceConfig

    Returns
    -------
    str
        E.g. ``"person 1 below the floor (marker at z = -0.21 m)"``.
    """
    if not config.enabled:
        return ""
    for p, z in enumerate(lowest_marker_z):
        if not math.isfinite(z):
            return f"person {p + 1} pose is not finite"
        if z < config.floor_z_m:
            return f"person {p + 1} below the floor (marker at z = {z:.2f} m)"
    if not math.isfinite(residual_px):
        return "residual is not finite"
    if len(history) >= config.min_history_frames:
        median = float(np.median(history))
        if residual_px > config.residual_jump_factor * median and residual_px > config.min_residual_px:
            return (f"residual jump ({residual_px:.1f} px > {config.residual_jump_factor:g} x "
                    f"running median {median:.1f} px)")
    return ""


def _heading_hints(state: TrackState, config: TrackerConfig) -> list[float | None] | None:
    """Direction of travel per person from the last frame's root motion, where fast enough."""
    if state.previous is None:
        return None
    out: list[float | None] = []
    for a, b in zip(state.previous, state.poses):
        d = (b.root_position - a.root_position)[:2]
        fast = float(np.linalg.norm(d)) * state.fps >= config.init.motion_min_speed_m_s
        out.append(math.atan2(d[1], d[0]) if fast else None)
    return out


def track_step(state: TrackState, observation: FrameObservation, config: TrackerConfig, *,
               record: bool = False) -> tuple[TrackState, FrameResult]:
    """Track one frame (module docstring); pure: the same inputs give the same outputs (but
    for the measured ``seconds``).

    Parameters
    ----------
    state : TrackState
        After the previous frame (or :func:`initial_state`).
    observation : FrameObservation
        This frame's views.
    config : TrackerConfig
    record : bool, keyword-only
        Keep the fit's iterations in ``FrameResult.records`` (for a diagnostics sink); the
        track itself is the same either way.

    Returns
    -------
    state : TrackState
        For the next frame.
    result : FrameResult
    """
    seconds = dict(observation.seconds)
    seconds.setdefault("fit", 0.0)
    seconds.setdefault("init", 0.0)
    skeleton = state.skeleton
    obs = observation.observations()
    names = observation.cameras_used
    predicted = predicted_poses(state, config)
    if not obs:
        result = FrameResult(observation.frame, predicted, 0, math.nan, {}, (), False,
                             "no camera sees anybody", seconds)
        # Coast on the prediction once, with zero velocity afterwards.
        new = replace(state, poses=predicted, previous=predicted, frame=observation.frame,
                      fitted=False)
        return new, result
    t0 = time.perf_counter()
    try:
        fit = fit_frame(skeleton, state.bodies, obs, predicted, config.fit, record=record)
    except BodyModelError as exc:  # a step produced NaN or infinite angles: Pose refuses them
        fit, broken = None, str(exc)
    seconds["fit"] = time.perf_counter() - t0
    if fit is None:
        poses, residual, per_camera, iterations = predicted, math.nan, {}, 0
        records: tuple[IterationRecord, ...] = ()
        reason = f"the fit broke down ({broken})"
    else:
        records = tuple(fit.records)
        poses = tuple(fit.poses)
        residual = float(fit.residual_px)
        per_camera = {n: float(r) for n, r, c in zip(names, fit.residual_per_camera,
                                                      fit.points_per_camera) if c > 0}
        iterations = int(fit.iterations)
        reason = divergence_reason(residual, _marker_heights(state, poses), state.residuals,
                                   config.divergence)
    if reason:
        t1 = time.perf_counter()
        good = state.poses
        init = initialise(skeleton, observation, state.n_persons, config, bodies=state.bodies,
                          hints=[p.root_position for p in good],
                          heading_hints=_heading_hints(state, config), with_alternatives=False)
        seconds["init"] = time.perf_counter() - t1
        poses = init.poses
        residual, per_camera = _measure(state, observation, poses, config)
        iterations += init.iterations
        result = FrameResult(observation.frame, poses, iterations, residual, per_camera,
                             names, True, f"re-initialised: {reason}", seconds, records)
        new = replace(state, poses=poses, previous=None, residuals=(), frame=observation.frame,
                      fitted=False, baseline_px=math.nan)
        return new, result
    t1 = time.perf_counter()
    recovered, event = recover_limbs(skeleton, state.bodies, poses, observation, config)
    if event:
        poses = recovered
        residual, per_camera = _measure(state, observation, poses, config)
        iterations += config.recovery.refit_iterations
    seconds["fit"] += time.perf_counter() - t1
    dc = config.divergence
    history = (*state.residuals, residual)[-dc.window_frames:]
    baseline, last_redetect = state.baseline_px, state.last_redetect
    if math.isnan(baseline) and len(history) == dc.window_frames:
        baseline = float(np.median(history))
    recent = history[-dc.min_history_frames:]
    redetected = False
    if (dc.enabled and dc.redetect_factor > 0 and math.isfinite(baseline)
            and len(recent) == dc.min_history_frames
            and float(np.median(recent)) > dc.redetect_factor * baseline
            and observation.frame - last_redetect >= dc.redetect_every_frames):
        t1 = time.perf_counter()
        last_redetect = observation.frame
        fresh = redetect(state, observation, poses, residual, config)
        seconds["init"] += time.perf_counter() - t1
        if fresh is not None:
            init, ours, theirs = fresh
            poses = init.poses
            residual, per_camera = _measure(state, observation, poses, config)
            iterations += init.iterations
            event = (f"re-detected: the track matched the silhouettes {ours:.1f} px, a fresh "
                     f"search {theirs:.1f} px")
            history, baseline, redetected = (residual,), math.nan, True
    result = FrameResult(observation.frame, poses, iterations, residual, per_camera, names,
                         False, event, seconds, records)
    consecutive = state.frame >= 0 and state.frame == observation.frame - 1
    anchor = state.anchor
    if anchor is None:
        anchor = anchor_masks(skeleton, state.bodies, poses, [v.camera for v in observation.views])
        for view in observation.views:
            # Only static pixels that showed their usual look under the model are the
            # person's for good; the chair behind the first frame's legs is not.
            if view.looks_static is not None and view.name in anchor:
                anchor[view.name] &= view.looks_static
    new = replace(state, poses=poses,
                  previous=state.poses if consecutive and not redetected else None,
                  residuals=history, frame=observation.frame, fitted=False, anchor=anchor,
                  baseline_px=baseline, last_redetect=last_redetect)
    return new, result


def redetect(state: TrackState, observation: FrameObservation, poses: Sequence[Pose],
             residual_px: float, config: TrackerConfig):
    """Find every person afresh and say whether that beats the track (pure).

    The search is the initialisation's (:func:`~tracker_core.tracking.initialise.initialise`)
    with the track's models and positions but no direction of travel, so every facing and
    posture is tried: a person initialised facing backwards (a silhouette hardly tells front
    from back until they sit down) is turned round once the silhouettes can tell.

    Returns
    -------
    (InitResult, float, float) or None
        The fresh result with the track's and its :func:`symmetric_score` (summed over the
        persons, px) when the fresh one is below ``DivergenceConfig.redetect_gain`` times
        the track's; None otherwise (also when the search finds nobody).
    """
    views = observation.used_views
    try:
        init = initialise(state.skeleton, observation, state.n_persons, config,
                          bodies=state.bodies, hints=[p.root_position for p in poses],
                          with_alternatives=False)
    except InputError:  # nobody to be found in this frame's silhouettes: keep the track
        return None
    md = config.fit.max_distance_px

    def score(candidate: Sequence[Pose], forward: float) -> float:
        return sum(symmetric_score(state.skeleton, b, p, views, forward, max_distance_px=md)
                   for b, p in zip(state.bodies, candidate))

    ours, theirs = score(poses, residual_px), score(init.poses, init.residual_px)
    if math.isfinite(theirs) and theirs < config.divergence.redetect_gain * ours:
        return init, ours, theirs
    return None


def _measure(state: TrackState, observation: FrameObservation, poses: Sequence[Pose],
             config: TrackerConfig) -> tuple[float, dict[str, float]]:
    residual, per_cam, counts = measure_residual(state.skeleton, state.bodies,
                                                 observation.observations(), poses, config.fit)
    names = observation.cameras_used
    return float(residual), {n: float(r) for n, r, c in zip(names, per_cam, counts) if c > 0}


class Tracker:
    """Stateful wrapper of :func:`track_step` for the command line and the workbench.

    Parameters
    ----------
    state : TrackState
        The starting state (:func:`initial_state`).
    config : TrackerConfig

    Examples
    --------
    >>> tracker = Tracker(initial_state(skeleton, bodies, poses), config)  # doctest: +SKIP
    >>> result = tracker.step(observer.observe(i, images))                 # doctest: +SKIP
    """

    def __init__(self, state: TrackState, config: TrackerConfig) -> None:
        self.state = state
        self.config = config
        self.results: list[FrameResult] = []

    @property
    def poses(self) -> tuple[Pose, ...]:
        """The latest estimate per person."""
        return self.state.poses

    def step(self, observation: FrameObservation, *, record: bool = False) -> FrameResult:
        """Track one frame, keep the result and return it.

        With ``record=True`` the returned result carries the fit's iterations (``records``);
        the one kept in ``results`` does not, so a long track's memory stays bounded.
        """
        self.state, result = track_step(self.state, observation, self.config, record=record)
        self.results.append(replace(result, records=()) if result.records else result)
        return result
