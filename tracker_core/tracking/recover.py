"""Recovering a lost limb: a search over arm postures when the model leaves silhouette unexplained.

The fit pulls each model contour point to the *nearest* image contour. An arm that was raised
faster than the fit followed ends up folded against the torso: its outline is inside the
torso's, the visibility test drops its points, and no force ever pulls it out again, while
the raised arm stays in the silhouette, unexplained. The whole-body divergence test does not
see this (the residual of the visible points is fine).

:func:`recover_limbs` measures, per camera, the fraction of the silhouette farther than
``RecoveryConfig.margin_px`` from every projected model (:func:`unexplained_fraction`). Above
``unexplained_fraction``, each arm of each person is tried in a few standard postures
(:data:`ARM_POSTURES`: down, out to the side, up, forward, the hand raised with the forearm
up...), everything else kept, scored by the mean silhouette IoU over the cameras; the best
posture, if it beats the current one by ``min_gain``, is refitted and kept when the refit
still beats it.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import cv2
import numpy as np

from tracker_core.body import Pose, Skeleton, forward_kinematics
from tracker_core.fitting import BodyModel, fit_frame
from tracker_core.fitting.model_contour import project_model_mask
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.observe import FrameObservation

__all__ = ["ARM_POSTURES", "model_masks", "recover_limbs", "unexplained_fraction"]

ARM_POSTURES: dict[str, tuple[float, float, float, float]] = {
    "down": (0.1, 0.0, 0.0, 0.15),
    "out": (1.5, 0.0, 0.0, 0.2),
    "up": (2.5, 0.0, 0.0, 0.2),
    "forward": (0.1, 1.5, 0.0, 0.2),
    "forward_bent": (0.1, 0.8, 0.0, 1.5),
    "raised_hand": (1.45, 0.25, -1.3, 1.1),
    "up_front": (0.3, 2.5, 0.0, 0.2),
}
"""Arm posture -> (shoulder roll, pitch, yaw, elbow flexion), radians, skeleton conventions."""

_ARM_DOFS = ("shoulder_roll", "shoulder_pitch", "shoulder_yaw", "elbow_flexion")


def model_masks(skeleton: Skeleton, bodies: Sequence[BodyModel], poses: Sequence[Pose],
                observation: FrameObservation) -> list[np.ndarray]:
    """The projected model (all persons) in every used view, (H, W) bool each."""
    kins = [forward_kinematics(skeleton, b.dims, p) for b, p in zip(bodies, poses)]
    posed = [b.topology.pose(k) for b, k in zip(bodies, kins)]
    return [project_model_mask(v.camera, posed)
            for v in observation.used_views]


def unexplained_fraction(masks: Sequence[np.ndarray], observation: FrameObservation,
                         margin_px: int) -> float:
    """Largest fraction, over the used views, of silhouette pixels beyond ``margin_px`` of the model."""
    worst = 0.0
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin_px + 1,) * 2)
    for mask, view in zip(masks, observation.used_views):
        area = int(np.count_nonzero(view.silhouette))
        if not area:
            continue
        near = cv2.dilate(mask.view(np.uint8), disc).view(bool)
        worst = max(worst, np.count_nonzero(view.silhouette & ~near) / area)
    return float(worst)


def _mean_iou(masks: Sequence[np.ndarray], observation: FrameObservation) -> float:
    ious = []
    for mask, view in zip(masks, observation.used_views):
        union = np.count_nonzero(mask | view.silhouette)
        ious.append(np.count_nonzero(mask & view.silhouette) / union if union else 1.0)
    return float(np.mean(ious)) if ious else 0.0


def recover_limbs(skeleton: Skeleton, bodies: Sequence[BodyModel], poses: Sequence[Pose],
                  observation: FrameObservation, config: TrackerConfig) -> tuple[tuple[Pose, ...], str]:
    """Search arm postures when the model leaves part of a silhouette unexplained (pure).

    Parameters
    ----------
    skeleton : Skeleton
    bodies : sequence of BodyModel, one per person
    poses : sequence of Pose
        The frame's fitted poses.
    observation : FrameObservation
    config : TrackerConfig
        ``recovery`` and ``fit``.

    Returns
    -------
    poses : tuple of Pose
        ``poses`` itself when nothing is unexplained or no posture helps.
    event : str
        What was changed (e.g. ``"person 1 r arm -> raised_hand"``), else ``""``.
    """
    rc = config.recovery
    poses = tuple(poses)
    if not rc.enabled or not observation.used_views:
        return poses, ""
    masks = model_masks(skeleton, bodies, poses, observation)
    if unexplained_fraction(masks, observation, rc.margin_px) < rc.unexplained_fraction:
        return poses, ""
    current = _mean_iou(masks, observation)
    best_poses, best_iou, changes = poses, current, []
    for p in range(len(poses)):
        for side in "rl":
            names = [f"{side}_{d}" for d in _ARM_DOFS]
            trial_best = None
            for label, values in ARM_POSTURES.items():
                pose = best_poses[p].with_angles(skeleton, **dict(zip(names, values))).clipped(skeleton)
                trial = (*best_poses[:p], pose, *best_poses[p + 1:])
                iou = _mean_iou(model_masks(skeleton, bodies, trial, observation), observation)
                if trial_best is None or iou > trial_best[0]:
                    trial_best = (iou, trial, label)
            if trial_best[0] > best_iou + rc.min_gain:
                best_iou, best_poses = trial_best[0], trial_best[1]
                changes.append(f"person {p + 1} {side} arm -> {trial_best[2]}")
    if not changes:
        return poses, ""
    fit = fit_frame(skeleton, tuple(bodies), observation.observations(), best_poses,
                    replace(config.fit, max_iterations=rc.refit_iterations))
    refit = tuple(fit.poses)
    if _mean_iou(model_masks(skeleton, bodies, refit, observation), observation) <= current + rc.min_gain:
        return poses, ""
    return refit, "limb search: " + ", ".join(changes)
