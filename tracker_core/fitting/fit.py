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

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import Kinematics, forward_kinematics
from tracker_core.body.mesh import BodyMesh, build_body_mesh
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import InputError
from tracker_core.field.distance_field import DistanceField
from tracker_core.fitting.config import N_ROOT, FitConfig
from tracker_core.fitting.forces import ContourForces, contour_forces
from tracker_core.fitting.least_squares import ResidualRows, least_squares_increment, pinhole_jacobian
from tracker_core.fitting.model_contour import MeshTopology, ModelContour, project_model_contour
from tracker_core.fitting.paper_update import (
    ForcePoints,
    Increment,
    apply_increment,
    joint_moments,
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
    """

    contour: ModelContour
    forces: ContourForces
    skin: tuple[SkinPull, ...]
    residual_px: float
    n_points: int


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
    """

    poses: tuple[Pose, ...]
    next_poses: tuple[Pose, ...]
    residual_px: float
    residual_per_camera: np.ndarray
    points_per_camera: np.ndarray
    cameras: tuple[CameraRecord | None, ...]
    persons: tuple[PersonStep, ...]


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
             config: FitConfig, *, with_skin: bool) -> tuple[list[Kinematics], list]:
    """Kinematics per person and a CameraRecord (or None) per camera at ``poses``."""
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
        skin: tuple[SkinPull, ...] = ()
        if with_skin and config.enable_skin and len(obs.blob_centroids):
            skin = skin_pulls(skeleton, obs.camera, c, kins, [b.link_centres for b in bodies],
                              contour, forces, obs.blob_centroids, config)
        a = forces.abs_T
        records.append(CameraRecord(contour, forces, skin,
                                    float(a.mean()) if a.size else 0.0, int(a.size)))
    return kins, records


def _summary(records: Sequence[CameraRecord | None]) -> tuple[float, np.ndarray, np.ndarray]:
    res = np.array([r.residual_px if r is not None else 0.0 for r in records], dtype=np.float64)
    cnt = np.array([r.n_points if r is not None else 0 for r in records], dtype=np.intp)
    total = int(cnt.sum())
    mean = float((res * cnt).sum() / total) if total else 0.0
    return mean, res, cnt


def _person_points(records, observations, person: int, config: FitConfig):
    """The kept contour points of one person over all cameras, for either update."""
    x, link, f3, d3, res, g3 = [], [], [], [], [], []
    for rec, obs in zip(records, observations):
        if rec is None:
            continue
        sel = rec.forces.kept & (rec.contour.person == person)
        if not sel.any():
            continue
        pts = rec.contour.points_in_world[sel]
        x.append(pts)
        link.append(rec.contour.link[sel])
        f3.append(rec.forces.forces_3d[sel])
        d3.append(rec.forces.direction_3d[sel])
        if config.update != "paper":
            res.append(rec.forces.T[sel])
            jac = pinhole_jacobian(obs.camera, pts)
            g3.append(np.einsum("nc,ncx->nx", rec.forces.gradient[sel], jac))
    if not x:
        z3, zi = np.zeros((0, 3)), np.zeros(0, np.intp)
        return ForcePoints.empty(), ResidualRows(z3, zi, np.zeros(0), z3, np.zeros(0))
    x, link, f3, d3 = (np.concatenate(v) for v in (x, link, f3, d3))
    ones = np.ones(len(x))
    force_points = ForcePoints(x, link, f3, d3, ones)
    rows = None
    if config.update != "paper":
        rows = ResidualRows(x, link, np.concatenate(res), np.concatenate(g3), ones)
    return force_points, rows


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
    kins, records = _observe(skeleton, bodies, observations, poses, config, with_skin=True)
    residual, per_cam, counts = _summary(records)
    steps, new_poses = [], []
    for p, (body, pose, kin) in enumerate(zip(bodies, poses, kins)):
        contour, rows = _person_points(records, observations, p, config)
        pulls = [s for r in records if r is not None for s in r.skin if s.person == p]
        if config.update == "paper":
            inc = paper_increment(skeleton, body.dims, pose, contour,
                                  as_force_points(pulls) if pulls else None, config)
        else:
            # the paper's F and moments of the same forces, for the record
            x, f3 = contour.points_in_world, contour.forces_3d
            zero = Increment.zero(skeleton)
            diag = Increment(zero.dq, joint_moments(skeleton, kin.joint_positions, x,
                                                    contour.link, f3, contour.weight),
                             np.cross(x - pose.root_position, f3).sum(axis=0), f3.sum(axis=0),
                             zero.support)
            inc = least_squares_increment(skeleton, body.dims, pose, rows,
                                          as_residual_rows(pulls) if pulls else None, config,
                                          diagnostics=diag)
        steps.append(PersonStep(inc))
        new_poses.append(apply_increment(skeleton, pose, inc.dq))
    return IterationRecord(poses=poses, next_poses=tuple(new_poses), residual_px=residual,
                           residual_per_camera=per_cam, points_per_camera=counts,
                           cameras=tuple(records), persons=tuple(steps))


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
    _, records = _observe(skeleton, bodies, observations, poses, config, with_skin=False)
    return _summary(records)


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
    poses = tuple(initial_poses)
    history: list[float] = []
    records: list[IterationRecord] = []
    best = None
    stalled = 0
    converged = False
    for _ in range(config.max_iterations):
        rec = fit_iteration(skeleton, bodies, observations, poses, config)
        history.append(rec.residual_px)
        if best is None or rec.residual_px < best[0] - config.tolerance_px:
            stalled = 0
        else:
            stalled += 1
        if best is None or rec.residual_px < best[0]:
            best = (rec.residual_px, poses, rec.residual_per_camera, rec.points_per_camera)
        if stalled >= config.patience:
            converged = True
            break
        if record:
            records.append(rec)
        poses = rec.next_poses
    else:
        residual, per_cam, counts = measure_residual(skeleton, bodies, observations, poses, config)
        history.append(residual)
        if residual < best[0]:
            best = (residual, poses, per_cam, counts)
    # A converged loop evaluated one step it did not keep: it counts (and records) all but that.
    iterations = len(history) - 1
    return FitResult(poses=best[1], iterations=iterations, residual_px=best[0],
                     residual_per_camera=best[2], points_per_camera=best[3],
                     history=np.array(history), converged=converged, records=tuple(records))
