"""Retargeting a BVH clip onto the body model by joint positions.

Pipeline (:func:`retarget_bvh`): forward kinematics of the BVH hierarchy gives its joints'
positions; CMU joints are matched to points of the model (:data:`CMU_POINTS`: hips, knees,
ankles, balls of the feet, neck, chin, head centre, shoulders, elbows, wrists, hands; both the
``bvh11`` names ``LeftHip``/``LeftKnee`` and the ``cgspeed`` names ``LeftUpLeg``/``LeftLeg`` are
understood); lengths are scaled so that
the performer is ``height`` metres tall (the file's unit is not trusted); Y up becomes Z up as
``(x, y, z)_world = (z, x, y)_bvh``; the clip is resampled to the output rate by linear
interpolation of the joint positions, centred on the origin, and every frame is fitted by
:func:`fit_poses` (bounded least squares on the point positions, warm-started from the previous
frame, with the joint limits as bounds and a penalty on heels and toes below the floor). The
floor z = 0 is put an ankle height below the clip's lowest planted ankle.

The actor's dimensions come from the BVH skeleton's own segment lengths (:func:`dims_from_bvh`),
so the residual measures what the model's DOFs cannot express, not a proportion mismatch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from tracker_core.body.dimensions import BodyDimensions, rest_landmarks, rest_link_origins
from tracker_core.body.kinematics import forward_kinematics, joint_axes_world
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import DEFAULT_SKELETON, Skeleton
from tracker_core.errors import InputError
from tracker_core.geometry.rotation import matrix_from_rotvec, rotvec_from_matrix
from tracker_core.synth.bvh import Bvh, bvh_end_site_positions, bvh_joint_positions, load_bvh

# model point -> (BVH candidates, first found wins; "X:end" is X's End Site), weight, required
CMU_POINTS: tuple[tuple[str, tuple[str, ...], float, bool], ...] = tuple(
    row for s, side in (("r", "Right"), ("l", "Left")) for row in (
        (f"{s}_hip", (f"{side}UpLeg", f"{side}Hip"), 1.0, True),
        (f"{s}_knee", (f"{side}Leg", f"{side}Knee"), 1.0, True),
        (f"{s}_ankle", (f"{side}Foot", f"{side}Ankle"), 1.0, True),
        (f"{s}_ball", (f"{side}ToeBase", f"{side}Toe"), 0.5, False),
        (f"{s}_shoulder", (f"{side}Arm", f"{side}Shoulder"), 1.0, True),
        (f"{s}_elbow", (f"{side}ForeArm", f"{side}Elbow"), 1.0, True),
        (f"{s}_wrist", (f"{side}Hand", f"{side}Wrist"), 1.0, True),
        (f"{s}_hand_centre", (f"{side[0]}Fingers:end", f"{side}HandIndex1:end"), 0.5, False),
    )
) + (
    ("neck", ("Neck1", "Neck"), 1.0, True),
    ("chin", ("Head",), 0.5, False),
    ("head_centre", ("Head:end",), 0.5, False),
)
_LANDMARK_LINK = {"pelvis_centre": "pelvis", "head_centre": "head", "head_top": "head", "chin": "head",
                  **{f"{s}_{k}": f"{s}_{link}" for s in "rl" for k, link in (
                      ("hand_centre", "hand"), ("fingertip", "hand"), ("heel", "foot"), ("toe", "foot"),
                      ("ball", "foot"))}}
BALL_FRACTION = 0.66
"""The ball of the foot (CMU's toe joint) lies this fraction of the way from the ankle to the toe."""
FLOOR_WEIGHT = 3.0
"""Weight of the penalty on a heel or toe below the floor in :func:`fit_poses` (joints weigh 1)."""
# Stature fractions of the parts a CMU skeleton lacks (Winter): ankle height and chin-to-crown.
_ANKLE_RATIO, _HEAD_RATIO = 0.039, 0.130


@dataclass(frozen=True, eq=False)
class RetargetResult:
    """Output of :func:`retarget_bvh`.

    Attributes
    ----------
    poses : tuple of Pose, one per output frame (world, metres, Z up, floor z = 0)
    dims : BodyDimensions
        The performer's dimensions, metres.
    fps : float
    residual_mm : float
        Mean distance between fitted model points and BVH joints over frames and points, mm.
    residual_per_point_mm : dict of str -> float
    point_names : tuple of str, length K
    targets : ndarray of shape (F, K, 3), metres, world
        The BVH joint positions the poses were fitted to.
    scale : float
        Metres per BVH unit.
    source_frames : int
        BVH frames the output spans (the last one is held if more output frames were asked for).
    """

    poses: tuple[Pose, ...]
    dims: BodyDimensions
    fps: float
    residual_mm: float
    residual_per_point_mm: dict
    point_names: tuple[str, ...]
    targets: np.ndarray
    scale: float
    source_frames: int


def model_points(skeleton: Skeleton, dims: BodyDimensions, names) -> tuple[np.ndarray, np.ndarray]:
    """Links (K,) and offsets (K, 3) m in link frames of named model points.

    A name is a skeleton joint (the origin of the link it moves), a key of ``rest_landmarks``,
    ``"chin"`` (the head link's point a neck length above the neck joint) or ``"r_ball"`` /
    ``"l_ball"`` (the sole under the ball of the foot, :data:`BALL_FRACTION` of the way to the toe).
    """
    marks = dict(rest_landmarks(dims))
    marks["chin"] = marks["neck"] + np.array([0.0, 0.0, dims.neck_length])
    for s in "rl":
        marks[f"{s}_ball"] = marks[f"{s}_heel"] + (marks[f"{s}_toe"] - marks[f"{s}_heel"]) * (
            (dims.heel_length + BALL_FRACTION * (dims.foot_length - dims.heel_length)) / dims.foot_length)
    origins = rest_link_origins(skeleton, dims)
    links, offsets = [], []
    for name in names:
        if name in skeleton.joint_names:
            links.append(int(skeleton.joint_child[skeleton.joint_index(name)]))
            offsets.append(np.zeros(3))
        elif name in _LANDMARK_LINK:
            link = skeleton.link_index(_LANDMARK_LINK[name])
            links.append(link)
            offsets.append(marks[name] - origins[link])
        else:
            raise ValueError(f"model point {name!r}: expected a joint ({', '.join(skeleton.joint_names)}) "
                             f"or a landmark ({', '.join(_LANDMARK_LINK)})")
    return np.array(links, dtype=np.intp), np.array(offsets).reshape(-1, 3)


def _skew(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices of (..., 3) vectors."""
    out = np.zeros(v.shape + (3,))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    return out - np.swapaxes(out, -1, -2)


def _left_jacobian(phi: np.ndarray) -> np.ndarray:
    """SO(3) left Jacobian (3, 3): d exp(phi) = exp(J dphi) exp(phi)."""
    theta = float(np.linalg.norm(phi))
    k = _skew(phi)
    if theta < 1e-6:
        return np.eye(3) + 0.5 * k
    return np.eye(3) + (1 - math.cos(theta)) / theta**2 * k + (theta - math.sin(theta)) / theta**3 * (k @ k)


def fit_poses(skeleton: Skeleton, dims: BodyDimensions, targets: np.ndarray, names, *,
              weights: np.ndarray | None = None, init: Pose | None = None,
              smoothness: float = 0.01, prior: float = 0.002,
              floor: bool = False) -> tuple[list[Pose], np.ndarray]:
    """Fit one pose per frame to target positions of model points.

    Parameters
    ----------
    targets : ndarray of shape (F, K, 3), metres, world
    names : sequence of K model point names (see :func:`model_points`)
    weights : ndarray of shape (K,), optional
    init : Pose, optional
        Start of frame 0 (otherwise: root from the hips and neck, angles ~0).
    smoothness, prior : float, metres per radian
        Weights pulling each angle towards the previous frame's and towards 0 (they keep
        unobservable DOFs, e.g. the yaw of a straight limb, from wandering).
    floor : bool
        Also penalise (weight :data:`FLOOR_WEIGHT`) heels and toes below z = 0.

    Returns
    -------
    poses : list of F Pose, angles within the skeleton's limits
    errors : ndarray of shape (F, K), metres
        Distance of each fitted point from its target.
    """
    targets = np.asarray(targets, dtype=np.float64)
    names = tuple(names)
    n_fit = len(names)
    w = np.ones(n_fit) if weights is None else np.asarray(weights, dtype=np.float64)
    if floor:  # the sole points ride along as extra points with a one-sided residual in z
        names = names + ("r_heel", "r_toe", "l_heel", "l_toe")
        w = np.concatenate([w, np.full(4, FLOOR_WEIGHT)])
    links, offsets = model_points(skeleton, dims, names)
    below = skeleton.below[skeleton.dof_joint][:, links]  # (D, K) which points each DOF moves
    n_dofs = skeleton.n_dofs
    lo = np.concatenate([np.full(6, -np.inf), skeleton.lower])
    hi = np.concatenate([np.full(6, np.inf), skeleton.upper])

    def points(x: np.ndarray) -> tuple[np.ndarray, Pose]:
        pose = Pose(x[:3], x[3:6], x[6:])
        frames = forward_kinematics(skeleton, dims, pose).world_from_link[links]
        return np.einsum("kij,kj->ki", frames[:, :3, :3], offsets) + frames[:, :3, 3], pose

    def point_residual(p: np.ndarray, target: np.ndarray) -> np.ndarray:
        diff = np.zeros_like(p)
        diff[:n_fit] = p[:n_fit] - target
        diff[n_fit:, 2] = np.minimum(p[n_fit:, 2], 0.0)
        return diff

    def residual(x, target, q_prev):
        p, _ = points(x)
        return np.concatenate([(w[:, None] * point_residual(p, target)).ravel(),
                               smoothness * (x[6:] - q_prev), prior * x[6:]])

    def jacobian(x, target, q_prev):
        p, pose = points(x)
        axes, pivots = joint_axes_world(skeleton, dims, pose)
        jac = np.zeros((3 * len(names) + 2 * n_dofs, 6 + n_dofs))
        block = np.zeros((len(names), 3, 6 + n_dofs))
        block[:, :, :3] = np.eye(3)
        block[:, :, 3:6] = -_skew(p - x[:3]) @ _left_jacobian(x[3:6])
        moved = np.cross(axes[:, None, :], p[None, :, :] - pivots[:, None, :])  # (D, K, 3)
        block[:, :, 6:] = np.transpose(moved * below[:, :, None], (1, 2, 0))
        block[n_fit:, :2] = 0.0
        block[n_fit:, 2] *= (p[n_fit:, 2] < 0.0)[:, None]
        jac[: 3 * len(names)] = (w[:, None, None] * block).reshape(-1, 6 + n_dofs)
        jac[3 * len(names):3 * len(names) + n_dofs, 6:] = smoothness * np.eye(n_dofs)
        jac[3 * len(names) + n_dofs:, 6:] = prior * np.eye(n_dofs)
        return jac

    x = _initial(skeleton, targets[0], names) if init is None else np.concatenate(
        [init.root_position, init.root_rotvec, init.angles])
    poses, errors = [], np.zeros(targets.shape[:2])
    for f in range(targets.shape[0]):
        q_prev = x[6:].copy()
        x0 = np.clip(x, lo + 1e-9, hi - 1e-9)
        for _ in range(2 if f == 0 else 1):
            x0 = least_squares(residual, x0, jac=jacobian, bounds=(lo, hi), method="trf",
                               args=(targets[f], q_prev), x_scale=1.0, max_nfev=60).x
            q_prev = x0[6:].copy() if f == 0 else q_prev
        x = x0
        x[3:6] = rotvec_from_matrix(matrix_from_rotvec(x[3:6]))  # keep the angle in [0, pi]
        p, pose = points(x)
        poses.append(pose)
        errors[f] = np.linalg.norm(p[:n_fit] - targets[f], axis=1)
    return poses, errors


def _initial(skeleton: Skeleton, target: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """Start vector [root (3), rotvec (3), angles (D)]: pelvis between the hips, upright to the neck."""
    ix = {n: i for i, n in enumerate(names)}
    x = np.zeros(6 + skeleton.n_dofs)
    if {"r_hip", "l_hip", "neck"} <= ix.keys():
        mid = 0.5 * (target[ix["r_hip"]] + target[ix["l_hip"]])
        left = target[ix["l_hip"]] - target[ix["r_hip"]]
        up = target[ix["neck"]] - mid
        left /= np.linalg.norm(left)
        up -= left * (up @ left)
        up /= np.linalg.norm(up)
        x[:3] = mid
        x[3:6] = rotvec_from_matrix(np.column_stack([np.cross(left, up), left, up]))
    for name in ("r_knee_flexion", "l_knee_flexion", "r_elbow_flexion", "l_elbow_flexion"):
        if name in skeleton.dof_names:
            x[6 + skeleton.dof_index(name)] = 0.1
    return x


def _resolve(bvh: Bvh) -> tuple[list[str], list[tuple[str, int]], np.ndarray]:
    """Model point names, their BVH sources ("joint"/"end", index) and weights, for this file."""
    ends = {bvh.names[j]: s for s, (j, _) in enumerate(bvh.end_sites)}
    names, sources, weights = [], [], []
    for point, candidates, weight, required in CMU_POINTS:
        for cand in candidates:
            joint, _, end = cand.partition(":")
            if end and joint in ends:
                names.append(point), sources.append(("end", ends[joint])), weights.append(weight)
                break
            if not end and joint in bvh.names:
                names.append(point), sources.append(("joint", bvh.names.index(joint))), weights.append(weight)
                break
        else:
            if required:
                raise InputError(bvh.source, "HIERARCHY", f"no joint for the model's {point} "
                                 f"(tried {', '.join(candidates)})", "a CMU-style skeleton")
    return names, sources, np.array(weights)


def _positions(bvh: Bvh, sources, frames) -> np.ndarray:
    """(F, K, 3) positions of the mapped points, file units and axes."""
    joints = bvh_joint_positions(bvh, frames)
    ends = bvh_end_site_positions(bvh, frames)
    return np.stack([joints[:, i] if kind == "joint" else ends[:, i] for kind, i in sources], axis=1)


def bvh_height(bvh: Bvh) -> float:
    """Standing height of the BVH skeleton, file units.

    Sum of the segment lengths ankle-knee-hip, hip centre to neck base and neck base to chin
    (rest pose), completed with the standard fractions of stature for the ankle height and the
    head (0.039 H and 0.130 H), which CMU skeletons do not model.
    """
    names, sources, _ = _resolve(bvh)
    rest = _positions(_rest(bvh), sources, [0])[0]
    p = dict(zip(names, rest))
    leg = np.mean([np.linalg.norm(p[f"{s}_knee"] - p[f"{s}_hip"]) + np.linalg.norm(p[f"{s}_ankle"] - p[f"{s}_knee"])
                   for s in "rl"])
    torso = np.linalg.norm(p["neck"] - 0.5 * (p["r_hip"] + p["l_hip"]))
    neck = np.linalg.norm(p["chin"] - p["neck"]) if "chin" in p else 0.0
    ratio = 1 - _ANKLE_RATIO - _HEAD_RATIO - (0.0 if "chin" in p else 0.04)
    return float((leg + torso + neck) / ratio)


def _rest(bvh: Bvh) -> Bvh:
    """The same skeleton with one frame of all-zero channels (its rest pose)."""
    from dataclasses import replace

    return replace(bvh, motion=np.zeros((1, bvh.motion.shape[1])))


def dims_from_bvh(bvh: Bvh, height: float) -> BodyDimensions:
    """The performer's dimensions (metres) at stature ``height``: segment lengths from the BVH
    rest pose, scaled by ``height / bvh_height``; girths and the parts the BVH lacks from
    :meth:`BodyDimensions.from_height`."""
    scale = height / bvh_height(bvh)
    names, sources, _ = _resolve(bvh)
    p = {n: v * scale for n, v in zip(names, _positions(_rest(bvh), sources, [0])[0])}
    dist = lambda a, b: float(np.mean([np.linalg.norm(p[a.format(s)] - p[b.format(s)]) for s in "rl"]))  # noqa: E731
    hip_mid = 0.5 * (p["r_hip"] + p["l_hip"])
    up = np.array([0.0, 1.0, 0.0])
    values = {f.name: getattr(BodyDimensions.from_height(height), f.name) for f in fields(BodyDimensions)}
    values.update(
        thigh_length=dist("{}_knee", "{}_hip"), shank_length=dist("{}_ankle", "{}_knee"),
        upper_arm_length=dist("{}_elbow", "{}_shoulder"), forearm_length=dist("{}_wrist", "{}_elbow"),
        hip_width=float(np.linalg.norm(p["l_hip"] - p["r_hip"])),
        shoulder_width=float(np.linalg.norm(p["l_shoulder"] - p["r_shoulder"])),
        torso_length=float(np.linalg.norm(p["neck"] - hip_mid)),
        shoulder_drop=float(max(0.005, (p["neck"] - 0.5 * (p["r_shoulder"] + p["l_shoulder"])) @ up)),
    )
    if "chin" in p:
        values["neck_length"] = float(np.linalg.norm(p["chin"] - p["neck"]))
    if "r_hand_centre" in p:
        values["hand_length"] = 2 * dist("{}_hand_centre", "{}_wrist")
    return BodyDimensions(**values)


def retarget_bvh(path: str | Path | Bvh, *, fps: float, n_frames: int | None = None,
                 height: float = 1.75, skeleton: Skeleton = DEFAULT_SKELETON) -> RetargetResult:
    """Retarget a BVH clip (Y up, CMU joint names) to ``skeleton`` poses at ``fps``.

    Parameters
    ----------
    path : str, Path or Bvh
    fps : float
        Output frame rate; the clip is resampled by linear interpolation of joint positions.
    n_frames : int, optional
        Output frames from the clip's start (default: the whole clip); past its end the last
        frame is held.
    height : float, metres
        Stature the performer is scaled to.

    Raises
    ------
    InputError
        If the file is missing or malformed, or lacks a joint the model needs.
    """
    bvh = path if isinstance(path, Bvh) else load_bvh(path)
    names, sources, weights = _resolve(bvh)
    scale = height / bvh_height(bvh)
    dims = dims_from_bvh(bvh, height)
    if n_frames is None:
        n_frames = int((bvh.n_frames - 1) / bvh.fps * fps) + 1
    u = np.minimum(np.arange(n_frames) * bvh.fps / fps, bvh.n_frames - 1)
    first = np.floor(u).astype(int)
    second = np.minimum(first + 1, bvh.n_frames - 1)
    used = np.unique(np.concatenate([first, second]))
    file_points = _positions(bvh, sources, used)
    lookup = np.searchsorted(used, first), np.searchsorted(used, second)
    frac = (u - first)[:, None, None]
    pts = (1 - frac) * file_points[lookup[0]] + frac * file_points[lookup[1]]
    world = scale * pts[..., [2, 0, 1]]  # Y up -> Z up
    hips = 0.5 * (world[:, names.index("r_hip")] + world[:, names.index("l_hip")])
    centre = 0.5 * (hips[:, :2].min(axis=0) + hips[:, :2].max(axis=0))
    # Floor: the lower ankle of a frame is planted at ankle height; the clip's lowest such
    # ankle (2nd percentile, robust to a few glitches) sets z = 0.
    ankles = world[:, [names.index("r_ankle"), names.index("l_ankle")], 2].min(axis=1)
    world -= np.array([centre[0], centre[1], np.percentile(ankles, 2) - dims.ankle_height])
    poses, errors = fit_poses(skeleton, dims, world, names, weights=weights, floor=True)
    return RetargetResult(
        poses=tuple(poses), dims=dims, fps=float(fps), residual_mm=float(1000 * errors.mean()),
        residual_per_point_mm={n: float(1000 * e) for n, e in zip(names, errors.mean(axis=0))},
        point_names=tuple(names), targets=world, scale=float(scale),
        source_frames=int(second.max()) + 1,
    )

