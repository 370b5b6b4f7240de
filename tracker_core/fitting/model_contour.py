"""The projected model contour (method step 4): where each body's outline falls in a camera.

For a closed mesh the *occluding contour* seen from a camera centre ``C`` is the set of
edges between a front-facing and a back-facing triangle (a face is front-facing when its
outward normal points towards ``C``: ``n . (x0 - C) < 0`` for any of its vertices ``x0``).
Those edges are projected with the camera's full model (distortion included) and sampled
every ``sample_spacing_px``; each sample is the point ``p_i`` of the paper with its
triangle ``u_i`` (the front face of its edge).

Most of those edges are not on the person's image outline: an arm's contour in front of the
torso, the torso's contour behind the arm, the parts of overlapping capsules inside the
body, or a limb hidden by another person. A sample is kept only where it is on the
**outer** boundary of the union of every person's projected model: the pixel
``visibility_offset_px`` beyond it along its 2D outward normal (pointing away from its front
face) must be empty in the union mask.

The mask is drawn per closed mesh component: every component of
:mod:`tracker_core.body.mesh` is a convex capsule, and the projection of a convex body is
the convex hull of its projected vertices, so one ``cv2.convexHull`` + ``cv2.fillConvexPoly``
per component draws exactly what filling its front faces would. (Filling the front faces
with ``cv2.fillPoly`` is both slower, about 0.7 us per triangle, and wrong inside one call:
``fillPoly`` uses the even-odd rule, so overlapping triangles cancel.) With lens distortion
the hull is a sub-pixel over-approximation of the curved outline.

Each person also gets its own mask (``person_masks``) rather than one label image, since
two people's projections may overlap. Components with a vertex closer than ``NEAR_M`` to
the camera are left out of the masks, and edges with such a vertex out of the contour.

:class:`MeshTopology` holds what depends on the mesh only (face normals in link frames, the
opposite vertex of each edge face, the vertices grouped by component); build it once per
person. Everything per frame is vectorised over faces, edges and samples (of all persons at
once: their meshes are searched side by side, as one), one quantity per array row; the only
loop is over the ~16 components per person for the mask.

For cameras without distortion the same search runs as compiled loops
(:mod:`tracker_core.fitting.kernels`, numba): the front-facing test, the contour edges,
their normals and samples, and the visibility probe with the compaction of the kept
samples; the projections and the masks stay the numpy/OpenCV calls below. The results are
the same arrays bit for bit; without numba, or with distortion, the numpy code runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import Sequence

import cv2
import numpy as np

from tracker_core.body.kinematics import Kinematics
from tracker_core.body.mesh import BodyMesh, link_runs
from tracker_core.errors import InputError
from tracker_core.geometry.camera import Camera

try:  # compiled loops for cameras without distortion (numpy below when numba is missing)
    from tracker_core.fitting import kernels as _kernels
except (ImportError, RuntimeError):  # pragma: no cover - no numba, or no writable cache dir
    _kernels = None

__all__ = ["MeshTopology", "PosedMesh", "ModelContour", "project_model_contour", "project_model_mask"]

NEAR_M = 0.05
"""Faces with a vertex closer to a camera than this (metres along its axis) are not used."""

_SHIFT = 4  # fillPoly fixed-point bits: vertices to 1/16 px


@dataclass(frozen=True, eq=False)
class MeshTopology:
    """What the contour search needs from a :class:`BodyMesh`, computed once.

    Attributes
    ----------
    mesh : BodyMesh
    face_normals_in_link : ndarray of shape (F, 3), float64, unit, each in its link frame
    edge_opposite : ndarray of shape (E, 2), int64
        For each edge and each of its two faces (``mesh.edge_faces`` order), the face's
        vertex that is not on the edge.
    vertex_order : ndarray of shape (V,), intp
        Vertex indices grouped by closed (convex) component.
    component_bounds : ndarray of shape (K + 1,), intp
        Component ``k`` is ``vertex_order[component_bounds[k]:component_bounds[k + 1]]``.
    face_link_runs : tuple of (link, start, stop), derived
        When the faces are stored link by link (as :mod:`tracker_core.body.mesh` builds
        them), the slice of faces of each link, so the normals turn with one small matrix
        product per link instead of a gathered (F, 3, 3) stack; empty otherwise.
    """

    mesh: BodyMesh
    face_normals_in_link: np.ndarray
    edge_opposite: np.ndarray
    vertex_order: np.ndarray
    component_bounds: np.ndarray
    face_link_runs: tuple = field(init=False, repr=False)
    _columns: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "face_link_runs", link_runs(self.mesh.face_link))
        # Contiguous columns of the per-edge tables (gathers with them skip a strided copy).
        ef, edges, opp = self.mesh.edge_faces, self.mesh.edges, self.edge_opposite
        columns = tuple(np.ascontiguousarray(a) for a in
                        (ef[:, 0], ef[:, 1], edges[:, 0], edges[:, 1], opp[:, 0], opp[:, 1]))
        # The same tables one row per quantity: (4, E) edge ends and opposite vertices,
        # (2, E) edge faces, so one gather fetches every column of the contour edges.
        quad = np.stack([columns[2], columns[3], columns[4], columns[5]]).astype(np.intp)
        faces2 = np.stack([columns[0], columns[1]]).astype(np.intp)
        # Link-frame normals one per column, and n . x0 of every face in its link frame (a
        # rigid motion adds n_world . t_link to it, see :meth:`pose`).
        n_t = np.ascontiguousarray(self.face_normals_in_link.T)
        f0 = self.mesh.faces[:, 0]
        offsets = np.einsum("ij,ij->i", self.face_normals_in_link, self.mesh.vertices_in_link[f0])
        order, bounds = self.vertex_order, self.component_bounds
        identity = bool(np.array_equal(order, np.arange(order.size)))
        slices = tuple((int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]))
        for a in (*columns, quad, faces2, n_t, offsets):
            a.setflags(write=False)
        object.__setattr__(self, "_columns", columns)
        object.__setattr__(self, "_edge_quad_t", quad)
        object.__setattr__(self, "_edge_faces_t", faces2)
        object.__setattr__(self, "_normals_t", n_t)
        object.__setattr__(self, "_offsets_in_link", offsets)
        object.__setattr__(self, "_order_is_identity", identity)
        object.__setattr__(self, "_component_slices", slices)

    @classmethod
    def from_mesh(cls, mesh: BodyMesh) -> MeshTopology:
        """Precompute the topology of ``mesh``."""
        v, f = mesh.vertices_in_link, mesh.faces
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
        edge_tri = f[mesh.edge_faces]                                     # (E, 2, 3)
        on_edge = (edge_tri == mesh.edges[:, None, 0:1]) | (edge_tri == mesh.edges[:, None, 1:2])
        opposite = np.where(~on_edge, edge_tri, 0).sum(axis=2)            # exactly one is off
        component = mesh.vertex_component
        order = np.argsort(component, kind="stable")
        bounds = np.searchsorted(component[order], np.arange(component.max(initial=-1) + 2))
        for a in (n, opposite, order, bounds):
            a.setflags(write=False)
        return cls(mesh, n, opposite, order, bounds)

    def pose(self, kin: Kinematics) -> PosedMesh:
        """The mesh at the pose of ``kin``: world vertices and face normals."""
        mesh = self.mesh
        vertices_h = mesh.vertices_t(kin, homogeneous=True)
        if self.face_link_runs:
            # One (4, 3) product per link: rows R_l (the normal) and t_l^T R_l (the normal
            # dotted with the link origin), since n_w . x0_w = n_l . x0_l + n_w . t_l.
            frames = kin.world_from_link
            rot = frames[:, :3, :3]
            turn = np.empty((frames.shape[0], 4, 3))
            turn[:, :3] = rot
            np.matmul(frames[:, None, :3, 3], rot, out=turn[:, 3:])
            out = np.empty((4, self.face_normals_in_link.shape[0]))
            n_t = self._normals_t
            for link, a, b in self.face_link_runs:  # ~15 links, not faces
                np.matmul(turn[link], n_t[:, a:b], out=out[:, a:b])
            normals_t = out[:3]
            offsets = out[3]
            offsets += self._offsets_in_link
        else:
            rot = kin.world_from_link[mesh.face_link, :3, :3]
            normals_t = np.ascontiguousarray(np.einsum("fij,fj->if", rot, self.face_normals_in_link))
            offsets = None
        posed = PosedMesh(self, vertices_h[:3].T, normals_t.T)
        object.__setattr__(posed, "_vertices_h", vertices_h)
        if offsets is not None:
            object.__setattr__(posed, "face_offsets", offsets)  # the cached property's value
        return posed


@dataclass(frozen=True, eq=False)
class PosedMesh:
    """One person's mesh at a pose.

    Attributes
    ----------
    topology : MeshTopology
    vertices_in_world : ndarray of shape (V, 3), float64, metres
    face_normals_in_world : ndarray of shape (F, 3), float64, unit

    Both may be transposed views of (3, V) and (3, F) arrays (one point per column), which
    is the layout the contour search works in.
    """

    topology: MeshTopology
    vertices_in_world: np.ndarray
    face_normals_in_world: np.ndarray

    def __post_init__(self) -> None:
        # One point per column (no copy when the attributes are views of such arrays), and
        # the vertices with a row of ones (homogeneous; set by MeshTopology.pose).
        v_t = np.ascontiguousarray(np.asarray(self.vertices_in_world, dtype=np.float64).T)
        object.__setattr__(self, "_vertices_t", v_t)
        object.__setattr__(self, "_normals_t", np.ascontiguousarray(
            np.asarray(self.face_normals_in_world, dtype=np.float64).T))
        h = np.ones((4, v_t.shape[1]))
        h[:3] = v_t
        object.__setattr__(self, "_vertices_h", h)

    @cached_property
    def face_offsets(self) -> np.ndarray:
        """(F,) ``n_f . x0_f`` (normal dotted with the face's first vertex), metres.

        Computed once per pose, so each camera's front-facing test is one matrix-vector
        product: ``n . (x0 - C) = n . x0 - n . C``.
        """
        faces = self.topology.mesh.faces
        return np.einsum("ij,ij->i", self.face_normals_in_world, self.vertices_in_world[faces[:, 0]])


@dataclass(frozen=True, eq=False)
class ModelContour:
    """The visible outer model contour of every person in one camera.

    Attributes
    ----------
    pixels : ndarray of shape (N, 2), float64, px (u, v)
    points_in_world : ndarray of shape (N, 3), float64, metres
        The 3D point on the mesh edge that projects to ``pixels``.
    depth : ndarray of shape (N,), float64, metres along the camera's optical axis
    face : ndarray of shape (N,), intp
        Front face of the point's edge (the paper's triangle ``u_i``), index into its
        person's ``mesh.faces``.
    link : ndarray of shape (N,), intp, skeleton link of that face
    person : ndarray of shape (N,), intp, index into the bodies
    normal_2d : ndarray of shape (N, 2), float64, unit
        Outward normal of the projected outline, away from the model's inside.
    mask : ndarray of shape (H, W), bool
        Union of every person's projected model.
    person_masks : ndarray of shape (P, H, W), bool
        Each person's projected model (persons may overlap, which one label image could not
        hold).
    """

    pixels: np.ndarray
    points_in_world: np.ndarray
    depth: np.ndarray
    face: np.ndarray
    link: np.ndarray
    person: np.ndarray
    normal_2d: np.ndarray
    mask: np.ndarray
    person_masks: np.ndarray
    _derived: dict | None = field(default=None, init=False, repr=False)
    # Set by project_model_contour: the same points one per column ("pixels_t" (2, N),
    # "points_t" (3, N)) and "boxes" (P, 4) int: x0, y0, x1, y1 (exclusive) holding each
    # person's mask.

    def __len__(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def n_persons(self) -> int:
        return int(self.person_masks.shape[0])

    def count_per_person(self) -> np.ndarray:
        """(P,) intp: contour points of each person."""
        return np.bincount(self.person, minlength=self.n_persons)


def _hull_points(topology: MeshTopology, uv_t: np.ndarray, depth: np.ndarray,
                 limit: float) -> tuple[np.ndarray, list]:
    """Fixed-point pixels of the vertices in component order, and the drawable components.

    Returns ``(pts, slices)``: ``pts`` (V, 2) int32, 1/16 px; ``slices`` the ``(lo, hi)``
    rows of every component with all its vertices at least ``NEAR_M`` in front.
    """
    q = np.maximum(uv_t, -limit)
    np.minimum(q, limit, out=q)
    near = depth >= NEAR_M
    if not topology._order_is_identity:
        q = q[:, topology.vertex_order]
        near = near[topology.vertex_order]
    q *= 1 << _SHIFT
    np.rint(q, out=q)
    pts = q.T.astype(np.int32, order="C")
    slices = topology._component_slices
    if near.all():
        return pts, [(lo, hi) for lo, hi in slices if hi > lo]
    return pts, [(lo, hi) for lo, hi in slices if hi > lo and near[lo:hi].all()]


def _fill_hulls(mask: np.ndarray, pts: np.ndarray, slices: list) -> None:
    """Draw the convex hull of every component's points into ``mask`` (uint8)."""
    for lo, hi in slices:  # a handful of capsules
        cv2.fillConvexPoly(mask, cv2.convexHull(pts[lo:hi]), 1, lineType=cv2.LINE_8, shift=_SHIFT)


