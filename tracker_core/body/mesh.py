"""The body's surface: a closed triangle mesh, each vertex rigidly attached to one link.

Each link is one or more closed *tapered elliptic capsules*: rings of superellipse cross
section swept along a segment, closed by elliptic domes at both ends (a single vertex at each
pole). Limbs are round tapered capsules, the pelvis and chest boxy (exponent 2.5) elliptic
ones, the head an ellipsoid on a neck capsule, the hands flat capsules and the feet
flat-soled rounded boxes. Components overlap at the joints but never share vertices, so every
component, and the whole mesh, is closed with outward winding (positive volume).

:class:`BodyMesh` stores each vertex in its own link frame; posing is one einsum per call
(:meth:`BodyMesh.vertices`), or one small matrix product per link with the points one per
column (:meth:`BodyMesh.vertices_t`, what the fit uses).
The edge topology the occluding-contour search needs is precomputed: ``edges`` (E, 2) and
``edge_faces`` (E, 2), where ``edge_faces[e, 0]`` is the face that runs ``edges[e, 0] ->
edges[e, 1]`` and ``edge_faces[e, 1]`` the one that runs back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import Kinematics
from tracker_core.body.skeleton import Skeleton
from tracker_core.errors import BodyModelError

_X, _Y, _Z = np.eye(3)


def link_runs(links: np.ndarray) -> tuple[tuple[int, int, int], ...]:
    """``(link, start, stop)`` of each run of equal entries of ``links`` when it is sorted
    (entries stored link by link, as :func:`build_body_mesh` stores vertices and faces), so
    per-link work is one slice per link; empty when ``links`` is empty or unsorted.

    Parameters
    ----------
    links : ndarray of shape (N,), int
    """
    links = np.asarray(links)
    if not links.size or not (np.diff(links) >= 0).all():
        return ()
    starts = np.flatnonzero(np.r_[True, links[1:] != links[:-1]])
    stops = np.r_[starts[1:], links.size]
    return tuple((int(links[a]), int(a), int(b)) for a, b in zip(starts, stops))


@dataclass(frozen=True)
class _Capsule:
    """A tapered elliptic capsule in link coordinates (metres).

    The core runs from ``start`` along unit ``axis`` for ``length``; cross sections have half
    extents ``a`` along ``e_a`` and ``b`` along ``axis x e_a``, interpolated linearly from
    ``(a0, b0)`` to ``(a1, b1)``; domes of height ``cap0``/``cap1`` close both ends. With
    ``flat``, sections are shifted by ``+b`` along the ``b`` direction, so that side is flat.
    """

    start: tuple
    axis: tuple
    e_a: tuple
    length: float
    a0: float
    b0: float
    a1: float
    b1: float
    cap0: float
    cap1: float
    n_around: int
    n_cap: int
    n_body: int
    exponent: float = 2.0
    flat: bool = False


def _capsule_mesh(c: _Capsule) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and outward-wound faces (F, 3) of one closed capsule."""
    axis, e_a = np.asarray(c.axis, float), np.asarray(c.e_a, float)
    e_b = np.cross(axis, e_a)
    rings = []  # (offset along axis, a, b)
    for k in range(1, c.n_cap + 1):
        phi = 0.5 * np.pi * k / c.n_cap
        rings.append((-c.cap0 * np.cos(phi), c.a0 * np.sin(phi), c.b0 * np.sin(phi)))
    for k in range(1, c.n_body + 1):
        t = k / (c.n_body + 1)
        rings.append((t * c.length, (1 - t) * c.a0 + t * c.a1, (1 - t) * c.b0 + t * c.b1))
    top = range(c.n_cap, 0, -1) if c.length > 0 else range(c.n_cap - 1, 0, -1)
    for k in top:
        phi = 0.5 * np.pi * k / c.n_cap
        rings.append((c.length + c.cap1 * np.cos(phi), c.a1 * np.sin(phi), c.b1 * np.sin(phi)))
    s, a, b = (np.array(v) for v in zip(*rings))
    theta = 2 * np.pi * np.arange(c.n_around) / c.n_around
    p = 2.0 / c.exponent
    ca = np.sign(np.cos(theta)) * np.abs(np.cos(theta)) ** p
    cb = np.sign(np.sin(theta)) * np.abs(np.sin(theta)) ** p
    start = np.asarray(c.start, float)
    lift = b if c.flat else np.zeros_like(b)
    centres = start + s[:, None] * axis + lift[:, None] * e_b                  # (R, 3)
    ring_pts = (centres[:, None, :] + (a[:, None] * ca)[:, :, None] * e_a
                + (b[:, None] * cb)[:, :, None] * e_b)                          # (R, N, 3)
    pole0 = start - c.cap0 * axis
    pole1 = start + (c.length + c.cap1) * axis
    verts = np.vstack([pole0, ring_pts.reshape(-1, 3), pole1])
    n, r = c.n_around, len(rings)
    ring = 1 + np.arange(r)[:, None] * n + np.arange(n)[None, :]               # (R, N) ids
    nxt = np.roll(ring, -1, axis=1)
    faces = [np.stack([np.zeros(n, int), nxt[0], ring[0]], 1)]                 # bottom fan
    lo, lo_n, hi, hi_n = ring[:-1], nxt[:-1], ring[1:], nxt[1:]
    faces.append(np.stack([lo, lo_n, hi_n], -1).reshape(-1, 3))
    faces.append(np.stack([lo, hi_n, hi], -1).reshape(-1, 3))
    faces.append(np.stack([np.full(n, len(verts) - 1), ring[-1], nxt[-1]], 1))  # top fan
    return verts, np.vstack(faces).astype(np.int64)


