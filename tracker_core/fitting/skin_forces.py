"""Skin-colour pulls on the hands and feet (method step 6, Eq. 12-17).

When a hand is in front of the torso its outline vanishes from the silhouette and the
contour forces cannot place it. The paper then pulls the projected hand to the skin-colour
blob: ``f_hand = blob - p_hand`` (px), back-projected at the hand's depth to ``f'_hand``,
with the moments ``r_ch x f'`` on the elbow and ``(r_se + r_ch) x f'`` on the shoulder, i.e.
``(X_hand - pivot_d) x f'`` for every DOF of the limb's chain. Feet the same (knee, hip).

Decisions where the paper is silent:

- *Which point*: the centre of the end link's mesh (mean of its vertices, in its frame).
- *When*: always, but at full weight only when the end link has **no** kept outer-contour
  point in that camera (its outline vanished: the paper's case), and at
  ``skin_visible_factor`` of it otherwise. A hand on the model's outline is mostly placed
  by its contour forces, yet those can hold it on the wrong edge (a model hand sticking out
  of the torso's side while the image hand is in front of the torso): the weaker pull
  still drags it off.
- *Which blob*: the nearest within ``skin_radius_px``, and only if the blob is not nearer to
  another projected end link (of any person, visible or not): two hands never share a blob
  and a person never takes a neighbour's hand.
- *Which DOFs*: the DOFs of the joints that move the end link but no torso link (shoulder,
  elbow, wrist / hip, knee, ankle); the skin pull never moves the root or the spine.
- *Weight*: ``skin_weight`` times the number of the limb's kept contour points in that
  camera (at least 1): a pull counts as a fixed fraction of the limb's own evidence, at any
  image resolution.

Each pull becomes two rows for the updates, along the camera's image axes: for the paper's
update (:func:`as_force_points`) two forces in the plane of constant depth whose sum is
``f'_hand``; for least squares (:func:`as_residual_rows`) the residuals ``p_hand - blob``
(u and v, px).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from tracker_core.body.kinematics import Kinematics
from tracker_core.body.mesh import BodyMesh
from tracker_core.body.skeleton import Skeleton
from tracker_core.fitting.config import N_ROOT, FitConfig
from tracker_core.fitting.forces import ContourForces
from tracker_core.fitting.least_squares import ResidualRows, pinhole_jacobian
from tracker_core.fitting.model_contour import NEAR_M, ModelContour
from tracker_core.fitting.paper_update import ForcePoints
from tracker_core.geometry.camera import Camera

__all__ = ["SkinPull", "link_centres_in_link", "limb_chain", "skin_pulls", "as_force_points",
           "as_residual_rows"]


@dataclass(frozen=True, eq=False)
class SkinPull:
    """One end link pulled towards one skin blob in one camera.

    Attributes
    ----------
    person : int
    link : int
        End link (skeleton index), e.g. ``r_hand``.
    camera : int
        Index of the camera among the fit's observations.
    point_in_world : ndarray of shape (3,), metres
        The end link's centre.
    pixel : ndarray of shape (2,), px
        Its projection ``p_hand``.
    depth : float
        Its depth in the camera, metres.
    target : ndarray of shape (2,), px
        The blob centroid.
    force_2d : ndarray of shape (2,), px
        ``f_hand = target - pixel``.
    force_3d : ndarray of shape (3,), metres, world
        ``f'_hand`` (at the hand's depth).
    weight : float
    on_outline : bool
        Whether the end link had outer-contour points in this camera (reduced weight).
    columns : ndarray of shape (6 + D,), bool
        Entries of ``q`` the pull moves (the limb's DOFs).
    image_axes_in_world : ndarray of shape (2, 3)
        The camera's x and y axes in the world.
    pixel_jacobian : ndarray of shape (2, 3), px per metre
        d(pixel)/d(X) at the point (pinhole).
    """

    person: int
    link: int
    camera: int
    point_in_world: np.ndarray
    pixel: np.ndarray
    depth: float
    target: np.ndarray
    force_2d: np.ndarray
    force_3d: np.ndarray
    weight: float
    on_outline: bool
    columns: np.ndarray
    image_axes_in_world: np.ndarray
    pixel_jacobian: np.ndarray


def link_centres_in_link(mesh: BodyMesh, n_links: int) -> np.ndarray:
    """(L, 3) mean vertex of each link's surface, in that link's frame (0 for none)."""
    counts = np.bincount(mesh.vertex_link, minlength=n_links).astype(np.float64)
    sums = np.zeros((n_links, 3))
    np.add.at(sums, mesh.vertex_link, mesh.vertices_in_link)
    return sums / np.maximum(counts, 1.0)[:, None]


@lru_cache(maxsize=64)
def limb_chain(skeleton: Skeleton, end_link: int) -> tuple[np.ndarray, np.ndarray]:
    """The limb above ``end_link``: joints that move it but no torso link.

    Returns
    -------
    columns : ndarray of shape (6 + D,), bool
        The DOFs of those joints (entries of ``q``).
    links : ndarray of shape (L,), bool
        The links the limb's top joint moves (e.g. upper arm, forearm, hand).
    """
    torso = np.array([ln.paper_link == "torso" for ln in skeleton.links])
    below = skeleton.below
    chain = below[:, end_link] & ~(below & torso[None, :]).any(axis=1)
    columns = np.zeros(N_ROOT + skeleton.n_dofs, dtype=bool)
    columns[N_ROOT:] = chain[skeleton.dof_joint]
    links = below[chain].any(axis=0) if chain.any() else np.zeros(skeleton.n_links, bool)
    for a in (columns, links):
        a.setflags(write=False)
    return columns, links


def skin_pulls(skeleton: Skeleton, camera: Camera, camera_index: int,
               kinematics: Sequence[Kinematics], centres: Sequence[np.ndarray],
               contour: ModelContour, forces: ContourForces, blob_centroids: np.ndarray,
               config: FitConfig) -> tuple[SkinPull, ...]:
    """The skin pulls of every person in one camera (rules in the module docstring).

    Parameters
    ----------
    skeleton : Skeleton
    camera : Camera
    camera_index : int
    kinematics : sequence of Kinematics, one per person
    centres : sequence of ndarray of shape (L, 3), one per person
        :func:`link_centres_in_link` of each person's mesh.
    contour, forces : ModelContour, ContourForces
        This camera's contour and its forces (which points are kept).
    blob_centroids : ndarray of shape (B, 2), px
    config : FitConfig

    Returns
    -------
    tuple of SkinPull
    """
    blobs = np.asarray(blob_centroids, dtype=np.float64).reshape(-1, 2)
    if not config.enable_skin or blobs.shape[0] == 0 or not kinematics:
        return ()
    ends = [skeleton.link_index(name) for name in config.skin_links]
    if not ends:
        return ()
    owners = [(p, l) for p in range(len(kinematics)) for l in ends]
    ends_arr = np.asarray(ends, dtype=np.intp)
    points = np.concatenate([(kin.world_from_link[ends_arr, :3, :3] @ c[ends_arr][:, :, None])[:, :, 0]
                             + kin.world_from_link[ends_arr, :3, 3] for kin, c in zip(kinematics, centres)])
    pixels, depth = camera.project_with_depth(points)
    w, h = camera.width, camera.height
    seen = (depth > NEAR_M) & np.isfinite(pixels).all(axis=1) & (pixels[:, 0] >= -0.5) \
        & (pixels[:, 0] <= w - 0.5) & (pixels[:, 1] >= -0.5) & (pixels[:, 1] <= h - 0.5)
    dist = np.linalg.norm(pixels[:, None, :] - blobs[None, :, :], axis=2)    # (O, B)
    dist[~seen] = np.inf
    nearest_blob = np.argmin(dist, axis=1)
    nearest_owner = np.argmin(dist, axis=0)
    chosen = []
    for o in range(len(owners)):  # at most four end links per person
        b = int(nearest_blob[o])
        if seen[o] and dist[o, b] <= config.skin_radius_px and nearest_owner[b] == o:
            chosen.append((o, b))
    if not chosen:
        return ()
    kept_person = contour.person[forces.kept]
    kept_link = contour.link[forces.kept]
    jac = pinhole_jacobian(camera, points)
    axes = camera.rotation[:2].copy()
    picks = [(o, b) for o, b in chosen if limb_chain(skeleton, owners[o][1])[0].any()]
    if not picks:
        return ()
    # Every pull's pixel and blob back-projected at the hand's depth, in one call.
    rows = np.array([o for o, _ in picks])
    ends_px = np.concatenate([pixels[rows], blobs[[b for _, b in picks]]])
    world = camera.pixels_at_depth(ends_px, np.concatenate([depth[rows], depth[rows]]))
    k = len(picks)
    pulls = []
    for i, (o, b) in enumerate(picks):
        p, l = owners[o]
        mine = kept_person == p
        on_outline = bool(np.any(mine & (kept_link == l)))
        columns, chain_links = limb_chain(skeleton, l)
        n_chain = int(np.count_nonzero(mine & chain_links[kept_link]))
        target = blobs[b]
        pulls.append(SkinPull(
            person=p, link=l, camera=camera_index, point_in_world=points[o],
            pixel=pixels[o], depth=float(depth[o]), target=target.copy(),
            force_2d=target - pixels[o], force_3d=world[k + i] - world[i],
            weight=config.skin_weight * max(1, n_chain)
            * (config.skin_visible_factor if on_outline else 1.0), on_outline=on_outline,
            columns=columns,
            image_axes_in_world=axes, pixel_jacobian=jac[o],
        ))
    return tuple(pulls)


def as_force_points(pulls: Sequence[SkinPull]) -> ForcePoints:
    """Two rows per pull for the paper's update: ``f'`` split along the image axes."""
    if not pulls:
        return ForcePoints.empty()
    x = np.repeat(np.array([s.point_in_world for s in pulls]), 2, axis=0)
    axes = np.concatenate([s.image_axes_in_world for s in pulls])              # (2P, 3)
    f3 = np.repeat(np.array([s.force_3d for s in pulls]), 2, axis=0)
    f3 = axes * np.einsum("ij,ij->i", f3, axes)[:, None]
    return ForcePoints(
        points_in_world=x, link=np.repeat([s.link for s in pulls], 2), forces_3d=f3,
        direction_3d=axes, weight=np.repeat([s.weight for s in pulls], 2),
        columns=np.repeat(np.array([s.columns for s in pulls]), 2, axis=0),
    )


def as_residual_rows(pulls: Sequence[SkinPull]) -> ResidualRows:
    """Two rows per pull for least squares: ``p - blob`` in u and v, px."""
    if not pulls:
        return ResidualRows(np.zeros((0, 3)), np.zeros(0, np.intp), np.zeros(0),
                            np.zeros((0, 3)), np.zeros(0))
    return ResidualRows(
        points_in_world=np.repeat(np.array([s.point_in_world for s in pulls]), 2, axis=0),
        link=np.repeat([s.link for s in pulls], 2),
        residual=-np.concatenate([s.force_2d for s in pulls]),
        gradient_3d=np.concatenate([s.pixel_jacobian for s in pulls]),
        weight=np.repeat([s.weight for s in pulls], 2),
        columns=np.repeat(np.array([s.columns for s in pulls]), 2, axis=0),
    )
