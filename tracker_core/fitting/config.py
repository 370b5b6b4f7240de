"""Parameters of one frame's fit (method steps 4-8), with every default in one place.

The pose of one person is optimised as a parameter vector ``q`` of ``6 + D`` entries:

    q = [root translation (3, metres, world), root rotation (3, radians, world axes),
         joint angles (D, radians, skeleton DOF order)]

Each entry belongs to a *gain group*: ``"root_translation"``, ``"root_rotation"`` or the
DOF's ``group`` in the skeleton (``"shoulder"``, ``"elbow"``, ``"hip"``, ``"knee"``,
``"neck"``, ``"wrist"``, ``"ankle"``, ``"spine"``). :meth:`FitConfig.parameter_gains` and
:meth:`FitConfig.active_parameters` turn the groups into per-entry vectors.

Gains are dimensionless (see :mod:`tracker_core.fitting.paper_update`): a gain of 1 is the
step that would cancel the forces exactly if that parameter were the only one moving, and
the paper update's line search then shortens the combined step of all parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import InputError

__all__ = ["FitConfig", "GroupGains", "UPDATE_METHODS", "PAPER_GROUPS", "ROOT_GROUPS",
           "parameter_groups", "N_ROOT"]

UPDATE_METHODS = ("paper", "gauss_newton", "levenberg_marquardt")
ROOT_GROUPS = ("root_translation", "root_rotation")
N_ROOT = 6
"""Root entries at the start of ``q``: translation (3) then rotation (3)."""

PAPER_GROUPS = ("root_translation", "root_rotation", "shoulder", "elbow", "hip", "knee")
"""The paper's estimated parameters (plus the torso rotation, which the paper keeps fixed)."""


@dataclass(frozen=True)
class GroupGains:
    """Gain per gain group, dimensionless (>= 0).

    With the paper update's line search (the default) the whole step is scaled to the best
    length along its direction, so the gains are relative weights: 1 everywhere follows the
    normalised moments as they are, a smaller gain makes its group move more cautiously than
    the rest, 0 freezes it. Without the line search a gain is the fraction of the
    one-parameter Gauss-Newton step taken each iteration (keep it below 1 for coupled
    parameters).
    """

    root_translation: float = 1.0
    root_rotation: float = 1.0
    shoulder: float = 1.0
    elbow: float = 1.0
    hip: float = 1.0
    knee: float = 1.0
    neck: float = 1.0
    wrist: float = 1.0
    ankle: float = 1.0
    spine: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0:
                raise InputError("GroupGains", f.name, f"got {value!r}", "a finite gain >= 0")

    def of(self, group: str) -> float:
        """The gain of ``group``."""
        if not hasattr(self, group) or group.startswith("_"):
            raise InputError("GroupGains", group, "unknown gain group",
                             ", ".join(f.name for f in fields(self)))
        return float(getattr(self, group))


def parameter_groups(skeleton: Skeleton) -> tuple[str, ...]:
    """Gain group of every entry of ``q`` (length ``6 + skeleton.n_dofs``)."""
    return ("root_translation",) * 3 + ("root_rotation",) * 3 + tuple(d.group for d in skeleton.dofs)


