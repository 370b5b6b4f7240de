"""Analytic inverse kinematics of a leg, and the foot geometry it plants.

:func:`solve_leg` puts the ankle joint at a world point with the foot's toe axis at a wanted
pitch, for a chosen hip yaw, in closed form (law of cosines for the knee, then hip pitch and
roll, then the ankle). It assumes the leg DOF conventions of ``DEFAULT_SKELETON`` (see
:mod:`tracker_core.body.skeleton`): hip ``R = Rx(-+roll) @ Ry(-pitch) @ Rz(+-yaw)`` (right/left),
knee ``Ry(+flexion)``, ankle ``Ry(-flexion)``; :func:`check_leg_axes` verifies a skeleton uses
them. Frames: world metres, Z up; headings radians about +z from +x.
"""

from __future__ import annotations

import math

import numpy as np

from tracker_core.body.dimensions import BodyDimensions, rest_landmarks
from tracker_core.body.skeleton import Skeleton

_EXPECTED_AXES = {  # right-side leg axes; the left side flips x and z
    "hip_roll": (-1.0, 0.0, 0.0), "hip_pitch": (0.0, -1.0, 0.0), "hip_yaw": (0.0, 0.0, 1.0),
    "knee_flexion": (0.0, 1.0, 0.0), "ankle_flexion": (0.0, -1.0, 0.0),
}
KNEE_MIN = 0.08
"""Knee flexion (rad) of the 'straight' leg: the pelvis is never higher than this allows."""


def rot_x(a: float) -> np.ndarray:
    """(3, 3) rotation by ``a`` rad about +x (scalar maths: these run per frame and leg)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """(3, 3) rotation by ``a`` rad about +y."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """(3, 3) rotation by ``a`` rad about +z."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wrap(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def min_jerk(u: np.ndarray | float) -> np.ndarray:
    """Minimum-jerk ease 10u^3 - 15u^4 + 6u^5 of u clipped to [0, 1]: zero speed and acceleration at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def check_leg_axes(skeleton: Skeleton) -> None:
    """Raise ValueError unless the skeleton's leg DOFs have the axes :func:`solve_leg` assumes."""
    for side, mirror in (("r", 1.0), ("l", -1.0)):
        for name, axis in _EXPECTED_AXES.items():
            want = np.array(axis) * (np.array([mirror, 1.0, mirror]))
            got = np.array(skeleton.dofs[skeleton.dof_index(f"{side}_{name}")].axis)
            if not np.allclose(got, want):
                raise ValueError(f"skeleton: DOF {side}_{name} has axis {tuple(got)}, expected "
                                 f"{tuple(want)} (the DEFAULT_SKELETON convention)")


def foot_points(dims: BodyDimensions) -> tuple[np.ndarray, np.ndarray]:
    """Heel and toe (3,) in the foot link frame (origin at the ankle), metres; both on the floor at rest."""
    marks = rest_landmarks(dims)
    return marks["r_heel"] - marks["r_ankle"], marks["r_toe"] - marks["r_ankle"]


def foot_frame(heading: float, pitch: float) -> np.ndarray:
    """world_from_foot rotation (3, 3) of a foot turned to ``heading`` with its toe raised by ``pitch`` rad."""
    return rot_z(heading) @ rot_y(-pitch)


