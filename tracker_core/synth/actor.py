"""The rendered actor: a clothed person built on the skeleton, deliberately not the tracker's mesh.

The actor is a set of closed surfaces, each rigidly attached to one link: a loose shirt with a
waist, hem and collar on the chest; trousers on the pelvis and legs, wider than the legs and
flared at the hem; long sleeves with round shoulders, elbows and cuffs; shoes larger than the
feet with a flat sole on the floor; a skin-coloured head with a nose and neck, skin-coloured
hands; hair as a cap over the top and back of the head, with a ponytail for some styles.
Surfaces are lofts: rings of superellipse cross-section swept along a polyline, closed at both
ends by a fan to a pole (see :func:`loft`). Girths are the ``BodyDimensions`` (the motion's
actor dimensions) times clothing factors, so they differ from the tracker's body model.

Geometry is laid out in the body frame at rest (``rest_landmarks``: x forward, y left, z up,
origin at the pelvis centre) and stored in each link's frame (link frames are parallel to the
body frame at rest, with origins at the proximal joints); posing maps every vertex with its
link's ``world_from_link``. Labels are :func:`~tracker_core.synth.raster.person_label`
(person, link), so a label image tells which person and link is seen at each pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracker_core.body.dimensions import BodyDimensions, rest_landmarks, rest_link_origins
from tracker_core.body.skeleton import Skeleton
from tracker_core.synth.raster import Mesh, person_label

_X, _Y, _Z = np.eye(3)


@dataclass(frozen=True)
class ActorStyle:
    """Colours (RGB in [0, 1]) and hair of one actor."""

    shirt: tuple[float, float, float]
    trousers: tuple[float, float, float]
    shoes: tuple[float, float, float]
    hair: tuple[float, float, float]
    skin: tuple[float, float, float]
    ponytail: bool


STYLES: tuple[ActorStyle, ...] = (
    ActorStyle((0.78, 0.16, 0.14), (0.14, 0.20, 0.48), (0.10, 0.09, 0.09), (0.22, 0.13, 0.07), (0.88, 0.66, 0.52), True),
    ActorStyle((0.16, 0.60, 0.30), (0.30, 0.28, 0.26), (0.85, 0.85, 0.80), (0.80, 0.64, 0.30), (0.76, 0.55, 0.41), False),
    ActorStyle((0.92, 0.72, 0.10), (0.40, 0.10, 0.38), (0.35, 0.20, 0.10), (0.08, 0.06, 0.05), (0.62, 0.44, 0.32), True),
)
"""Style of person 0, 1, 2 (then repeating): distinct clothes per person."""


def loft(
    centres: np.ndarray,
    half_a: np.ndarray,
    half_b: np.ndarray,
    side_axis: np.ndarray,
    *,
    n_around: int,
    exponent: float = 2.0,
    start_pole: np.ndarray | None = None,
    end_pole: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """A closed tube through rings of superellipse cross-section.

    Parameters
    ----------
    centres : ndarray of shape (R, 3)
        Ring centres, R >= 1, ordered along the tube direction ``t`` (first to last centre).
    half_a, half_b : ndarray of shape (R,)
        Half extents of each ring along ``side_axis`` and along ``t x side_axis``.
    side_axis : ndarray of shape (3,)
        Unit vector perpendicular to ``t``.
    n_around : int
        Vertices per ring.
    exponent : float
        Superellipse exponent (2 = ellipse, larger = boxier).
    start_pole, end_pole : ndarray of shape (3,), optional
        Where the end fans meet; default the first and last ring centres (flat ends).

    Returns
    -------
    vertices : ndarray of shape (R * n_around + 2, 3)
    faces : ndarray of shape (F, 3), int64, counter-clockwise seen from outside
    """
    c = np.atleast_2d(np.asarray(centres, dtype=np.float64))
    e_a = np.asarray(side_axis, dtype=np.float64)
    t = c[-1] - c[0] if len(c) > 1 else np.asarray(end_pole, float) - np.asarray(start_pole, float)
    t = t / np.linalg.norm(t)
    e_b = np.cross(t, e_a)
    phi = 2.0 * np.pi * np.arange(n_around) / n_around
    p = 2.0 / exponent
    ca = np.sign(np.cos(phi)) * np.abs(np.cos(phi)) ** p
    cb = np.sign(np.sin(phi)) * np.abs(np.sin(phi)) ** p
    a, b = np.asarray(half_a, float)[:, None, None], np.asarray(half_b, float)[:, None, None]
    rings = c[:, None, :] + a * ca[None, :, None] * e_a + b * cb[None, :, None] * e_b  # (R, n, 3)
    s = c[0] if start_pole is None else np.asarray(start_pole, float)
    e = c[-1] if end_pole is None else np.asarray(end_pole, float)
    verts = np.vstack([rings.reshape(-1, 3), s, e])
    n, r = n_around, len(c)
    idx = np.arange(r * n).reshape(r, n)
    nxt = np.roll(idx, -1, axis=1)
    faces = [
        np.stack([idx[:-1], nxt[:-1], nxt[1:]], -1).reshape(-1, 3),
        np.stack([idx[:-1], nxt[1:], idx[1:]], -1).reshape(-1, 3),
        np.stack([np.full(n, r * n), nxt[0], idx[0]], -1),
        np.stack([np.full(n, r * n + 1), idx[-1], nxt[-1]], -1),
    ]
    return verts, np.vstack(faces).astype(np.int64)


def ellipsoid(centre, radii, *, n_around: int = 16, n_rings: int = 9, axis=_Z, side_axis=_X) -> tuple[np.ndarray, np.ndarray]:
    """A closed ellipsoid: ``radii`` (3,) along (side_axis, axis x side_axis, axis)."""
    theta = np.pi * (np.arange(n_rings, 0, -1) / (n_rings + 1))  # from the start pole to the end pole
    u = np.asarray(axis, float)
    centre = np.asarray(centre, float)
    centres = centre + (radii[2] * np.cos(theta))[:, None] * u
    return loft(centres, radii[0] * np.sin(theta), radii[1] * np.sin(theta), side_axis, n_around=n_around,
                start_pole=centre - radii[2] * u, end_pole=centre + radii[2] * u)


def cap(centre, radii, axis, side_axis, *, max_angle: float, n_around: int = 18, n_rings: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """The part of an ellipsoid within ``max_angle`` (radians) of ``axis``, closed flat at its rim."""
    u = np.asarray(axis, float) / np.linalg.norm(axis)
    theta = max_angle * np.arange(n_rings, 0, -1) / n_rings
    centre = np.asarray(centre, float)
    centres = centre + (radii[2] * np.cos(theta))[:, None] * u
    return loft(centres, radii[0] * np.sin(theta), radii[1] * np.sin(theta), side_axis, n_around=n_around,
                end_pole=centre + radii[2] * u)


def _tube(p0, p1, r0, r1, side_axis, *, n_around=14, n_rings=4, round_ends=True, radii_b=None):
    """A tapered round tube from p0 to p1 (radii r0 -> r1), with domed or flat ends."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    s = np.linspace(0.0, 1.0, n_rings)
    centres = p0 + s[:, None] * (p1 - p0)
    ra = r0 + s * (r1 - r0)
    rb = ra if radii_b is None else radii_b[0] + s * (radii_b[1] - radii_b[0])
    t = (p1 - p0) / np.linalg.norm(p1 - p0)
    poles = (p0 - 0.6 * r0 * t, p1 + 0.6 * r1 * t) if round_ends else (None, None)
    return loft(centres, ra, rb, side_axis, n_around=n_around, start_pole=poles[0], end_pole=poles[1])


