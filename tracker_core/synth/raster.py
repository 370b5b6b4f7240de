"""The CPU renderer: triangle meshes to face-index, colour and label images.

A vectorised numpy z-buffer: faces are transformed into the camera frame, back-face culled and
clipped against the near plane; every pixel centre inside a triangle's bounding box becomes a
candidate, barycentric coordinates decide coverage, 1 / depth is interpolated (it is affine on
the image, so this is perspective-correct) and one sort of packed (pixel, depth, face) keys
keeps the nearest face per pixel. The result is an int32 *face-index buffer* (plus depth);
colours and labels are looked up from it, so one pass gives the image, the label image and the
coverage. Interpenetrating closed parts (a sleeve inside a shoulder ball) are resolved exactly.

Rasterisation is pinhole only. A camera with lens distortion is rendered through a
:class:`LensWarp`: the mesh is rasterised into an enlarged ideal pinhole canvas with the same
pose and ``K`` (shifted), then every real pixel samples that canvas at its undistorted position
(``cv2.undistortPoints``), so a world point lands exactly where OpenCV's ``projectPoints`` puts it.

Conventions: pixels (u, v) = (column, row) with the origin at the centre of the top-left pixel;
face vertices are counter-clockwise seen from outside (the outward normal follows the right-hand
rule); colours are float32 in [0, 1], RGB.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from tracker_core.geometry.camera import Camera

EMPTY = -1
"""Value of the face-index and label buffers where nothing was drawn."""

LABEL_PROP = 1
"""Label of props (the chair): foreground that is not a person."""

_PERSON_LABEL_BASE = 1000


def person_label(person: int, link: int) -> int:
    """Label of link ``link`` (index in the skeleton) of person ``person`` (0-based)."""
    return _PERSON_LABEL_BASE * (person + 1) + link


def person_of_label(labels: np.ndarray) -> np.ndarray:
    """0-based person index per label (any shape), -1 for background and props."""
    labels = np.asarray(labels)
    return np.where(labels >= _PERSON_LABEL_BASE, labels // _PERSON_LABEL_BASE - 1, -1)


def link_of_label(labels: np.ndarray) -> np.ndarray:
    """Skeleton link index per label (any shape), -1 for background and props."""
    labels = np.asarray(labels)
    return np.where(labels >= _PERSON_LABEL_BASE, labels % _PERSON_LABEL_BASE, -1)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A coloured, labelled triangle mesh in the world.

    Attributes
    ----------
    vertices : ndarray of shape (V, 3), float64, metres, world frame
    faces : ndarray of shape (F, 3), int64, counter-clockwise seen from outside
    albedo : ndarray of shape (F, 3), float, [0, 1] RGB per face (before shading)
    labels : ndarray of shape (F,), int32, label per face (see :func:`person_label`, :data:`LABEL_PROP`)
    """

    vertices: np.ndarray
    faces: np.ndarray
    albedo: np.ndarray
    labels: np.ndarray

    @staticmethod
    def concatenate(meshes: "list[Mesh] | tuple[Mesh, ...]") -> "Mesh":
        """One mesh holding all of ``meshes`` (faces re-indexed)."""
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes])
        return Mesh(
            np.concatenate([m.vertices for m in meshes]).reshape(-1, 3),
            np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]).reshape(-1, 3).astype(np.int64),
            np.concatenate([m.albedo for m in meshes]).reshape(-1, 3),
            np.concatenate([m.labels for m in meshes]).astype(np.int32),
        )


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals (F, 3) of the faces (F, 3) int of the vertices (V, 3); zero for degenerate faces."""
    v = np.asarray(vertices, dtype=np.float64)
    a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    n = np.cross(b - a, c - a)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0.0, length, 1.0)


def lambert(albedo: np.ndarray, normals: np.ndarray, light_direction: np.ndarray, *, ambient: float) -> np.ndarray:
    """Lambert shading with one directional light plus ambient light.

    Parameters
    ----------
    albedo : ndarray of shape (F, 3), float, [0, 1] RGB
    normals : ndarray of shape (F, 3), unit, world frame
    light_direction : ndarray of shape (3,)
        The direction the light *travels* (world), e.g. (0.3, 0.2, -1) for light from above.
    ambient : float in [0, 1]
        Fraction of the albedo seen with no direct light; direct light adds ``1 - ambient``.

    Returns
    -------
    ndarray of shape (F, 3), float32, [0, 1] RGB
    """
    d = np.asarray(light_direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    cosine = np.clip(-(normals @ d), 0.0, 1.0)
    return (np.asarray(albedo) * (ambient + (1.0 - ambient) * cosine)[:, None]).astype(np.float32)


def _clip_near(points_in_camera: np.ndarray, near_m: float) -> np.ndarray:
    """Clip one polygon (k, 3) (camera frame) to z >= near_m (Sutherland-Hodgman, one plane)."""
    out = []
    k = len(points_in_camera)
    for i in range(k):
        p, q = points_in_camera[i], points_in_camera[(i + 1) % k]
        p_in, q_in = p[2] >= near_m, q[2] >= near_m
        if p_in:
            out.append(p)
        if p_in != q_in:
            s = (near_m - p[2]) / (q[2] - p[2])
            out.append(p + s * (q - p))
    return np.array(out).reshape(-1, 3)


def _screen_triangles(camera: Camera, tri: np.ndarray, near_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project camera-frame triangles (F, 3, 3), clipping at ``near_m``.

    Returns screen triangles (n, 3, 2) px, their vertex depths (n, 3) metres and the index (n,)
    of the input triangle each comes from (a clipped triangle may give two).
    """
    z = tri[:, :, 2]
    inside = z.min(axis=1) >= near_m
    partial = ~inside & (z.max(axis=1) > near_m)
    pieces, source = [tri[inside]], [np.flatnonzero(inside)]
    for i in np.flatnonzero(partial):
        poly = _clip_near(tri[i], near_m)
        fan = np.array([[poly[0], poly[k], poly[k + 1]] for k in range(1, len(poly) - 1)]).reshape(-1, 3, 3)
        pieces.append(fan)
        source.append(np.full(len(fan), i))
    tri, source = np.concatenate(pieces), np.concatenate(source)
    x, y, depth = tri[..., 0] / tri[..., 2], tri[..., 1] / tri[..., 2], tri[..., 2]
    K = camera.K
    uv = np.stack([K[0, 0] * x + K[0, 1] * y + K[0, 2], K[1, 1] * y + K[1, 2]], axis=-1)
    return uv, depth, source


