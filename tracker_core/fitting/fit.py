"""One frame's fit (method steps 4-8): iterate contour, forces, skin pulls and the update.

:func:`fit_iteration` is one pure step: project every body's outer contour into every
camera (:mod:`~tracker_core.fitting.model_contour`), read the forces off that camera's field
(:mod:`~tracker_core.fitting.forces`), add the skin pulls
(:mod:`~tracker_core.fitting.skin_forces`), and move each person by the paper's update or a
least-squares step, summing over all cameras. Several persons are fitted together against
one field per camera; each person's step uses only its own points.

:func:`fit_frame` is the loop: it stops when the mean ``|T|`` over all kept contour points
has not fallen more than ``tolerance_px`` below its best for ``patience`` steps in a row,
or after ``max_iterations`` steps, and returns the evaluated poses with the lowest
residual. A camera whose field is None or empty (nobody in view) is skipped. With no
contour point at all the residual is reported as 0.0 (``points_per_camera`` tells) and
nothing moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import Kinematics, forward_kinematics, forward_kinematics_with_axes
from tracker_core.body.mesh import BodyMesh, build_body_mesh
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import InputError
from tracker_core.field.distance_field import DistanceField
from tracker_core.fitting.config import N_ROOT, FitConfig
from tracker_core.fitting.forces import ContourForces, contour_forces
from tracker_core.fitting.backward import BackwardMatches, match_backward
from tracker_core.fitting.least_squares import (
    huber_weights,
    pinhole_gradient_from_pixels_t,
    pinhole_gradient_t,
    solve_increment,
)
from tracker_core.fitting.model_contour import MeshTopology, ModelContour, project_model_contour
from tracker_core.fitting.motion import MotionBasis, cross_t, link_moments_t
from tracker_core.fitting.paper_update import (
    ForcePoints,
    Increment,
    apply_increment,
    paper_increment,
)
from tracker_core.fitting.skin_forces import (
    SkinPull,
    as_force_points,
    as_residual_rows,
    link_centres_in_link,
    skin_pulls,
)
from tracker_core.geometry.camera import Camera

__all__ = ["BodyModel", "CameraObservation", "CameraRecord", "PersonStep", "IterationRecord",
           "FitResult", "fit_iteration", "fit_frame", "measure_residual"]


@dataclass(frozen=True, eq=False)
class BodyModel:
    """One person's body: dimensions and surface, with the topology cached once.

    Attributes
    ----------
    dims : BodyDimensions
    mesh : BodyMesh
    topology : MeshTopology (derived)
    link_centres : ndarray of shape (L, 3), metres, link frames (derived)
    """

    dims: BodyDimensions
    mesh: BodyMesh
    topology: MeshTopology = field(init=False, repr=False)
    link_centres: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.dims, BodyDimensions) or not isinstance(self.mesh, BodyMesh):
            raise InputError("BodyModel", None, f"got ({type(self.dims).__name__}, "
                             f"{type(self.mesh).__name__})", "(BodyDimensions, BodyMesh)")
        object.__setattr__(self, "topology", MeshTopology.from_mesh(self.mesh))
        centres = link_centres_in_link(self.mesh, int(self.mesh.vertex_link.max(initial=-1)) + 1)
        centres.setflags(write=False)
        object.__setattr__(self, "link_centres", centres)

    @classmethod
    def build(cls, skeleton: Skeleton, dims: BodyDimensions, *, segments: int = 16) -> BodyModel:
        """Build the mesh of ``dims`` for ``skeleton`` and cache its topology."""
        return cls(dims, build_body_mesh(skeleton, dims, segments=segments))


@dataclass(frozen=True, eq=False)
class CameraObservation:
    """What one camera saw in this frame.

    Attributes
    ----------
    camera : Camera
    field : DistanceField or None
        Its distance field, shape ``(camera.height, camera.width)``; None or an empty field
        skips the camera.
    skin_blobs : tuple
        Skin blobs (:class:`~tracker_core.segmentation.skin.Blob`, or (2,) centroids in px).
    """

    camera: Camera
    field: DistanceField | None
    skin_blobs: tuple = ()

    def __post_init__(self) -> None:
        if not isinstance(self.camera, Camera):
            raise InputError("CameraObservation", "camera", f"a {type(self.camera).__name__}",
                             "a Camera")
        if self.field is not None:
            if not isinstance(self.field, DistanceField):
                raise InputError("CameraObservation", "field", f"a {type(self.field).__name__}",
                                 "a DistanceField or None")
            if self.field.shape != (self.camera.height, self.camera.width):
                raise InputError(f"camera {self.camera.name!r}", "field",
                                 f"shape {self.field.shape}",
                                 f"({self.camera.height}, {self.camera.width}) like the camera")
        object.__setattr__(self, "skin_blobs", tuple(self.skin_blobs))
        cents = [np.asarray(getattr(b, "centroid", b), dtype=np.float64).reshape(-1)
                 for b in self.skin_blobs]
        if any(c.shape != (2,) or not np.isfinite(c).all() for c in cents):
            raise InputError(f"camera {self.camera.name!r}", "skin_blobs",
                             "an entry without a finite (u, v) centroid", "Blob or (2,) px")
        arr = np.array(cents, dtype=np.float64).reshape(-1, 2)
        arr.setflags(write=False)
        object.__setattr__(self, "_centroids", arr)

    @property
    def blob_centroids(self) -> np.ndarray:
        """(B, 2) float64 blob centroids, px."""
        return self._centroids

    @property
    def usable(self) -> bool:
        """Whether the fit uses this camera (a field with a contour)."""
        return self.field is not None and self.field.has_contour


@dataclass(frozen=True, eq=False)
class CameraRecord:
    """One camera in one iteration.

    Attributes
    ----------
    contour : ModelContour
    forces : ContourForces
        ``forces.forces_2d`` (N, 2) are the arrows to draw.
    skin : tuple of SkinPull
    residual_px : float
        Mean ``|T|`` over the kept points (0.0 when there are none).
    n_points : int
        Kept points.
    backward : BackwardMatches or None
        The image contour matched to the kept points (``FitConfig.backward_weight`` > 0),
        else None.
    """

    contour: ModelContour
    forces: ContourForces
    skin: tuple[SkinPull, ...]
    residual_px: float
    n_points: int
    backward: BackwardMatches | None = None


@dataclass(frozen=True, eq=False)
class PersonStep:
    """One person's update in one iteration (:class:`Increment` with named views)."""

    increment: Increment

    @property
    def dphi(self) -> np.ndarray:
        """(D,) change of every joint angle, radians."""
        return self.increment.dq[N_ROOT:]

    @property
    def root_translation(self) -> np.ndarray:
        """(3,) metres, world."""
        return self.increment.dq[:3]

    @property
    def root_rotation(self) -> np.ndarray:
        """(3,) world rotation vector, radians."""
        return self.increment.dq[3:6]

    @property
    def moments(self) -> np.ndarray:
        """(J, 3) per-joint moments ``M_j`` (Eq. 6, 8)."""
        return self.increment.moments


