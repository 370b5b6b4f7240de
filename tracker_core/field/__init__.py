"""Distance field ``T`` from the contour (method step 3, Eq. 1-2), three backends."""

from tracker_core.field.coarse_to_fine import coarse_to_fine_distance, fine_region
from tracker_core.field.config import BACKENDS, FieldConfig
from tracker_core.field.distance_field import (
    DistanceField,
    FieldSample,
    central_gradient,
    compute_distance_field,
    field_difference_in_band,
)
from tracker_core.field.edt import signed_edt
from tracker_core.field.fmm import has_zero_level, signed_distance

__all__ = [
    "BACKENDS",
    "DistanceField",
    "FieldConfig",
    "FieldSample",
    "central_gradient",
    "coarse_to_fine_distance",
    "compute_distance_field",
    "field_difference_in_band",
    "fine_region",
    "has_zero_level",
    "signed_distance",
    "signed_edt",
]