@dataclass(frozen=True)
class FitConfig:
    """How one frame is fitted.

    Attributes
    ----------
    gains : GroupGains
        Paper-update gain per group (ignored by the least-squares updates, which use 1).
    update : str
        ``"paper"`` (the paper's Jacobian-transpose forces and moments, Eq. 5-11),
        ``"gauss_newton"`` or ``"levenberg_marquardt"`` (beyond the paper: a least-squares
        step over the same residuals, see :mod:`tracker_core.fitting.least_squares`).
        The default is Levenberg-Marquardt: ``fieldtrack bench accuracy`` measured it
        against the paper's update on every clip (README), and the paper's update lost
        (walk, 4 cameras, 60 frames: 56 mm against 26 mm mean error).
    max_iterations : int
        Most steps per frame.
    tolerance_px : float
        The mean ``|T|`` at the contour points must fall by more than this to count as
        still falling, px (see ``patience``).
    patience : int
        Stop after this many consecutive steps that did not bring the residual more than
        ``tolerance_px`` below the best so far (1: stop at the first such step). The mean
        over the *visible* points is not monotone even when the pose improves (a hand
        crossing the torso's edge adds and removes points), hence the default 3.
    sample_spacing_px : float
        Spacing of the samples along each projected contour edge, px.
    visibility_offset_px : float
        How far outside a contour point (along its 2D outward normal) the union model mask
        must be empty for the point to count as outer contour, px. Must exceed the half
        pixel by which the filled mask over-covers the outline.
    max_distance_px : float
        ``|T|`` is clipped here for the forces (a point far from every image contour is
        pulled no harder than this), px; with several persons such points are dropped.
    person_margin_px : float
        Multi-person gating: a point whose image-contour target lies within this distance of
        another person's projected model is dropped (see :mod:`tracker_core.fitting.forces`).
    active_groups : tuple of str
        Gain groups that are estimated; the default is the paper's set plus the torso
        rotation. ``"spine"`` is added by ``estimate_spine``.
    estimate_spine : bool
        Also estimate the spine DOFs (the paper's named weakness is a rigid torso).
    lm_damping : float
        Levenberg-Marquardt ``lambda`` (Marquardt scaling: ``J^T J + lambda diag(J^T J)``).
    huber_px : float
        Huber threshold of the least-squares residuals, px.
    backward_weight : float
        Beyond the paper, least-squares updates only: weight of the image contour's pull on
        the model outline (:mod:`tracker_core.fitting.backward`) against the model contour's
        rows; 0 turns it off. With it on, the fit's stopping test and its choice of the best
        iterate judge ``residual + backward_weight * backward residual`` (both px).
    backward_stride : int
        Every this-many-th image contour pixel makes a backward row.
    paper_floor : float
        Paper update: each normaliser is at least this fraction of the parameter's total
        squared point motion (guards parameters the forces barely observe).
    paper_line_search : bool
        Paper update: scale the whole step by the exact line search of the linearised
        residual along it (at most 1), so coupled parameters answering the same forces do
        not overshoot (see :mod:`tracker_core.fitting.paper_update`).
    min_points : int
        A parameter moved by fewer contour points (all cameras) than this is not updated in
        that step: both updates are normalised per point, so a handful of stray points
        (a person whose outline the gating removed) would otherwise take a full step.
    enable_skin : bool
        Use the skin-colour pulls of Eq. 12-17.
    skin_weight : float
        Weight of one skin pull relative to the visible contour of its limb: a pull counts
        as ``skin_weight`` times the limb's contour points in that camera (at least 1).
    skin_visible_factor : float
        Fraction of that weight when the hand (foot) is on the model's outer contour in that
        camera (see :mod:`tracker_core.fitting.skin_forces`).
    skin_radius_px : float
        A blob further than this from the projected hand (foot) is ignored, px.
    skin_links : tuple of str
        End links pulled to skin blobs (hands and feet).
    max_step_rad : float
        Largest change of one angle, and of the root rotation's angle, per iteration.
    max_step_m : float
        Largest root translation per iteration, metres.
    """

    gains: GroupGains = GroupGains()
    update: str = "levenberg_marquardt"
    max_iterations: int = 30
    tolerance_px: float = 0.001
    patience: int = 3
    sample_spacing_px: float = 2.0
    visibility_offset_px: float = 2.0
    max_distance_px: float = 40.0
    person_margin_px: float = 3.0
    active_groups: tuple[str, ...] = PAPER_GROUPS
    estimate_spine: bool = False
    lm_damping: float = 0.1
    huber_px: float = 3.0
    backward_weight: float = 0.3
    backward_stride: int = 2
    paper_floor: float = 0.05
    paper_line_search: bool = True
    min_points: int = 10
    enable_skin: bool = True
    skin_weight: float = 0.5
    skin_visible_factor: float = 0.3
    skin_radius_px: float = 40.0
    skin_links: tuple[str, ...] = ("r_hand", "l_hand", "r_foot", "l_foot")
    max_step_rad: float = 0.2
    max_step_m: float = 0.05

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> InputError:
            return InputError("FitConfig", name, f"got {getattr(self, name)!r}", expected)

        if not isinstance(self.gains, GroupGains):
            raise bad("gains", "a GroupGains")
        if self.update not in UPDATE_METHODS:
            raise bad("update", " or ".join(repr(m) for m in UPDATE_METHODS))
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) \
                or self.max_iterations < 1:
            raise bad("max_iterations", "an integer >= 1")
        for name in ("min_points", "patience", "backward_stride"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise bad(name, "an integer >= 1")
        positive = ("sample_spacing_px", "visibility_offset_px", "max_distance_px", "huber_px",
                    "skin_radius_px", "max_step_rad", "max_step_m")
        non_negative = ("tolerance_px", "person_margin_px", "lm_damping", "paper_floor",
                        "skin_weight", "skin_visible_factor", "backward_weight")
        for name in positive + non_negative:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise bad(name, "a finite number")
            if name in positive and value <= 0:
                raise bad(name, "a number > 0")
            if value < 0:
                raise bad(name, "a number >= 0")
        object.__setattr__(self, "active_groups", tuple(self.active_groups))
        object.__setattr__(self, "skin_links", tuple(self.skin_links))
        known = {f.name for f in fields(GroupGains)}
        unknown = [g for g in self.active_groups if g not in known]
        if unknown:
            raise bad("active_groups", f"groups among {', '.join(sorted(known))}")

    @property
    def uses_backward(self) -> bool:
        """Whether the backward term takes part (a weight > 0 and a least-squares update)."""
        return self.backward_weight > 0 and self.update != "paper"

    @property
    def estimated_groups(self) -> tuple[str, ...]:
        """``active_groups``, plus ``"spine"`` when ``estimate_spine``."""
        extra = ("spine",) if self.estimate_spine and "spine" not in self.active_groups else ()
        return self.active_groups + extra

    def active_parameters(self, skeleton: Skeleton) -> np.ndarray:
        """(6 + D,) bool: which entries of ``q`` this fit estimates."""
        groups = set(self.estimated_groups)
        return np.array([g in groups for g in parameter_groups(skeleton)], dtype=bool)

    def parameter_gains(self, skeleton: Skeleton) -> np.ndarray:
        """(6 + D,) float64: the paper-update gain of every entry of ``q``."""
        return np.array([self.gains.of(g) for g in parameter_groups(skeleton)], dtype=np.float64)
