"""Where the people are: silhouette components, ray triangulation, a floor occupancy map.

:func:`locate_people` is step 1 of the automatic initialisation
(:mod:`tracker_core.tracking.initialise`). Each camera's silhouette is split into connected
components. Every pair of cameras triangulates every pair of component centroids
(least-squares intersection of the two pixel rays, :func:`triangulate_rays`); a candidate
point is supported by the cameras in which it projects inside a component. Candidates are
clustered (``_CLUSTER_M``), the best-supported clusters become the persons, and each is
re-triangulated from the centroids of the components it falls in, in every camera where it
falls in a component of its own (a component two persons share, because they overlap in
that view, is left out for both). With one camera, depth comes from the floor: the ray
through the component's lowest pixel meets z = 0 at the person's feet.

With several persons, who often overlap in some views, the people are the peaks of a floor
occupancy map, the visual hull of the silhouettes (:func:`occupancy_map`), each located at
the hull's centroid around its peak; each view's silhouette pixels are split between them
by the nearest projected vertical axis, for the heights of the centroid and the head top.
The top of each person's silhouette, brought onto the person's vertical axis, gives the
height of the head top.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from tracker_core.errors import InputError
from tracker_core.geometry.camera import Camera
from tracker_core.tracking.observe import CameraView

__all__ = [
    "Component",
    "PersonLocation",
    "locate_people",
    "occupancy_map",
    "silhouette_components",
    "triangulate_rays",
]

_CLUSTER_M = 0.35
"""Candidate points closer than this belong to the same person, metres."""
_MIN_SEPARATION_M = 0.45
"""Two persons' centroids are at least this far apart, metres."""

@dataclass(frozen=True, eq=False)
class Component:
    """One connected component of a silhouette.

    Attributes
    ----------
    label : int
        Its label in ``labels`` of :func:`silhouette_components`.
    area : int
        Pixels.
    centroid : ndarray of shape (2,), float64, px (u, v)
    top, bottom : ndarray of shape (2,), float64, px (u, v)
        Its highest and lowest pixel (mean column of the extreme row).
    """

    label: int
    area: int
    centroid: np.ndarray
    top: np.ndarray
    bottom: np.ndarray


def silhouette_components(mask: np.ndarray, min_area_px: int) -> tuple[np.ndarray, list[Component]]:
    """Connected components of at least ``min_area_px`` pixels, largest first.

    Parameters
    ----------
    mask : ndarray of shape (H, W) and dtype bool
    min_area_px : int

    Returns
    -------
    labels : ndarray of shape (H, W) and dtype int32
        0 background, k for component k (including the small ones, which are not listed).
    components : list of Component
    """
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(mask).view(np.uint8), connectivity=8)
    out = []
    for k in range(1, n):
        area = int(stats[k, cv2.CC_STAT_AREA])
        if area < min_area_px:
            continue
        x, y, w, h = (int(v) for v in stats[k, :4])
        top_cols = np.flatnonzero(labels[y] == k)
        bot_cols = np.flatnonzero(labels[y + h - 1] == k)
        out.append(Component(k, area, np.asarray(centroids[k], dtype=np.float64),
                             np.array([top_cols.mean(), y], dtype=np.float64),
                             np.array([bot_cols.mean(), y + h - 1], dtype=np.float64)))
    out.sort(key=lambda c: -c.area)
    return labels, out


def triangulate_rays(origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, float]:
    """The point nearest to several rays in the least-squares sense.

    Minimises ``sum_i |(I - d_i d_i^T)(x - o_i)|^2``, the squared distances to the lines.

    Parameters
    ----------
    origins : ndarray of shape (N, 3), metres, world
    directions : ndarray of shape (N, 3), unit vectors, world
        N >= 2, not all parallel.

    Returns
    -------
    point : ndarray of shape (3,), float64, metres, world
    rms_m : float
        Root-mean-square distance of the rays to ``point``, metres.
    """
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if o.shape != d.shape or len(o) < 2:
        raise InputError("triangulate_rays", "rays", f"{len(o)} origins, {len(d)} directions",
                         "at least two rays")
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    proj = np.eye(3)[None] - d[:, :, None] * d[:, None, :]
    a = proj.sum(axis=0)
    b = np.einsum("nij,nj->i", proj, o)
    if np.linalg.cond(a) > 1e8:
        raise InputError("triangulate_rays", "directions", "all rays (nearly) parallel",
                         "rays from different viewpoints")
    x = np.linalg.solve(a, b)
    res = np.einsum("nij,nj->ni", proj, x[None] - o)
    return x, float(np.sqrt(np.mean(np.sum(res * res, axis=1))))