def _box(topology: MeshTopology, uv_t: np.ndarray, slices: list, w: int,
         h: int) -> tuple[int, int, int, int]:
    """A pixel box ``x0, y0, x1, y1`` (exclusive, inside the image) holding every pixel
    :func:`_fill_hulls` sets for ``slices`` of the person's projected vertices ``uv_t``."""
    if not slices:
        return (0, 0, 0, 0)
    bounds = topology.component_bounds
    if len(slices) == bounds.shape[0] - 1 or not slices:
        u, v = uv_t[0], uv_t[1]
    else:
        order = topology.vertex_order
        rows = np.concatenate([order[lo:hi] for lo, hi in slices])
        u, v = uv_t[0, rows], uv_t[1, rows]
    # A filled pixel's centre is within 1 px of the polygon (vertices rounded to 1/16 px).
    x0 = max(0, math.floor(float(u.min())) - 2)
    y0 = max(0, math.floor(float(v.min())) - 2)
    x1 = min(w, math.floor(float(u.max())) + 3)
    y1 = min(h, math.floor(float(v.max())) + 3)
    return (x0, y0, max(x0, x1), max(y0, y1))


@dataclass(frozen=True, eq=False)
class _Stack:
    """The contour search's tables of several persons' meshes side by side (one mesh).

    Vertex and face indices of person ``p`` are offset by ``vertex_start[p]`` and
    ``face_start[p]``; ``face_person`` tells whose face a face is.
    """

    ef0: np.ndarray
    ef1: np.ndarray
    quad: np.ndarray          # (4, E) edge ends and opposite vertices
    faces2: np.ndarray        # (2, E) edge faces
    face_link: np.ndarray     # (F,)
    face_person: np.ndarray   # (F,)
    vertex_start: tuple
    face_start: np.ndarray    # (P,) first face of every person


