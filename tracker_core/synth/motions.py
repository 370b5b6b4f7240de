"""The motions that drive synthetic footage: procedural walks, sitting, waving, and BVH clips.

:func:`make_motion` turns a spec string into a :class:`Motion`: per frame and person a
:class:`~tracker_core.body.pose.Pose` (world frame: metres, Z up, floor z = 0; angles radians)
plus each actor's :class:`~tracker_core.body.dimensions.BodyDimensions` and the props of the
scene. Actors are never the default 1.75 m adult: height (1.65-1.85 m), segment lengths and
girths are drawn from the seed, so the tracker is never tested on its own proportions.

Specs
-----
``walk``        walking at ~1.2 m/s on a running-track loop (straights and 180-degree turns)
                within 2.5 m of the origin, starting on a straight shortly before a turn.
``sit``         standing, sitting down on a chair (hips and knees ~95 degrees, trunk leaning
                forward in the transitions), sitting, standing up again.
``wave``        standing with a little sway, one arm raised and waving, the other relaxed.
``two-people``  two different actors walking concentric loops in opposite directions, about
                1 m apart, passing each other in the middle of the clip.
``bvh:PATH``    a real clip, retargeted by joint positions (:mod:`tracker_core.synth.retarget`).

Feet: the procedural motions plant the feet with analytic leg IK (:mod:`tracker_core.synth.leg_ik`),
so a stance foot's heel and toe are on the floor, never below it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from tracker_core.body.dimensions import BodyDimensions, rest_landmarks
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import DEFAULT_SKELETON, Skeleton
from tracker_core.errors import InputError
from tracker_core.geometry.rotation import rotvec_from_matrix
from tracker_core.synth.gait import GaitParams, StadiumPath, walk_angles
from tracker_core.synth.leg_ik import (
    check_leg_axes, leg_reach, max_hip_height, min_jerk, rot_y, rot_z, solve_leg,
)
from tracker_core.synth.retarget import retarget_bvh

SPECS = ("walk", "sit", "wave", "two-people", "bvh:PATH")

_LENGTHS = ("torso_length", "upper_arm_length", "forearm_length", "hand_length", "thigh_length",
            "shank_length", "foot_length", "neck_length")
_BREADTHS = ("shoulder_width", "hip_width")
_HEAD = ("head_height", "head_width", "head_depth")
_GIRTHS = ("neck_radius", "chest_width", "chest_depth", "waist_width", "waist_depth",
           "pelvis_width", "pelvis_depth", "upper_arm_radius", "forearm_radius", "wrist_radius",
           "hand_width", "hand_thickness", "thigh_radius", "knee_radius", "shank_radius",
           "ankle_radius", "foot_width")


@dataclass(frozen=True)
class Motion:
    """A clip: poses per frame and person, the actors' dimensions, and scene props.

    Attributes
    ----------
    name : str
        The spec it was made from (``"walk"``, ``"bvh:131_01.bvh"``, ...).
    fps : float
        Frames per second.
    poses : tuple (n_frames) of tuple (n_persons) of Pose
        World frame; ``poses[i][p]`` is person p at time i / fps seconds.
    dims : tuple (n_persons) of BodyDimensions
        Each actor's body (not the tracker's model).
    props : dict
        Scene objects. ``"chair"`` (for ``sit``): ``{"position": (x, y, 0.0)`` the floor point
        under the seat centre (m, world), ``"yaw"`` the way a sitter faces (rad about +z from
        +x), ``"seat_height"`` top of the seat (m), ``"seat_depth"``, ``"seat_width"`` (m)``}``.
    info : dict
        Facts about how it was made, e.g. ``"retarget_residual_mm"`` for BVH clips.
    """

    name: str
    fps: float
    poses: tuple[tuple[Pose, ...], ...]
    dims: tuple[BodyDimensions, ...]
    props: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.poses)

    @property
    def n_persons(self) -> int:
        return len(self.dims)


def actor_dimensions(rng: np.random.Generator) -> BodyDimensions:
    """A seeded adult: stature 1.65-1.85 m, then lengths +-4 %, breadths +-7 %, girths x 0.85-1.2."""
    height = float(rng.uniform(1.65, 1.85))
    base = BodyDimensions.from_height(height)
    values = {f.name: getattr(base, f.name) for f in fields(BodyDimensions)}
    for name in _LENGTHS:
        values[name] *= float(rng.uniform(0.96, 1.04))
    for name in _BREADTHS:
        values[name] *= float(rng.uniform(0.93, 1.07))
    for name in _HEAD:
        values[name] *= float(rng.uniform(0.95, 1.05))
    return vary_girths(BodyDimensions(**values), rng)


def vary_girths(dims: BodyDimensions, rng: np.random.Generator) -> BodyDimensions:
    """``dims`` with its surface girths (radii, widths, depths; not the kinematic lengths) x 0.85-1.2."""
    girth = float(rng.uniform(0.85, 1.2))
    return replace(dims, **{n: getattr(dims, n) * girth * float(rng.uniform(0.95, 1.05)) for n in _GIRTHS})


def _gait(rng: np.random.Generator, dims: BodyDimensions) -> GaitParams:
    speed = float(rng.uniform(1.1, 1.3))
    stride = 0.74 * dims.height * math.sqrt(speed / 1.2)
    return GaitParams(speed=speed, stride=stride, step_width=float(rng.uniform(0.11, 0.15)),
                      phase=float(rng.uniform(0.0, 1.0)), arm_swing=float(rng.uniform(0.22, 0.35)),
                      elbow=float(rng.uniform(0.2, 0.4)))


def _poses(root: np.ndarray, rot: np.ndarray, angles: np.ndarray, skeleton: Skeleton) -> list[Pose]:
    angles = np.clip(angles, skeleton.lower, skeleton.upper)
    rotvecs = rotvec_from_matrix(rot)
    return [Pose(root[i], rotvecs[i], angles[i]) for i in range(len(root))]


def _walk(skeleton, times, fps, rng):
    """One actor on a loop, starting on a straight shortly before the first turn."""
    dims = actor_dimensions(rng)
    gait = _gait(rng, dims)
    path = StadiumPath(straight=2.2, radius=1.3, yaw=float(rng.uniform(-np.pi, np.pi)),
                       ccw=bool(rng.integers(2)))
    before_turn = min(1.5, 0.3 * gait.speed * (times[-1] + 1 / fps))
    root, rot, angles = walk_angles(skeleton, dims, path, s0=path.straight - before_turn,
                                    times=times, gait=gait, fps=fps)
    return [_poses(root, rot, angles, skeleton)], [dims], {}


def _two_people(skeleton, times, fps, rng):
    """Two actors on concentric loops, opposite ways, side by side in the middle of the clip."""
    persons, dims_all = [], []
    gap = float(rng.uniform(0.8, 1.2))
    yaw = float(rng.uniform(-np.pi, np.pi))
    t_meet = 0.5 * (times[-1] + 1 / fps)
    straight = 1.6
    for k, radius in enumerate((1.0 + gap, 1.0)):
        dims = actor_dimensions(rng)
        gait = _gait(rng, dims)
        path = StadiumPath(straight=straight, radius=radius, yaw=yaw, ccw=k == 0)
        # Both are at the middle of the straight at y = -radius (path frame) at t_meet, going
        # +x (person 0, anticlockwise) and -x (person 1, clockwise).
        s_meet = straight / 2 if k == 0 else 1.5 * straight + math.pi * radius
        root, rot, angles = walk_angles(skeleton, dims, path, s0=s_meet - gait.speed * t_meet,
                                        times=times, gait=gait, fps=fps)
        persons.append(_poses(root, rot, angles, skeleton))
        dims_all.append(dims)
    return persons, dims_all, {}


def _stand(skeleton, dims, pelvis, heading, lean, foot_heading, ankles):
    """Pelvis positions (N, 3), root rotations (N, 3, 3) and leg angles (N, D) with planted feet.

    The ankles stay at ``ankles`` {side: (3,) world}; the pelvis is lowered where the legs
    could not reach them otherwise (knees never straighter than ``KNEE_MIN``).
    """
    n = len(pelvis)
    rot = np.stack([rot_z(heading[i]) @ rot_y(lean[i]) for i in range(n)])
    marks = rest_landmarks(dims)
    pelvis = np.array(pelvis, dtype=np.float64)
    for side, ankle in ankles.items():
        hip_off = rot @ marks[f"{side}_hip"]
        top = max_hip_height(pelvis[:, :2] + hip_off[:, :2], np.tile(ankle, (n, 1)), leg_reach(dims))
        pelvis[:, 2] = np.minimum(pelvis[:, 2], top - hip_off[:, 2] - 5e-4)
    angles = np.zeros((n, skeleton.n_dofs))
    for side, ankle in ankles.items():
        for i in range(n):
            yaw = float(foot_heading - heading[i])
            sol = solve_leg(side, rot[i], pelvis[i] + rot[i] @ marks[f"{side}_hip"], ankle,
                            thigh=dims.thigh_length, shank=dims.shank_length,
                            hip_yaw=yaw if side == "r" else -yaw, foot_pitch=0.0)
            for name, value in sol.items():
                angles[i, skeleton.dof_index(name)] = value
    return pelvis, rot, angles


def _frame_ankles(dims, heading, origin):
    """Planted ankle positions {side: (3,)} under the hips of a person at ``origin`` facing ``heading``."""
    marks = rest_landmarks(dims)
    return {s: origin + rot_z(heading) @ np.array([0.0, marks[f"{s}_hip"][1], dims.ankle_height])
            for s in ("r", "l")}


def _sit(skeleton, times, fps, rng):
    """Stand, sit down (pelvis back, then down; trunk leaning forward), sit, stand up, stand."""
    dims = actor_dimensions(rng)
    duration = times[-1] + 1 / fps
    trans = min(1.8, 0.22 * duration)
    rest = duration - 2 * trans
    t_down, t_up = 0.2 * rest, 0.2 * rest + trans + 0.5 * rest
    s = min_jerk((times - t_down) / trans) - min_jerk((times - t_up) / trans)  # 0 standing, 1 seated
    shank_lean = 0.1  # seated, the knee is this far (rad) ahead of the ankle
    z_stand = dims.ankle_height + leg_reach(dims)
    x_seat = dims.shank_length * math.sin(shank_lean) - dims.thigh_length
    z_seat = dims.ankle_height + dims.shank_length * math.cos(shank_lean)
    heading = float(rng.uniform(-np.pi, np.pi))
    origin = rot_z(heading) @ np.array([-0.5 * x_seat, 0.0, 0.0]) + np.append(rng.uniform(-0.3, 0.3, 2), 0.0)
    # Pelvis path in the person's frame: back first, then down (reachable with planted feet).
    local = np.column_stack([x_seat * np.sin(0.5 * np.pi * s), np.zeros_like(s),
                             z_stand + (z_seat - z_stand) * (1 - np.cos(0.5 * np.pi * s))])
    pelvis = origin + local @ rot_z(heading).T
    lean = 0.06 * s + 0.5 * np.sin(np.pi * s) ** 2
    pelvis, rot, angles = _stand(skeleton, dims, pelvis, np.full(len(s), heading), lean, heading,
                                 _frame_ankles(dims, heading, origin))
    reach = np.sin(np.pi * s) ** 2
    for side in ("r", "l"):
        angles[:, skeleton.dof_index(f"{side}_shoulder_roll")] = 0.1
        angles[:, skeleton.dof_index(f"{side}_shoulder_pitch")] = 0.35 * s + 0.35 * reach
        angles[:, skeleton.dof_index(f"{side}_elbow_flexion")] = 0.15 + 0.75 * s
    angles[:, skeleton.dof_index("neck_flexion")] = 0.15 * reach
    seat_centre = origin + rot_z(heading) @ np.array([x_seat - 0.03, 0.0, 0.0])
    chair = {"position": (float(seat_centre[0]), float(seat_centre[1]), 0.0), "yaw": heading,
             "seat_height": float(z_seat - 1.2 * dims.thigh_radius), "seat_depth": 0.46,
             "seat_width": 0.46}
    return [_poses(pelvis, rot, angles, skeleton)], [dims], {"chair": chair}


def _wave(skeleton, times, fps, rng):
    """Stand with a little sway; one arm rises, waves (elbow oscillation) and, in long clips, comes down."""
    dims = actor_dimensions(rng)
    duration = times[-1] + 1 / fps
    heading = float(rng.uniform(-np.pi, np.pi))
    origin = np.append(rng.uniform(-0.5, 0.5, 2), 0.0)
    f_sway = rng.uniform(0.2, 0.35, 2)
    local = np.column_stack([0.012 * np.sin(2 * np.pi * f_sway[0] * times),
                             0.018 * np.sin(2 * np.pi * f_sway[1] * times + 1.0),
                             np.full(len(times), dims.ankle_height + leg_reach(dims))])
    pelvis = origin + local @ rot_z(heading).T
    yaw = heading + 0.04 * np.sin(2 * np.pi * 0.17 * times)
    pelvis, rot, angles = _stand(skeleton, dims, pelvis, yaw, np.full(len(times), 0.03), heading,
                                 _frame_ankles(dims, heading, origin))
    side, other = ("r", "l") if rng.random() < 0.7 else ("l", "r")
    ramp = min(0.8, 0.25 * duration)
    up = min_jerk(times / ramp)
    if duration > 3.0:
        up = up * (1 - min_jerk((times - (duration - ramp)) / ramp))
    f_wave = float(rng.uniform(1.5, 2.5))
    ix = skeleton.dof_index
    # Upper arm out to the side and a little forward, turned out so that elbow flexion swings
    # the forearm in the frontal plane, about the vertical.
    angles[:, ix(f"{side}_shoulder_roll")] = 0.1 + 1.45 * up
    angles[:, ix(f"{side}_shoulder_pitch")] = 0.25 * up
    angles[:, ix(f"{side}_shoulder_yaw")] = -1.45 * up
    angles[:, ix(f"{side}_elbow_flexion")] = 0.15 + up * (1.3 + 0.4 * np.sin(2 * np.pi * f_wave * times))
    angles[:, ix(f"{other}_shoulder_roll")] = 0.1
    angles[:, ix(f"{other}_shoulder_pitch")] = 0.04 * np.sin(2 * np.pi * f_sway[0] * times)
    angles[:, ix(f"{other}_elbow_flexion")] = 0.15
    return [_poses(pelvis, rot, angles, skeleton)], [dims], {}


_PROCEDURAL = {"walk": _walk, "sit": _sit, "wave": _wave, "two-people": _two_people}


def make_motion(spec: str, *, n_frames: int, fps: float, seed: int,
                skeleton: Skeleton = DEFAULT_SKELETON) -> Motion:
    """Make the clip named by ``spec`` (see the module docstring).

    Parameters
    ----------
    spec : str
        ``"walk"``, ``"sit"``, ``"wave"``, ``"two-people"`` or ``"bvh:PATH"``.
    n_frames : int
        Frames wanted (>= 1); a BVH clip shorter than that holds its last frame.
    fps : float
        Frames per second of the output (> 0).
    seed : int
        Everything random (actors, paths, gait) comes from this seed: same seed, same motion.
    skeleton : Skeleton
        Must have the DOFs of ``DEFAULT_SKELETON`` with its leg axis conventions.

    Raises
    ------
    InputError
        On an unknown spec, bad ``n_frames``/``fps``, or a missing or malformed BVH file.
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
        raise InputError("motion", "n_frames", f"{n_frames!r}", "an integer >= 1")
    if not (isinstance(fps, (int, float, np.number)) and math.isfinite(fps) and fps > 0):
        raise InputError("motion", "fps", f"{fps!r}", "a frame rate > 0")
    rng = np.random.default_rng(seed)
    if isinstance(spec, str) and spec.startswith("bvh:"):
        path = spec[4:]
        result = retarget_bvh(path, fps=float(fps), n_frames=int(n_frames), skeleton=skeleton,
                              height=float(rng.uniform(1.65, 1.85)))
        dims = vary_girths(result.dims, rng)  # girths do not move joints: the fit still holds
        return Motion(spec, float(fps), tuple((p,) for p in result.poses), (dims,), {},
                      {"retarget_residual_mm": result.residual_mm, "source": path,
                       "source_frames_used": result.source_frames, "scale_m_per_unit": result.scale})
    if spec not in _PROCEDURAL:
        raise InputError("motion", "spec", f"unknown motion {spec!r}", f"one of {', '.join(SPECS)}")
    check_leg_axes(skeleton)
    times = np.arange(int(n_frames)) / float(fps)
    persons, dims, props = _PROCEDURAL[spec](skeleton, times, float(fps), rng)
    poses = tuple(tuple(person[i] for person in persons) for i in range(int(n_frames)))
    return Motion(spec, float(fps), poses, tuple(dims), props)