@dataclass(frozen=True, eq=False)
class IterationRecord:
    """Everything one :func:`fit_iteration` computed.

    Attributes
    ----------
    poses : tuple of Pose
        The poses the step started from (where ``residual_px`` was measured).
    next_poses : tuple of Pose
        The poses after the step.
    residual_px : float
        Mean ``|T|`` over every kept contour point of every camera at ``poses``.
    residual_per_camera : ndarray of shape (C,), float64, px (0 for skipped cameras)
    points_per_camera : ndarray of shape (C,), intp (0 for skipped cameras)
    cameras : tuple of (CameraRecord or None), one per observation (None: skipped)
    persons : tuple of PersonStep, one per body
    objective_px : float
        What :func:`fit_frame` minimises at ``poses``: ``residual_px``, plus
        ``backward_weight`` times the mean backward distance when that term is on, px.
    """

    poses: tuple[Pose, ...]
    next_poses: tuple[Pose, ...]
    residual_px: float
    residual_per_camera: np.ndarray
    points_per_camera: np.ndarray
    cameras: tuple[CameraRecord | None, ...]
    persons: tuple[PersonStep, ...]
    objective_px: float = math.nan


@dataclass(frozen=True, eq=False)
class FitResult:
    """Result of :func:`fit_frame`.

    Attributes
    ----------
    poses : tuple of Pose
        Fitted pose per person (the evaluated poses with the lowest residual).
    iterations : int
        Steps taken, ``len(history) - 1`` (a converged loop's last :func:`fit_iteration`
        only measured the residual; its proposed step is dropped).
    residual_px : float
        Mean ``|T|`` over all kept contour points at ``poses`` (0.0 with no points).
    residual_per_camera : ndarray of shape (C,), px
    points_per_camera : ndarray of shape (C,), intp
    history : ndarray of shape (iterations + 1,), px
        Residual at the initial poses, then after every step.
    converged : bool
        True when the residual stopped falling before ``max_iterations``.
    records : tuple of IterationRecord
        One per step when ``record=True``, else empty.
    """

    poses: tuple[Pose, ...]
    iterations: int
    residual_px: float
    residual_per_camera: np.ndarray
    points_per_camera: np.ndarray
    history: np.ndarray
    converged: bool
    records: tuple[IterationRecord, ...] = ()


