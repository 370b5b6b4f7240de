"""Girths of the body model matched to the silhouettes (clothes make people look thicker).

The model's proportions are standard ones scaled by stature; real (and synthetic) people
wear clothes, so their torso, arms and legs look thicker than the model's. Girth groups
(:data:`GIRTH_GROUPS`) are calibrated from the signed distance field at the model contour
(:func:`girth_offsets`), alternating with fits (:func:`calibrate_girths`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple, Sequence

import numpy as np

from tracker_core.body import FIELD_NAMES, BodyDimensions, Pose, Skeleton
from tracker_core.fitting import BodyModel, fit_frame, fit_iteration
from tracker_core.geometry.rotation import matrix_from_rotvec
from tracker_core.tracking.config import TrackerConfig

__all__ = ["GIRTH_GROUPS", "Calibrated", "body_model", "calibrate_girths", "girth_offsets", "scaled_girths",
           "with_girths_of"]


def body_model(skeleton: Skeleton, dims: BodyDimensions) -> BodyModel:
    """The fit's model of a person of ``dims`` (its surface mesh built once)."""
    return BodyModel.build(skeleton, dims)


GIRTH_GROUPS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "torso_width": (("pelvis", "chest"), ("chest_width", "waist_width", "pelvis_width")),
    "torso_depth": (("pelvis", "chest"), ("chest_depth", "waist_depth", "pelvis_depth")),
    "arms": (("r_upper_arm", "r_forearm", "l_upper_arm", "l_forearm"),
             ("upper_arm_radius", "forearm_radius", "wrist_radius")),
    "legs": (("r_thigh", "r_shank", "l_thigh", "l_shank"),
             ("thigh_radius", "knee_radius", "shank_radius", "ankle_radius")),
}
"""Girth group -> (links whose contour measures it, BodyDimensions fields it scales).

The torso's breadth and depth are separate groups (a person can be slimmer than the model
seen from the front and deeper seen from the side): a torso contour point counts for the
breadth when it is observed along the body's left-right axis (its back-projected field
direction closer to y than to x), else for the depth."""

_TORSO_AXIS = {"torso_width": 1, "torso_depth": 0}
"""Torso group -> the body axis (x forward, y left) its contour points are observed along."""

_SLOT_REACH_M = 0.25
"""How far out along a contour point's outward normal the model's own outline is looked for,
metres at the point's depth (:func:`_faces_own_model`)."""

_MIN_SAMPLES = 20
"""Fewest contour points that measure a girth group."""

_HALF = {"chest_width", "chest_depth", "waist_width", "waist_depth", "pelvis_width", "pelvis_depth"}


def _group_radius(dims: BodyDimensions, names: tuple[str, ...]) -> float:
    """Mean half-breadth of a group's surfaces, metres."""
    return float(np.mean([getattr(dims, n) * (0.5 if n in _HALF else 1.0) for n in names]))


