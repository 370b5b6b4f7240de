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
person. Everything per frame is vectorised over faces, edges and samples; the only loop is
over the ~16 components per person for the mask.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Sequence

import cv2
import numpy as np

from tracker_core.body.kinematics import Kinematics
from tracker_core.body.mesh import BodyMesh
from tracker_core.errors import InputError
from tracker_core.geometry.camera import Camera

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
        fl = np.asarray(self.mesh.face_link)
        runs: tuple = ()
        if fl.size and (np.diff(fl) >= 0).all():
            starts = np.flatnonzero(np.r_[True, fl[1:] != fl[:-1]])
            stops = np.r_[starts[1:], fl.size]
            runs = tuple((int(fl[a]), int(a), int(b)) for a, b in zip(starts, stops))
        object.__setattr__(self, "face_link_runs", runs)
        # Contiguous columns of the per-edge tables (gathers with them skip a strided copy).
        ef, edges, opp = self.mesh.edge_faces, self.mesh.edges, self.edge_opposite
        columns = tuple(np.ascontiguousarray(a) for a in
                        (ef[:, 0], ef[:, 1], edges[:, 0], edges[:, 1], opp[:, 0], opp[:, 1]))
        for a in columns:
            a.setflags(write=False)
        object.__setattr__(self, "_columns", columns)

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
        vertices = mesh.vertices(kin)
        n_link = self.face_normals_in_link
        if self.face_link_runs:
            normals = np.empty_like(n_link)
            for link, a, b in self.face_link_runs:  # ~14 links, not faces
                np.matmul(n_link[a:b], kin.world_from_link[link, :3, :3].T, out=normals[a:b])
        else:
            rot = kin.world_from_link[mesh.face_link, :3, :3]
            normals = np.einsum("fij,fj->fi", rot, n_link)
        return PosedMesh(self, vertices, normals)


