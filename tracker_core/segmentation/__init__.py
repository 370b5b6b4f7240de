"""Per-camera silhouettes (method step 1) and skin-colour blobs (Eq. 12-17)."""

from tracker_core.segmentation.adaptive import (
    AdaptiveConfig,
    AdaptiveSegmenter,
    add_sample,
    temporal_median_plate,
)
from tracker_core.segmentation.background import (
    PlateSegmenter,
    SegmentationConfig,
    check_mask,
    check_rgb_image,
    clean_mask,
    colour_foreground,
    segment_with_plate,
)
from tracker_core.segmentation.skin import Blob, SkinConfig, detect_skin, skin_blobs

__all__ = [
    "Blob",
    "SkinConfig",
    "detect_skin",
    "skin_blobs",
    "AdaptiveConfig",
    "AdaptiveSegmenter",
    "add_sample",
    "temporal_median_plate",
    "PlateSegmenter",
    "SegmentationConfig",
    "check_mask",
    "check_rgb_image",
    "clean_mask",
    "colour_foreground",
    "segment_with_plate",
]