def girth_offsets(skeleton: Skeleton, bodies: Sequence[BodyModel], observations: Sequence,
                  poses: Sequence[Pose], config: TrackerConfig) -> list[dict[str, float]]:
    """How much thicker each person's limbs and torso look than the model, metres.

    Per person and girth group (:data:`GIRTH_GROUPS`), the median over every camera's kept
    contour points of that group's links of ``-T * depth / f``: a model contour point inside
    the silhouette (``T < 0``) says the surface is that far further out. Pose errors move one
    side of a limb in and the other out, so they largely cancel in the median; a girth error
    moves both sides the same way.

    A point whose outward normal runs into the person's own projected model within
    ``_SLOT_REACH_M`` (the torso edge between a hanging arm and the body, the inner edge of a
    leg) does not measure its surface: clothes close such slots in the image (a sleeve
    touching the shirt, trouser legs touching), so the silhouette's edge beyond them belongs
    to the arm or the other leg. Counting those points made the torso as wide as torso and
    arms together (1.6 to 1.8 times the clothed actor's breadth).

    Returns
    -------
    list (P) of dict of str to float
        Group -> offset in metres (absent when the group has fewer than 20 points).
    """
    # Only the contour and its forces are read: no backward matches are needed.
    rec = fit_iteration(skeleton, tuple(bodies), tuple(observations), tuple(poses),
                        replace(config.fit, backward_weight=0.0))
    link_group: dict[int, list[str]] = {}
    for group, (links, _) in GIRTH_GROUPS.items():
        for name in links:
            link_group.setdefault(skeleton.link_index(name), []).append(group)
    samples: list[dict[str, list[np.ndarray]]] = [{g: [] for g in GIRTH_GROUPS} for _ in bodies]
    body_axes = [matrix_from_rotvec(p.root_rotvec) for p in poses]  # columns: x, y, z of the body
    for obs, cam in zip(observations, rec.cameras):
        if cam is None:
            continue
        keep = cam.forces.kept
        metres = -cam.forces.T[keep] * cam.contour.depth[keep] / obs.camera.fx
        links, persons = cam.contour.link[keep], cam.contour.person[keep]
        seen_along = cam.forces.direction_3d[keep]
        open_side = ~_faces_own_model(cam.contour, keep, obs.camera.fx)
        for link, groups in link_group.items():
            sel = links == link
            for p in range(len(bodies)):
                both = sel & (persons == p)
                if not both.any():
                    continue
                for group in groups:
                    pick = both
                    if group in _TORSO_AXIS:
                        both = both & open_side
                        along = np.abs(seen_along[both] @ body_axes[p])  # (n, 3): |x|, |y|, |z|
                        mine = along.argmax(axis=1) == _TORSO_AXIS[group]
                        pick = np.flatnonzero(both)[mine]
                    samples[p][group].append(metres[pick])
    out = []
    for per, body in zip(samples, bodies):
        offsets = {}
        for group, chunks in per.items():
            values = np.concatenate(chunks) if chunks else np.zeros(0)
            if values.size >= _MIN_SAMPLES:
                offsets[group] = float(np.median(values))
        if "torso_width" not in offsets and "torso_depth" in offsets:
            # breadth unseen (arms beside the torso in every view): clothes thicken the
            # torso alike both ways, so it takes the depth's factor
            r_w = _group_radius(body.dims, GIRTH_GROUPS["torso_width"][1])
            r_d = _group_radius(body.dims, GIRTH_GROUPS["torso_depth"][1])
            offsets["torso_width"] = offsets["torso_depth"] * r_w / r_d
        out.append(offsets)
    return out


def _faces_own_model(contour, keep: np.ndarray, fx: float) -> np.ndarray:
    """(M,) bool over the kept points: the outward normal meets the point's own person's
    projected model within ``_SLOT_REACH_M`` (sampled every pixel from 2 px out)."""
    pixels, normal = contour.pixels[keep], contour.normal_2d[keep]
    person, depth = contour.person[keep], contour.depth[keep]
    masks = contour.person_masks
    h, w = masks.shape[1:]
    reach = np.clip(_SLOT_REACH_M * fx / np.maximum(depth, 1e-6), 2.0, 200.0)  # px
    steps = np.arange(2.0, float(reach.max()) + 1.0) if len(reach) else np.zeros(0)
    if not len(steps):
        return np.zeros(len(pixels), dtype=bool)
    at = pixels[:, None, :] + steps[None, :, None] * normal[:, None, :]  # (M, S, 2)
    u = np.rint(at[..., 0]).astype(np.intp)
    v = np.rint(at[..., 1]).astype(np.intp)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h) & (steps[None, :] <= reach[:, None])
    hit = np.zeros(u.shape, dtype=bool)
    hit[inside] = masks[np.broadcast_to(person[:, None], u.shape)[inside], v[inside], u[inside]]
    return hit.any(axis=1)