def _check(skeleton: Skeleton, bodies, observations, poses, config) -> None:
    if not isinstance(config, FitConfig):
        raise InputError("fit", "config", f"a {type(config).__name__}", "a FitConfig")
    if len(bodies) != len(poses):
        raise InputError("fit", "initial_poses", f"{len(poses)} poses for {len(bodies)} bodies",
                         "one pose per body")
    for i, b in enumerate(bodies):
        if not isinstance(b, BodyModel):
            raise InputError("fit", f"bodies[{i}]", f"a {type(b).__name__}", "a BodyModel")
        if int(b.mesh.vertex_link.max(initial=-1)) >= skeleton.n_links:
            raise InputError("fit", f"bodies[{i}].mesh", "links beyond the skeleton",
                             f"a mesh built for this {skeleton.n_links}-link skeleton")
    for i, p in enumerate(poses):
        if not isinstance(p, Pose) or p.angles.shape != (skeleton.n_dofs,):
            raise InputError("fit", f"initial_poses[{i}]", "not a Pose of this skeleton",
                             f"a Pose with {skeleton.n_dofs} angles")
    for i, o in enumerate(observations):
        if not isinstance(o, CameraObservation):
            raise InputError("fit", f"observations[{i}]", f"a {type(o).__name__}",
                             "a CameraObservation")


def _observe(skeleton: Skeleton, bodies: Sequence[BodyModel],
             observations: Sequence[CameraObservation], poses: Sequence[Pose],
             config: FitConfig, *, with_axes: bool = False, with_backward: bool = True):
    """Kinematics per person and a CameraRecord (or None) per camera at ``poses`` (with the
    backward matches when ``with_backward`` and the config uses them; without skin pulls,
    which :func:`_with_skin` adds).

    Returns ``(kins, records)``, or ``(kins, axes, records)`` with ``with_axes``: ``axes``
    the ``(axes, pivots)`` of :func:`~tracker_core.body.kinematics.joint_axes_world` per
    person, from the same evaluation of the tree.
    """
    if with_axes:
        solved = [forward_kinematics_with_axes(skeleton, b.dims, p) for b, p in zip(bodies, poses)]
        kins = [k for k, _, _ in solved]
        axes = [(a, q) for _, a, q in solved]
    else:
        kins = [forward_kinematics(skeleton, b.dims, p) for b, p in zip(bodies, poses)]
    posed = [b.topology.pose(k) for b, k in zip(bodies, kins)]
    records: list[CameraRecord | None] = []
    for c, obs in enumerate(observations):
        if not obs.usable or not bodies:
            records.append(None)
            continue
        contour = project_model_contour(obs.camera, posed,
                                        sample_spacing_px=config.sample_spacing_px,
                                        visibility_offset_px=config.visibility_offset_px)
        forces = contour_forces(obs.camera, obs.field, contour,
                                max_distance_px=config.max_distance_px,
                                person_margin_px=config.person_margin_px)
        a = forces.abs_T
        backward = None
        if with_backward and config.uses_backward:
            targets = contour.pixels - (forces.T + 0.5)[:, None] * forces.gradient
            backward = match_backward(obs.field, contour.pixels, forces.kept,
                                      max_distance_px=config.max_distance_px,
                                      stride=config.backward_stride, model_mask=contour.mask,
                                      model_targets=targets)
        records.append(CameraRecord(contour, forces, (),
                                    float(a.mean()) if a.size else 0.0, int(a.size), backward))
    if with_axes:
        return kins, axes, records
    return kins, records


