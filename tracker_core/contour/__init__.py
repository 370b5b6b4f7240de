"""Contours of silhouettes (method step 2): OpenCV tracing or a level-set refinement."""

from tracker_core.contour.extract import (
    Contour,
    ContourConfig,
    contour_from_silhouette,
    extract_contour,
    fill_holes,
    phi_from_mask,
)
from tracker_core.contour.level_set import (
    curvature_step,
    morphological_chan_vese,
    refine_silhouette,
)

__all__ = [
    "Contour",
    "ContourConfig",
    "contour_from_silhouette",
    "curvature_step",
    "extract_contour",
    "fill_holes",
    "morphological_chan_vese",
    "phi_from_mask",
    "refine_silhouette",
]
