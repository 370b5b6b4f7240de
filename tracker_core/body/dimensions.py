"""Body dimensions (metres) and the rest geometry they define.

:class:`BodyDimensions` holds segment lengths, widths and radii. The default is an adult of
1.75 m; :meth:`BodyDimensions.from_height` scales anthropometric proportions of stature
(Drillis & Contini segment ratios as tabulated by Winter, *Biomechanics and Motor Control of
Human Movement*, Fig. 4.1: hip 0.530 H, knee 0.285 H, ankle 0.039 H, shoulder 0.818 H,
chin 0.870 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, foot 0.152 H x 0.055 H).
Widths and radii are scaled with height too, which is a simplification.

:func:`rest_landmarks` is the one place where dimensions become positions: every joint's and
marker landmark's position in the body frame in the rest pose (standing, facing +x, left +y,
z up, origin at the pelvis centre midway between the hip joints). :func:`rest_joint_offsets`
derives the joint offsets used by forward kinematics from it.

Files: :func:`save_dimensions` / :func:`load_dimensions` read and write a flat table of the
field names below, in metres, as TOML (``.toml``) or JSON (``.json``).
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import tomli_w

from tracker_core.errors import BodyModelError
from tracker_core.io import write_text_atomic

if TYPE_CHECKING:
    from tracker_core.body.skeleton import Skeleton

DEFAULT_HEIGHT = 1.75

# Each field as a fraction of stature H.
_RATIOS = {
    "height": 1.0,
    "shoulder_width": 0.208,   # between shoulder joint centres (outer width 0.259 H)
    "hip_width": 0.105,        # between hip joint centres (outer hip width 0.191 H)
    "torso_length": 0.300,     # pelvis centre (0.530 H) to neck base (0.830 H)
    "lumbar_height": 0.070,    # pelvis centre up to the spine joint (waist)
    "shoulder_drop": 0.012,    # neck base down to the shoulder joint centres (0.818 H)
    "neck_length": 0.040,      # neck base to chin level (0.870 H)
    "head_height": 0.130,      # chin to crown
    "upper_arm_length": 0.186,
    "forearm_length": 0.146,
    "hand_length": 0.108,      # wrist to fingertip
    "thigh_length": 0.245,
    "shank_length": 0.246,
    "foot_length": 0.152,      # heel to toe
    "heel_length": 0.038,      # heel back to below the ankle joint
    "ankle_height": 0.039,     # floor to ankle joint
    "head_width": 0.088,
    "head_depth": 0.110,
    "neck_radius": 0.030,
    "chest_width": 0.160,
    "chest_depth": 0.110,
    "waist_width": 0.145,
    "waist_depth": 0.100,
    "pelvis_width": 0.180,
    "pelvis_depth": 0.110,
    "upper_arm_radius": 0.025,
    "forearm_radius": 0.021,   # at the elbow
    "wrist_radius": 0.016,
    "hand_width": 0.050,
    "hand_thickness": 0.016,
    "thigh_radius": 0.043,     # at the hip
    "knee_radius": 0.030,
    "shank_radius": 0.031,     # calf
    "ankle_radius": 0.018,
    "foot_width": 0.055,
}


def _d(name: str) -> float:
    return round(_RATIOS[name] * DEFAULT_HEIGHT, 6)


@dataclass(frozen=True)
class BodyDimensions:
    """Segment lengths, widths and radii of one person, metres (all > 0).

    Lengths are joint-centre to joint-centre; widths and depths are full breadths of the
    surface (left-right and front-back); radii are of the limb surfaces. ``height`` is the
    stature the other values were scaled from; the model itself does not use it.
    """

    height: float = _d("height")
    shoulder_width: float = _d("shoulder_width")
    hip_width: float = _d("hip_width")
    torso_length: float = _d("torso_length")
    lumbar_height: float = _d("lumbar_height")
    shoulder_drop: float = _d("shoulder_drop")
    neck_length: float = _d("neck_length")
    head_height: float = _d("head_height")
    upper_arm_length: float = _d("upper_arm_length")
    forearm_length: float = _d("forearm_length")
    hand_length: float = _d("hand_length")
    thigh_length: float = _d("thigh_length")
    shank_length: float = _d("shank_length")
    foot_length: float = _d("foot_length")
    heel_length: float = _d("heel_length")
    ankle_height: float = _d("ankle_height")
    head_width: float = _d("head_width")
    head_depth: float = _d("head_depth")
    neck_radius: float = _d("neck_radius")
    chest_width: float = _d("chest_width")
    chest_depth: float = _d("chest_depth")
    waist_width: float = _d("waist_width")
    waist_depth: float = _d("waist_depth")
    pelvis_width: float = _d("pelvis_width")
    pelvis_depth: float = _d("pelvis_depth")
    upper_arm_radius: float = _d("upper_arm_radius")
    forearm_radius: float = _d("forearm_radius")
    wrist_radius: float = _d("wrist_radius")
    hand_width: float = _d("hand_width")
    hand_thickness: float = _d("hand_thickness")
    thigh_radius: float = _d("thigh_radius")
    knee_radius: float = _d("knee_radius")
    shank_radius: float = _d("shank_radius")
    ankle_radius: float = _d("ankle_radius")
    foot_width: float = _d("foot_width")

    def __post_init__(self) -> None:
        _validate(self, "BodyDimensions")

    @classmethod
    def from_height(cls, height: float) -> BodyDimensions:
        """Dimensions of a person of stature ``height`` (metres) from standard proportions."""
        h = _checked_value("BodyDimensions.from_height", "height", height)
        return cls(**{name: ratio * h for name, ratio in _RATIOS.items()})

    @property
    def hip_height(self) -> float:
        """Height of the pelvis centre above the floor when standing at rest, metres."""
        return self.ankle_height + self.shank_length + self.thigh_length


FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(BodyDimensions))


def _checked_value(source: str, name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise BodyModelError(source, name, f"{value!r} is not a number", "a length in metres")
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise BodyModelError(source, name, f"{v}", "a finite length > 0 m")
    return v


def _validate(dims: BodyDimensions, source: str) -> None:
    for name in FIELD_NAMES:
        object.__setattr__(dims, name, _checked_value(source, name, getattr(dims, name)))
    if dims.lumbar_height + dims.shoulder_drop >= dims.torso_length:
        raise BodyModelError(
            source, "lumbar_height", f"{dims.lumbar_height} + shoulder_drop {dims.shoulder_drop}",
            f"less than torso_length {dims.torso_length}",
        )
    if dims.heel_length >= dims.foot_length:
        raise BodyModelError(source, "heel_length", f"{dims.heel_length}",
                             f"less than foot_length {dims.foot_length}")


def rest_landmarks(dims: BodyDimensions) -> dict[str, np.ndarray]:
    """Rest-pose positions of the joints and marker landmarks in the body frame.

    Parameters
    ----------
    dims : BodyDimensions

    Returns
    -------
    dict of str -> ndarray of shape (3,), metres, body frame
        Keys: ``pelvis_centre``, ``spine``, ``neck`` (neck base), ``head_centre``,
        ``head_top``, and per side ``s`` in ``r``/``l``: ``s_shoulder``, ``s_elbow``,
        ``s_wrist``, ``s_hand_centre``, ``s_fingertip``, ``s_hip``, ``s_knee``, ``s_ankle``,
        ``s_heel``, ``s_toe`` (heel and toe on the floor).
    """
    d = dims
    out = {
        "pelvis_centre": (0.0, 0.0, 0.0),
        "spine": (0.0, 0.0, d.lumbar_height),
        "neck": (0.0, 0.0, d.torso_length),
        "head_centre": (0.0, 0.0, d.torso_length + d.neck_length + d.head_height / 2),
        "head_top": (0.0, 0.0, d.torso_length + d.neck_length + d.head_height),
    }
    for side, sign in (("r", -1.0), ("l", 1.0)):
        zs = d.torso_length - d.shoulder_drop
        ys, yh = sign * d.shoulder_width / 2, sign * d.hip_width / 2
        za = -(d.thigh_length + d.shank_length)
        out.update({
            f"{side}_shoulder": (0.0, ys, zs),
            f"{side}_elbow": (0.0, ys, zs - d.upper_arm_length),
            f"{side}_wrist": (0.0, ys, zs - d.upper_arm_length - d.forearm_length),
            f"{side}_hand_centre": (0.0, ys, zs - d.upper_arm_length - d.forearm_length
                                    - d.hand_length / 2),
            f"{side}_fingertip": (0.0, ys, zs - d.upper_arm_length - d.forearm_length
                                  - d.hand_length),
            f"{side}_hip": (0.0, yh, 0.0),
            f"{side}_knee": (0.0, yh, -d.thigh_length),
            f"{side}_ankle": (0.0, yh, za),
            f"{side}_heel": (-d.heel_length, yh, za - d.ankle_height),
            f"{side}_toe": (d.foot_length - d.heel_length, yh, za - d.ankle_height),
        })
    return {k: np.array(v, dtype=np.float64) for k, v in out.items()}


def rest_link_origins(skeleton: Skeleton, dims: BodyDimensions) -> np.ndarray:
    """Rest-pose origin of every link frame in the body frame.

    Returns
    -------
    ndarray of shape (L, 3), metres, body frame, in ``skeleton.links`` order
        The root's origin is the pelvis centre; every other link's is its proximal joint.
    """
    marks = rest_landmarks(dims)
    origins = np.zeros((skeleton.n_links, 3))
    origins[0] = marks["pelvis_centre"]
    for joint, child in zip(skeleton.joints, skeleton.joint_child):
        if joint.name not in marks:
            raise BodyModelError("skeleton", f"joints.{joint.name}", "has no rest position",
                                 f"one of {', '.join(marks)}")
        origins[child] = marks[joint.name]
    return origins


def rest_joint_offsets(skeleton: Skeleton, dims: BodyDimensions) -> np.ndarray:
    """Each joint's position in its parent link frame (constant, since frames are rigid).

    Parameters
    ----------
    skeleton : Skeleton
    dims : BodyDimensions

    Returns
    -------
    ndarray of shape (J, 3), metres, parent link frame, in ``skeleton.joints`` order
    """
    origins = rest_link_origins(skeleton, dims)
    return origins[skeleton.joint_child] - origins[skeleton.joint_parent]


def save_dimensions(path: str | Path, dims: BodyDimensions) -> None:
    """Write ``dims`` to ``path`` (``.toml`` or ``.json``), atomically; values in metres."""
    path = Path(path)
    values = asdict(dims)
    if path.suffix.lower() == ".toml":
        text = "# fieldtrack body dimensions, metres\n" + tomli_w.dumps(values)
    elif path.suffix.lower() == ".json":
        text = json.dumps(values, indent=2) + "\n"
    else:
        raise BodyModelError(path, None, f"unknown extension {path.suffix!r}", "'.toml' or '.json'")
    write_text_atomic(path, text)


def load_dimensions(path: str | Path) -> BodyDimensions:
    """Read dimensions written by :func:`save_dimensions` (or by hand).

    Missing fields take the proportional value for the file's ``height`` (or for the default
    1.75 m when ``height`` is missing too). Unknown fields, non-numbers, NaN and values <= 0
    raise :class:`~tracker_core.errors.BodyModelError` naming the file and field.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise BodyModelError(path, None, f"unknown extension {path.suffix!r}", "'.toml' or '.json'")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise BodyModelError(path, None, f"cannot be read ({exc.strerror})", "a readable file") from None
    try:
        data = tomllib.loads(text) if suffix == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise BodyModelError(path, None, f"not valid {suffix[1:].upper()} ({exc})",
                             "a flat table of lengths in metres") from None
    if not isinstance(data, dict):
        raise BodyModelError(path, None, f"top level is a {type(data).__name__}", "a table")
    unknown = sorted(set(data) - set(FIELD_NAMES))
    if unknown:
        raise BodyModelError(path, unknown[0], "unknown field", f"one of {', '.join(FIELD_NAMES)}")
    values = {k: _checked_value(str(path), k, v) for k, v in data.items()}
    base = BodyDimensions.from_height(values.get("height", DEFAULT_HEIGHT))
    try:
        return BodyDimensions(**{**asdict(base), **values})
    except BodyModelError as exc:
        raise BodyModelError(path, exc.field, exc.problem, exc.expected) from None
