"""One camera's picture in the workbench: base image by view, then the overlays (pure, no viser).

:func:`compose_camera` stacks, at display resolution,

1. the base: the raw image, the silhouette over the dimmed image (static clutter taken out
   tinted blue, the unsure region where the fit takes no force magenta), or the distance
   field as a diverging heat map (:data:`~workbench.app.state.VIEWS`);
2. the image contour (green) when the frame's observation is at hand;
3. each person's projected model contour (dots in the person's colour) and, in the
   silhouette and field views, the forces on it (yellow arrows, Eq. 3-4);
4. the tracked skeleton through the projected markers, and the ground truth's as a grey ghost;
5. a label saying what is shown and, when the observation is still being computed, so.

Colours are shared with the 3D scene (:data:`PERSON_COLOURS`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from tracker_core.fitting import ContourForces, ModelContour
from tracker_core.geometry.camera import Camera
from tracker_core.tracking.observe import CameraView
from workbench.app.overlays import (
    DisplayScale,
    colourise_field,
    downsize,
    draw_forces,
    draw_label,
    draw_markers,
    draw_points,
    draw_polylines,
    draw_segments,
    resize_field,
    silhouette_view,
)
from workbench.app.posing import bone_segments

__all__ = ["GHOST_COLOUR", "PERSON_COLOURS", "CameraLayers", "compose_camera", "person_colour",
           "project_markers", "thumbnails"]

PERSON_COLOURS: tuple[tuple[int, int, int], ...] = (
    (255, 140, 0), (0, 160, 255), (80, 200, 80), (220, 60, 200),
)
"""RGB per person (cycled), in the scene and on the images."""
GHOST_COLOUR = (190, 190, 190)
IMAGE_CONTOUR_COLOUR = (40, 230, 40)
FORCE_COLOUR = (255, 235, 0)


def person_colour(person: int) -> tuple[int, int, int]:
    return PERSON_COLOURS[person % len(PERSON_COLOURS)]


def project_markers(camera: Camera, markers_in_world: np.ndarray) -> np.ndarray:
    """(15, 2) pixels of (15, 3) world markers; NaN for markers behind the camera or NaN."""
    m = np.asarray(markers_in_world, dtype=np.float64).reshape(-1, 3)
    out = np.full((len(m), 2), np.nan)
    ok = np.isfinite(m).all(axis=1)
    if ok.any():
        px, depth = camera.project_with_depth(m[ok])
        px[depth <= 0.05] = np.nan
        out[ok] = px
    return out


@dataclass(eq=False)
class CameraLayers:
    """Everything drawn for one camera in one frame (pixels are full-resolution).

    Attributes
    ----------
    image : ndarray of shape (h, w, 3), uint8 RGB
        The display-sized frame.
    scale : DisplayScale
        Source -> display pixels.
    view : CameraView or None
        The camera's observation of this frame (None: not computed yet).
    contour : ModelContour or None
        Projected model contour of every person.
    forces : ContourForces or None
        Forces on ``contour`` (needs ``view``'s field).
    markers_px : list of ndarray of shape (15, 2)
        Projected tracked markers, one per person.
    ghost_markers_px : list of ndarray of shape (15, 2)
        Projected ground-truth markers, one per person.
    pending : bool
        The observation is being computed (said in the label).
    """

    image: np.ndarray
    scale: DisplayScale
    view: CameraView | None = None
    contour: ModelContour | None = None
    forces: ContourForces | None = None
    markers_px: list = field(default_factory=list)
    ghost_markers_px: list = field(default_factory=list)
    pending: bool = False


def _base(layers: CameraLayers, mode: str, clip_px: float) -> tuple[np.ndarray, str]:
    img, v = layers.image, layers.view
    if mode == "silhouette" and v is not None:
        raw = v.raw_silhouette
        return silhouette_view(img, v.silhouette, clutter=None if raw is v.silhouette else raw,
                               unsure=v.unsure), "silhouette"
    if mode == "field" and v is not None and v.field is not None:
        h, w = img.shape[:2]
        T = resize_field(v.field.T, (w, h))
        return colourise_field(T, clip_px=clip_px, px_per_value=layers.scale.sx), "distance field"
    if mode == "field" and v is not None:
        return silhouette_view(img, v.silhouette), f"no field ({v.reason or 'left out'})"
    return img.copy(), "image"


def compose_camera(layers: CameraLayers, mode: str, *, name: str = "", frame: int | None = None,
                   show_forces: bool = True, show_ghost: bool = True, clip_px: float = 40.0,
                   force_every: int = 2, label: bool = True) -> np.ndarray:
    """The picture of one camera (module docstring), (h, w, 3) uint8 RGB, a new array."""
    out, what = _base(layers, mode, clip_px)
    s = layers.scale
    if layers.view is not None and layers.view.contour is not None and mode != "image":
        draw_polylines(out, layers.view.contour.polylines, s, IMAGE_CONTOUR_COLOUR, thickness=1)
    if show_ghost:
        for px in layers.ghost_markers_px:
            draw_segments(out, bone_segments(px), s, GHOST_COLOUR, thickness=1)
    c = layers.contour
    if c is not None and len(c):
        for p in range(c.n_persons):
            sel = c.person == p
            if layers.forces is not None:
                sel = sel & layers.forces.kept
            draw_points(out, c.pixels[sel], s, person_colour(p), radius=1)
        if show_forces and layers.forces is not None and mode != "image":
            f = layers.forces
            draw_forces(out, c.pixels[f.kept], f.forces_2d[f.kept], s, FORCE_COLOUR, every=force_every)
    for p, px in enumerate(layers.markers_px):
        draw_segments(out, bone_segments(px), s, person_colour(p), thickness=2)
        draw_markers(out, px, s, person_colour(p), radius=2)
    if label:
        text = " ".join(t for t in (name, f"frame {frame}" if frame is not None else "", what) if t)
        if layers.pending and mode != "image":
            text += " (computing...)"
        draw_label(out, text)
    return out


def thumbnails(images: Sequence[np.ndarray], width: int) -> list[np.ndarray]:
    """Each image shrunk to ``width`` px (for the frustums), aspect kept."""
    return [downsize(im, width)[0] for im in images]