@dataclass(frozen=True, eq=False)
class PosedMesh:
    """One person's mesh at a pose.

    Attributes
    ----------
    topology : MeshTopology
    vertices_in_world : ndarray of shape (V, 3), float64, metres
    face_normals_in_world : ndarray of shape (F, 3), float64, unit
    """

    topology: MeshTopology
    vertices_in_world: np.ndarray
    face_normals_in_world: np.ndarray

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

    def __len__(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def n_persons(self) -> int:
        return int(self.person_masks.shape[0])

    def count_per_person(self) -> np.ndarray:
        """(P,) intp: contour points of each person."""
        return np.bincount(self.person, minlength=self.n_persons)


def _fill_components(mask: np.ndarray, topology: MeshTopology, uv: np.ndarray,
                     depth: np.ndarray, limit: float) -> None:
    """Draw one person's projected model into ``mask`` (uint8): the hull of each component."""
    order, bounds = topology.vertex_order, topology.component_bounds
    pts = np.round(np.clip(uv[order], -limit, limit) * (1 << _SHIFT)).astype(np.int32)
    in_front = depth[order] >= NEAR_M
    starts, stops = bounds[:-1], bounds[1:]
    filled = stops > starts
    if filled.any():
        # all(in_front) per component, in one call (reduceat of an empty run is ill-defined,
        # hence the filled mask).
        whole = np.zeros(len(starts), dtype=bool)
        whole[filled] = np.logical_and.reduceat(in_front, starts[filled])
        for lo, hi in zip(starts[whole].tolist(), stops[whole].tolist()):  # a handful of capsules
            cv2.fillConvexPoly(mask, cv2.convexHull(pts[lo:hi]), 1, lineType=cv2.LINE_8,
                               shift=_SHIFT)


def _person_contour(camera: Camera, centre: np.ndarray, body: PosedMesh, spacing: float):
    """Contour samples of one person (before the visibility test), and its projection."""
    topo = body.topology
    mesh = topo.mesh
    ef0, ef1, ev0, ev1, op0, op1 = topo._columns
    verts = body.vertices_in_world
    uv, depth = camera.project_with_depth(verts)
    facing = body.face_offsets - body.face_normals_in_world @ centre
    front = facing < 0.0
    f0_front = front[ef0]
    e_idx = np.flatnonzero(f0_front != front[ef1])
    near = depth >= NEAR_M
    e0, e1 = ev0[e_idx], ev1[e_idx]
    keep = near[e0] & near[e1]
    e_idx, e0, e1 = e_idx[keep], e0[keep], e1[keep]
    a2 = uv[e0]
    d = uv[e1] - a2
    length = np.hypot(d[:, 0], d[:, 1])
    # Outward normal: perpendicular to the edge, away from both faces' opposite vertices
    # (at an occluding contour both faces project onto the model's inner side).
    inner = (uv[op0[e_idx]] - a2) + (uv[op1[e_idx]] - a2)
    normal = np.empty_like(d)
    normal[:, 0] = d[:, 1]
    normal[:, 1] = -d[:, 0]
    side = np.einsum("ij,ij->i", normal, inner)
    ok = (length > 1e-9) & (np.abs(side) > 1e-12)
    normal = normal * (-np.sign(side) / np.where(ok, length, 1.0))[:, None]
    e_idx, e0, e1, length, normal = e_idx[ok], e0[ok], e1[ok], length[ok], normal[ok]
    front_face = np.where(f0_front[e_idx], ef0[e_idx], ef1[e_idx])

    n_per = np.maximum(1, np.ceil(length / spacing)).astype(np.intp)
    which = np.repeat(np.arange(len(e_idx)), n_per)
    k = np.arange(which.size) - np.repeat(np.cumsum(n_per) - n_per, n_per)
    t = ((k + 0.5) / n_per[which])[:, None]
    a3, b3 = verts[e0[which]], verts[e1[which]]
    points = a3 + t * (b3 - a3)
    face = front_face[which]
    return points, face, mesh.face_link[face], normal[which], uv, depth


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
    masks = np.zeros((len(bodies), h, w), dtype=np.uint8)
    parts = []
    limit = 8.0 * max(h, w)  # keeps fixed-point pixels inside int32
    centre = camera.centre_in_world
    for p, body in enumerate(bodies):
        points, face, link, normal, uv, depth = _person_contour(camera, centre, body,
                                                                sample_spacing_px)
        _fill_components(masks[p], body.topology, uv, depth, limit)
        parts.append((points, face, link, normal, np.full(len(face), p, dtype=np.intp)))
    person_masks = masks.view(bool)  # filled with 1 on 0: already 0/1
    if len(bodies) == 1:
        union = person_masks[0]
    elif len(bodies):
        union = np.logical_or.reduce(person_masks, axis=0)
    else:
        union = np.zeros((h, w), dtype=bool)
    if parts:
        points, face, link, normal, person = (np.concatenate(x) for x in zip(*parts))
    else:
        points, normal = np.zeros((0, 3)), np.zeros((0, 2))
        face = link = person = np.zeros(0, dtype=np.intp)
    pixels, depth = camera.project_with_depth(points)
    finite = np.isfinite(pixels).all(axis=1) & (depth > NEAR_M)
    probe = np.rint(np.where(finite[:, None], pixels, -1.0) + visibility_offset_px * normal)
    pu, pv = probe[:, 0], probe[:, 1]
    inside = (pu >= 0) & (pu < w) & (pv >= 0) & (pv < h)
    covered = np.zeros(len(pixels), dtype=bool)
    covered[inside] = union[pv[inside].astype(np.intp), pu[inside].astype(np.intp)]
    keep = finite & ~covered
    for a in (person_masks, union):
        a.setflags(write=False)
    return ModelContour(
        pixels=pixels[keep], points_in_world=points[keep], depth=depth[keep],
        face=face[keep].astype(np.intp), link=link[keep].astype(np.intp),
        person=person[keep], normal_2d=normal[keep], mask=union, person_masks=person_masks,
    )


def project_model_mask(camera: Camera, bodies: Sequence[PosedMesh]) -> np.ndarray:
    """The union of every person's projected model in ``camera``, (H, W) bool.

    The same array as ``project_model_contour(camera, bodies).mask`` (a new, writeable
    one), without the contour search: for callers that only want the mask.
    """
    h, w = camera.height, camera.width
    mask = np.zeros((h, w), dtype=np.uint8)
    limit = 8.0 * max(h, w)
    for body in bodies:
        uv, depth = camera.project_with_depth(body.vertices_in_world)
        _fill_components(mask, body.topology, uv, depth, limit)
    return mask.view(bool)