def _resolve(px, py, inv_depth, tri_local, width, n_tri):
    """Nearest candidate per pixel: (pixel index (m,), inverse depth (m,), triangle (m,))."""
    pix = py * width + px
    lo, hi = float(inv_depth.min()), float(inv_depth.max())
    pix_bits, tri_bits = int(pix.max()).bit_length(), int(n_tri).bit_length()
    depth_bits = 62 - pix_bits - tri_bits
    if depth_bits >= 20:  # one sort of packed keys: pixel, then nearer first, then triangle
        q_max = (1 << depth_bits) - 1
        q = np.round((hi - inv_depth) / max(hi - lo, 1e-300) * q_max).astype(np.int64)
        key = np.sort((pix << (depth_bits + tri_bits)) | (q << tri_bits) | tri_local)
        p = key >> (depth_bits + tri_bits)
        first = np.ones(len(key), dtype=bool)
        first[1:] = p[1:] != p[:-1]
        key = key[first]
        q = (key >> tri_bits) & q_max
        return p[first], hi - q / q_max * (hi - lo), key & ((1 << tri_bits) - 1)
    order = np.lexsort((tri_local, -inv_depth, pix))
    first = np.ones(len(order), dtype=bool)
    first[1:] = pix[order][1:] != pix[order][:-1]
    order = order[first]
    return pix[order], inv_depth[order], tri_local[order]