def _summary(records: Sequence[CameraRecord | None]) -> tuple[float, np.ndarray, np.ndarray]:
    res = np.array([r.residual_px if r is not None else 0.0 for r in records], dtype=np.float64)
    cnt = np.array([r.n_points if r is not None else 0 for r in records], dtype=np.intp)
    total = int(cnt.sum())
    mean = float((res * cnt).sum() / total) if total else 0.0
    return mean, res, cnt


def _objective(records: Sequence[CameraRecord | None], residual_px: float,
               config: FitConfig) -> float:
    """``residual_px`` plus ``backward_weight`` times the mean backward distance (px)."""
    if not config.uses_backward:
        return residual_px
    d = [r.backward.distance_px for r in records if r is not None and r.backward is not None]
    total = sum(int(x.size) for x in d)
    mean = float(sum(float(x.sum()) for x in d) / total) if total else 0.0
    return residual_px + config.backward_weight * mean


def _person_points(records, person: int) -> ForcePoints:
    """The kept contour points of one person over all cameras, for the paper's update."""
    x, link, f3, d3 = [], [], [], []
    for rec in records:
        if rec is None:
            continue
        sel = rec.forces.kept & (rec.contour.person == person)
        if not sel.any():
            continue
        x.append(rec.contour.points_in_world[sel])
        link.append(rec.contour.link[sel])
        f3.append(rec.forces.forces_3d[sel])
        d3.append(rec.forces.direction_3d[sel])
    if not x:
        return ForcePoints.empty()
    x, link, f3, d3 = (np.concatenate(v) for v in (x, link, f3, d3))
    return ForcePoints(x, link, f3, d3, np.ones(len(x)))


def _backward_rows(rec: CameraRecord, derived: dict, camera, person: int, n_persons: int,
                   weight: float) -> list[tuple]:
    """One camera's backward rows of one person (:mod:`tracker_core.fitting.backward`), in
    the form of :func:`_contour_rows`' parts, scaled by ``sqrt(weight)``; no paper force."""
    m = rec.backward if n_persons == 1 else rec.backward.for_person(rec.contour.person, person)
    if not len(m):
        return []
    i, c = m.point, rec.contour
    root = math.sqrt(weight)
    x_t, px_t = derived["points_t"][:, i], derived["pixels_t"][:, i]
    direction_t = root * m.direction.T
    if camera._pinhole:
        g_t = pinhole_gradient_from_pixels_t(camera, px_t, c.depth[i], direction_t)
    else:
        g_t = pinhole_gradient_t(camera, camera.camera_points_t(x_t), direction_t)
    return [(x_t, c.link[i], root * m.distance_px, g_t, np.zeros((3, len(m))))]