def _ray(camera: Camera, pixel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    origins, directions = camera.backproject(np.asarray(pixel, dtype=np.float64).reshape(1, 2))
    return origins[0], directions[0]


def _floor_point(camera: Camera, pixel: np.ndarray) -> np.ndarray | None:
    o, d = _ray(camera, pixel)
    if d[2] > -1e-6:
        return None
    return o + d * (-o[2] / d[2])


@dataclass(frozen=True)
class PersonLocation:
    """Where a person was found.

    Attributes
    ----------
    centroid : ndarray of shape (3,), float64, metres, world
        Triangulated silhouette centroid (about the body's centroid).
    head_top_z : float
        Height of the highest silhouette point above the floor, metres (NaN if unknown).
    cameras : tuple of str
        Cameras whose centroids were used.
    rms_m : float
        Ray residual of the triangulation, metres (0 with one camera).
    """

    centroid: np.ndarray
    head_top_z: float
    cameras: tuple[str, ...]
    rms_m: float


def _project_inside(camera: Camera, labels: np.ndarray, point: np.ndarray) -> int:
    """Label of the component ``point`` projects into (0: none or off the image)."""
    uv, depth = camera.project_with_depth(point.reshape(1, 3))
    if not (depth[0] > 0.1 and np.isfinite(uv).all()):
        return 0
    u, v = int(round(uv[0, 0])), int(round(uv[0, 1]))
    if not (0 <= u < camera.width and 0 <= v < camera.height):
        return 0
    return int(labels[v, u])


def _head_top(camera: Camera, top_pixel: np.ndarray, axis_xy: np.ndarray) -> float:
    """Height where the ray through ``top_pixel`` passes closest to the vertical line at ``axis_xy``."""
    o, d = _ray(camera, top_pixel)
    h = d[:2]
    hh = float(h @ h)
    if hh < 1e-9:
        return math.nan
    s = float((axis_xy - o[:2]) @ h) / hh
    return float(o[2] + s * d[2]) if s > 0 else math.nan


def locate_people(views: Sequence[CameraView], n_persons: int, *,
                  min_component_fraction: float = 0.0015,
                  hints: Sequence[np.ndarray] | None = None) -> list[PersonLocation]:
    """Find ``n_persons`` people in the silhouettes of one frame (module docstring, step 1).

    Parameters
    ----------
    views : sequence of CameraView
        The used views of one frame.
    n_persons : int
    min_component_fraction : float, keyword-only
        Smaller components are ignored (fraction of the image).
    hints : sequence of ndarray (3,), optional
        Expected positions (metres, world), one per person: the result is ordered to match
        them (least total distance).

    Returns
    -------
    list of PersonLocation
        ``n_persons`` entries, ordered like ``hints`` when given, else by support.

    Raises
    ------
    InputError
        When fewer than ``n_persons`` people can be found.
    """
    views = [v for v in views if v.used]
    if not views:
        raise InputError("initialise", "silhouettes", "no camera sees anybody",
                         "a person in at least one view")
    comps, labels = [], []
    for v in views:
        lab, cs = silhouette_components(v.silhouette, int(min_component_fraction * v.silhouette.size))
        labels.append(lab)
        comps.append(cs[: n_persons + 3])
    found = (_locate_multi(views, comps, labels, n_persons) if len(views) >= 2
             else _locate_single(views[0], comps[0], n_persons))
    if len(found) < n_persons:
        raise InputError("initialise", "silhouettes", f"found {len(found)} of {n_persons} persons",
                         f"{n_persons} separable people (or --init POSE.json)")
    found = found[:n_persons]
    if hints is not None and len(hints) == n_persons:
        cost = np.array([[np.linalg.norm((f.centroid - np.asarray(h))[:2]) for f in found]
                         for h in hints])
        rows, cols = linear_sum_assignment(cost)
        found = [found[c] for _, c in sorted(zip(rows, cols))]
    return found


def _locate_single(view: CameraView, comps: list[Component], n_persons: int) -> list[PersonLocation]:
    cam = view.camera
    out = []
    for c in comps[:n_persons]:
        feet = _floor_point(cam, c.bottom)
        if feet is None:
            continue
        depth = float(cam.world_to_camera(feet.reshape(1, 3))[0, 2])
        centroid = cam.pixels_at_depth(c.centroid.reshape(1, 2), np.array([depth]))[0]
        top = _head_top(cam, c.top, feet[:2])
        out.append(PersonLocation(centroid, top, (cam.name,), 0.0))
    return out


def _locate_by_centroids(views, comps, labels, n_persons) -> list[PersonLocation]:
    """Pairwise-triangulated component centroids, clustered (one person, or people apart)."""
    rays = [[_ray(v.camera, c.centroid) for c in cs] for v, cs in zip(views, comps)]
    candidates = []  # (point, support)
    for a, b in itertools.combinations(range(len(views)), 2):
        for ia, ib in itertools.product(range(len(comps[a])), range(len(comps[b]))):
            (oa, da), (ob, db) = rays[a][ia], rays[b][ib]
            if abs(float(da @ db)) > 0.999:
                continue
            point, rms = triangulate_rays(np.stack([oa, ob]), np.stack([da, db]))
            if not (-0.2 < point[2] < 2.2) or rms > 0.3:
                continue
            support = sum(_project_inside(v.camera, lab, point) > 0
                          for v, lab in zip(views, labels))
            candidates.append((point, support - rms))
    if not candidates:
        return []
    candidates.sort(key=lambda c: -c[1])
    clusters: list[list[tuple[np.ndarray, float]]] = []
    for point, score in candidates:
        for cl in clusters:
            if np.linalg.norm(cl[0][0][:2] - point[:2]) < _CLUSTER_M:
                cl.append((point, score))
                break
        else:
            clusters.append([(point, score)])
    ranked = sorted(clusters, key=lambda cl: -(cl[0][1] + 0.01 * len(cl)))
    seeds = []
    for cl in ranked:
        p = cl[0][0]
        if all(np.linalg.norm((p - s)[:2]) >= _MIN_SEPARATION_M for s in seeds):
            seeds.append(p)
        if len(seeds) == n_persons:
            break
    # Which component each seed falls in, per camera; shared components are left out.
    hits = [[_project_inside(v.camera, lab, s) for v, lab in zip(views, labels)] for s in seeds]
    out = []
    for k, seed in enumerate(seeds):
        origins, directions, names, tops = [], [], [], []
        for j, v in enumerate(views):
            label = hits[k][j]
            if label == 0 or any(hits[m][j] == label for m in range(len(seeds)) if m != k):
                continue
            comp = next((c for c in comps[j] if c.label == label), None)
            if comp is None:
                continue
            o, d = _ray(v.camera, comp.centroid)
            origins.append(o)
            directions.append(d)
            names.append(v.name)
            tops.append((v.camera, comp.top))
        if len(origins) >= 2:
            try:
                point, rms = triangulate_rays(np.stack(origins), np.stack(directions))
            except InputError:
                point, rms = seed, math.nan
        else:
            point, rms = seed, math.nan
        z_tops = [z for z in (_head_top(cam, top, point[:2]) for cam, top in tops) if np.isfinite(z)]
        out.append(PersonLocation(point, float(np.median(z_tops)) if z_tops else math.nan,
                                  tuple(names), rms))
    return out


_OCCUPANCY_STEP_M = 0.05
_OCCUPANCY_HEIGHTS_M = (0.15, 0.45, 0.75, 1.05, 1.35)


def occupancy_map(views: Sequence[CameraView], centre_xy: np.ndarray, half_size_m: float, *,
                  step_m: float = _OCCUPANCY_STEP_M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """How likely a person stands on each floor cell: the visual hull of the silhouettes.

    A cell's score is the product over cameras of the fraction of the points above it (at
    :data:`_OCCUPANCY_HEIGHTS_M`) that project inside that camera's silhouette, dilated by 1 %
    of the image height (thin limbs, the gap between striding legs). A camera a point falls
    outside of cannot rule it out, but cannot confirm it either: it counts one half. A cell
    no camera sees scores 0. Two people who overlap in one view are apart in the hull as
    soon as another view separates them.

    Returns
    -------
    xs, ys : ndarray of shape (Nx,), (Ny,), metres, world
    score : ndarray of shape (Ny, Nx), in [0, 1]
    """
    xs = np.arange(centre_xy[0] - half_size_m, centre_xy[0] + half_size_m + 1e-9, step_m)
    ys = np.arange(centre_xy[1] - half_size_m, centre_xy[1] + half_size_m + 1e-9, step_m)
    gx, gy = np.meshgrid(xs, ys)
    zs = np.asarray(_OCCUPANCY_HEIGHTS_M)
    pts = np.stack([np.repeat(gx.ravel(), len(zs)), np.repeat(gy.ravel(), len(zs)),
                    np.tile(zs, gx.size)], axis=1)
    score = np.ones(gx.size)
    seen_by = np.zeros(gx.size, dtype=np.intp)
    for v in views:
        r = max(1, int(round(0.01 * v.camera.height)))
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        sil = cv2.dilate(v.silhouette.view(np.uint8), disc).view(bool)
        uv, depth = v.camera.project_with_depth(pts)
        u, w = np.round(uv[:, 0]), np.round(uv[:, 1])
        seen = ((depth > 0.1) & np.isfinite(u) & (u >= 0) & (u < v.camera.width)
                & (w >= 0) & (w < v.camera.height))
        inside = np.full(len(pts), 0.5)
        inside[seen] = sil[w[seen].astype(np.intp), u[seen].astype(np.intp)]
        score *= inside.reshape(-1, len(zs)).mean(axis=1)
        seen_by += seen.reshape(-1, len(zs)).any(axis=1)
    score[seen_by == 0] = 0.0
    return xs, ys, score.reshape(gx.shape)


def _split_pixels(view: CameraView, axes_xy: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The silhouette's pixels (N, 2) (u, v) nearest to each person's projected vertical axis."""
    vs, us = np.nonzero(view.silhouette)
    pix = np.stack([us, vs], axis=1).astype(np.float64)
    dists = []
    for xy in axes_xy:
        ends = view.camera.project(np.array([[xy[0], xy[1], 0.1], [xy[0], xy[1], 1.6]]))
        a, d = ends[0], ends[1] - ends[0]
        t = np.clip(((pix - a) @ d) / max(float(d @ d), 1e-9), 0.0, 1.0)
        dists.append(np.linalg.norm(pix - (a + t[:, None] * d), axis=1))
    nearest = np.argmin(np.stack(dists), axis=0)
    return [pix[nearest == k] for k in range(len(axes_xy))]


def _locate_multi(views, comps, labels, n_persons) -> list[PersonLocation]:
    if n_persons == 1:
        return _locate_by_centroids(views, comps, labels, n_persons)
    # Where to look: everything the component centroids and feet suggest, with a margin.
    guesses = [p.centroid[:2] for p in _locate_by_centroids(views, comps, labels, n_persons)]
    for v, cs in zip(views, comps):
        for c in cs:
            feet = _floor_point(v.camera, c.bottom)
            if feet is not None and np.linalg.norm(feet[:2] - v.camera.centre_in_world[:2]) < 30:
                guesses.append(feet[:2])
    if not guesses:
        return []
    guesses = np.array(guesses)
    lo, hi = guesses.min(axis=0) - 1.0, guesses.max(axis=0) + 1.0
    xs, ys, raw = occupancy_map(views, 0.5 * (lo + hi), float(max(hi - lo)) / 2)
    gx, gy = np.meshgrid(xs, ys)
    score = cv2.GaussianBlur(raw.astype(np.float32), (0, 0), 1.5)
    step = xs[1] - xs[0]
    radius = int(round(_MIN_SEPARATION_M / step))
    peaks, work = [], score.copy()
    for _ in range(n_persons):
        iy, ix = np.unravel_index(int(np.argmax(work)), work.shape)
        if work[iy, ix] < 0.2:
            break
        peaks.append(np.array([xs[ix], ys[iy]]))
        yy, xx = np.ogrid[: work.shape[0], : work.shape[1]]
        work[(yy - iy) ** 2 + (xx - ix) ** 2 <= radius ** 2] = 0.0
    out = []
    splits = [_split_pixels(v, peaks) for v in views]
    for k, peak in enumerate(peaks):
        origins, directions, names, tops = [], [], [], []
        for v, parts in zip(views, splits):
            pix = parts[k]
            if len(pix) < 0.2 * v.silhouette.sum() / n_persons:
                continue  # (mostly) hidden behind the other person in this view
            o, d = _ray(v.camera, pix.mean(axis=0))
            origins.append(o)
            directions.append(d)
            names.append(v.name)
            top_row = pix[:, 1].min()
            tops.append((v.camera, np.array([pix[pix[:, 1] == top_row, 0].mean(), top_row])))
        # The hull locates the person on the floor better than centroids of split pixels
        # (a split of a merged blob is crude); their triangulation gives the height.
        near = (gx - peak[0]) ** 2 + (gy - peak[1]) ** 2 <= _CLUSTER_M ** 2
        weight = np.where(near, raw, 0.0)
        xy = (np.array([(gx * weight).sum(), (gy * weight).sum()]) / weight.sum()
              if weight.sum() > 0 else peak)
        point, rms = np.array([xy[0], xy[1], 0.9]), math.nan
        if len(origins) >= 2:
            try:
                tri, rms = triangulate_rays(np.stack(origins), np.stack(directions))
                point[2] = tri[2]
            except InputError:
                pass
        z_tops = [z for z in (_head_top(cam, top, point[:2]) for cam, top in tops) if np.isfinite(z)]
        out.append(PersonLocation(point, float(np.median(z_tops)) if z_tops else math.nan,
                                  tuple(names), rms))
    return out
