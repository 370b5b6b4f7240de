"""The kinematic tree of the body model, as data.

The paper's body (METHOD.md, Fig. 2) has 14 links joined by 13 joints with 21 DOF: shoulders
and hips 3 DOF (roll, pitch, yaw), elbows and knees 1 DOF, neck, wrists and ankles 1 DOF each.
Here the paper's rigid *torso* is split into two segments, ``pelvis`` and ``chest``, joined by a
``spine`` joint whose DOFs (``spine_pitch``, ``spine_roll``) are inactive by default, so in the
paper's configuration the torso stays one rigid link. The link list therefore holds 15
segments and the joint list 14 joints; :data:`PAPER_LINKS` maps the paper's 14 links onto them.

Everything about the tree is plain data: :class:`LinkSpec`, :class:`JointSpec` and
:class:`DofSpec` rows gathered in a :class:`Skeleton`. Adding a DOF is adding a row.

Frames
------
Every link frame has its origin at the link's proximal joint (the root link ``pelvis``: at the
pelvis centre, midway between the hip joints) and axes parallel to the body frame in the rest
pose: standing upright, arms hanging at the sides with palms facing the thighs, legs straight,
feet forward, facing +x, left = +y, z up.

A joint's rotation (child link frame relative to the parent link frame, about the joint) is the
product of its DOF rotations in listed order, ``R = R(a_1, q_1) @ R(a_2, q_2) @ ...``. Each axis
``a_k`` is a unit vector in the parent link frame as left by the preceding DOFs of the same
joint (it is the parent frame itself for the first DOF, or whenever the preceding angles are 0).

Sign conventions (positive angle):

- shoulder/hip ``roll``: abduction (the limb swings out sideways, away from the body);
- shoulder/hip ``pitch``: flexion (the limb swings forward);
- shoulder/hip ``yaw``: internal rotation about the limb's long axis;
- elbow ``flexion``: the forearm comes forward and up; knee ``flexion``: the shank goes back;
- ``neck_flexion``: the head nods forward; wrist ``flexion``: the hand bends towards the palm
  (medially at rest); ankle ``flexion``: dorsiflexion, toes up;
- ``spine_pitch``: the chest bends forward; ``spine_roll``: the chest leans to the person's right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from tracker_core.errors import BodyModelError

DOF_KINDS = ("roll", "pitch", "yaw", "flexion")


@dataclass(frozen=True)
class LinkSpec:
    """One rigid segment of the body.

    Parameters
    ----------
    name : str
        Segment name, e.g. ``"r_forearm"``.
    paper_link : str
        The link of the paper's 14-link model this segment belongs to (``"torso"`` for both
        ``pelvis`` and ``chest``).
    """

    name: str
    paper_link: str


@dataclass(frozen=True)
class JointSpec:
    """A joint: where ``child`` hangs from ``parent``.

    Parameters
    ----------
    name : str
        Joint name, e.g. ``"r_elbow"``; also the name of its rest position in
        :func:`tracker_core.body.dimensions.rest_landmarks`.
    parent : str
        Parent link name.
    child : str
        Child link name; its frame's origin is this joint.
    """

    name: str
    parent: str
    child: str


@dataclass(frozen=True)
class DofSpec:
    """One rotational degree of freedom of a joint.

    Parameters
    ----------
    name : str
        E.g. ``"r_shoulder_roll"``.
    joint : str
        The joint it turns.
    axis : tuple of 3 floats
        Unit rotation axis in the parent link frame (see the module docstring).
    kind : {"roll", "pitch", "yaw", "flexion"}
    group : str
        Gain group, e.g. ``"shoulder"``, ``"elbow"``, ``"spine"``.
    lower, upper : float
        Joint limits, radians; the rest angle 0 must lie within them.
    active_by_default : bool
        Whether the tracker updates it unless told otherwise.
    """

    name: str
    joint: str
    axis: tuple[float, float, float]
    kind: str
    group: str
    lower: float
    upper: float
    active_by_default: bool = True

    def __post_init__(self) -> None:
        src = "DofSpec"
        axis = tuple(float(v) for v in np.asarray(self.axis, dtype=np.float64).reshape(-1))
        if len(axis) != 3 or not all(math.isfinite(v) for v in axis):
            raise BodyModelError(src, f"{self.name}.axis", f"{self.axis!r}", "3 finite numbers")
        if abs(math.sqrt(sum(v * v for v in axis)) - 1.0) > 1e-9:
            raise BodyModelError(src, f"{self.name}.axis", f"norm of {axis}", "a unit vector")
        object.__setattr__(self, "axis", axis)
        if self.kind not in DOF_KINDS:
            raise BodyModelError(src, f"{self.name}.kind", f"{self.kind!r}", f"one of {DOF_KINDS}")
        if not (self.lower <= 0.0 <= self.upper) or self.lower >= self.upper:
            raise BodyModelError(
                src, f"{self.name}.limits", f"[{self.lower}, {self.upper}]", "lower <= 0 <= upper"
            )


@dataclass(frozen=True)
class Skeleton:
    """The kinematic tree: links, joints and DOFs, in a fixed order.

    ``links[0]`` is the root (its world pose is the pose's root position and rotation). Joints
    are listed parents first: a joint's parent link is the root or the child of an earlier
    joint. DOF order is the order of ``Pose.angles``.

    Derived arrays (read-only): ``axes`` (D, 3) DOF axes in the parent frame, ``lower`` and
    ``upper`` (D,) radians, ``active_by_default`` (D,) bool, ``joint_parent`` and
    ``joint_child`` (J,) link indices, ``dof_joint`` (D,) joint indices, ``below`` (J, L) bool:
    which links each joint moves.
    """

    links: tuple[LinkSpec, ...]
    joints: tuple[JointSpec, ...]
    dofs: tuple[DofSpec, ...]
    _derived: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", tuple(self.links))
        object.__setattr__(self, "joints", tuple(self.joints))
        object.__setattr__(self, "dofs", tuple(self.dofs))
        src = "Skeleton"
        for kind, rows in (("link", self.links), ("joint", self.joints), ("dof", self.dofs)):
            names = [r.name for r in rows]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise BodyModelError(src, f"{kind}s", f"duplicate names {dup}", "unique names")
        if not self.links:
            raise BodyModelError(src, "links", "empty", "at least the root link")
        link_ix = {ln.name: i for i, ln in enumerate(self.links)}
        joint_ix = {jt.name: i for i, jt in enumerate(self.joints)}
        placed = {self.links[0].name}
        for jt in self.joints:
            if jt.parent not in placed:
                raise BodyModelError(
                    src, f"joints.{jt.name}.parent", f"{jt.parent!r} is not placed yet",
                    "the root link or the child of an earlier joint",
                )
            if jt.child not in link_ix or jt.child in placed:
                raise BodyModelError(
                    src, f"joints.{jt.name}.child", f"{jt.child!r}", "a link not yet placed"
                )
            placed.add(jt.child)
        missing = [ln.name for ln in self.links if ln.name not in placed]
        if missing:
            raise BodyModelError(src, "links", f"{missing} hang from no joint", "a joint each")
        for d in self.dofs:
            if d.joint not in joint_ix:
                raise BodyModelError(src, f"dofs.{d.name}.joint", f"{d.joint!r}", "a joint name")

        n_links, n_joints = len(self.links), len(self.joints)
        parent = np.array([link_ix[j.parent] for j in self.joints], dtype=np.intp)
        child = np.array([link_ix[j.child] for j in self.joints], dtype=np.intp)
        below = np.zeros((n_joints, n_links), dtype=bool)
        for j in range(n_joints - 1, -1, -1):  # children come after parents
            below[j, child[j]] = True
            for k in range(j + 1, n_joints):
                if parent[k] == child[j]:
                    below[j] |= below[k]
        derived = {
            "link_ix": link_ix,
            "joint_ix": joint_ix,
            "dof_ix": {d.name: i for i, d in enumerate(self.dofs)},
            "axes": np.array([d.axis for d in self.dofs], dtype=np.float64).reshape(-1, 3),
            "lower": np.array([d.lower for d in self.dofs], dtype=np.float64),
            "upper": np.array([d.upper for d in self.dofs], dtype=np.float64),
            "active": np.array([d.active_by_default for d in self.dofs], dtype=bool),
            "joint_parent": parent,
            "joint_child": child,
            "dof_joint": np.array([joint_ix[d.joint] for d in self.dofs], dtype=np.intp),
            "below": below,
        }
        for v in derived.values():
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        object.__setattr__(self, "_derived", derived)
        object.__setattr__(self, "_hash", hash((self.links, self.joints, self.dofs)))

    def __hash__(self) -> int:  # cached: the tracker looks skeletons up per call
        return self._hash

    n_dofs = property(lambda self: len(self.dofs), doc="Number of DOFs, D.")
    n_links = property(lambda self: len(self.links), doc="Number of links, L.")
    n_joints = property(lambda self: len(self.joints), doc="Number of joints, J.")
    dof_names = property(lambda self: tuple(d.name for d in self.dofs))
    link_names = property(lambda self: tuple(ln.name for ln in self.links))
    joint_names = property(lambda self: tuple(j.name for j in self.joints))
    axes = property(lambda self: self._derived["axes"])
    lower = property(lambda self: self._derived["lower"])
    upper = property(lambda self: self._derived["upper"])
    active_by_default = property(lambda self: self._derived["active"])
    joint_parent = property(lambda self: self._derived["joint_parent"])
    joint_child = property(lambda self: self._derived["joint_child"])
    dof_joint = property(lambda self: self._derived["dof_joint"])
    below = property(lambda self: self._derived["below"])

    def _lookup(self, table: str, kind: str, name: str) -> int:
        try:
            return self._derived[table][name]
        except KeyError:
            known = ", ".join(self._derived[table])
            raise BodyModelError("skeleton", kind, f"unknown name {name!r}", f"one of {known}") from None

    def dof_index(self, name: str) -> int:
        """Index of DOF ``name`` in ``dofs`` (and in ``Pose.angles``)."""
        return self._lookup("dof_ix", "dof", name)

    def link_index(self, name: str) -> int:
        """Index of link ``name`` in ``links`` (and in ``Kinematics.world_from_link``)."""
        return self._lookup("link_ix", "link", name)

    def joint_index(self, name: str) -> int:
        """Index of joint ``name`` in ``joints`` (and in ``Kinematics.joint_positions``)."""
        return self._lookup("joint_ix", "joint", name)

    def dofs_of_joint(self, name: str) -> tuple[int, ...]:
        """Indices of the DOFs of joint ``name``, in rotation order."""
        j = self.joint_index(name)
        return tuple(int(i) for i in np.flatnonzero(self.dof_joint == j))

    def dofs_in_group(self, group: str) -> tuple[int, ...]:
        """Indices of the DOFs whose gain group is ``group``."""
        return tuple(i for i, d in enumerate(self.dofs) if d.group == group)

    def links_below(self, joint: str) -> tuple[int, ...]:
        """Indices of the links that joint ``joint`` moves (its child and everything below)."""
        return tuple(int(i) for i in np.flatnonzero(self.below[self.joint_index(joint)]))


def _sym(side: str, vec: tuple[float, float, float], mirror: tuple[int, int, int]):
    """Axis for ``side``: the right side's ``vec`` with components negated where ``mirror``."""
    if side == "r":
        return vec
    return tuple(float(-v if m else v) for v, m in zip(vec, mirror))


def _limb_rows(side: str) -> tuple[list, list, list]:
    s = side
    links = [LinkSpec(f"{s}_upper_arm", f"{s}_upper_arm"), LinkSpec(f"{s}_forearm", f"{s}_forearm"),
             LinkSpec(f"{s}_hand", f"{s}_hand")]
    legs = [LinkSpec(f"{s}_thigh", f"{s}_thigh"), LinkSpec(f"{s}_shank", f"{s}_shank"),
            LinkSpec(f"{s}_foot", f"{s}_foot")]
    arm_joints = [JointSpec(f"{s}_shoulder", "chest", f"{s}_upper_arm"),
                  JointSpec(f"{s}_elbow", f"{s}_upper_arm", f"{s}_forearm"),
                  JointSpec(f"{s}_wrist", f"{s}_forearm", f"{s}_hand")]
    leg_joints = [JointSpec(f"{s}_hip", "pelvis", f"{s}_thigh"),
                  JointSpec(f"{s}_knee", f"{s}_thigh", f"{s}_shank"),
                  JointSpec(f"{s}_ankle", f"{s}_shank", f"{s}_foot")]
    # Right-side axes; the left side mirrors y -> -y, so roll (x) and yaw (z) axes flip sign.
    flip_xz = (1, 0, 1)
    flip_x = (1, 0, 0)
    arm_dofs = [
        DofSpec(f"{s}_shoulder_roll", f"{s}_shoulder", _sym(s, (-1.0, 0.0, 0.0), flip_xz), "roll",
                "shoulder", -0.6, 3.1),
        DofSpec(f"{s}_shoulder_pitch", f"{s}_shoulder", (0.0, -1.0, 0.0), "pitch", "shoulder",
                -1.0, 3.1),
        DofSpec(f"{s}_shoulder_yaw", f"{s}_shoulder", _sym(s, (0.0, 0.0, 1.0), flip_xz), "yaw",
                "shoulder", -1.6, 1.6),
        DofSpec(f"{s}_elbow_flexion", f"{s}_elbow", (0.0, -1.0, 0.0), "flexion", "elbow", 0.0, 2.6),
        DofSpec(f"{s}_wrist_flexion", f"{s}_wrist", _sym(s, (1.0, 0.0, 0.0), flip_x), "flexion",
                "wrist", -1.2, 1.4, active_by_default=False),
    ]
    leg_dofs = [
        DofSpec(f"{s}_hip_roll", f"{s}_hip", _sym(s, (-1.0, 0.0, 0.0), flip_xz), "roll", "hip",
                -0.5, 0.9),
        DofSpec(f"{s}_hip_pitch", f"{s}_hip", (0.0, -1.0, 0.0), "pitch", "hip", -0.5, 2.3),
        DofSpec(f"{s}_hip_yaw", f"{s}_hip", _sym(s, (0.0, 0.0, 1.0), flip_xz), "yaw", "hip",
                -0.8, 0.8),
        DofSpec(f"{s}_knee_flexion", f"{s}_knee", (0.0, 1.0, 0.0), "flexion", "knee", 0.0, 2.5),
        DofSpec(f"{s}_ankle_flexion", f"{s}_ankle", (0.0, -1.0, 0.0), "flexion", "ankle",
                -0.9, 0.4, active_by_default=False),
    ]
    return links + legs, arm_joints + leg_joints, arm_dofs + leg_dofs


def _default_skeleton() -> Skeleton:
    links = [LinkSpec("pelvis", "torso"), LinkSpec("chest", "torso"), LinkSpec("head", "head")]
    joints = [JointSpec("spine", "pelvis", "chest"), JointSpec("neck", "chest", "head")]
    dofs = [
        DofSpec("spine_pitch", "spine", (0.0, 1.0, 0.0), "pitch", "spine", -0.5, 1.4,
                active_by_default=False),
        DofSpec("spine_roll", "spine", (1.0, 0.0, 0.0), "roll", "spine", -0.6, 0.6,
                active_by_default=False),
        DofSpec("neck_flexion", "neck", (0.0, 1.0, 0.0), "flexion", "neck", -0.9, 1.1,
                active_by_default=False),
    ]
    rl, rj, rd = _limb_rows("r")
    ll, lj, ld = _limb_rows("l")
    # Order: arms then legs, right then left: links follow their joints.
    links += rl[:3] + ll[:3] + rl[3:] + ll[3:]
    joints += rj[:3] + lj[:3] + rj[3:] + lj[3:]
    dofs += rd[:5] + ld[:5] + rd[5:] + ld[5:]
    return Skeleton(tuple(links), tuple(joints), tuple(dofs))


DEFAULT_SKELETON: Skeleton = _default_skeleton()
"""15 links, 14 joints, 23 DOF: the paper's 21 plus the inactive ``spine_pitch``/``spine_roll``."""

PAPER_LINKS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {name: tuple(ln.name for ln in DEFAULT_SKELETON.links if ln.paper_link == name)
     for name in dict.fromkeys(ln.paper_link for ln in DEFAULT_SKELETON.links)}
)
"""The paper's 14 links -> the segments of :data:`DEFAULT_SKELETON` that make each one up."""

PAPER_JOINTS: tuple[str, ...] = tuple(
    j.name for j in DEFAULT_SKELETON.joints
    if DEFAULT_SKELETON.links[DEFAULT_SKELETON.link_index(j.parent)].paper_link
    != DEFAULT_SKELETON.links[DEFAULT_SKELETON.link_index(j.child)].paper_link
)
"""The paper's 13 joints (every joint but ``spine``, which is inside the paper's torso)."""

PAPER_DOFS: tuple[str, ...] = tuple(d.name for d in DEFAULT_SKELETON.dofs if d.joint in PAPER_JOINTS)
"""The paper's 21 DOF names."""
