"""Plate-less segmenters: a blob moving over a static textured background."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.segmentation import (
    AdaptiveConfig,
    AdaptiveSegmenter,
    SegmentationConfig,
    add_sample,
    segment_with_plate,
    temporal_median_plate,
)

H, W = 120, 160
RADIUS = 14
ENTER = 20


def background(rng: np.random.Generator) -> np.ndarray:
    low = rng.uniform(-1, 1, size=(H // 10, W // 10, 3)).astype(np.float32)
    tex = cv2.resize(low, (W, H), interpolation=cv2.INTER_CUBIC)
    return np.clip(np.array([90.0, 120.0, 150.0]) + 40.0 * tex, 0, 255).astype(np.float32)


def blob_mask(k: int) -> np.ndarray:
    """Empty scene for 20 frames, then a disc walks in from the left at 1.5 px per frame."""
    vv, uu = np.mgrid[:H, :W]
    if k < ENTER:
        return np.zeros((H, W), bool)
    u = -RADIUS + 1.5 * (k - ENTER)
    return (uu - u) ** 2 + (vv - 60) ** 2 <= RADIUS ** 2


def sequence(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    bg = background(rng)
    frames, masks = [], []
    for k in range(n):
        m = blob_mask(k)
        img = bg.copy()
        img[m] = (220.0, 60.0, 40.0)
        img += rng.normal(0, 3.0, img.shape)
        frames.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
        masks.append(m)
    return frames, masks, np.clip(np.rint(bg), 0, 255).astype(np.uint8)


def iou(a, b):
    return float((a & b).sum()) / float((a | b).sum())


SEG = SegmentationConfig(min_area_fraction=0.01, max_components=1)


@pytest.mark.parametrize("method", ["mog2", "knn", "median"])
def test_recovers_moving_blob_after_warm_up(method):
    frames, masks, _ = sequence(100)
    seg = AdaptiveSegmenter(AdaptiveConfig(method=method, warmup_frames=40), SEG)
    out = [seg.update(f) for f in frames]
    assert not any(m.any() for m in out[:39])  # nothing before warm-up
    assert seg.ready
    # From frame 50 on the whole disc is in view (u >= 31 > RADIUS); it moves slowly
    # (1.5 px per frame, so it overlaps itself for about 19 frames) and must not fade in.
    scores = [iou(out[k], masks[k]) for k in range(50, 100)]
    assert min(scores) > 0.85, scores


def test_temporal_median_recovers_plate():
    frames, _, bg = sequence(120)
    plate = temporal_median_plate(frames)
    # The disc covers any pixel for at most 2 * RADIUS / 1.5 = 19 of the 120 frames, well
    # under half: the median is background, off only by sensor noise (sigma 3).
    assert np.abs(plate.astype(int) - bg).max() <= 6
    assert np.abs(plate.astype(int) - bg).mean() < 1.0
    frames_mask = segment_with_plate(frames[60], plate, SEG)
    assert iou(frames_mask, blob_mask(60)) > 0.9


def test_temporal_median_known_values_and_subsampling():
    frames = [np.full((4, 5, 3), v, np.uint8) for v in (10, 200, 30, 40)]
    assert (temporal_median_plate(frames) == 35).all()            # even count: (30 + 40) / 2
    assert (temporal_median_plate(frames[:3]) == 30).all()
    assert (temporal_median_plate(frames, max_frames=2) == 25).all()  # frames 0 and 3


def test_median_class_agrees_with_pure_functions():
    frames, _, _ = sequence(50, seed=3)
    cfg = AdaptiveConfig(method="median", warmup_frames=1, median_frames=5, median_every=3)
    seg = AdaptiveSegmenter(cfg, SEG)
    buffer: tuple = ()
    for k, f in enumerate(frames):
        got = seg.update(f)
        buffer = add_sample(buffer, f, k, cfg)
        want = segment_with_plate(f, temporal_median_plate(buffer), SEG)
        np.testing.assert_array_equal(got, want)
    assert len(buffer) == 5
    np.testing.assert_array_equal(seg.background(), temporal_median_plate(buffer))


def test_errors():
    with pytest.raises(InputError, match="AdaptiveConfig: method: got 'gmm'"):
        AdaptiveConfig(method="gmm")
    with pytest.raises(InputError, match="median_frames"):
        AdaptiveConfig(median_frames=4)
    with pytest.raises(InputError, match="temporal_median_plate: frames: no frames"):
        temporal_median_plate([])
    seg = AdaptiveSegmenter()
    seg.update(np.zeros((H, W, 3), np.uint8))
    with pytest.raises(InputError, match=r"AdaptiveSegmenter: image: shape \(60, 80, 3\)"):
        seg.update(np.zeros((60, 80, 3), np.uint8))
    with pytest.raises(InputError, match=r"frames\[1\]"):
        temporal_median_plate([np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5, 3), np.uint8)])