def _contour_rows(records, observations, person: int, n_persons: int,
                  backward_weight: float = 0.0):
    """The kept contour points of one person over all cameras, one quantity per row.

    Returns ``points_t`` (3, M) world, ``link`` (M,), ``T`` (M,) px, ``gradient_t`` (3, M)
    (``grad T . dp/dX``, px per metre, the pinhole Jacobian of each point's camera) and
    ``forces_t`` (3, M) (``f'_i``), camera by camera; with ``backward_weight`` > 0 each
    camera's backward rows follow its contour rows.
    """
    parts = []
    for rec, obs in zip(records, observations):
        if rec is None:
            continue
        c, f = rec.contour, rec.forces
        cd, fd = c._derived, f._derived
        if cd is None:  # built by hand: from the public arrays
            cd = {"points_t": np.ascontiguousarray(c.points_in_world.T),
                  "pixels_t": np.ascontiguousarray(c.pixels.T)}
        if fd is None:
            fd = {"gradient_t": np.ascontiguousarray(f.gradient.T),
                  "forces_3d_t": np.ascontiguousarray(f.forces_3d.T)}
        sel = f.kept if n_persons == 1 else f.kept & (c.person == person)
        x_t, px_t, depth, link, T = cd["points_t"], cd["pixels_t"], c.depth, c.link, f.T
        grad_t, f3_t = fd["gradient_t"], fd["forces_3d_t"]
        if not sel.all():
            if not sel.any():
                continue
            x_t, px_t, depth, link, T = x_t[:, sel], px_t[:, sel], depth[sel], link[sel], T[sel]
            grad_t, f3_t = grad_t[:, sel], f3_t[:, sel]
        cam = obs.camera
        if cam._pinhole:
            g_t = pinhole_gradient_from_pixels_t(cam, px_t, depth, grad_t)
        else:
            g_t = pinhole_gradient_t(cam, cam.camera_points_t(x_t), grad_t)
        parts.append((x_t, link, T, g_t, f3_t))
        if rec.backward is not None and len(rec.backward) and backward_weight > 0:
            parts.extend(_backward_rows(rec, cd, cam, person, n_persons, backward_weight))
    if not parts:
        z3 = np.zeros((3, 0))
        return z3, np.zeros(0, np.intp), np.zeros(0), z3, z3
    if len(parts) == 1:
        return parts[0]
    x_t, link, T, g_t, f3_t = zip(*parts)
    return (np.concatenate(x_t, axis=1), np.concatenate(link), np.concatenate(T),
            np.concatenate(g_t, axis=1), np.concatenate(f3_t, axis=1))


def _least_squares_step(skeleton: Skeleton, body: BodyModel, pose: Pose, kin: Kinematics,
                        axes_pivots, records, observations, person: int, n_persons: int,
                        pulls, config: FitConfig) -> Increment:
    """:func:`~tracker_core.fitting.least_squares.least_squares_increment` of the person's
    contour rows and skin pulls, with the paper's moments of the same forces for the record
    (what ``diagnostics`` carried), from one pass over the points."""
    x_t, link, T, g_t, f3_t = _contour_rows(records, observations, person, n_persons,
                                            config.backward_weight if config.uses_backward else 0.0)
    n_links = skeleton.n_links
    extra = np.empty((6, link.shape[0]))
    extra[:3] = f3_t
    cross_t(x_t, f3_t, out=extra[3:])
    w = huber_weights(T, config.huber_px)
    second, first, sums = link_moments_t(link, x_t, g_t, w, T, n_links, extra_t=extra)
    # The paper's F and moments of the same forces (Eq. 5, 6, 8), for the record:
    # M_j = sum_{i below j} X_i x f'_i - P_j x sum_{i below j} f'_i.
    below = _below_float(skeleton)
    force_l, moment_l = sums[:3].T, sums[3:].T                                   # (L, 3)
    force_sum = force_l.sum(axis=0)
    root = np.asarray(pose.root_position, dtype=np.float64)
    moments = below @ moment_l - cross_t(kin.joint_positions.T, (below @ force_l).T).T
    root_moment = moment_l.sum(axis=0) - cross_t(root[:, None], force_sum[:, None])[:, 0]
    base = Increment(np.zeros(N_ROOT + skeleton.n_dofs), moments, root_moment, force_sum,
                     np.zeros(N_ROOT + skeleton.n_dofs, np.intp))
    skin = as_residual_rows(pulls) if pulls else None
    if link.shape[0] == 0 and skin is None:
        return base
    basis = MotionBasis.at(skeleton, body.dims, pose, axes_pivots=axes_pivots)
    H, g = basis.from_link_moments(second, first)
    support = basis.support_of_counts(np.bincount(link, minlength=n_links))
    return solve_increment(skeleton, basis, H, g, support, skin, config, base)