def link_shapes(dims: BodyDimensions, *, segments: int = 16) -> dict[str, list[_Capsule]]:
    """The capsules of every link of the default body, in link coordinates.

    ``segments`` is the number of vertices around a limb; the torso uses 1.5 times as many.
    """
    d, n = dims, int(segments)
    nt = (3 * n) // 2
    down = (0.0, 0.0, -1.0)

    def limb(length, r0, r1):
        return _Capsule((0.0, 0.0, 0.0), down, tuple(_X), length, r0, r0, r1, r1, r0, r1,
                        n, 3, 4)

    shoulder_level = d.torso_length - d.lumbar_height - d.shoulder_drop
    shapes = {
        "pelvis": [_Capsule((0.0, 0.0, 0.0), tuple(_Z), tuple(_X), d.lumbar_height,
                            d.pelvis_depth / 2, d.pelvis_width / 2, d.waist_depth / 2,
                            d.waist_width / 2, d.thigh_radius, 0.3 * d.waist_depth / 2,
                            nt, 4, 3, exponent=2.5)],
        "chest": [_Capsule((0.0, 0.0, 0.0), tuple(_Z), tuple(_X), shoulder_level,
                           d.waist_depth / 2, d.waist_width / 2, d.chest_depth / 2,
                           d.chest_width / 2, 0.3 * d.waist_depth / 2, 0.45 * d.chest_depth,
                           nt, 4, 5, exponent=2.5)],
        "head": [
            _Capsule((0.0, 0.0, 0.0), tuple(_Z), tuple(_X), d.neck_length, d.neck_radius,
                     d.neck_radius, d.neck_radius, d.neck_radius, 0.5 * d.neck_radius,
                     0.5 * d.neck_radius, n, 2, 1),
            _Capsule((0.0, 0.0, d.neck_length + d.head_height / 2), tuple(_Z), tuple(_X), 0.0,
                     d.head_depth / 2, d.head_width / 2, d.head_depth / 2, d.head_width / 2,
                     d.head_height / 2, d.head_height / 2, n + 4, 6, 0),
        ],
    }
    heel_cap, toe_cap = 0.5 * d.heel_length, 0.15 * d.foot_length
    hand_cap = 0.25 * d.hand_length
    for side in ("r", "l"):
        shapes[f"{side}_upper_arm"] = [limb(d.upper_arm_length, d.upper_arm_radius, d.forearm_radius)]
        shapes[f"{side}_forearm"] = [limb(d.forearm_length, d.forearm_radius, d.wrist_radius)]
        shapes[f"{side}_hand"] = [_Capsule(
            (0.0, 0.0, 0.0), down, tuple(_X), d.hand_length - hand_cap, 0.4 * d.hand_width,
            d.hand_thickness / 2, d.hand_width / 2, 0.4 * d.hand_thickness, 0.5 * d.wrist_radius,
            hand_cap, n, 3, 2, exponent=2.5)]
        shapes[f"{side}_thigh"] = [limb(d.thigh_length, d.thigh_radius, d.knee_radius)]
        shapes[f"{side}_shank"] = [limb(d.shank_length, d.shank_radius, d.ankle_radius)]
        shapes[f"{side}_foot"] = [_Capsule(
            (-d.heel_length + heel_cap, 0.0, -d.ankle_height), tuple(_X), tuple(_Y),
            d.foot_length - heel_cap - toe_cap, 0.4 * d.foot_width,
            (d.ankle_height + d.ankle_radius) / 2, d.foot_width / 2, 0.3 * d.ankle_height,
            heel_cap, toe_cap, n, 3, 4, exponent=3.0, flat=True)]
    return shapes