def _single(topo: MeshTopology) -> _Stack:
    stack = topo.__dict__.get("_stack")
    if stack is None or not hasattr(stack, "face_start"):  # (or unpickled from an older one)
        fl = np.asarray(topo.mesh.face_link, dtype=np.intp)
        stack = _Stack(topo._columns[0], topo._columns[1], topo._edge_quad_t, topo._edge_faces_t,
                       fl, np.zeros(fl.shape[0], dtype=np.intp), (0, int(topo.mesh.n_vertices)),
                       np.zeros(1, dtype=np.intp))
        topo.__dict__["_stack"] = stack
    return stack


def _stacked(topologies: tuple) -> _Stack:
    """:class:`_Stack` of the persons' topologies (cached)."""
    return _single(topologies[0]) if len(topologies) == 1 else _stacked_many(topologies)


@lru_cache(maxsize=8)
def _stacked_many(topologies: tuple) -> _Stack:
    v0 = np.cumsum([0] + [t.mesh.n_vertices for t in topologies])
    f0 = np.cumsum([0] + [t.mesh.n_faces for t in topologies])
    parts = [_single(t) for t in topologies]
    ef0 = np.concatenate([s.ef0 + f for s, f in zip(parts, f0)])
    ef1 = np.concatenate([s.ef1 + f for s, f in zip(parts, f0)])
    quad = np.concatenate([s.quad + v for s, v in zip(parts, v0)], axis=1)
    faces2 = np.concatenate([s.faces2 + f for s, f in zip(parts, f0)], axis=1)
    face_link = np.concatenate([s.face_link for s in parts])
    face_person = np.repeat(np.arange(len(parts)), np.diff(f0))
    face_start = np.asarray(f0[:-1], dtype=np.intp)
    for a in (ef0, ef1, quad, faces2, face_link, face_person, face_start):
        a.setflags(write=False)
    return _Stack(ef0, ef1, quad, faces2, face_link, face_person, tuple(int(v) for v in v0),
                  face_start)


