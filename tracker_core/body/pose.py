"""The pose of one person: root position, root rotation and joint angles.

A :class:`Pose` is a frozen value; every change makes a new one. Its angles are in the order
of ``skeleton.dofs``, so the skeleton is passed to the methods that use names.

JSON form (what ``fieldtrack track --init POSE.json`` reads), metres and radians::

    {"persons": [
      {"root_position": [0.0, 0.0, 0.93],      # world, metres
       "root_rotvec": [0.0, 0.0, 1.57],        # world_from_body, radians
       "angles": {"r_elbow_flexion": 1.2, "l_knee_flexion": 0.4}}
    ]}

Angles left out are 0 (the rest pose). :func:`load_poses_json` also accepts a bare list of
persons or a single person's object.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import BodyModelError
from tracker_core.io import write_text_atomic


def _vector(source: str, name: str, value: Any, length: int | None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise BodyModelError(source, name, f"{value!r} is not numeric", "numbers") from None
    if arr.ndim != 1 or (length is not None and arr.shape[0] != length):
        raise BodyModelError(source, name, f"shape {arr.shape}",
                             f"({length},)" if length is not None else "a 1-D array")
    if not np.all(np.isfinite(arr)):
        raise BodyModelError(source, name, f"{arr.tolist()} has NaN or infinite values",
                             "finite numbers")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Pose:
    """One person's pose.

    Attributes
    ----------
    root_position : ndarray of shape (3,), float64, metres, world
        Position of the root link origin (the pelvis centre).
    root_rotvec : ndarray of shape (3,), float64, radians
        Rotation vector of ``world_from_body`` (the root link's orientation).
    angles : ndarray of shape (D,), float64, radians
        Joint angles in ``skeleton.dofs`` order.

    All three are read-only copies; make changed poses with :meth:`with_angles`,
    :meth:`with_root` or :func:`dataclasses.replace`.
    """

    root_position: np.ndarray
    root_rotvec: np.ndarray
    angles: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "root_position", _vector("Pose", "root_position", self.root_position, 3))
        object.__setattr__(self, "root_rotvec", _vector("Pose", "root_rotvec", self.root_rotvec, 3))
        object.__setattr__(self, "angles", _vector("Pose", "angles", self.angles, None))

    @classmethod
    def rest(cls, skeleton: Skeleton, root_position: Sequence[float] = (0.0, 0.0, 0.0),
             root_rotvec: Sequence[float] = (0.0, 0.0, 0.0)) -> Pose:
        """All angles 0 (standing, arms down, facing the root's +x), at ``root_position``.

        For feet on the floor use ``root_position=(x, y, dims.hip_height)``.
        """
        return cls(np.asarray(root_position), np.asarray(root_rotvec), np.zeros(skeleton.n_dofs))

    def _check(self, skeleton: Skeleton, source: str = "Pose") -> None:
        if self.angles.shape[0] != skeleton.n_dofs:
            raise BodyModelError(source, "angles", f"{self.angles.shape[0]} values",
                                 f"{skeleton.n_dofs} (one per skeleton DOF)")

    def angle(self, skeleton: Skeleton, name: str) -> float:
        """Angle of DOF ``name``, radians."""
        self._check(skeleton)
        return float(self.angles[skeleton.dof_index(name)])

    def with_angles(self, skeleton: Skeleton, /, **angles: float) -> Pose:
        """A copy with the named angles (radians) set, e.g. ``with_angles(sk, r_knee_flexion=1.0)``."""
        self._check(skeleton)
        new = self.angles.copy()
        for name, value in angles.items():
            v = float(value)
            if not math.isfinite(v):
                raise BodyModelError("Pose", name, f"{value!r}", "a finite angle in radians")
            new[skeleton.dof_index(name)] = v
        return Pose(self.root_position, self.root_rotvec, new)

    def with_angle(self, skeleton: Skeleton, name: str, value: float) -> Pose:
        """A copy with DOF ``name`` set to ``value`` radians."""
        return self.with_angles(skeleton, **{name: value})

    def with_root(self, *, position: Sequence[float] | None = None,
                  rotvec: Sequence[float] | None = None) -> Pose:
        """A copy with the root position (metres, world) and/or rotation vector replaced."""
        return Pose(self.root_position if position is None else np.asarray(position),
                    self.root_rotvec if rotvec is None else np.asarray(rotvec), self.angles)

    def clipped(self, skeleton: Skeleton) -> Pose:
        """A copy with every angle clipped to ``[dof.lower, dof.upper]``."""
        self._check(skeleton)
        return Pose(self.root_position, self.root_rotvec,
                    np.clip(self.angles, skeleton.lower, skeleton.upper))

    def to_dict(self, skeleton: Skeleton) -> dict[str, Any]:
        """JSON-ready form with named angles (see the module docstring)."""
        self._check(skeleton)
        return {
            "root_position": [float(v) for v in self.root_position],
            "root_rotvec": [float(v) for v in self.root_rotvec],
            "angles": {d.name: float(a) for d, a in zip(skeleton.dofs, self.angles)},
        }

    @classmethod
    def from_dict(cls, skeleton: Skeleton, data: Any, *, source: str = "pose") -> Pose:
        """Parse the form of :meth:`to_dict`; missing angles and root fields are 0.

        ``angles`` may also be a list of ``skeleton.n_dofs`` radians in skeleton order.

        Raises
        ------
        BodyModelError
            On unknown keys or DOF names, NaN, non-numbers or wrong lengths, naming ``source``.
        """
        if not isinstance(data, dict):
            raise BodyModelError(source, None, f"a {type(data).__name__}",
                                 "an object with root_position, root_rotvec, angles")
        unknown = sorted(set(data) - {"root_position", "root_rotvec", "angles"})
        if unknown:
            raise BodyModelError(source, unknown[0], "unknown key",
                                 "root_position, root_rotvec or angles")
        position = _vector(source, "root_position", data.get("root_position", [0.0] * 3), 3)
        rotvec = _vector(source, "root_rotvec", data.get("root_rotvec", [0.0] * 3), 3)
        named = data.get("angles", {})
        if isinstance(named, list):  # positional form: one value per DOF, skeleton order
            return cls(position, rotvec, _vector(source, "angles", named, skeleton.n_dofs))
        if not isinstance(named, dict):
            raise BodyModelError(source, "angles", f"a {type(named).__name__}",
                                 "an object of DOF name -> radians")
        angles = np.zeros(skeleton.n_dofs)
        for name, value in named.items():
            if name not in skeleton.dof_names:
                raise BodyModelError(source, f"angles.{name}", "unknown DOF",
                                     f"one of {', '.join(skeleton.dof_names)}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise BodyModelError(source, f"angles.{name}", f"{value!r}",
                                     "a finite angle in radians")
            angles[skeleton.dof_index(name)] = float(value)
        return cls(position, rotvec, angles)


def save_poses_json(path: str | Path, skeleton: Skeleton, poses_per_person: Sequence[Pose]) -> None:
    """Write one pose per person to ``path`` as ``{"persons": [...]}``, atomically."""
    persons = [pose.to_dict(skeleton) for pose in poses_per_person]
    write_text_atomic(Path(path), json.dumps({"persons": persons}, indent=2) + "\n")


def load_poses_json(path: str | Path, skeleton: Skeleton) -> list[Pose]:
    """Read the poses written by :func:`save_poses_json` (or one person's object, or a list).

    Returns
    -------
    list of Pose, one per person, in file order

    Raises
    ------
    BodyModelError
        Naming the file and the person (``persons[1].angles.r_knee``) on any malformed entry.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise BodyModelError(path, None, f"cannot be read ({exc.strerror})", "a JSON file") from None
    except json.JSONDecodeError as exc:
        raise BodyModelError(path, None, f"not valid JSON ({exc})", "a JSON object") from None
    if isinstance(data, dict) and "persons" in data:
        extra = sorted(set(data) - {"persons"})
        if extra:
            raise BodyModelError(path, extra[0], "unknown key", "only 'persons'")
        persons = data["persons"]
    elif isinstance(data, dict):
        persons = [data]
    else:
        persons = data
    if not isinstance(persons, list) or not persons:
        raise BodyModelError(path, "persons", f"{persons!r}"[:60], "a non-empty list of poses")
    out = []
    for i, person in enumerate(persons):
        try:
            out.append(Pose.from_dict(skeleton, person, source=str(path)))
        except BodyModelError as exc:
            field = f"persons[{i}]" + (f".{exc.field}" if exc.field else "")
            raise BodyModelError(path, field, exc.problem, exc.expected) from None
    return out