def _edge_topology(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    face_of = np.repeat(np.arange(len(faces)), 3)
    key = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    if np.any(counts != 2):
        raise BodyModelError("mesh", "faces", f"{int(np.sum(counts != 2))} edges not shared "
                             "by exactly 2 faces", "a closed mesh")
    backward = directed[:, 0] > directed[:, 1]
    order = np.lexsort((backward, inverse.reshape(-1)))
    if np.any(backward[order[0::2]]) or not np.all(backward[order[1::2]]):
        raise BodyModelError("mesh", "faces", "inconsistent winding", "outward-wound faces")
    return directed[order[0::2]], np.stack([face_of[order[0::2]], face_of[order[1::2]]], 1)


def _vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = verts[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    normals = np.zeros_like(verts)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_n)
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


@dataclass(frozen=True, eq=False)
class BodyMesh:
    """A closed triangle surface, each vertex fixed in one link frame.

    Attributes
    ----------
    vertices_in_link : ndarray of shape (V, 3), float64, metres, each in its link's frame
    vertex_link : ndarray of shape (V,), intp, link index (``skeleton.links`` order)
    vertex_component : ndarray of shape (V,), intp, index of the closed component
    faces : ndarray of shape (F, 3), int64, outward (counter-clockwise seen from outside)
    face_link : ndarray of shape (F,), intp
    normals_in_link : ndarray of shape (V, 3), float64, unit, link frames
    edges : ndarray of shape (E, 2), int64, unique edges
    edge_faces : ndarray of shape (E, 2), int64, the two faces of each edge (see module doc)
    """

    vertices_in_link: np.ndarray
    vertex_link: np.ndarray
    vertex_component: np.ndarray
    faces: np.ndarray
    face_link: np.ndarray
    normals_in_link: np.ndarray
    edges: np.ndarray
    edge_faces: np.ndarray

    def __post_init__(self) -> None:
        homogeneous = np.hstack([self.vertices_in_link, np.ones((len(self.vertices_in_link), 1))])
        object.__setattr__(self, "_homogeneous", homogeneous)
        # One point per column, for :meth:`vertices_t` (one small matrix product per link).
        object.__setattr__(self, "_homogeneous_t", np.ascontiguousarray(homogeneous.T))
        object.__setattr__(self, "_vertex_runs", link_runs(self.vertex_link))
        for value in (*vars(self).values(),):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    n_vertices = property(lambda self: len(self.vertices_in_link))
    n_faces = property(lambda self: len(self.faces))

    def vertices(self, kin: Kinematics) -> np.ndarray:
        """Posed vertices, (V, 3) float64, metres, world."""
        frames = kin.world_from_link[self.vertex_link, :3, :]
        return np.einsum("vij,vj->vi", frames, self._homogeneous)

    def vertices_t(self, kin: Kinematics, *, homogeneous: bool = False) -> np.ndarray:
        """Posed vertices one per column, (3, V) float64, metres, world.

        The same points as :meth:`vertices` (equal up to float rounding: one matrix product
        per link when the vertices are stored link by link, as :func:`build_body_mesh`
        stores them). With ``homogeneous`` (keyword-only), (4, V) with a last row of ones.
        """
        rows = 4 if homogeneous else 3
        if not self._vertex_runs:
            out = np.ones((rows, self.n_vertices))
            out[:3] = self.vertices(kin).T
            return out
        frames = kin.world_from_link
        out = np.empty((rows, self.n_vertices))
        h = self._homogeneous_t
        for link, a, b in self._vertex_runs:  # ~15 links, not vertices
            np.matmul(frames[link, :rows, :], h[:, a:b], out=out[:, a:b])
        return out

    def normals(self, kin: Kinematics) -> np.ndarray:
        """Posed unit vertex normals, (V, 3) float64, world."""
        rotations = kin.world_from_link[self.vertex_link, :3, :3]
        return np.einsum("vij,vj->vi", rotations, self.normals_in_link)

    def to_trimesh(self, kin: Kinematics) -> trimesh.Trimesh:
        """The posed mesh as a :class:`trimesh.Trimesh` (not processed: vertex order kept)."""
        return trimesh.Trimesh(vertices=self.vertices(kin), faces=self.faces,
                               vertex_normals=self.normals(kin), process=False)


def build_body_mesh(skeleton: Skeleton, dims: BodyDimensions, *, segments: int = 16) -> BodyMesh:
    """Build the body surface for ``skeleton`` and ``dims``.

    Parameters
    ----------
    skeleton : Skeleton
        Its links must be those of :func:`link_shapes` (the default body's 15 segments).
    dims : BodyDimensions
    segments : int, keyword-only
        Vertices around a limb (>= 6); the default gives about 5000 faces.

    Returns
    -------
    BodyMesh
    """
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or segments < 6:
        raise BodyModelError("build_body_mesh", "segments", f"{segments!r}", "an integer >= 6")
    shapes = link_shapes(dims, segments=segments)
    verts, faces, v_link, v_comp = [], [], [], []
    offset = 0
    for li, link in enumerate(skeleton.links):
        if link.name not in shapes:
            raise BodyModelError("build_body_mesh", f"links.{link.name}", "has no shape",
                                 f"one of {', '.join(shapes)}")
        for capsule in shapes[link.name]:
            v, f = _capsule_mesh(capsule)
            verts.append(v)
            faces.append(f + offset)
            v_link.append(np.full(len(v), li, dtype=np.intp))
            v_comp.append(np.full(len(v), len(v_comp), dtype=np.intp))
            offset += len(v)
    vertices = np.vstack(verts)
    all_faces = np.vstack(faces)
    vertex_link = np.concatenate(v_link)
    edges, edge_faces = _edge_topology(all_faces)
    return BodyMesh(
        vertices_in_link=vertices, vertex_link=vertex_link,
        vertex_component=np.concatenate(v_comp), faces=all_faces,
        face_link=vertex_link[all_faces[:, 0]], normals_in_link=_vertex_normals(vertices, all_faces),
        edges=edges, edge_faces=edge_faces,
    )