def scaled_girths(dims: BodyDimensions, offsets: dict[str, float], *, low: float = 0.7,
                  high: float = 1.9, reference: BodyDimensions | None = None,
                  max_torso_ratio: float | None = None) -> BodyDimensions:
    """``dims`` with each girth group grown by its offset (metres), as one factor per group.

    The factor of a group is ``(r + offset) / r`` with ``r`` its mean half-breadth; the result
    stays within ``[low, high]`` times ``reference`` (default ``dims``). With
    ``max_torso_ratio``, the torso's breadth factor (against ``reference``) then stays within
    that ratio of its depth factor, either way: arms hanging beside the torso hide its
    breadth in front views, and a narrow torso with the arms at the silhouette's edges
    explains those views as well as the true one (the CMU walk's first frame measured the
    breadth at 0.5 times the actor's, the depth at 1.3 times).
    """
    ref = reference or dims
    relative = {}  # group -> factor against ref
    for group, (_, names) in GIRTH_GROUPS.items():
        r, r_ref = _group_radius(dims, names), _group_radius(ref, names)
        factor = r / r_ref
        if group in offsets:
            factor = float(np.clip((r + offsets[group]) / r_ref, low, high))
        relative[group] = factor
    if max_torso_ratio is not None and ("torso_width" in offsets or "torso_depth" in offsets):
        depth = relative["torso_depth"]
        relative["torso_width"] = float(np.clip(relative["torso_width"], depth / max_torso_ratio,
                                                depth * max_torso_ratio))
    values = {f: getattr(dims, f) for f in FIELD_NAMES}
    for group, (_, names) in GIRTH_GROUPS.items():
        factor = relative[group] * _group_radius(ref, names) / _group_radius(dims, names)
        for n in names:
            values[n] = getattr(dims, n) * factor
    return BodyDimensions(**values)


class Calibrated(NamedTuple):
    """What :func:`calibrate_girths` returns."""

    bodies: tuple[BodyModel, ...]
    poses: tuple[Pose, ...]
    residual_px: float
    iterations: int


def calibrate_girths(skeleton: Skeleton, bodies: Sequence[BodyModel], observations: Sequence,
                     poses: Sequence[Pose], config: TrackerConfig, *,
                     references: Sequence[BodyDimensions] | None = None) -> Calibrated:
    """Alternate fits and girth updates (:func:`girth_offsets`), ``body.girth_rounds`` times.

    Every fit runs ``init.refine_iterations`` iterations at most; the girth factors stay
    within ``[body.min_girth_factor, body.max_girth_factor]`` of ``references`` (default
    ``bodies``' own dimensions: pass the uncalibrated ones when calibrating again, or the
    bounds compound), and the torso's breadth within ``body.max_torso_girth_ratio`` of its
    depth (:func:`scaled_girths`).

    Returns
    -------
    Calibrated
        The final models, the poses refitted with them, the residual (px) and the fit
        iterations spent in all.
    """
    bodies, poses = tuple(bodies), tuple(poses)
    fit_cfg = replace(config.fit, max_iterations=max(1, config.init.refine_iterations))
    result = fit_frame(skeleton, bodies, tuple(observations), poses, fit_cfg)
    poses, iterations = tuple(result.poses), result.iterations
    references = [b.dims for b in bodies] if references is None else list(references)
    bc = config.body
    for _ in range(bc.girth_rounds):
        offsets = girth_offsets(skeleton, bodies, observations, poses, config)
        bodies = tuple(
            body_model(skeleton, scaled_girths(b.dims, off, low=bc.min_girth_factor,
                                               high=bc.max_girth_factor, reference=ref,
                                               max_torso_ratio=bc.max_torso_girth_ratio))
            if off else b
            for b, off, ref in zip(bodies, offsets, references))
        result = fit_frame(skeleton, bodies, tuple(observations), poses, fit_cfg)
        poses, iterations = tuple(result.poses), iterations + result.iterations
    return Calibrated(bodies, poses, float(result.residual_px), int(iterations))


def with_girths_of(target: BodyDimensions, before: BodyDimensions,
                    after: BodyDimensions) -> BodyDimensions:
    """``target`` with the girth factors that turned ``before`` into ``after``."""
    values = {f: getattr(target, f) for f in FIELD_NAMES}
    for _, names in GIRTH_GROUPS.values():
        factor = _group_radius(after, names) / _group_radius(before, names)
        for n in names:
            values[n] = getattr(target, n) * factor
    return BodyDimensions(**values)