def _person_contour(camera: Camera, centre: np.ndarray, verts_h: np.ndarray,
                    normals_t: np.ndarray, offsets: np.ndarray, stack: _Stack, spacing: float):
    """Contour samples of the persons of ``stack`` (before the visibility test).

    ``verts_h`` (4, V) homogeneous world vertices, ``normals_t`` (3, F) world face normals
    and ``offsets`` (F,) their ``n . x0``, every person's side by side. Everything one
    quantity per row: returns ``points_h`` (4, S) world (homogeneous: a last row of ones),
    ``face`` (S,) (index into the stack's faces), ``normal_t`` (2, S), and the projected
    vertices ``uv_t`` (2, V) px with their depth (V,). The samples come person by person,
    edge by edge.
    """
    uv_t, depth = camera.project_h(verts_h)
    facing = offsets - centre @ normals_t
    front = facing < 0.0
    f0_front = front[stack.ef0]
    e_idx = np.flatnonzero(f0_front != front[stack.ef1])
    quad = stack.quad[:, e_idx]                              # (4, m) edge ends, opposites
    near = depth >= NEAR_M
    if not near.all():
        keep = near[quad[0]] & near[quad[1]]
        e_idx, quad = e_idx[keep], quad[:, keep]
    uvq = uv_t[:, quad]                                      # (2, 4, m)
    a2 = uvq[:, 0]
    d = uvq[:, 1] - a2
    du, dv = d[0], d[1]
    length = np.hypot(du, dv)
    # Outward normal: perpendicular to the edge, away from both faces' opposite vertices
    # (at an occluding contour both faces project onto the model's inner side).
    inner = (uvq[:, 2] - a2) + (uvq[:, 3] - a2)
    side = dv * inner[0] - du * inner[1]
    ok = (length > 1e-9) & (np.abs(side) > 1e-12)
    scale = -np.sign(side) / np.where(ok, length, 1.0)
    normal = np.empty_like(d)
    np.multiply(dv, scale, out=normal[0])
    np.multiply(du, scale, out=normal[1])
    np.negative(normal[1], out=normal[1])
    if not ok.all():
        e_idx, quad, length, normal = e_idx[ok], quad[:, ok], length[ok], normal[:, ok]
    faces2 = stack.faces2[:, e_idx]
    front_face = np.where(f0_front[e_idx], faces2[0], faces2[1])

    n_per = np.ceil(length / spacing)
    np.maximum(n_per, 1.0, out=n_per)
    n_per = n_per.astype(np.intp)
    which = np.repeat(np.arange(n_per.shape[0]), n_per)
    k = np.arange(which.shape[0]) - np.repeat(np.cumsum(n_per) - n_per, n_per)
    t = (k + 0.5) / n_per[which]
    ends = verts_h[:, quad[:2]]                              # (4, 2, m), homogeneous
    a3 = ends[:, 0]
    step = ends[:, 1] - a3
    points = a3[:, which]
    points += t * step[:, which]
    face = front_face[which]
    return points, face, normal[:, which], uv_t, depth


