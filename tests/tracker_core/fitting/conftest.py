"""Synthetic observations for the fitting tests: the body mesh rendered at a known pose.

Silhouettes come from the synthetic renderer's z-buffer (:func:`tracker_core.synth.raster.rasterize`,
pixel-centre coverage), which shares no code with the fit's own projected model mask; the
distance field is the project's (coarse-to-fine FMM of ``phi = -0.5`` inside, ``+0.5``
outside). So at the true pose the model contour lies on the image contour up to the half
pixel of the binary silhouette: a mean ``|T|`` of about 0.24 px, the floor every fit is
measured against.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose, forward_kinematics
from tracker_core.field import FieldConfig, compute_distance_field
from tracker_core.fitting import BodyModel, CameraObservation
from tracker_core.geometry import Camera
from tracker_core.synth.raster import rasterize

DIMS = BodyDimensions()
STAND = Pose.rest(SK, root_position=(0.0, 0.0, DIMS.hip_height))


@lru_cache(maxsize=1)
def body_model() -> BodyModel:
    return BodyModel.build(SK, DIMS)


@pytest.fixture(scope="session")
def body() -> BodyModel:
    return body_model()


def ring(n: int, *, radius: float = 3.5, focal_px: float = 400.0, size=(320, 240),
         height: float = 1.2, phase: float = 0.3, target=(0.0, 0.0, 0.9)) -> tuple[Camera, ...]:
    """``n`` cameras on a circle around ``target``, all looking at it."""
    w, h = size
    cams = []
    for k in range(n):
        a = phase + 2.0 * np.pi * k / n
        centre = (target[0] + radius * np.cos(a), target[1] + radius * np.sin(a), height)
        cams.append(Camera.look_at(f"cam{k}", w, h, centre_in_world=centre, target_in_world=target,
                                   focal_px=focal_px))
    return tuple(cams)


def silhouette(camera: Camera, poses, body: BodyModel | None = None) -> np.ndarray:
    """(H, W) bool: pixels whose centre a face of any of the posed bodies covers."""
    body = body or body_model()
    mask = np.zeros((camera.height, camera.width), dtype=bool)
    for pose in poses:
        verts = body.mesh.vertices(forward_kinematics(SK, body.dims, pose))
        face_id, _ = rasterize(camera, verts, body.mesh.faces)
        mask |= face_id >= 0
    return mask


def field_of(mask: np.ndarray):
    return compute_distance_field(np.where(mask, -0.5, 0.5), FieldConfig())


def observe(cameras, poses, blobs=None) -> tuple[CameraObservation, ...]:
    """One observation per camera of the bodies at ``poses`` (blobs per camera optional)."""
    blobs = blobs or [()] * len(cameras)
    return tuple(CameraObservation(c, field_of(silhouette(c, poses)), tuple(b))
                 for c, b in zip(cameras, blobs))


def link_centre(body: BodyModel, pose: Pose, link: str) -> np.ndarray:
    """World position (3,) of the centre the skin pulls use for ``link``."""
    li = SK.link_index(link)
    frame = forward_kinematics(SK, body.dims, pose).world_from_link[li]
    return frame[:3, :3] @ body.link_centres[li] + frame[:3, 3]


class Synth:
    """The helpers above, handed to tests as one fixture (``--import-mode=importlib``)."""

    DIMS = DIMS
    STAND = STAND
    ring = staticmethod(ring)
    silhouette = staticmethod(silhouette)
    field_of = staticmethod(field_of)
    observe = staticmethod(observe)
    link_centre = staticmethod(link_centre)


@pytest.fixture(scope="session")
def synth() -> type[Synth]:
    return Synth
