"""Compiled (numba) loops of the contour search and of the contour forces.

:func:`tracker_core.fitting.model_contour.project_model_contour` and
:func:`tracker_core.fitting.forces.contour_forces` spend most of their numpy time building
temporaries (gathers over ~8,000 edges, ``np.repeat`` of the samples, boolean compaction
of a dozen arrays, the field's 4 x 4 pixel stencils). The kernels here do the same
arithmetic in plain loops:

* :func:`contour_samples`: the front-facing test, the contour edges, their outward 2D
  normals and the samples along them (one pass over the faces, one over the edges, one
  over the samples);
* :func:`visible_samples`: the visibility probe against the union mask and the
  compaction of the kept samples (face, link and person per sample included);
* :func:`single_person_forces` and :func:`unit_directions`: the field sample, the 2D
  forces and the unit 3D directions of ``contour_forces`` for one person;
* :func:`multi_person_rules`: the three multi-person rules of ``contour_forces`` (inside
  another person's model, pulled to within ``person_margin_px`` of one, beyond
  ``max_distance_px``) after :func:`single_person_forces`' field sample, the margin test
  read off the masks through the dilation's own structuring element instead of dilating
  them;
* :func:`link_moments`: the per-link moments of the least-squares step
  (:func:`tracker_core.fitting.motion.link_moments_t`) in one pass over the rows, where
  numpy makes some forty passes and an ``add.at``;
* :func:`nearest_within`: the nearest model contour point of every image contour point for
  the backward term (:mod:`tracker_core.fitting.backward`), by a uniform grid, in place of a
  k-d tree (the same distances; about 5x faster at ~1,000 points).

The contour, force and matching kernels are used for cameras **without distortion** only
(the link moments for every camera); the other cases keep the numpy/OpenCV code. The
callers keep the parts that are matrix products (``camera.project_h`` of the vertices and
the samples, the back-projection ``camera.steps_at_depth_t``) and the mask drawing
(``cv2.convexHull`` + ``cv2.fillConvexPoly``), so that every floating-point step is the
numpy code's, in the same order: the results are the same bit for bit (the backward
matching's but for which of two equidistant points it picks).

Compiled with ``cache=True``: the machine code is written to ``__pycache__`` next to this
file on first use and loaded from there by later processes.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["contour_samples", "link_moments", "multi_person_rules", "nearest_within",
           "visible_samples"]


@numba.njit(cache=True, nogil=True)
def contour_samples(verts_h, uv, depth, centre, normals_t, offsets, ef0, ef1, quad, faces2,
                    spacing, near_m):
    """Samples along the occluding-contour edges (before the visibility test).

    Parameters
    ----------
    verts_h : ndarray (4, V) float64
        World vertices (metres), one per column, with a last row of ones.
    uv : ndarray (2, V) float64, px
        The vertices' pixels (``camera.project_h`` of the homogeneous vertices).
    depth : ndarray (V,) float64, metres
        The vertices' camera-frame z.
    centre : ndarray (3,) float64, metres, world
        Camera centre.
    normals_t : ndarray (3, F) float64, unit, world
        Face normals, one per column.
    offsets : ndarray (F,) float64, metres
        ``n_f . x0_f`` of every face (normal dotted with one of its vertices).
    ef0, ef1 : ndarray (E,) intp
        The two faces of every edge.
    quad : ndarray (4, E) intp
        Rows: the edge's two end vertices, then the opposite vertex of face ``ef0`` and of
        face ``ef1``.
    faces2 : ndarray (2, E) intp
        The faces reported for the edge (``faces2[0]`` when face ``ef0`` is the front one,
        else ``faces2[1]``).
    spacing : float
        Sample spacing along the projected edge, px (at least one sample per edge).
    near_m : float
        Edges with an end vertex closer than this (camera z, metres) are skipped.

    Returns
    -------
    points_h : ndarray (4, S) float64
        World samples (metres) with a last row of ones, edge by edge in edge order,
        ``a + (k + 0.5) / n (b - a)`` for ``k < n`` samples of edge ``a b``.
    face : ndarray (S,) intp
        Front face of each sample's edge.
    normal : ndarray (2, S) float64, unit
        Outward 2D normal of each sample's projected edge (away from both faces' opposite
        vertices).

    An edge is on the contour when exactly one of its faces is front-facing
    (``offset - centre . n < 0``); it is skipped when it is near the camera, projects to
    less than 1e-9 px, or its opposite vertices do not tell a side (``|side| <= 1e-12``).
    """
    n_faces = offsets.shape[0]
    n_edges = ef0.shape[0]
    front = np.empty(n_faces, np.bool_)
    c0, c1, c2 = centre[0], centre[1], centre[2]
    for f in range(n_faces):
        front[f] = offsets[f] - (c0 * normals_t[0, f] + c1 * normals_t[1, f]
                                 + c2 * normals_t[2, f]) < 0.0
    # pass 1: the contour edges, their normals and sample counts
    sel = np.empty(n_edges, np.intp)
    count = np.empty(n_edges, np.intp)
    nrm = np.empty((2, n_edges))
    m = 0
    total = 0
    for e in range(n_edges):
        f0 = front[ef0[e]]
        if f0 == front[ef1[e]]:
            continue
        a, b, o0, o1 = quad[0, e], quad[1, e], quad[2, e], quad[3, e]
        if not (depth[a] >= near_m and depth[b] >= near_m):
            continue
        au, av = uv[0, a], uv[1, a]
        du = uv[0, b] - au
        dv = uv[1, b] - av
        length = np.hypot(du, dv)
        iu = (uv[0, o0] - au) + (uv[0, o1] - au)
        iv = (uv[1, o0] - av) + (uv[1, o1] - av)
        side = dv * iu - du * iv
        if not (length > 1e-9 and abs(side) > 1e-12):
            continue
        scale = (-1.0 if side > 0.0 else 1.0) / length
        nrm[0, m] = dv * scale
        nrm[1, m] = -(du * scale)
        n = np.ceil(length / spacing)
        if n < 1.0:
            n = 1.0
        sel[m] = e
        count[m] = np.intp(n)
        total += np.intp(n)
        m += 1
    # pass 2: the samples
    points = np.empty((4, total))
    face = np.empty(total, np.intp)
    normal = np.empty((2, total))
    k = 0
    for j in range(m):
        e = sel[j]
        n = count[j]
        a, b = quad[0, e], quad[1, e]
        ff = faces2[0, e] if front[ef0[e]] else faces2[1, e]
        for q in range(n):
            t = (q + 0.5) / n
            for r in range(4):
                points[r, k] = verts_h[r, a] + t * (verts_h[r, b] - verts_h[r, a])
            face[k] = ff
            normal[0, k] = nrm[0, j]
            normal[1, k] = nrm[1, j]
            k += 1
    return points, face, normal


@numba.njit(cache=True, nogil=True)
def visible_samples(points_h, pixels, sample_depth, face, normal, union, offset_px, near_m,
                    face_person, face_link, face_start):
    """The samples on the outer boundary of the persons' union mask, compacted.

    Parameters
    ----------
    points_h, face, normal
        What :func:`contour_samples` returned (S samples).
    pixels : ndarray (2, S) float64, px, and sample_depth (S,) float64, metres
        The samples' projection (``camera.project_h(points_h)``).
    union : ndarray (H, W) bool
        Union of every person's projected model.
    offset_px : float
        Probe distance along the outward normal, px.
    near_m : float
        Samples with camera z at most this (metres) are dropped.
    face_person, face_link : ndarray (F,) intp
        Person and skeleton link of every (stacked) face.
    face_start : ndarray (P,) intp
        First stacked face of every person.

    Returns
    -------
    pixels_t : ndarray (2, M) float64, px, and ``pixels`` (M, 2), the same values
    points_t : ndarray (3, M) float64, metres, world, and ``points`` (M, 3)
    depth : ndarray (M,) float64, metres
    face : ndarray (M,) intp, index into the person's own faces
    link, person : ndarray (M,) intp
    normal : ndarray (M, 2) float64, unit

    A sample is kept when its pixel is finite, its depth is more than ``near_m``, and the
    pixel nearest (``rint``) to ``pixel + offset_px normal`` is off the image or empty in
    ``union``. The kept samples stay in their order.
    """
    h, w = union.shape
    n = face.shape[0]
    keep = np.empty(n, np.bool_)
    m = 0
    for i in range(n):
        pu, pv = pixels[0, i], pixels[1, i]
        ok = np.isfinite(pu) and np.isfinite(pv) and sample_depth[i] > near_m
        if not ok:
            pu = -1.0
            pv = -1.0
        qu = np.rint(offset_px * normal[0, i] + pu)
        qv = np.rint(offset_px * normal[1, i] + pv)
        if qu >= 0 and qu < w and qv >= 0 and qv < h:
            if union[np.intp(qv), np.intp(qu)]:
                ok = False
        keep[i] = ok
        if ok:
            m += 1
    pixels_t = np.empty((2, m))
    pixels_r = np.empty((m, 2))
    points_t = np.empty((3, m))
    points_r = np.empty((m, 3))
    depth = np.empty(m)
    face_out = np.empty(m, np.intp)
    link = np.empty(m, np.intp)
    person = np.empty(m, np.intp)
    normal_r = np.empty((m, 2))
    j = 0
    for i in range(n):
        if not keep[i]:
            continue
        for r in range(2):
            pixels_t[r, j] = pixels[r, i]
            pixels_r[j, r] = pixels[r, i]
            normal_r[j, r] = normal[r, i]
        for r in range(3):
            points_t[r, j] = points_h[r, i]
            points_r[j, r] = points_h[r, i]
        depth[j] = sample_depth[i]
        f = face[i]
        p = face_person[f]
        person[j] = p
        link[j] = face_link[f]
        face_out[j] = f - face_start[p]
        j += 1
    return pixels_t, pixels_r, points_t, points_r, depth, face_out, link, person, normal_r


@numba.njit(cache=True, nogil=True, inline="always")
def _cell(T, Tx, Ty, has_grad, r, c):
    """``T``, ``Tx``, ``Ty`` at pixel (row r, column c) as float32: the gradient arrays'
    values, or without them (``has_grad`` False) :func:`~tracker_core.field.distance_field.
    central_gradient`'s float32 central difference, halved (one-sided, unhalved, on the
    image border)."""
    h, w = T.shape
    t = np.float32(T[r, c])
    if has_grad:
        return t, np.float32(Tx[r, c]), np.float32(Ty[r, c])
    half = np.float32(0.5)
    if c == 0:
        tx = np.float32(np.float32(T[r, 1]) - np.float32(T[r, 0]))
    elif c == w - 1:
        tx = np.float32(np.float32(T[r, w - 1]) - np.float32(T[r, w - 2]))
    else:
        tx = np.float32(np.float32(np.float32(T[r, c + 1]) - np.float32(T[r, c - 1])) * half)
    if r == 0:
        ty = np.float32(np.float32(T[1, c]) - np.float32(T[0, c]))
    elif r == h - 1:
        ty = np.float32(np.float32(T[h - 1, c]) - np.float32(T[h - 2, c]))
    else:
        ty = np.float32(np.float32(np.float32(T[r + 1, c]) - np.float32(T[r - 1, c])) * half)
    return t, tx, ty


@numba.njit(cache=True, nogil=True)
def single_person_forces(pixels_t, T, Tx, Ty, has_grad, min_gradient, max_distance_px):
    """Field sample and 2D forces of :func:`tracker_core.fitting.forces.contour_forces` for
    one person (no multi-person rules).

    Parameters
    ----------
    pixels_t : ndarray (2, N) float64, px
        Finite contour pixels (u, v).
    T : ndarray (H, W), float32 (any float dtype is read as float32), px
        The signed distance field; ``H, W >= 2``.
    Tx, Ty : ndarray (H, W) float32
        Its gradient arrays when ``has_grad``; otherwise ignored (pass ``T``) and the
        central differences are taken at the pixels read.
    has_grad : bool
    min_gradient : float
        ``MIN_GRADIENT``: points with a smaller ``|grad T|`` are dropped.
    max_distance_px : float
        Clip of ``|T|``, px.

    Returns
    -------
    kept : ndarray (N,) bool
    T_kept : ndarray (N,) float64, px, 0 where dropped
    unit : ndarray (2, N) float64, unit ``grad T`` (0 where dropped)
    unit_r : ndarray (N, 2), the same values one point per row
    f2 : ndarray (2, N) float64, px, ``-clip(T) unit``, and f2_r (N, 2)
    resultant : ndarray (2,) float64, px, ``sum f2`` (summed in point order)

    ``DistanceField.sample``'s bilinear interpolation, step for step: each point clamped
    to ``[0, W - 1] x [0, H - 1]``, the float32 values of its cell's four pixels times
    float64 weights, summed in the order (0, 0), (0, 1), (1, 0), (1, 1); "in image" is
    ``[-0.5, W - 0.5] x [-0.5, H - 0.5]`` before the clamp.
    """
    # Two inlined copies of one loop, one per kind of field: a run-time test of has_grad
    # inside the loop makes it several times slower.
    if has_grad:
        return _forces_loop(pixels_t, T, Tx, Ty, True, min_gradient, max_distance_px)
    return _forces_loop(pixels_t, T, T, T, False, min_gradient, max_distance_px)


@numba.njit(cache=True, nogil=True, inline="always")
def _forces_loop(pixels_t, T, Tx, Ty, has_grad, min_gradient, max_distance_px):
    """The loop of :func:`single_person_forces` (``has_grad`` a constant where inlined)."""
    h, w = T.shape
    n = pixels_t.shape[1]
    kept = np.empty(n, np.bool_)
    T_out = np.empty(n)
    unit = np.empty((2, n))
    unit_r = np.empty((n, 2))
    f2 = np.empty((2, n))
    f2_r = np.empty((n, 2))
    res0 = 0.0
    res1 = 0.0
    for i in range(n):
        u, v = pixels_t[0, i], pixels_t[1, i]
        in_image = u >= -0.5 and u <= w - 0.5 and v >= -0.5 and v <= h - 0.5
        uc = min(max(u, 0.0), w - 1.0)
        vc = min(max(v, 0.0), h - 1.0)
        u0 = min(np.intp(uc), w - 2)
        v0 = min(np.intp(vc), h - 2)
        fu = uc - u0
        fv = vc - v0
        r0, r1 = 1.0 - fv, fv
        k0, k1 = 1.0 - fu, fu
        t00, x00, y00 = _cell(T, Tx, Ty, has_grad, v0, u0)
        t01, x01, y01 = _cell(T, Tx, Ty, has_grad, v0, u0 + 1)
        t10, x10, y10 = _cell(T, Tx, Ty, has_grad, v0 + 1, u0)
        t11, x11, y11 = _cell(T, Tx, Ty, has_grad, v0 + 1, u0 + 1)
        w00, w01, w10, w11 = r0 * k0, r0 * k1, r1 * k0, r1 * k1
        t = np.float64(t00) * w00 + np.float64(t01) * w01
        t += np.float64(t10) * w10
        t += np.float64(t11) * w11
        gx = np.float64(x00) * w00 + np.float64(x01) * w01
        gx += np.float64(x10) * w10
        gx += np.float64(x11) * w11
        gy = np.float64(y00) * w00 + np.float64(y01) * w01
        gy += np.float64(y10) * w10
        gy += np.float64(y11) * w11
        gnorm = np.hypot(gx, gy)
        ok = in_image and gnorm >= min_gradient and np.isfinite(t)
        kept[i] = ok
        if ok:
            ux, uy = gx / gnorm, gy / gnorm
            mag = max(t, -max_distance_px)
            mag = min(mag, max_distance_px)
            mag = 0.0 - mag
        else:
            t = 0.0
            ux, uy = 0.0, 0.0
            mag = 0.0 - 0.0
        T_out[i] = t
        unit[0, i] = ux
        unit[1, i] = uy
        unit_r[i, 0] = ux
        unit_r[i, 1] = uy
        a, b = mag * ux, mag * uy
        f2[0, i] = a
        f2[1, i] = b
        f2_r[i, 0] = a
        f2_r[i, 1] = b
        res0 += a
        res1 += b
    return kept, T_out, unit, unit_r, f2, f2_r, np.array([res0, res1])


@numba.njit(cache=True, nogil=True)
def unit_directions(d3, kept):
    """``d3 / |d3|`` where ``kept`` and ``|d3| > 0``, else 0, in place; returns ``d3``
    (3, N) float64 and the same values one point per row, (N, 3)."""
    n = d3.shape[1]
    rows = np.empty((n, 3))
    for i in range(n):
        x, y, z = d3[0, i], d3[1, i], d3[2, i]
        norm = np.sqrt(x * x + y * y + z * z)
        if kept[i] and norm > 0:
            x, y, z = x / norm, y / norm, z / norm
        else:
            x, y, z = 0.0, 0.0, 0.0
        d3[0, i] = x
        d3[1, i] = y
        d3[2, i] = z
        rows[i, 0] = x
        rows[i, 1] = y
        rows[i, 2] = z
    return d3, rows


@numba.njit(cache=True, nogil=True)
def nearest_within(points, queries, max_distance, cell):
    """For every query point, the nearest of ``points`` within ``max_distance`` (both (N, 2)
    and (K, 2) float64, px): returns ``distance`` (K,) float64 (inf where none) and
    ``index`` (K,) intp (-1 where none). A uniform grid of ``cell`` px is searched ring by
    ring outwards until no nearer point can remain (the backward term's matching,
    :mod:`tracker_core.fitting.backward`; the same nearest distances as a k-d tree)."""
    n, k = points.shape[0], queries.shape[0]
    dist = np.full(k, np.inf)
    index = np.full(k, -1, np.intp)
    if n == 0 or k == 0:
        return dist, index
    u0, v0 = points[0, 0], points[0, 1]
    u1, v1 = u0, v0
    for i in range(n):
        u0 = min(u0, points[i, 0])
        u1 = max(u1, points[i, 0])
        v0 = min(v0, points[i, 1])
        v1 = max(v1, points[i, 1])
    gw = int((u1 - u0) / cell) + 1
    gh = int((v1 - v0) / cell) + 1
    counts = np.zeros(gw * gh + 1, np.intp)
    cell_of = np.empty(n, np.intp)
    for i in range(n):
        c = int((points[i, 1] - v0) / cell) * gw + int((points[i, 0] - u0) / cell)
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(gw * gh):
        counts[c + 1] += counts[c]
    order = np.empty(n, np.intp)
    fill = counts[:-1].copy()
    for i in range(n):
        order[fill[cell_of[i]]] = i
        fill[cell_of[i]] += 1
    max_sq = max_distance * max_distance
    for q in range(k):
        qu, qv = queries[q, 0], queries[q, 1]
        cu = int(np.floor((qu - u0) / cell))
        cv = int(np.floor((qv - v0) / cell))
        # The box's cells nearest to the query: the first ring that can hold a point.
        first = max(0, -cu, cu - (gw - 1), -cv, cv - (gh - 1))
        best, arg = np.inf, -1
        r = first
        while True:
            # Points in ring r are at least (r - 1) * cell away.
            if r > first and (r - 1) * cell * ((r - 1) * cell) > min(best, max_sq):
                break
            if r > first + gw + gh + 2:
                break
            for gy in range(cv - r, cv + r + 1):
                if gy < 0 or gy >= gh:
                    continue
                on_edge = gy == cv - r or gy == cv + r
                step = 1 if on_edge else 2 * r
                gx = cu - r
                while gx <= cu + r:
                    if 0 <= gx < gw:
                        c = gy * gw + gx
                        for j in range(counts[c], counts[c + 1]):
                            p = order[j]
                            du = points[p, 0] - qu
                            dv = points[p, 1] - qv
                            d = du * du + dv * dv
                            if d < best:
                                best, arg = d, p
                    gx += step
            r += 1
        if arg >= 0 and best <= max_sq:
            dist[q] = np.sqrt(best)
            index[q] = arg
    return dist, index


@numba.njit(cache=True, nogil=True)
def backward_matches(model_pixels, kept, targets, use_targets, image, normal, component,
                     stride, labels, n_labels, mask, use_mask, probe_px, max_distance, cell):
    """The whole of :func:`tracker_core.fitting.backward.match_backward` after the cached
    image contour: the stride, the component and inside-the-model tests, the nearest kept
    model point (:func:`nearest_within`) and the compaction; the same arrays as the numpy
    code. Returns ``point`` (K,) intp, ``distance`` (K,), ``direction`` (K, 2) and ``pixels``
    (K, 2)."""
    n = model_pixels.shape[0]
    n_kept = 0
    for i in range(n):
        if kept[i]:
            n_kept += 1
    cand = np.empty(n_kept, np.intp)
    model = np.empty((n_kept, 2))
    j = 0
    for i in range(n):
        if kept[i]:
            cand[j] = i
            model[j, 0] = model_pixels[i, 0]
            model[j, 1] = model_pixels[i, 1]
            j += 1
    h, w = labels.shape
    reached = np.zeros(n_labels, np.bool_)
    if use_targets:
        for j in range(n_kept):
            i = cand[j]
            u = min(max(int(np.rint(targets[i, 0])), 0), w - 1)
            v = min(max(int(np.rint(targets[i, 1])), 0), h - 1)
            reached[labels[v, u]] = True
        reached[0] = False
    k_all = image.shape[0]
    sel = np.empty((k_all + stride - 1) // stride, np.intp)
    m = 0
    if n_kept > 0:
        for q in range(0, k_all, stride):
            if use_targets and not reached[component[q]]:
                continue
            if use_mask:
                hm, wm = mask.shape
                u = min(max(int(np.rint(image[q, 0] + probe_px * normal[q, 0])), 0), wm - 1)
                v = min(max(int(np.rint(image[q, 1] + probe_px * normal[q, 1])), 0), hm - 1)
                if mask[v, u]:
                    continue
            sel[m] = q
            m += 1
    queries = np.empty((m, 2))
    for a in range(m):
        queries[a, 0] = image[sel[a], 0]
        queries[a, 1] = image[sel[a], 1]
    dist, idx = nearest_within(model, queries, max_distance, cell)
    found = 0
    for a in range(m):
        if idx[a] >= 0:
            found += 1
    point = np.empty(found, np.intp)
    distance = np.empty(found)
    direction = np.zeros((found, 2))
    pixels = np.empty((found, 2))
    b = 0
    for a in range(m):
        if idx[a] < 0:
            continue
        d = dist[a]
        point[b] = cand[idx[a]]
        distance[b] = d
        du = model[idx[a], 0] - queries[a, 0]
        dv = model[idx[a], 1] - queries[a, 1]
        if d > 1e-9:
            direction[b, 0] = du / d
            direction[b, 1] = dv / d
        pixels[b, 0] = queries[a, 0]
        pixels[b, 1] = queries[a, 1]
        b += 1
    return point, distance, direction, pixels


@numba.njit(cache=True, nogil=True)
def multi_person_rules(pixels_t, T, unit, kept, person, masks, disc, max_distance_px):
    """Drop, in place in ``kept``, the points the multi-person rules of
    :func:`tracker_core.fitting.forces.contour_forces` drop; returns the number dropped.

    Parameters
    ----------
    pixels_t : ndarray (2, N) float64, px
    T : ndarray (N,) float64, px (0 where not kept), and unit : ndarray (2, N), as
        :func:`single_person_forces` returns them
    kept : ndarray (N,) bool (updated)
    person : ndarray (N,) intp
    masks : ndarray (P, H, W) bool
        Every person's projected model.
    disc : ndarray (S, S) uint8, S odd
        ``cv2.getStructuringElement(MORPH_ELLIPSE, (S, S))``: a pixel is within the margin
        of mask ``k`` where OpenCV's dilation of ``k`` by it is set, i.e. some element
        ``disc[a, b]`` has ``masks[k, v + a - S // 2, u + b - S // 2]`` (inside the image).

    A kept point of person ``p`` is dropped when its nearest pixel (``rint``) is in another
    person's mask, when ``|T| > max_distance_px``, or when ``T != 0`` and the nearest
    pixel of its target ``p_i - T unit`` is inside the image and within the margin of
    another person's mask.
    """
    n_persons, h, w = masks.shape
    s = disc.shape[0]
    r = s // 2
    dropped = 0
    for i in range(pixels_t.shape[1]):
        if not kept[i]:
            continue
        me = person[i]
        t = T[i]
        drop = abs(t) > max_distance_px
        u = np.rint(pixels_t[0, i])
        v = np.rint(pixels_t[1, i])
        if not drop and u >= 0 and u < w and v >= 0 and v < h:
            iu, iv = np.intp(u), np.intp(v)
            for k in range(n_persons):
                if k != me and masks[k, iv, iu]:
                    drop = True
                    break
        if not drop and t != 0:
            qu = np.rint(pixels_t[0, i] - t * unit[0, i])
            qv = np.rint(pixels_t[1, i] - t * unit[1, i])
            if qu >= 0 and qu < w and qv >= 0 and qv < h:
                iu, iv = np.intp(qu), np.intp(qv)
                for k in range(n_persons):
                    if k == me or drop:
                        continue
                    for a in range(s):
                        y = iv + a - r
                        if y < 0 or y >= h:
                            continue
                        for b in range(s):
                            x = iu + b - r
                            if x >= 0 and x < w and disc[a, b] and masks[k, y, x]:
                                drop = True
                                break
                        if drop:
                            break
        if drop:
            kept[i] = False
            dropped += 1
    return dropped


@numba.njit(cache=True, nogil=True)
def link_moments(link, points_t, directions_t, weights, residuals, has_residuals, extra_t,
                 n_links):
    """Per-link sums of ``w psi psi^T`` (upper triangle), ``w r psi`` and ``extra`` columns,
    as :func:`tracker_core.fitting.motion.link_moments_t`'s numpy code forms and sums them.

    Parameters
    ----------
    link : ndarray (N,) intp, in ``[0, n_links)``
    points_t, directions_t : ndarray (3, N) float64
        ``X_i`` and ``n_i``; ``psi_i = [n_i, X_i x n_i]``.
    weights : ndarray (N,) float64
    residuals : ndarray (N,) float64 (read only when ``has_residuals``)
    extra_t : ndarray (K, N) float64, K >= 0
        More rows summed per link, unweighted.
    n_links : int

    Returns
    -------
    ndarray (21 + 6 + K, n_links) float64
        Rows: the upper triangle of the second moment in ``numpy.triu_indices(6)`` order,
        then the first moment (zero without residuals), then the extra sums.

    Every product is numpy's, in numpy's order, and each link's values are added in row
    order starting from zero (what ``numpy.add.at`` does), so the sums are the numpy code's
    bit for bit.
    """
    n = link.shape[0]
    k_extra = extra_t.shape[0]
    out = np.zeros((27 + k_extra, n_links))
    for i in range(n):
        l = link[i]
        nx, ny, nz = directions_t[0, i], directions_t[1, i], directions_t[2, i]
        x, y, z = points_t[0, i], points_t[1, i], points_t[2, i]
        psi3 = y * nz
        psi3 -= z * ny
        psi4 = z * nx
        psi4 -= x * nz
        psi5 = x * ny
        psi5 -= y * nx
        psi = (nx, ny, nz, psi3, psi4, psi5)
        w = weights[i]
        row = 0
        for a in range(6):
            wa = psi[a] * w
            for b in range(a, 6):
                out[row, l] += wa * psi[b]
                row += 1
        if has_residuals:
            r = residuals[i]
            for a in range(6):
                out[21 + a, l] += (psi[a] * w) * r
        for e in range(k_extra):
            out[27 + e, l] += extra_t[e, i]
    return out
