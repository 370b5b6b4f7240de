"""Walking: a path, footsteps planted on the floor, and the leg angles that follow.

The walk is driven by the feet, not by angle curves: each foot is planted at a footprint on the
floor for the stance phase (heel strike rolling about the heel, flat, heel-off rolling about the
toe) and swings to the next footprint in between; the pelvis moves along the path at constant
speed with a little sway and pelvic rotation; its height is the highest the legs can reach (knees
never quite straight), low-pass filtered; hip, knee and ankle angles then come from the analytic
leg IK of :mod:`tracker_core.synth.leg_ik`. So a stance foot neither slides nor leaves or enters
the floor. Frames: world (metres, Z up, floor z = 0); headings radians about +z from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, minimum_filter1d

from tracker_core.body.dimensions import BodyDimensions, rest_landmarks
from tracker_core.body.kinematics import forward_kinematics
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.geometry.rotation import rotvec_from_matrix
from tracker_core.synth.leg_ik import (
    check_leg_axes, foot_frame, foot_points, foot_rotation, leg_reach, max_hip_height, min_jerk,
    rot_y, rot_z, solve_leg, wrap,
)


def smooth_below(z: np.ndarray, fps: float, secs: float = 0.05) -> np.ndarray:
    """A smooth curve (N,) that stays at or below ``z``: min-filter, Gaussian, then min with ``z``."""
    n = max(1, int(round(secs * fps)))
    smooth = gaussian_filter1d(minimum_filter1d(z, 2 * n + 1, mode="nearest"), n / 2, mode="nearest")
    return np.minimum(smooth, z)


@dataclass(frozen=True)
class StadiumPath:
    """A closed running-track path: two straights of ``straight`` m joined by half circles of ``radius`` m.

    Centred on the origin, straights along the path frame's x at y = -+radius, turned by ``yaw``
    about +z; walked anticlockwise (seen from above) when ``ccw``, clockwise otherwise. Arc
    length ``s`` (metres) starts at the beginning of the first straight and wraps around.
    """

    straight: float
    radius: float
    yaw: float = 0.0
    ccw: bool = True

    @property
    def length(self) -> float:
        return 2 * self.straight + 2 * math.pi * self.radius

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, 2) m and headings (N,) rad at arc lengths ``s`` (N,)."""
        ls, r = self.straight, self.radius
        u = np.mod(np.asarray(s, float), self.length)
        xy = np.zeros((u.size, 2))
        head = np.zeros(u.size)
        seg = np.searchsorted([ls, ls + math.pi * r, 2 * ls + math.pi * r], u, side="right")
        for k, (cx, y0, th0, sign) in enumerate([(-ls / 2, -r, 0.0, 1.0), (ls / 2, 0.0, 0.0, 1.0),
                                                 (ls / 2, r, math.pi, -1.0), (-ls / 2, 0.0, math.pi, 1.0)]):
            m = seg == k
            start = [0.0, ls, ls + math.pi * r, 2 * ls + math.pi * r][k]
            t = u[m] - start
            if k in (0, 2):  # straight
                xy[m] = np.stack([cx + sign * t, np.full(t.shape, y0)], axis=1)
                head[m] = th0
            else:  # half circle about (cx, 0), starting at angle -pi/2 (k=1) or +pi/2 (k=3)
                ang = (-math.pi / 2 if k == 1 else math.pi / 2) + t / r
                xy[m] = np.stack([cx + r * np.cos(ang), r * np.sin(ang)], axis=1)
                head[m] = ang + math.pi / 2
        if not self.ccw:
            xy[:, 1] *= -1.0
            head = -head
        c, s_ = math.cos(self.yaw), math.sin(self.yaw)
        xy = xy @ np.array([[c, s_], [-s_, c]])
        return xy, wrap(head + self.yaw)