def _parts(dims: BodyDimensions, style: ActorStyle) -> list[tuple[str, np.ndarray, np.ndarray, tuple]]:
    """(link, vertices (V, 3) body rest frame, faces, albedo) of every surface of the actor."""
    d, m = dims, rest_landmarks(dims)
    out = []

    def add(link, mesh, colour):
        out.append((link, mesh[0], mesh[1], colour))

    lumbar, zs = d.lumbar_height, d.torso_length - d.shoulder_drop
    # shirt: hem over the hips, a waist, a fuller chest, square shoulders, a collar
    z = np.array([lumbar - 0.10, lumbar + 0.02, lumbar + 0.5 * (zs - lumbar), zs - 0.03, zs + 0.03, d.torso_length + 0.01])
    half_depth = np.array([1.25 * d.waist_depth, 1.10 * d.waist_depth, 1.18 * d.chest_depth, 1.05 * d.chest_depth, 0.85 * d.chest_depth, 3.0 * d.neck_radius]) / 2
    half_width = np.array([1.12 * d.pelvis_width, 1.10 * d.waist_width, 1.15 * d.chest_width,
                           d.shoulder_width + 1.6 * d.upper_arm_radius, 0.85 * d.shoulder_width, 3.6 * d.neck_radius]) / 2
    add("chest", loft(np.outer(z, _Z), half_depth, half_width, _X, n_around=22, exponent=2.6), style.shirt)
    # trousers: seat and waistband
    z = np.array([-0.12, -0.03, lumbar + 0.02])
    add("pelvis", loft(np.outer(z, _Z), np.array([0.9 * d.pelvis_depth, 1.15 * d.pelvis_depth, 1.08 * d.waist_depth]) / 2,
                       np.array([d.hip_width + 2.2 * d.thigh_radius, 1.15 * d.pelvis_width, 1.06 * d.waist_width]) / 2,
                       _X, n_around=20, exponent=2.4), style.trousers)
    # head, nose, neck, hair
    head_c = m["head_centre"]
    radii = np.array([1.04 * d.head_depth, 1.06 * d.head_width, 0.95 * d.head_height]) / 2
    add("head", ellipsoid(head_c, radii, n_around=18, n_rings=9), style.skin)
    add("head", ellipsoid(head_c + (0.92 * radii[0], 0, -0.15 * radii[2]), np.array([0.022, 0.012, 0.02]), n_around=8, n_rings=3), style.skin)
    add("head", _tube(m["neck"] - (0, 0, 0.03), m["neck"] + (0, 0, d.neck_length + 0.03), 1.05 * d.neck_radius,
                      1.0 * d.neck_radius, _X, n_around=12, n_rings=2, round_ends=False), style.skin)
    hair_axis = np.array([-0.5, 0.0, 0.87])
    add("head", cap(head_c + (-0.01, 0, 0.012), radii[[1, 0, 2]] * (1.10, 1.08, 1.08), hair_axis, _Y,
                    max_angle=np.radians(100)), style.hair)
    if style.ponytail:
        top = head_c + (-0.95 * radii[0], 0, 0.25 * radii[2])
        add("head", _tube(top, top + (-0.07, 0, -0.20), 0.032, 0.018, _Y, n_around=10, n_rings=3), style.hair)
    for side in ("r", "l"):
        sh, el, wr, hip, kn, an = (m[f"{side}_{k}"] for k in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle"))
        # sleeves: shoulder ball, upper sleeve, elbow ball, forearm sleeve with a cuff
        add(f"{side}_upper_arm", ellipsoid(sh, np.full(3, 1.55 * d.upper_arm_radius), n_around=14, n_rings=6), style.shirt)
        add(f"{side}_upper_arm", _tube(sh + (0, 0, 0.02), el, 1.5 * d.upper_arm_radius, 1.5 * d.forearm_radius, _Y), style.shirt)
        add(f"{side}_forearm", ellipsoid(el, np.full(3, 1.5 * d.forearm_radius), n_around=14, n_rings=6), style.shirt)
        add(f"{side}_forearm", _tube(el, wr - (0, 0, 0.008), 1.5 * d.forearm_radius, 1.9 * d.wrist_radius, _Y,
                                     round_ends=False), style.shirt)  # the cuff reaches just past the wrist
        # hand: flat, palm facing the thigh at rest (thickness along y, width along x); it starts
        # inside the cuff, so the wrist joint is inside the actor's surface
        tip = m[f"{side}_fingertip"]
        s = np.array([-0.12, 0.35, 0.75, 0.92])
        centres = wr + s[:, None] * (tip - wr)
        add(f"{side}_hand", loft(centres, np.array([1.0, 1.3, 1.2, 0.9]) * d.hand_thickness / 2,
                                 np.array([1.1 * d.wrist_radius, 0.53 * d.hand_width, 0.50 * d.hand_width, 0.40 * d.hand_width]),
                                 _Y, n_around=12, exponent=2.4, end_pole=tip), style.skin)
        # trouser legs, wider than the legs, with a knee ball and flared hems
        add(f"{side}_thigh", _tube(hip + (0, 0, 0.04), kn, 1.30 * d.thigh_radius, 1.45 * d.knee_radius, _Y, n_rings=5), style.trousers)
        add(f"{side}_shank", ellipsoid(kn, np.full(3, 1.45 * d.knee_radius), n_around=14, n_rings=6), style.trousers)
        add(f"{side}_shank", _tube(kn, an + (0, 0, 0.025), 1.45 * d.knee_radius, 1.9 * d.ankle_radius, _Y,
                                   n_rings=5, round_ends=False), style.trousers)
        # shoe: longer and wider than the foot, flat sole on the floor
        floor = an[2] - d.ankle_height
        x = np.array([-1.25 * d.heel_length, 0.0, 0.5 * (d.foot_length - d.heel_length), 1.08 * (d.foot_length - d.heel_length)])
        half_h = np.array([0.95, 1.35, 0.80, 0.55]) * d.ankle_height
        centres = np.column_stack([an[0] + x, np.full(4, an[1]), floor + half_h])
        add(f"{side}_foot", loft(centres, np.array([1.05, 1.2, 1.32, 1.0]) * d.foot_width / 2, half_h, _Y, n_around=14,
                                 exponent=3.0, start_pole=centres[0] - (0.02, 0, 0), end_pole=centres[-1] + (0.035, 0, 0)), style.shoes)
        add(f"{side}_foot", _tube(an - (0, 0, 0.3 * d.ankle_height), an + (0, 0, 0.03), 1.55 * d.ankle_radius,
                                  1.45 * d.ankle_radius, _Y, n_around=12, n_rings=2, round_ends=False), style.shoes)
    return out


@dataclass(frozen=True, eq=False)
class Actor:
    """A person's rendered surface, each vertex fixed in its link's frame.

    Attributes
    ----------
    vertices_in_link : ndarray of shape (V, 3), float64, metres, each in its link's frame
    vertex_link : ndarray of shape (V,), intp, link index (``skeleton.links`` order)
    faces : ndarray of shape (F, 3), int64, counter-clockwise seen from outside
    albedo : ndarray of shape (F, 3), float64, [0, 1] RGB
    labels : ndarray of shape (F,), int32, ``person_label(person, link)``
    part_of_face : ndarray of shape (F,), intp, index of the closed part each face belongs to
    """

    vertices_in_link: np.ndarray
    vertex_link: np.ndarray
    faces: np.ndarray
    albedo: np.ndarray
    labels: np.ndarray
    part_of_face: np.ndarray

    def vertices(self, world_from_link: np.ndarray) -> np.ndarray:
        """Posed vertices (V, 3), metres, world, from link frames (L, 4, 4) (``Kinematics.world_from_link``)."""
        frames = np.asarray(world_from_link)[self.vertex_link]
        return np.einsum("vij,vj->vi", frames[:, :3, :3], self.vertices_in_link) + frames[:, :3, 3]

    def posed(self, world_from_link: np.ndarray) -> Mesh:
        """The actor as a world :class:`~tracker_core.synth.raster.Mesh` in the given link frames."""
        return Mesh(self.vertices(world_from_link), self.faces, self.albedo, self.labels)


def build_actor(skeleton: Skeleton, dims: BodyDimensions, *, person: int = 0, style: ActorStyle | None = None) -> Actor:
    """Build the clothed actor for ``dims`` (metres) on ``skeleton``.

    Parameters
    ----------
    skeleton : Skeleton
        Must have the default body's links (pelvis, chest, head, r/l upper_arm, forearm, hand,
        thigh, shank, foot).
    dims : BodyDimensions
        The actor's dimensions (``Motion.dims[person]``).
    person : int
        0-based person index: sets the labels and, unless ``style`` is given, the style
        ``STYLES[person % len(STYLES)]``.
    style : ActorStyle, optional
    """
    style = STYLES[person % len(STYLES)] if style is None else style
    origins = rest_link_origins(skeleton, dims)
    verts, links, faces, albedo, labels, part = [], [], [], [], [], []
    n = 0
    for k, (link_name, v, f, colour) in enumerate(_parts(dims, style)):
        link = skeleton.link_index(link_name)
        verts.append(v - origins[link])
        links.append(np.full(len(v), link, dtype=np.intp))
        faces.append(f + n)
        albedo.append(np.tile(np.asarray(colour, float), (len(f), 1)))
        labels.append(np.full(len(f), person_label(person, link), dtype=np.int32))
        part.append(np.full(len(f), k, dtype=np.intp))
        n += len(v)
    return Actor(np.vstack(verts), np.concatenate(links), np.vstack(faces), np.vstack(albedo),
                 np.concatenate(labels), np.concatenate(part))