def rasterize(
    camera: Camera,
    vertices_in_world: np.ndarray,
    faces: np.ndarray,
    *,
    cull_back: bool = True,
    near_m: float = 0.05,
    max_fragments: int = 2_000_000,
) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise a triangle mesh with a pinhole camera (z-buffer, pixel-centre sampling).

    A pixel belongs to a triangle when its centre lies inside the projected triangle (edges
    included); among the triangles covering it the nearest wins, with depth interpolated
    perspective-correctly (1 / depth is affine on the image).

    Parameters
    ----------
    camera : Camera
        Pinhole camera (its ``dist`` must be all zero: use :class:`LensWarp` otherwise).
    vertices_in_world : ndarray of shape (V, 3), float, metres, world frame
    faces : ndarray of shape (F, 3), int
        Counter-clockwise seen from outside.
    cull_back : bool
        Skip faces whose outward normal points away from the camera (closed surfaces).
    near_m : float
        Near clipping plane, metres along the optical axis; parts of faces closer are cut off.
    max_fragments : int
        Candidate pixels processed per batch (bounds the memory used).

    Returns
    -------
    face_id : ndarray of shape (height, width), int32
        Index of the face seen at each pixel, :data:`EMPTY` (-1) where none.
    depth : ndarray of shape (height, width), float32, metres along the optical axis
        Depth of that face at the pixel centre, ``inf`` where none.
    """
    if camera.has_distortion or camera.fisheye:
        raise ValueError(f"camera {camera.name!r}: rasterize needs a pinhole camera, expected one without distortion (use LensWarp)")
    v = np.asarray(vertices_in_world, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices_in_world: shape {v.shape}, expected (V, 3)")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces: shape {f.shape}, expected (F, 3)")
    w, h = camera.width, camera.height
    face_id = np.full(h * w, EMPTY, dtype=np.int32)
    best = np.zeros(h * w)  # inverse depth of the nearest face so far (0 = at infinity)
    if len(f):
        tri = (v @ camera.rotation.T + camera.translation)[f]  # (F, 3, 3) camera frame
        keep = np.ones(len(f), dtype=bool)
        if cull_back:
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            keep = np.einsum("ij,ij->i", normal, tri[:, 0]) < 0.0  # camera on the outer side
        uv, depth, source = _screen_triangles(camera, tri[keep], near_m)
        source = np.flatnonzero(keep)[source]
        x0 = np.clip(np.ceil(uv[..., 0].min(axis=1)), 0, w)
        x1 = np.clip(np.floor(uv[..., 0].max(axis=1)), -1, w - 1)
        y0 = np.clip(np.ceil(uv[..., 1].min(axis=1)), 0, h)
        y1 = np.clip(np.floor(uv[..., 1].max(axis=1)), -1, h - 1)
        e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        ok = (x1 >= x0) & (y1 >= y0) & (np.abs(det) > 1e-12)
        uv, depth, source, e1, e2, det = uv[ok], depth[ok], source[ok], e1[ok], e2[ok], det[ok]
        x0, y0 = x0[ok].astype(np.int64), y0[ok].astype(np.int64)
        bw, bh = x1[ok].astype(np.int64) - x0 + 1, y1[ok].astype(np.int64) - y0 + 1
        # barycentric coordinates l1, l2 of (u, v) are linear in (u - u0, v - v0)
        coef = np.stack([e2[:, 1], -e2[:, 0], -e1[:, 1], e1[:, 0]], axis=1) / det[:, None]
        inv = 1.0 / depth
        counts = bw * bh
        cum = np.cumsum(counts)
        start = 0
        while start < len(counts):  # batches of at most max_fragments candidates (or one triangle)
            done = int(cum[start - 1]) if start else 0
            stop = max(int(np.searchsorted(cum, done + max_fragments, side="right")), start + 1)
            sl, n = slice(start, stop), counts[start:stop]
            start = stop
            t = np.repeat(np.arange(len(n)), n)  # candidate -> triangle of the batch
            local = np.arange(t.size) - np.repeat(np.cumsum(n) - n, n)
            px = x0[sl][t] + local % bw[sl][t]
            py = y0[sl][t] + local // bw[sl][t]
            du, dv = px - uv[sl][t, 0, 0], py - uv[sl][t, 0, 1]
            c = coef[sl][t]
            l1, l2 = c[:, 0] * du + c[:, 1] * dv, c[:, 2] * du + c[:, 3] * dv
            hit = (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1.0 + 1e-9)
            if not np.any(hit):
                continue
            iz = inv[sl][t[hit]]
            l1, l2 = l1[hit], l2[hit]
            inv_z = iz[:, 0] + l1 * (iz[:, 1] - iz[:, 0]) + l2 * (iz[:, 2] - iz[:, 0])
            pix, inv_z, tri_local = _resolve(px[hit], py[hit], inv_z, t[hit], w, len(n))
            nearer = inv_z > best[pix]
            best[pix[nearer]] = inv_z[nearer]
            face_id[pix[nearer]] = source[sl][tri_local[nearer]]
    with np.errstate(divide="ignore"):
        depth_image = np.where(best > 0, 1.0 / best, np.inf).astype(np.float32)
    return face_id.reshape(h, w), depth_image.reshape(h, w)


@dataclass(frozen=True, eq=False)
class LensWarp:
    """Renders a (possibly distorted) camera through an ideal pinhole canvas.

    Attributes
    ----------
    camera : Camera
        The real camera, with its distortion.
    pinhole : Camera
        Same pose and focal lengths, no distortion, principal point shifted so that its canvas
        covers the undistorted position of every real pixel. Equal to ``camera`` when the camera
        has no distortion.
    map_x, map_y : ndarray of shape (H, W), float32, or None
        Position in the pinhole canvas sampled by each real pixel (None when no distortion).
    """

    camera: Camera
    pinhole: Camera
    map_x: np.ndarray | None
    map_y: np.ndarray | None

    @classmethod
    def for_camera(cls, camera: Camera, *, max_growth: float = 1.0) -> "LensWarp":
        """Build the warp; the canvas grows at most ``max_growth`` times the image size per side."""
        if not camera.has_distortion and not camera.fisheye:
            return cls(camera, camera, None, None)
        h, w = camera.height, camera.width
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        ideal = camera.undistort_pixels(np.column_stack([uu.ravel(), vv.ravel()])).reshape(h, w, 2)
        pad_x, pad_y = max_growth * w, max_growth * h
        lo_u = max(np.floor(ideal[..., 0].min()) - 2, -pad_x)
        lo_v = max(np.floor(ideal[..., 1].min()) - 2, -pad_y)
        hi_u = min(np.ceil(ideal[..., 0].max()) + 2, w - 1 + pad_x)
        hi_v = min(np.ceil(ideal[..., 1].max()) + 2, h - 1 + pad_y)
        K = camera.K.copy()
        K[0, 2] -= lo_u
        K[1, 2] -= lo_v
        size = (int(hi_u - lo_u) + 1, int(hi_v - lo_v) + 1)
        pinhole = replace(camera, name=f"{camera.name}-pinhole", width=size[0], height=size[1], K=K, dist=np.zeros(5), fisheye=False)
        map_x = (ideal[..., 0] - lo_u).astype(np.float32)
        map_y = (ideal[..., 1] - lo_v).astype(np.float32)
        return cls(camera, pinhole, map_x, map_y)

    def warp(self, canvas: np.ndarray, *, nearest: bool = False, fill: float = 0.0) -> np.ndarray:
        """Resample a pinhole-canvas image (h', w'[, c]) into the real image (H, W[, c])."""
        if self.map_x is None:
            return canvas
        mode = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        return cv2.remap(canvas, self.map_x, self.map_y, mode, borderMode=cv2.BORDER_CONSTANT, borderValue=fill)


@dataclass(frozen=True)
class Layer:
    """A rendered foreground layer of one camera, ready to composite over a background.

    Attributes
    ----------
    rgb : ndarray of shape (H, W, 3), float32
        Colour premultiplied by ``alpha``, [0, 1] RGB (zero where nothing was drawn).
    alpha : ndarray of shape (H, W), float32, [0, 1]
        Coverage (0/1 without distortion; interpolated at edges with distortion).
    labels : ndarray of shape (H, W), int32
        Label of the face seen at each pixel, :data:`EMPTY` where none.
    """

    rgb: np.ndarray
    alpha: np.ndarray
    labels: np.ndarray

    def over(self, background: np.ndarray) -> np.ndarray:
        """Composite over a (H, W, 3) float [0, 1] background; returns (H, W, 3) float32."""
        return (background * (1.0 - self.alpha)[..., None] + self.rgb).astype(np.float32)


def render_layer(
    warp: LensWarp,
    vertices_in_world: np.ndarray,
    faces: np.ndarray,
    face_rgb: np.ndarray,
    face_labels: np.ndarray,
) -> Layer:
    """Render a shaded mesh for ``warp.camera``.

    Parameters
    ----------
    warp : LensWarp
        The camera (with its pinhole canvas).
    vertices_in_world : ndarray of shape (V, 3), metres, world frame
    faces : ndarray of shape (F, 3), int, counter-clockwise seen from outside
    face_rgb : ndarray of shape (F, 3), float, [0, 1] shaded RGB per face
    face_labels : ndarray of shape (F,), int, label per face (>= 0)

    Returns
    -------
    Layer
    """
    face_id, _ = rasterize(warp.pinhole, vertices_in_world, faces)
    covered = face_id >= 0
    ids = face_id[covered]
    rgb = np.zeros(face_id.shape + (3,), dtype=np.float32)
    rgb[covered] = np.asarray(face_rgb, dtype=np.float32)[ids]
    labels = np.full(face_id.shape, EMPTY, dtype=np.int32)
    labels[covered] = np.asarray(face_labels, dtype=np.int32)[ids]
    alpha = covered.astype(np.float32)
    if warp.map_x is None:
        return Layer(rgb, alpha, labels)
    return Layer(warp.warp(rgb), warp.warp(alpha), warp.warp(labels, nearest=True, fill=EMPTY))