@dataclass(frozen=True)
class GaitParams:
    """One walker's gait. Lengths metres, angles radians, phases in gait cycles."""

    speed: float = 1.2            # m/s along the path
    stride: float = 1.3           # m per gait cycle (two steps)
    step_width: float = 0.12      # m between the footprint lines
    stance: float = 0.6           # fraction of the cycle a foot is on the floor
    heel_strike_pitch: float = 0.25
    toe_off_pitch: float = -0.85
    lift: float = 0.06            # m of extra ankle lift at mid swing
    lean: float = 0.05            # forward trunk lean
    sway: float = 0.02            # m of lateral pelvis sway towards the stance foot
    pelvis_yaw: float = 0.07      # amplitude of pelvic rotation
    arm_swing: float = 0.3        # amplitude of shoulder flexion
    elbow: float = 0.3            # mean elbow flexion
    arm_abduction: float = 0.13   # shoulder roll keeping the arms clear of the hips
    phase: float = 0.0            # right-foot gait phase at t = 0


def _foot_track(path: StadiumPath, side: str, times: np.ndarray, s0: float, g: GaitParams,
                dims: BodyDimensions) -> tuple[np.ndarray, ...]:
    """Ankle targets (N, 3), foot headings (N,), foot pitches (N,), swing progress (N,), pivots.

    Swing progress is in [0, 1) during swing and NaN while the foot is on the floor; the swing
    pitch is provisional (:func:`walk_angles` sets the swing ankle angle itself). While the foot
    is on the floor, ``pivot`` (N, 3) is the world point its heel or toe rests on and ``local``
    (N, 3) that point in the foot frame (NaN / unused in swing).
    """
    heel, toe = foot_points(dims)
    period = g.stride / g.speed
    offset = g.phase + (0.0 if side == "r" else 0.5)
    cyc = times / period + offset
    k = np.floor(cyc)
    c = cyc - k
    lateral = (-0.5 if side == "r" else 0.5) * g.step_width
    t_flat, t_heel_off = 0.1 * g.stance / 0.6, 0.3 * g.stance / 0.6
    mid = 0.5 * (t_flat + t_heel_off)

    def footprint(kk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = s0 + g.speed * period * (kk + mid - offset)
        xy, head = path.at(s)
        normal = np.stack([-np.sin(head), np.cos(head)], axis=1)
        return np.column_stack([xy + lateral * normal, np.full(len(s), dims.ankle_height)]), head

    def planted(fp: np.ndarray, head: np.ndarray, pitch: np.ndarray, pivot: np.ndarray) -> np.ndarray:
        out = np.empty_like(fp)
        for i in range(len(fp)):
            flat_pivot = fp[i] + rot_z(head[i]) @ pivot
            out[i] = flat_pivot - foot_frame(head[i], pitch[i]) @ pivot
        return out

    fp_now, head_now = footprint(k)
    fp_next, head_next = footprint(k + 1)
    pitch = np.zeros_like(c)
    ankle = fp_now.copy()
    head = head_now.copy()
    strike = c < t_flat
    pitch[strike] = g.heel_strike_pitch * (1 - min_jerk(c[strike] / t_flat))
    ankle[strike] = planted(fp_now[strike], head_now[strike], pitch[strike], heel)
    push = (c >= t_heel_off) & (c < g.stance)
    pitch[push] = g.toe_off_pitch * min_jerk((c[push] - t_heel_off) / (g.stance - t_heel_off)) ** 0.8
    ankle[push] = planted(fp_now[push], head_now[push], pitch[push], toe)
    swing = c >= g.stance
    if np.any(swing):
        u = (c[swing] - g.stance) / (1 - g.stance)
        e = min_jerk(u) + u * (1 - u) ** 2  # leaves at speed, arrives at rest
        a0 = planted(fp_now[swing], head_now[swing], np.full(u.shape, g.toe_off_pitch), toe)
        a1 = planted(fp_next[swing], head_next[swing], np.full(u.shape, g.heel_strike_pitch), heel)
        ankle[swing] = a0 + (a1 - a0) * e[:, None]
        ankle[swing, 2] += g.lift * 6.75 * u * (1 - u) ** 2  # peaks at a third of the swing
        pitch[swing] = g.toe_off_pitch + (g.heel_strike_pitch - g.toe_off_pitch) * e
        head[swing] = head_now[swing] + wrap(head_next[swing] - head_now[swing]) * e
    progress = np.full(c.shape, np.nan)
    progress[swing] = (c[swing] - g.stance) / (1 - g.stance)
    # The point the planted foot turns about: the heel at heel strike, then the toe.
    local = np.where((c < t_flat)[:, None], heel, toe)
    pivot = np.full(ankle.shape, np.nan)
    # A short clip can be all swing for one foot: no planted frame, nothing to stack.
    pivot[~swing] = fp_now[~swing] + np.array(
        [rot_z(h) @ o for h, o in zip(head_now[~swing], local[~swing])]).reshape(-1, 3)
    return ankle, head, pitch, progress, pivot, local


def _swing_runs(progress: np.ndarray) -> list[tuple[int, int]]:
    """(first, last + 1) frame index of each contiguous run of swing frames."""
    swing = np.isfinite(progress)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], swing.astype(int), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def _foot_low(skeleton: Skeleton, dims: BodyDimensions, root: np.ndarray, rot: np.ndarray,
              angles: np.ndarray, side: str) -> float:
    """Lowest z of the heel and toe of one foot, metres (forward kinematics of the pose)."""
    kin = forward_kinematics(skeleton, dims, Pose(root, rotvec_from_matrix(rot), angles))
    foot = kin.world_from_link[skeleton.link_index(f"{side}_foot")]
    return float(min((foot[:3, :3] @ p + foot[:3, 3])[2] for p in foot_points(dims)))