def _below_float(skeleton: Skeleton) -> np.ndarray:
    """(J, L) float64 ``skeleton.below`` (cached per skeleton)."""
    cache = _BELOW.get(skeleton)
    if cache is None:
        cache = skeleton.below.astype(np.float64)
        cache.setflags(write=False)
        _BELOW[skeleton] = cache
    return cache


_BELOW: dict = {}


def fit_iteration(skeleton: Skeleton, bodies: Sequence[BodyModel],
                  observations: Sequence[CameraObservation], poses: Sequence[Pose],
                  config: FitConfig = FitConfig()) -> IterationRecord:
    """One step for all persons at once (pure).

    Parameters
    ----------
    skeleton : Skeleton
    bodies : sequence of BodyModel, one per person
    observations : sequence of CameraObservation, one per camera
    poses : sequence of Pose, one per person
    config : FitConfig

    Returns
    -------
    IterationRecord
        ``next_poses`` are the stepped poses; the rest is the diagnostics of the step.
    """
    bodies, observations, poses = tuple(bodies), tuple(observations), tuple(poses)
    _check(skeleton, bodies, observations, poses, config)
    return _iteration(skeleton, bodies, observations, poses, config)


def _iteration(skeleton: Skeleton, bodies: tuple, observations: tuple, poses: tuple,
               config: FitConfig) -> IterationRecord:
    """:func:`fit_iteration` of checked inputs."""
    return _step(skeleton, bodies, observations, poses, config,
                 _observe(skeleton, bodies, observations, poses, config, with_axes=True))


def _with_skin(skeleton: Skeleton, bodies: tuple, observations: tuple, kins, records,
               config: FitConfig) -> list:
    """``records`` with each camera's skin pulls (not in :func:`_observe`'s)."""
    if not config.enable_skin:
        return list(records)
    out = []
    for c, (obs, rec) in enumerate(zip(observations, records)):
        if rec is not None and len(obs.blob_centroids):
            pulls = skin_pulls(skeleton, obs.camera, c, kins, [b.link_centres for b in bodies],
                               rec.contour, rec.forces, obs.blob_centroids, config)
            rec = CameraRecord(rec.contour, rec.forces, pulls, rec.residual_px, rec.n_points,
                               rec.backward)
        out.append(rec)
    return out


def _step(skeleton: Skeleton, bodies: tuple, observations: tuple, poses: tuple,
          config: FitConfig, observed) -> IterationRecord:
    """The step of :func:`fit_iteration` from ``observed``, the ``(kins, axes, records)`` of
    ``_observe(..., with_axes=True)`` at ``poses``: the skin pulls are added
    here, so a caller can judge the residual before paying for them and the step."""
    kins, axes, records = observed
    records = _with_skin(skeleton, bodies, observations, kins, records, config)
    residual, per_cam, counts = _summary(records)
    steps, new_poses = [], []
    for p, (body, pose, kin) in enumerate(zip(bodies, poses, kins)):
        pulls = [s for r in records if r is not None for s in r.skin if s.person == p]
        if config.update == "paper":
            contour = _person_points(records, p)
            inc = paper_increment(skeleton, body.dims, pose, contour,
                                  as_force_points(pulls) if pulls else None, config)
        else:
            inc = _least_squares_step(skeleton, body, pose, kin, axes[p], records, observations,
                                      p, len(bodies), pulls, config)
        steps.append(PersonStep(inc))
        new_poses.append(apply_increment(skeleton, pose, inc.dq))
    return IterationRecord(poses=poses, next_poses=tuple(new_poses), residual_px=residual,
                           residual_per_camera=per_cam, points_per_camera=counts,
                           cameras=tuple(records), persons=tuple(steps),
                           objective_px=_objective(records, residual, config))


