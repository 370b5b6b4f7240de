"""The first pose of every person: from a file, or found in the silhouettes.

From a file: :func:`poses_from_file` reads ``--init POSE.json``
(:func:`~tracker_core.body.load_poses_json`), one pose per person.

Automatically (:func:`initialise`), per frame:

1. **Locate** (:func:`~tracker_core.tracking.locate.locate_people`): triangulated silhouette
   centroids, or for several people the peaks of a floor occupancy map; and each person's
   head-top height.
2. **Candidates** (:func:`candidate_poses`): every posture of ``InitConfig.postures``
   (``"standing"``: the rest pose with the arms slightly out; ``"sitting"``: hips and knees
   flexed, hands on the knees) at every one of ``yaw_candidates`` facing directions, feet on
   the floor, its surface centroid over the located point. Without a dimensions file or a
   fixed height, the model is scaled so that its head top in that posture matches the
   measured one.
   A silhouette hardly tells front from back: when the person's direction of travel is
   known (``heading_hints``), only yaws around it are tried (:func:`candidate_yaws`).
3. **Choose** each person's candidate after ``candidate_iterations`` fit iterations (that
   person's model alone), by :func:`symmetric_score`; then calibrate the girths on it
   (:func:`~tracker_core.tracking.girths.calibrate_girths`) and choose again with them (see
   :func:`initialise` for why twice).
   Beside the choice, **alternatives** to try over the next frames
   (``InitResult.alternatives``): with no direction of travel, the chosen fit's front/back
   mirror (``InitConfig.mirror_alternative``); with one, the chosen fit with its left and
   right limbs traded (``InitConfig.swap_alternative``); and any candidate facing far from
   it that scores almost as well (``InitConfig.alternative_*``).
4. **Refine** every person together: ``girth_rounds`` rounds of girth updates and fits of
   ``refine_iterations`` iterations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from tracker_core.body import (
    BodyDimensions,
    Pose,
    Skeleton,
    forward_kinematics,
    front_back_mirror,
    sagittal_mirror_angles,
    load_dimensions,
    load_poses_json,
    rest_landmarks,
)
from tracker_core.errors import InputError
from tracker_core.fitting import BodyModel, fit_frame
from tracker_core.fitting.model_contour import project_model_mask
from tracker_core.geometry.rotation import matrix_from_rotvec
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.girths import body_model, calibrate_girths, with_girths_of
from tracker_core.tracking.locate import PersonLocation, locate_people
from tracker_core.tracking.observe import CameraView, FrameObservation

__all__ = [
    "Candidate",
    "InitResult",
    "candidate_poses",
    "candidate_yaws",
    "implied_height",
    "initialise",
    "model_dimensions",
    "plausible_postures",
    "posture_pose",
    "poses_from_file",
    "symmetric_score",
]

_REFERENCE_HEIGHT_M = 1.75


# ----- candidate poses ---------------------------------------------------------------------

def posture_pose(skeleton: Skeleton, posture: str, config: TrackerConfig) -> Pose:
    """The joint angles of a candidate posture, root at the origin facing +x.

    ``"standing"``: upright, arms out by 0.1 rad, elbows bent 0.15 rad. ``"sitting"``: hip
    flexion ``InitConfig.sitting_hip_flexion`` (positive flexion swings the thigh forward,
    the skeleton's convention), knee flexion ``sitting_knee_flexion``, the upper arms forward
    and the elbows bent so that the hands rest near the knees. ``"stride_right"`` /
    ``"stride_left"``: that hip forward by ``InitConfig.stride_hip_pitch``, the other back
    with its knee bent 0.3 rad, each arm swung half as far against its leg.
    """
    pose = Pose.rest(skeleton)
    values = {f"{s}_shoulder_roll": 0.1 for s in "rl"}
    values.update({f"{s}_elbow_flexion": 0.15 for s in "rl"})
    if posture == "sitting":
        ic = config.init
        values.update({f"{s}_hip_pitch": ic.sitting_hip_flexion for s in "rl"})
        values.update({f"{s}_knee_flexion": ic.sitting_knee_flexion for s in "rl"})
        values.update({f"{s}_shoulder_pitch": 0.55 for s in "rl"})
        values.update({f"{s}_elbow_flexion": 0.9 for s in "rl"})
    elif posture in ("stride_right", "stride_left"):
        front, back = ("r", "l") if posture == "stride_right" else ("l", "r")
        a = config.init.stride_hip_pitch
        values.update({f"{front}_hip_pitch": a, f"{back}_hip_pitch": -a, f"{back}_knee_flexion": 0.3,
                       f"{front}_shoulder_pitch": -0.5 * a, f"{back}_shoulder_pitch": 0.5 * a})
    elif posture != "standing":
        raise InputError("init.postures", None, f"unknown posture {posture!r}",
                         "'standing' or 'sitting'")
    return pose.with_angles(skeleton, **values).clipped(skeleton)


def _lowest_and_top(skeleton: Skeleton, dims: BodyDimensions, pose: Pose) -> tuple[float, float]:
    """(lowest foot point z, head top z) of ``pose``, metres."""
    kin = forward_kinematics(skeleton, dims, pose)
    marks = rest_landmarks(dims)
    origins = {name: marks[name] for name in ("r_heel", "r_toe", "l_heel", "l_toe", "head_top")}
    heads = skeleton.link_index("head")
    head = kin.world_from_link[heads]
    top = head[:3, :3] @ (marks["head_top"] - marks["neck"]) + head[:3, 3]
    lows = []
    for side in "rl":
        foot = kin.world_from_link[skeleton.link_index(f"{side}_foot")]
        for name in (f"{side}_heel", f"{side}_toe"):
            lows.append(foot[:3, :3] @ (origins[name] - marks[f"{side}_ankle"]) + foot[:3, 3])
    return float(min(p[2] for p in lows)), float(top[2])


def _surface_centroid(model: BodyModel, skeleton: Skeleton, pose: Pose) -> np.ndarray:
    kin = forward_kinematics(skeleton, model.dims, pose)
    v = model.mesh.vertices(kin)
    f = model.mesh.faces
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return (tri.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()


def model_dimensions(skeleton: Skeleton, pose: Pose, head_top_z: float,
                     config: TrackerConfig) -> BodyDimensions:
    """The model's dimensions from ``config.body``, or scaled to a measured head height.

    Parameters
    ----------
    skeleton : Skeleton
    pose : Pose
        The posture the person is in (only its angles matter).
    head_top_z : float
        Measured height of the head top above the floor, metres (NaN: unknown, use
        :data:`_REFERENCE_HEIGHT_M`).
    config : TrackerConfig
        ``body.dimensions_file`` first, then ``body.height_m``, then the measurement,
        clamped to ``[min_height_m, max_height_m]``.
    """
    bc = config.body
    if bc.dimensions_file:
        return load_dimensions(bc.dimensions_file)
    if bc.height_m > 0:
        return BodyDimensions.from_height(bc.height_m)
    ref = BodyDimensions.from_height(_REFERENCE_HEIGHT_M)
    if not np.isfinite(head_top_z):
        return ref
    low, top = _lowest_and_top(skeleton, ref, pose.with_root(position=(0.0, 0.0, 0.0),
                                                             rotvec=(0.0, 0.0, 0.0)))
    height = _REFERENCE_HEIGHT_M * head_top_z / (top - low)
    return BodyDimensions.from_height(float(np.clip(height, bc.min_height_m, bc.max_height_m)))


def implied_height(skeleton: Skeleton, posture: str, head_top_z: float,
                   config: TrackerConfig) -> float:
    """Stature (metres) of a person in ``posture`` whose head top is at ``head_top_z``."""
    ref = BodyDimensions.from_height(_REFERENCE_HEIGHT_M)
    low, top = _lowest_and_top(skeleton, ref, posture_pose(skeleton, posture, config))
    return _REFERENCE_HEIGHT_M * head_top_z / (top - low)


def plausible_postures(skeleton: Skeleton, head_top_z: float,
                       config: TrackerConfig) -> tuple[str, ...]:
    """The postures of ``InitConfig.postures`` the measured head height allows.

    A posture is plausible when the stature it implies (:func:`implied_height`) lies within
    ``[min_height_m, max_height_m]``, or within 15 % of the model's stature when that is
    fixed (``body.height_m`` or a dimensions file). A head top at 1.75 m rules sitting out
    (it would take a 2.3 m person); one at 1.3 m rules standing out. When the head height is
    unknown, or no posture passes, all are tried.
    """
    postures = config.init.postures
    if not np.isfinite(head_top_z):
        return postures
    bc = config.body
    fixed = None
    if bc.dimensions_file:
        fixed = load_dimensions(bc.dimensions_file).height
    elif bc.height_m > 0:
        fixed = bc.height_m
    keep = []
    for posture in postures:
        h = implied_height(skeleton, posture, head_top_z, config)
        ok = (abs(h - fixed) <= 0.15 * fixed) if fixed else (bc.min_height_m <= h <= bc.max_height_m)
        if ok:
            keep.append(posture)
    return tuple(keep) or postures


@dataclass(frozen=True, eq=False)
class Candidate:
    """One candidate start of one person."""

    posture: str
    yaw: float
    model: BodyModel
    pose: Pose


def candidate_yaws(config: TrackerConfig, heading: float | None = None) -> tuple[float, ...]:
    """Facing directions to try, radians about +z from +x.

    ``yaw_candidates`` evenly spaced over the full turn; with a known direction of travel
    ``heading``, that direction and ``motion_spread_rad`` either side of it (a walker faces
    the way they go, and a silhouette alone hardly tells front from back).
    """
    if heading is not None:
        d = config.init.motion_spread_rad
        return (float(heading), float(heading) - d, float(heading) + d)
    n = config.init.yaw_candidates
    return tuple(2.0 * math.pi * k / n for k in range(n))


def candidate_poses(skeleton: Skeleton, location: PersonLocation, config: TrackerConfig, *,
                    models: dict | None = None, heading: float | None = None) -> list[Candidate]:
    """Every plausible posture at every candidate yaw, feet on the floor, over the location.

    Parameters
    ----------
    skeleton : Skeleton
    location : PersonLocation
    config : TrackerConfig
    models : dict, keyword-only, optional
        Posture -> BodyModel to use (e.g. the tracked person's own); built from
        ``config.body`` and the measured head height otherwise.
    heading : float, keyword-only, optional
        Direction of travel, radians (see :func:`candidate_yaws`).

    Returns
    -------
    list of Candidate
        Postures of :func:`plausible_postures` times :func:`candidate_yaws`; each pose's
        surface centroid is over ``location.centroid`` and its lowest foot point on the floor.
    """
    out = []
    yaws = candidate_yaws(config, heading)
    for posture in plausible_postures(skeleton, location.head_top_z, config):
        base = posture_pose(skeleton, posture, config)
        model = (models or {}).get(posture) or body_model(
            skeleton, model_dimensions(skeleton, base, location.head_top_z, config))
        low, _ = _lowest_and_top(skeleton, model.dims, base)
        for yaw in yaws:
            pose = base.with_root(position=(0.0, 0.0, -low), rotvec=(0.0, 0.0, yaw))
            offset = _surface_centroid(model, skeleton, pose) - pose.root_position
            root = np.array([location.centroid[0] - offset[0], location.centroid[1] - offset[1], -low])
            out.append(Candidate(posture, yaw, model, pose.with_root(position=root)))
    return out


# ----- choosing ----------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class InitResult:
    """Outcome of :func:`initialise`.

    Attributes
    ----------
    poses : tuple of Pose, one per person
    bodies : tuple of BodyModel, one per person
    residual_px : float
        Mean residual of the refined fit, px.
    postures : tuple of str
        Chosen posture per person.
    yaws : tuple of float
        Chosen candidate yaw per person, radians.
    locations : tuple of PersonLocation
    candidate_scores : tuple of tuple of float
        Per person, the :func:`symmetric_score` of every candidate (order of
        :func:`candidate_poses`), px, from the last ranking.
    iterations : int
        Fit iterations spent in all (every candidate, every calibration round).
    alternatives : tuple of tuple of (Pose, BodyModel)
        Per person, other starts to race the chosen one against: first the chosen fit's
        front/back mirror or, with a direction of travel, its left-for-right swap
        (``InitConfig.mirror_alternative``, ``swap_alternative``), then those that matched
        almost as well (``InitConfig.alternative_*``: facing far from the chosen one,
        scoring within ``alternative_margin`` of it), best first; each its short fit and its
        model; empty when none.
    """

    poses: tuple[Pose, ...]
    bodies: tuple[BodyModel, ...]
    residual_px: float
    postures: tuple[str, ...]
    yaws: tuple[float, ...]
    locations: tuple[PersonLocation, ...]
    candidate_scores: tuple[tuple[float, ...], ...]
    iterations: int = 0
    alternatives: tuple[tuple[tuple[Pose, BodyModel], ...], ...] = ()


def symmetric_score(skeleton: Skeleton, body: BodyModel, pose: Pose,
                    views: Sequence[CameraView], forward_px: float, *,
                    max_distance_px: float = 40.0) -> float:
    """How badly one person's model matches the silhouettes: the mean of both chamfer terms, px.

    ``forward_px`` is the fit's residual (model contour -> nearest image contour); the
    backward term is the mean distance from the image contour pixels to the model's outline,
    over the silhouette components the model overlaps (so other people's far away outlines
    do not count). The fit's residual alone cannot tell a model that is too thin, lying
    inside a silhouette, from a good one; the backward term sees the parts of the silhouette
    the model leaves out.
    """
    kin = forward_kinematics(skeleton, body.dims, pose)
    posed = [body.topology.pose(kin)]
    terms = []
    for v in views:
        if not v.used or v.contour is None:
            continue
        mask = project_model_mask(v.camera, posed)
        if not mask.any():
            continue
        m8 = mask.view(np.uint8)
        outline = mask & ~cv2.erode(m8, np.ones((3, 3), np.uint8)).view(bool)
        dist = cv2.distanceTransform((~outline).view(np.uint8), cv2.DIST_L2, 3)
        _, labels = cv2.connectedComponents(v.silhouette.view(np.uint8), connectivity=8)
        touched = np.unique(labels[mask & v.silhouette])
        touched = touched[touched > 0]
        pixels = v.contour.contour_mask & np.isin(labels, touched)
        if pixels.any():
            terms.append(float(np.minimum(dist[pixels], max_distance_px).mean()))
    backward = float(np.mean(terms)) if terms else max_distance_px
    return 0.5 * (float(forward_px) + backward)


def _rank(skeleton: Skeleton, cands: Sequence[Candidate], views, observations,
          config: TrackerConfig) -> tuple[int, list, list[float]]:
    """Short fits of every candidate; the index of the best by :func:`symmetric_score`, the
    fits and their scores."""
    short = replace(config.fit, max_iterations=config.init.candidate_iterations)
    fits = [fit_frame(skeleton, (c.model,), observations, (c.pose,), short) for c in cands]
    scores = [symmetric_score(skeleton, c.model, f.poses[0], views, f.residual_px,
                              max_distance_px=config.fit.max_distance_px)
              for c, f in zip(cands, fits)]
    scores = [sc if np.isfinite(sc) else math.inf for sc in scores]
    return int(np.argmin(scores)), fits, scores


def initialise(skeleton: Skeleton, observation: FrameObservation, n_persons: int,
               config: TrackerConfig, *, bodies: Sequence[BodyModel] | None = None,
               hints: Sequence[np.ndarray] | None = None,
               heading_hints: Sequence[float | None] | None = None,
               with_alternatives: bool = True) -> InitResult:
    """Find every person's pose in one frame (module docstring).

    With models to estimate (no ``bodies``, no dimensions file, ``girth_rounds > 0``) the
    candidates are ranked twice by :func:`symmetric_score`: first with standard girths, then,
    after calibrating the girths on the best of them (:func:`calibrate_girths`), again with
    those girths. A model much thinner than the person lies inside the silhouette at almost
    any yaw: the fit residual alone cannot rank it, the backward term (the silhouette the
    model leaves out) can, and with the right girths both discriminate much better. With the
    models given, one ranking.

    Parameters
    ----------
    skeleton : Skeleton
    observation : FrameObservation
    n_persons : int
    config : TrackerConfig
    bodies : sequence of BodyModel, keyword-only, optional
        Keep these models (re-initialising a track); else they are made from ``config.body``.
    hints : sequence of ndarray (3,), keyword-only, optional
        Expected positions, one per person, to keep the persons' order.
    heading_hints : sequence of float or None, keyword-only, optional
        Direction of travel per person (radians about +z from +x), or None where unknown.
    with_alternatives : bool, keyword-only
        Find ``InitResult.alternatives`` (False: leave them empty and skip the mirror's fit;
        a re-initialisation mid-track has no frames ahead to compare them on).

    Returns
    -------
    InitResult
    """
    views = observation.used_views
    observations = observation.observations()
    locations = locate_people(views, n_persons, hints=hints,
                              min_component_fraction=config.init.min_component_fraction)
    calibrate = (bodies is None and config.body.girth_rounds > 0
                 and not config.body.dimensions_file)
    chosen_poses, chosen_models, postures, yaws, all_scores = [], [], [], [], []
    standard = []  # per person, the chosen posture's uncalibrated dimensions
    alternatives = []
    spent = 0
    for p, loc in enumerate(locations):
        models = None
        if bodies is not None:
            models = {posture: bodies[p] for posture in config.init.postures}
        hint = None if heading_hints is None else heading_hints[p]
        cands = candidate_poses(skeleton, loc, config, models=models, heading=hint)
        best, fits, scores = _rank(skeleton, cands, views, observations, config)
        spent += sum(f.iterations for f in fits)
        if calibrate:
            before = cands[best].model.dims
            standard.append(before)
            calibrated = calibrate_girths(skeleton, (cands[best].model,), observations,
                                          fits[best].poses, config)
            spent += calibrated.iterations
            models_after = calibrated.bodies
            after = models_after[0].dims
            recal = {}
            for c in cands:
                if c.posture not in recal:
                    recal[c.posture] = (models_after[0] if c.model.dims is before else
                                        body_model(skeleton, with_girths_of(c.model.dims, before, after)))
            cands = [Candidate(c.posture, c.yaw, recal[c.posture], c.pose) for c in cands]
            best, fits, scores = _rank(skeleton, cands, views, observations, config)
            spent += sum(f.iterations for f in fits)
        first = None  # the chosen fit's front/back mirror or its left-for-right swap
        ic = config.init
        if (with_alternatives and ic.max_alternatives
                and (ic.mirror_alternative if hint is None else ic.swap_alternative)):
            short = replace(config.fit, max_iterations=ic.candidate_iterations)
            chosen = fits[best].poses[0]
            flipped = (front_back_mirror(skeleton, chosen) if hint is None else
                       Pose(chosen.root_position, chosen.root_rotvec,
                            sagittal_mirror_angles(skeleton, chosen.angles)))
            fit = fit_frame(skeleton, (cands[best].model,), observations, (flipped,), short)
            spent += fit.iterations
            first = (fit.poses[0], cands[best].model)
        alternatives.append(_alternatives(fits, cands, scores, best, config, first=first)
                            if with_alternatives else ())
        chosen_poses.append(fits[best].poses[0])
        chosen_models.append(cands[best].model)
        postures.append(cands[best].posture)
        yaws.append(cands[best].yaw)
        all_scores.append(tuple(scores))
    poses, models = tuple(chosen_poses), tuple(chosen_models)
    if calibrate:
        # Bound this calibration against standard girths (on the chosen models' lengths),
        # not against the first calibration's result: the bounds would compound.
        standard = [with_girths_of(m.dims, m.dims, s) for m, s in zip(models, standard)]
        models, poses, residual, used = calibrate_girths(skeleton, models, observations, poses,
                                                         config, references=standard)
        spent += used
    else:
        final = fit_frame(skeleton, models, observations, poses,
                          replace(config.fit, max_iterations=max(1, config.init.refine_iterations)))
        poses, residual = tuple(final.poses), float(final.residual_px)
        spent += final.iterations
    return InitResult(poses, models, residual, tuple(postures), tuple(yaws),
                      tuple(locations), tuple(all_scores), spent, tuple(alternatives))


def _facing(pose: Pose) -> float:
    """Yaw of the pelvis's forward axis about the vertical, radians."""
    forward = matrix_from_rotvec(pose.root_rotvec)[:2, 0]
    return math.atan2(forward[1], forward[0])


def _alternatives(fits, cands, scores, best: int, config: TrackerConfig, *,
                  first: tuple[Pose, BodyModel] | None = None
                  ) -> tuple[tuple[Pose, BodyModel], ...]:
    """The starts kept besides ``best``: ``first`` (the chosen fit's front/back mirror,
    ``InitConfig.mirror_alternative``, or its left-for-right swap, ``swap_alternative``)
    first when given, then the candidates of ``InitConfig.alternative_*``, best first."""
    ic = config.init
    if ic.max_alternatives == 0 or not math.isfinite(scores[best]):
        return ()
    chosen = _facing(fits[best].poses[0])
    out: list[tuple[Pose, BodyModel]] = []
    facings = [chosen]
    if first is not None:
        out.append(first)
        facings.append(_facing(first[0]))
        if len(out) == ic.max_alternatives:
            return tuple(out)
    for i in sorted(range(len(scores)), key=lambda k: scores[k]):
        if i == best or not scores[i] <= scores[best] * (1.0 + ic.alternative_margin):
            continue
        pose = fits[i].poses[0]
        yaw = _facing(pose)
        turned = [abs((yaw - f + math.pi) % (2 * math.pi) - math.pi) for f in facings]
        if min(turned) < math.radians(ic.alternative_min_turn_deg):
            continue
        out.append((pose, cands[i].model))
        facings.append(yaw)
        if len(out) == ic.max_alternatives:
            break
    return tuple(out)


def poses_from_file(path: str | Path, skeleton: Skeleton, n_persons: int | None = None) -> list[Pose]:
    """Initial poses from ``--init POSE.json``, one per person.

    Raises
    ------
    InputError
        The file is malformed (naming the person and key), or it holds fewer poses than
        ``n_persons``.
    """
    poses = load_poses_json(path, skeleton)
    if n_persons is not None and len(poses) < n_persons:
        raise InputError(path, "persons", f"{len(poses)} poses",
                         f"at least {n_persons} (one per tracked person)")
    return poses[:n_persons] if n_persons is not None else poses