def solve_leg(side: str, world_from_body: np.ndarray, hip: np.ndarray, ankle: np.ndarray, *,
              thigh: float, shank: float, hip_yaw: float = 0.0, foot_pitch: float = 0.0,
              ) -> dict[str, float]:
    """Leg angles putting the ankle at a world point and tilting the foot's toe up by ``foot_pitch``.

    Parameters
    ----------
    side : {"r", "l"}
    world_from_body : ndarray of shape (3, 3)
        Root (pelvis) rotation.
    hip, ankle : ndarray of shape (3,), metres, world
        Hip joint centre and the wanted ankle joint centre. Out-of-reach targets are clamped
        (the leg points at the target, as straight as allowed).
    thigh, shank : float, metres
    hip_yaw : float, radians
        Internal rotation of the hip (chosen, not solved).
    foot_pitch : float, radians
        Wanted angle of the foot's toe axis above the horizontal.

    Returns
    -------
    dict of DOF name -> radians: ``{side}_hip_roll``, ``_hip_pitch``, ``_hip_yaw``,
    ``_knee_flexion``, ``_ankle_flexion``.
    """
    s_roll, s_yaw = (-1.0, 1.0) if side == "r" else (1.0, -1.0)
    d = world_from_body.T @ (np.asarray(ankle, float) - np.asarray(hip, float))
    reach = min(max(np.linalg.norm(d), abs(thigh - shank) + 1e-6), thigh + shank - 1e-9)
    cos_inner = (thigh**2 + shank**2 - reach**2) / (2 * thigh * shank)
    knee = math.pi - math.acos(min(max(cos_inner, -1.0), 1.0))
    d = d * (reach / max(np.linalg.norm(d), 1e-12))
    v = rot_z(s_yaw * hip_yaw) @ np.array([-shank * math.sin(knee), 0.0, -thigh - shank * math.cos(knee)])
    a_xz = math.hypot(v[0], v[2])
    gamma = math.atan2(v[0], -v[2])
    pitch = math.asin(min(max(d[0] / a_xz, -1.0), 1.0)) - gamma
    w = rot_y(-pitch) @ v
    phi = math.atan2(d[2], d[1]) - math.atan2(w[2], w[1])
    phi = float(wrap(phi))
    m = world_from_body @ rot_x(phi) @ rot_y(-pitch) @ rot_z(s_yaw * hip_yaw) @ rot_y(knee)
    # foot x axis = m @ (cos a, 0, sin a); its z component must be sin(foot_pitch)
    r = math.hypot(m[2, 0], m[2, 2])
    delta = math.atan2(m[2, 2], m[2, 0])
    spread = math.acos(min(max(math.sin(foot_pitch) / max(r, 1e-12), -1.0), 1.0))
    ankle_angle = min((float(wrap(delta + spread)), float(wrap(delta - spread))), key=abs)
    return {f"{side}_hip_roll": phi / s_roll, f"{side}_hip_pitch": pitch, f"{side}_hip_yaw": hip_yaw,
            f"{side}_knee_flexion": knee, f"{side}_ankle_flexion": ankle_angle}


def foot_rotation(side: str, world_from_body: np.ndarray, angles: dict[str, float]) -> np.ndarray:
    """world_from_foot rotation (3, 3) of one leg's angles (the DOF names of :func:`solve_leg`)."""
    s_roll, s_yaw = (-1.0, 1.0) if side == "r" else (1.0, -1.0)
    a = {k[2:]: v for k, v in angles.items()}
    return (world_from_body @ rot_x(s_roll * a["hip_roll"]) @ rot_y(-a["hip_pitch"])
            @ rot_z(s_yaw * a["hip_yaw"]) @ rot_y(a["knee_flexion"]) @ rot_y(-a["ankle_flexion"]))


def max_hip_height(hip_xy: np.ndarray, ankle: np.ndarray, leg_reach: float) -> np.ndarray:
    """Highest hip joint z (N,) with the ankle (N, 3) within ``leg_reach`` of the hip at ``hip_xy`` (N, 2)."""
    horiz = np.linalg.norm(hip_xy - ankle[:, :2], axis=1)
    return ankle[:, 2] + np.sqrt(np.maximum(leg_reach**2 - horiz**2, 0.0))


def leg_reach(dims: BodyDimensions) -> float:
    """Hip-to-ankle distance with the knee flexed by :data:`KNEE_MIN`, metres."""
    a, b = dims.thigh_length, dims.shank_length
    return math.sqrt(a * a + b * b + 2 * a * b * math.cos(KNEE_MIN))