def measure_residual(skeleton: Skeleton, bodies: Sequence[BodyModel],
                     observations: Sequence[CameraObservation], poses: Sequence[Pose],
                     config: FitConfig = FitConfig()) -> tuple[float, np.ndarray, np.ndarray]:
    """Mean ``|T|`` over all kept contour points at ``poses``, without stepping.

    Returns
    -------
    residual_px : float
    residual_per_camera : ndarray of shape (C,), px
    points_per_camera : ndarray of shape (C,), intp
    """
    bodies, observations, poses = tuple(bodies), tuple(observations), tuple(poses)
    _check(skeleton, bodies, observations, poses, config)
    return _measure(skeleton, bodies, observations, poses, config, with_backward=False)[:3]


def _measure(skeleton: Skeleton, bodies: tuple, observations: tuple, poses: tuple,
             config: FitConfig, *, with_backward: bool = True
             ) -> tuple[float, np.ndarray, np.ndarray, float]:
    """:func:`measure_residual` of checked inputs, and the objective (see IterationRecord;
    the residual alone without ``with_backward``)."""
    _, records = _observe(skeleton, bodies, observations, poses, config,
                          with_backward=with_backward)
    residual, per_cam, counts = _summary(records)
    return residual, per_cam, counts, _objective(records, residual, config)


def fit_frame(skeleton: Skeleton, bodies: tuple[BodyModel, ...],
              observations: tuple[CameraObservation, ...], initial_poses: tuple[Pose, ...],
              config: FitConfig = FitConfig(), *, record: bool = False) -> FitResult:
    """Fit every person to one frame: :func:`fit_iteration` until the residual settles.

    Parameters
    ----------
    skeleton : Skeleton
    bodies : tuple of BodyModel, one per person
    observations : tuple of CameraObservation, one per camera
    initial_poses : tuple of Pose, one per person (e.g. the previous frame's result)
    config : FitConfig
    record : bool, keyword-only
        Keep every :class:`IterationRecord` in ``FitResult.records``.

    Returns
    -------
    FitResult
    """
    bodies, observations, poses = tuple(bodies), tuple(observations), tuple(initial_poses)
    _check(skeleton, bodies, observations, poses, config)
    history: list[float] = []
    records: list[IterationRecord] = []
    best = None
    stalled = 0
    converged = False
    for _ in range(config.max_iterations):
        # Judge the residual first: the step of the iteration that ends the loop would be
        # dropped, so it (and its skin pulls) is not computed.
        observed = _observe(skeleton, bodies, observations, poses, config, with_axes=True)
        residual, per_cam, counts = _summary(observed[2])
        objective = _objective(observed[2], residual, config)
        history.append(residual)
        if best is None or objective < best[4] - config.tolerance_px:
            stalled = 0
        else:
            stalled += 1
        if best is None or objective < best[4]:
            best = (residual, poses, per_cam, counts, objective)
        if stalled >= config.patience:
            converged = True
            break
        rec = _step(skeleton, bodies, observations, poses, config, observed)
        if record:
            records.append(rec)
        poses = rec.next_poses
    else:
        residual, per_cam, counts, objective = _measure(skeleton, bodies, observations, poses,
                                                        config)
        history.append(residual)
        if objective < best[4]:
            best = (residual, poses, per_cam, counts, objective)
    # A converged loop evaluated one step it did not keep: it counts (and records) all but that.
    iterations = len(history) - 1
    return FitResult(poses=best[1], iterations=iterations, residual_px=best[0],
                     residual_per_camera=best[2], points_per_camera=best[3],
                     history=np.array(history), converged=converged, records=tuple(records))