def project_model_contour(camera: Camera, bodies: Sequence[PosedMesh], *,
                          sample_spacing_px: float = 2.0,
                          visibility_offset_px: float = 2.0) -> ModelContour:
    """The visible outer contour of all ``bodies`` in ``camera``.

    Parameters
    ----------
    camera : Camera
    bodies : sequence of PosedMesh
        One per person (index = ``ModelContour.person``).
    sample_spacing_px : float, keyword-only
        Spacing of samples along each projected edge, px (at least one per edge).
    visibility_offset_px : float, keyword-only
        Probe distance outside a sample for the outer-boundary test, px.

    Returns
    -------
    ModelContour
    """
    if not sample_spacing_px > 0 or not visibility_offset_px > 0:
        raise InputError("project_model_contour", "sample_spacing_px/visibility_offset_px",
                         f"got {sample_spacing_px!r}, {visibility_offset_px!r}", "> 0 px")
    h, w = camera.height, camera.width
    n_bodies = len(bodies)
    if n_bodies:
        stack = _stacked(tuple(b.topology for b in bodies))
        if n_bodies == 1:
            b = bodies[0]
            verts_h, normals_t, offsets = b._vertices_h, b._normals_t, b.face_offsets
        else:
            verts_h = np.concatenate([b._vertices_h for b in bodies], axis=1)
            normals_t = np.concatenate([b._normals_t for b in bodies], axis=1)
            offsets = np.concatenate([b.face_offsets for b in bodies])
        if camera._pinhole and _kernels is not None:
            return _project_compiled(camera, bodies, stack, verts_h, normals_t, offsets,
                                     float(sample_spacing_px), float(visibility_offset_px))
    if n_bodies:
        points, face, normal, uv_all, vdepth = _person_contour(
            camera, camera._centre, verts_h, normals_t, offsets, stack, sample_spacing_px)
        # the persons' faces are offset by the faces before them: back to each own mesh
        person = stack.face_person[face]
        link = stack.face_link[face]
        if n_bodies > 1:
            starts = np.cumsum([0] + [b.topology.mesh.n_faces for b in bodies[:-1]])
            face = face - np.asarray(starts, dtype=np.intp)[person]
        person_masks, union, boxes = _draw_masks(camera, bodies, stack, uv_all, vdepth)
    else:
        points, normal = np.ones((4, 0)), np.zeros((2, 0))
        face = link = person = np.zeros(0, dtype=np.intp)
        person_masks = np.zeros((0, h, w), dtype=bool)
        union = np.zeros((h, w), dtype=bool)
        boxes = np.zeros((0, 4), dtype=np.intp)
    pixels, depth = camera.project_h(points)
    finite = np.isfinite(pixels).all(axis=0)
    finite &= depth > NEAR_M
    probe = visibility_offset_px * normal
    probe += pixels if finite.all() else np.where(finite, pixels, -1.0)
    np.rint(probe, out=probe)
    pu, pv = probe[0], probe[1]
    inside = (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
    flat = np.where(inside, pv * w + pu, 0.0).astype(np.intp)
    keep = union.reshape(-1)[flat]
    keep &= inside
    np.logical_not(keep, out=keep)
    keep &= finite
    for a in (person_masks, union):
        a.setflags(write=False)
    points = points[:3]
    if not keep.all():
        points, pixels, depth = points[:, keep], pixels[:, keep], depth[keep]
        face, link, person, normal = face[keep], link[keep], person[keep], normal[:, keep]
    out = ModelContour(
        pixels=np.ascontiguousarray(pixels.T), points_in_world=np.ascontiguousarray(points.T),
        depth=depth, face=face.astype(np.intp, copy=False), link=link.astype(np.intp, copy=False),
        person=person, normal_2d=np.ascontiguousarray(normal.T), mask=union,
        person_masks=person_masks,
    )
    object.__setattr__(out, "_derived", {"pixels_t": pixels, "points_t": points, "boxes": boxes})
    return out


def _draw_masks(camera: Camera, bodies: Sequence[PosedMesh], stack: _Stack, uv_all: np.ndarray,
                vdepth: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every person's mask (P, H, W) bool, their union (H, W) bool and boxes (P, 4)."""
    h, w = camera.height, camera.width
    n_bodies = len(bodies)
    masks = np.zeros((n_bodies, h, w), dtype=np.uint8)
    boxes = np.zeros((n_bodies, 4), dtype=np.intp)
    limit = 8.0 * max(h, w)  # keeps fixed-point pixels inside int32
    vs = stack.vertex_start
    for p, body in enumerate(bodies):
        uv_t, vd = uv_all[:, vs[p]:vs[p + 1]], vdepth[vs[p]:vs[p + 1]]
        pts, slices = _hull_points(body.topology, uv_t, vd, limit)
        _fill_hulls(masks[p], pts, slices)
        if n_bodies > 1:
            boxes[p] = _box(body.topology, uv_t, slices, w, h)
    person_masks = masks.view(bool)
    if n_bodies == 1:
        union = person_masks[0]
    elif n_bodies == 2:
        union = np.logical_or(person_masks[0], person_masks[1])
    else:
        union = np.logical_or.reduce(person_masks, axis=0)
    return person_masks, union, boxes


def _project_compiled(camera: Camera, bodies: Sequence[PosedMesh], stack: _Stack,
                      verts_h: np.ndarray, normals_t: np.ndarray, offsets: np.ndarray,
                      spacing: float, offset_px: float) -> ModelContour:
    """:func:`project_model_contour` of a camera without distortion, with the compiled
    kernels of :mod:`tracker_core.fitting.kernels` (the same arrays, see there)."""
    uv_all, vdepth = camera.project_h(verts_h)   # what the masks are drawn from
    points_h, face, normal = _kernels.contour_samples(
        verts_h, uv_all, vdepth, camera._centre, normals_t, offsets,
        stack.ef0, stack.ef1, stack.quad, stack.faces2, spacing, NEAR_M)
    pixels, sdepth = camera.project_h(points_h)
    person_masks, union, boxes = _draw_masks(camera, bodies, stack, uv_all, vdepth)
    pixels_t, pixels_r, points_t, points_r, depth, face, link, person, normal_r = \
        _kernels.visible_samples(points_h, pixels, sdepth, face, normal, union, offset_px,
                                 NEAR_M, stack.face_person, stack.face_link, stack.face_start)
    for a in (person_masks, union):
        a.setflags(write=False)
    out = ModelContour(pixels=pixels_r, points_in_world=points_r, depth=depth, face=face,
                       link=link, person=person, normal_2d=normal_r, mask=union,
                       person_masks=person_masks)
    object.__setattr__(out, "_derived", {"pixels_t": pixels_t, "points_t": points_t, "boxes": boxes})
    return out


def project_model_mask(camera: Camera, bodies: Sequence[PosedMesh]) -> np.ndarray:
    """The union of every person's projected model in ``camera``, (H, W) bool.

    The same array as ``project_model_contour(camera, bodies).mask`` (a new, writeable
    one), without the contour search: for callers that only want the mask.
    """
    h, w = camera.height, camera.width
    mask = np.zeros((h, w), dtype=np.uint8)
    limit = 8.0 * max(h, w)
    for body in bodies:
        uv_t, depth = camera.project_h(body._vertices_h)
        pts, slices = _hull_points(body.topology, uv_t, depth, limit)
        _fill_hulls(mask, pts, slices)
    return mask.view(bool)