def walk_angles(skeleton: Skeleton, dims: BodyDimensions, path: StadiumPath, *, s0: float,
                times: np.ndarray, gait: GaitParams, fps: float,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Root positions (N, 3), root rotations (N, 3, 3) and angles (N, D) of a walk along ``path``.

    ``s0`` is the pelvis's arc length at t = 0; the pelvis advances at ``gait.speed``.
    """
    check_leg_axes(skeleton)
    g = gait
    period = g.stride / g.speed
    n = len(times)
    xy, head = path.at(s0 + g.speed * times)
    c_r = times / period + g.phase
    normal = np.stack([-np.sin(head), np.cos(head)], axis=1)
    xy = xy - (g.sway * np.cos(2 * np.pi * (c_r - 0.19)))[:, None] * normal  # towards the right foot at its mid-stance
    pelvis_head = head + g.pelvis_yaw * np.cos(2 * np.pi * c_r)
    rot = np.stack([rot_z(h) @ rot_y(g.lean) for h in pelvis_head])
    marks = rest_landmarks(dims)
    reach = leg_reach(dims)
    legs = {}
    z = np.full(n, dims.ankle_height + reach)
    for side in ("r", "l"):
        ankle, fhead, fpitch, progress, pivot, local = _foot_track(path, side, times, s0, g, dims)
        hip_off = rot @ marks[f"{side}_hip"]
        z = np.minimum(z, max_hip_height(xy + hip_off[:, :2], ankle, reach) - hip_off[:, 2])
        legs[side] = (ankle, fhead, fpitch, progress, hip_off, pivot, local)
    z = smooth_below(z, fps)
    root = np.column_stack([xy, z])
    angles = np.zeros((n, skeleton.n_dofs))

    pitched = {side: np.zeros(n) for side in legs}  # swing: ankle angle giving the planned foot pitch
    heel, _ = foot_points(dims)

    def leg_angles(side: str, i: int) -> dict[str, float]:
        return {d.name: angles[i, k] for k, d in enumerate(skeleton.dofs) if d.name.startswith(side + "_")}

    def solve(side: str, i: int, ankle_at: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
        """Solve the leg (``yaw``: foot heading minus pelvis heading); returns world_from_foot."""
        sol = solve_leg(side, rot[i], root[i] + legs[side][4][i], ankle_at, thigh=dims.thigh_length,
                        shank=dims.shank_length, hip_yaw=yaw if side == "r" else -yaw, foot_pitch=pitch)
        for name, value in sol.items():
            if name.endswith("ankle_flexion") and not np.isnan(legs[side][3][i]):
                pitched[side][i] = value
            else:
                angles[i, skeleton.dof_index(name)] = value
        return foot_rotation(side, rot[i], sol)

    def plant(side: str, i: int, yaw: float, pitch: float) -> None:
        """Solve with the pivot exactly on its footprint and the foot on its planned heading.

        The foot has no roll or yaw DOF of its own, so its heading follows from the leg: the
        hip yaw is corrected by the heading error, and the ankle target by the pivot error.
        """
        _, head, _, _, _, pivot, local = legs[side]
        target = pivot[i] - foot_frame(head[i], pitch) @ local[i]
        for _ in range(12):
            foot = solve(side, i, target, yaw, pitch)
            error = float(wrap(head[i] - math.atan2(-foot[0, 1], foot[1, 1])))  # heading of the foot's y axis
            miss = pivot[i] - (target + foot @ local[i])
            if abs(error) < 1e-6 and np.linalg.norm(miss) < 1e-6:
                break
            yaw = float(np.clip(yaw + error, -0.75, 0.75))
            target = target + miss

    for side, (ankle, fhead, fpitch, progress, _, pivot, _) in legs.items():
        yaws = np.clip(wrap(fhead - pelvis_head), -0.6, 0.6)
        a_ix = skeleton.dof_index(f"{side}_ankle_flexion")
        a_max = skeleton.upper[a_ix] - 0.03
        for i in np.flatnonzero(np.isnan(progress)):
            pitch = float(fpitch[i])
            plant(side, i, float(yaws[i]), pitch)
            # At the dorsiflexion limit the heel comes up: the foot rolls over its toe instead.
            for _ in range(4):
                excess = angles[i, a_ix] - a_max
                if excess <= 1e-4 or pitch > 0.0:
                    break
                pitch -= excess
                plant(side, i, float(yaws[i]), pitch)
        # In swing the ankle angle leaves its toe-off value smoothly and, over the second half,
        # hands over to the one giving the planned foot pitch; the ankle target is nudged so that
        # the heel lands on its footprint, and raised wherever heel or toe would touch the floor.
        lo, hi = skeleton.lower[a_ix], skeleton.upper[a_ix]
        for first, end in _swing_runs(progress):
            a0 = angles[first - 1, a_ix] if first > 0 else -0.4
            a1 = angles[end, a_ix] if end < n else 0.0
            for i in range(first, end):
                u = float(progress[i])
                blend = float(min_jerk(2 * u - 1))
                free = a0 + (a1 - a0) * float(min_jerk(u))
                planned_heel = ankle[i] + foot_frame(fhead[i], fpitch[i]) @ heel
                target = ankle[i].copy()
                for attempt in range(3):
                    solve(side, i, target, float(yaws[i]), float(fpitch[i]))
                    angles[i, a_ix] = np.clip((1 - blend) * free + blend * pitched[side][i], lo, hi)
                    if attempt < 2:
                        foot = foot_rotation(side, rot[i], leg_angles(side, i))
                        target = target + blend * (planned_heel - (target + foot @ heel))
                for _ in range(3):
                    low = _foot_low(skeleton, dims, root[i], rot[i], angles[i], side)
                    if low >= 0.0:
                        break
                    target[2] -= low
                    solve(side, i, target, float(yaws[i]), float(fpitch[i]))
    for side, other in (("r", 0.5), ("l", 0.0)):  # an arm swings with the opposite leg
        forward = np.cos(2 * np.pi * (c_r + other))
        angles[:, skeleton.dof_index(f"{side}_shoulder_pitch")] = g.arm_swing * forward
        angles[:, skeleton.dof_index(f"{side}_shoulder_roll")] = g.arm_abduction
        angles[:, skeleton.dof_index(f"{side}_elbow_flexion")] = g.elbow + 0.12 * (1 + forward)
    return root, rot, angles
