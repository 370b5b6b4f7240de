"""Plate subtraction: a textured plate, a person of another colour, a cast shadow, noise."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.segmentation import (
    PlateSegmenter,
    SegmentationConfig,
    clean_mask,
    colour_foreground,
    segment_with_plate,
)

H, W = 240, 320


def textured_plate(rng: np.random.Generator) -> np.ndarray:
    """Smooth random texture in greenish-grey tones, 8-bit RGB, values about 70..190."""
    low = rng.uniform(-1.0, 1.0, size=(H // 16, W // 16, 3)).astype(np.float32)
    tex = cv2.resize(low, (W, H), interpolation=cv2.INTER_CUBIC)
    base = np.array([110.0, 135.0, 115.0], dtype=np.float32)
    grey = tex.mean(axis=2, keepdims=True)
    plate = base + 45.0 * grey + 8.0 * (tex - grey)
    return np.clip(plate, 0, 255).astype(np.uint8)


def person_mask() -> np.ndarray:
    """An ellipse torso and a rectangle of legs, about 9 % of the image."""
    m = np.zeros((H, W), np.uint8)
    cv2.ellipse(m, (150, 95), (32, 55), 0, 0, 360, 1, -1)
    cv2.rectangle(m, (128, 140), (172, 215), 1, -1)
    return m.astype(bool)


def shadow_mask() -> np.ndarray:
    """A cast shadow on the floor beside the person (it does not touch the person)."""
    m = np.zeros((H, W), np.uint8)
    cv2.ellipse(m, (235, 205), (50, 18), 0, 0, 360, 1, -1)
    return m.astype(bool)


def scene(rng: np.random.Generator, *, noise_sigma: float = 4.0):
    plate = textured_plate(rng)
    person = person_mask()
    image = plate.astype(np.float32)
    image[shadow_mask()] *= 0.55
    jacket = np.array([175.0, 70.0, 60.0], dtype=np.float32)
    image[person] = jacket + rng.normal(0.0, 10.0, size=(int(person.sum()), 1))
    image += rng.normal(0.0, noise_sigma, size=image.shape)
    # A plate with its own sensor noise, as a real captured plate has.
    plate_noisy = plate.astype(np.float32) + rng.normal(0.0, noise_sigma, size=plate.shape)
    to_u8 = lambda a: np.clip(np.rint(a), 0, 255).astype(np.uint8)  # noqa: E731
    return to_u8(image), to_u8(plate_noisy), person


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum()) / float((a | b).sum())


def test_person_segmented_and_shadow_rejected():
    rng = np.random.default_rng(1)
    image, plate, person = scene(rng)
    mask = segment_with_plate(image, plate, SegmentationConfig())
    assert mask.dtype == np.bool_ and mask.shape == (H, W)
    assert iou(mask, person) > 0.95
    shadow = shadow_mask()
    assert mask[shadow].mean() < 0.01


def test_raw_colour_test_keeps_shadow_as_background_before_cleanup():
    rng = np.random.default_rng(2)
    image, plate, _ = scene(rng)
    raw = PlateSegmenter(plate, SegmentationConfig()).raw(image)
    # The shadow darkens to 0.55 of the plate, well inside [shadow_min_ratio, 1].
    assert raw[shadow_mask()].mean() < 0.02


def test_small_noise_blobs_are_removed():
    rng = np.random.default_rng(3)
    image, plate, person = scene(rng)
    blobs = np.zeros((H, W), bool)
    for u, v in [(30, 30), (280, 40), (60, 200), (300, 120), (20, 120)]:
        image[v:v + 3, u:u + 3] = (250, 0, 250)
        blobs[v:v + 3, u:u + 3] = True
    mask = segment_with_plate(image, plate)
    assert not mask[blobs].any()
    assert iou(mask, person) > 0.95


def test_blob_larger_than_opening_but_below_min_area_is_dropped():
    rng = np.random.default_rng(4)
    image, plate, person = scene(rng)
    # 12 x 12 = 144 px survives a 3 px opening but is below
    # min_area_fraction * area = 0.002 * 76800 = 153.6 px.
    image[20:32, 20:32] = (250, 0, 250)
    mask = segment_with_plate(image, plate)
    assert not mask[20:32, 20:32].any()
    mask_keep = segment_with_plate(image, plate, SegmentationConfig(min_area_fraction=0.001))
    assert mask_keep[21:31, 21:31].all()
    assert iou(mask, person) > 0.95


def test_empty_foreground_gives_empty_mask():
    rng = np.random.default_rng(5)
    plate = textured_plate(rng)
    image = np.clip(plate + rng.normal(0, 4.0, plate.shape), 0, 255).astype(np.uint8)
    mask = segment_with_plate(image, plate)
    assert mask.shape == (H, W) and not mask.any()


def test_small_enclosed_hole_filled_and_max_components_respected():
    raw = np.zeros((100, 120), bool)
    raw[10:60, 10:50] = True
    raw[40:43, 30:33] = False            # 9 px hole
    raw[20:26, 20:26] = False            # 36 px hole
    raw[70:90, 70:110] = True            # second person
    cfg = SegmentationConfig(open_px=0, close_px=0, max_hole_area_fraction=0.004,
                             min_area_fraction=0.01, max_components=1)
    out = clean_mask(raw, cfg)
    # Holes of 9 and 36 px are below 0.004 * 12000 = 48 px: filled.
    assert out[10:60, 10:50].all()
    # Only the largest component (2000 px vs 800 px) is kept.
    assert not out[70:90, 70:110].any()
    out2 = clean_mask(raw, SegmentationConfig(open_px=0, close_px=0, max_components=2,
                                              max_hole_area_fraction=0.0))
    assert out2[70:90, 70:110].all() and not out2[20:26, 20:26].any()


def test_plate_segmenter_agrees_with_pure_function():
    rng = np.random.default_rng(6)
    image, plate, _ = scene(rng)
    cfg = SegmentationConfig(median_px=5)
    seg = PlateSegmenter(plate, cfg)
    np.testing.assert_array_equal(seg(image), segment_with_plate(image, plate, cfg))


def test_size_mismatch_names_the_plate():
    image = np.zeros((H, W, 3), np.uint8)
    plate = np.zeros((H // 2, W // 2, 3), np.uint8)
    with pytest.raises(InputError, match=r"segment_with_plate: plate: shape \(120, 160, 3\)") as e:
        segment_with_plate(image, plate)
    assert e.value.field == "plate"


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros((H, W), np.uint8), r"image: shape \(240, 320\)"),
        (np.zeros((H, W, 3), np.float32), r"image: dtype float32, expected uint8"),
        (np.zeros((H, W, 4), np.uint8), r"image: shape \(240, 320, 4\)"),
    ],
)
def test_bad_image_rejected(image, match):
    with pytest.raises(InputError, match=match):
        segment_with_plate(image, np.zeros((H, W, 3), np.uint8))


def test_bad_config_rejected():
    with pytest.raises(InputError, match="SegmentationConfig: shadow_min_ratio"):
        SegmentationConfig(shadow_min_ratio=1.5)


def _uniform(colour, shape=(40, 40)) -> np.ndarray:
    return np.broadcast_to(np.asarray(colour, np.uint8), (*shape, 3)).copy()


def _split(image_rgb, plate_rgb) -> tuple[float, float]:
    """Brightness ratio and colour distortion of one colour pair, computed here by hand."""
    i, b = np.asarray(image_rgb, float), np.asarray(plate_rgb, float)
    alpha = i @ b / (b @ b)
    return alpha, float(np.linalg.norm(i - alpha * b))


def test_shaded_hand_over_a_beige_floor_is_foreground():
    # Colours of a shaded hand and the floor tile behind it, read off a rendered frame.
    hand, floor = (88, 66, 48), (110, 100, 81)
    alpha, cd = _split(hand, floor)
    cfg = SegmentationConfig()
    # A hue change the floor keeps out (CD 14.6 < 15) but above any sensor noise.
    assert cfg.chroma_floor < cd < 15.0 and cd > cfg.chroma_threshold * np.linalg.norm(hand)
    assert cfg.shadow_min_ratio < alpha < 1.0  # as bright as a shadow: only the hue tells
    image = _uniform(floor)
    image[10:30, 10:30] = hand
    raw = PlateSegmenter(_uniform(floor), cfg).raw(image)
    assert raw[12:28, 12:28].all() and not raw[:5].any()
    old = PlateSegmenter(_uniform(floor), SegmentationConfig(chroma_floor=15.0)).raw(image)
    assert not old[12:28, 12:28].any()


def test_grey_cloth_darker_than_a_shadow_is_foreground_but_the_shadow_is_not():
    floor = (120, 120, 120)
    image = _uniform(floor)
    image[5:20, 5:35] = (55, 55, 55)    # grey trousers: alpha 0.46, no hue change
    image[25:38, 5:35] = (70, 70, 70)   # a soft shadow: alpha 0.58
    assert _split((55, 55, 55), floor)[0] < SegmentationConfig().shadow_min_ratio
    assert _split((70, 70, 70), floor)[0] > SegmentationConfig().shadow_min_ratio
    raw = PlateSegmenter(_uniform(floor), SegmentationConfig()).raw(image)
    assert raw[7:18, 7:33].all()
    assert not raw[27:36, 7:33].any()


def test_clean_mask_equals_the_whole_image_clean_up():
    """clean_mask works on crops; the result is the whole-image computation's, bit for bit."""
    from tracker_core.segmentation.background import _clean_box

    rng = np.random.default_rng(11)
    configs = [SegmentationConfig(), SegmentationConfig(open_px=0, close_px=0),
               SegmentationConfig(open_px=5, close_px=3, max_components=1),
               SegmentationConfig(max_hole_area_fraction=0.0),
               SegmentationConfig(min_area_fraction=0.0, max_components=2)]
    for k in range(150):
        h, w = (int(v) for v in rng.integers(20, 160, 2))
        raw = rng.random((h, w)) < rng.uniform(0.005, 0.5)
        if k % 2:
            raw = cv2.dilate(raw.view(np.uint8), np.ones((int(rng.integers(1, 5)),) * 2, np.uint8)).astype(bool)
        for config in configs:
            before = raw.copy()
            np.testing.assert_array_equal(clean_mask(raw, config), _clean_box(raw, raw.size, config))
            np.testing.assert_array_equal(raw, before)


def test_fast_colour_test_equals_the_float_colour_test():
    from tracker_core.segmentation.background import _as_float, _channel_dot

    rng = np.random.default_rng(12)
    for k in range(40):
        h, w = (int(v) for v in rng.integers(4, 80, 2))
        plate = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        image = np.clip(plate.astype(int) + rng.integers(-40, 40, (h, w, 3)), 0, 255).astype(np.uint8)
        if k % 3 == 0:
            image = np.clip(plate * rng.uniform(0.3, 1.5), 0, 255).astype(np.uint8)
        if k % 5 == 0:
            plate[: h // 2] = 0
        for config in (SegmentationConfig(), SegmentationConfig(median_px=0)):
            pf, imf = _as_float(plate, config.median_px), _as_float(image, config.median_px)
            expected = colour_foreground(imf, pf, _channel_dot(pf, pf), config)
            np.testing.assert_array_equal(PlateSegmenter(plate, config).raw(image), expected)


def test_colour_test_done_in_many_strips_equals_the_float_colour_test(monkeypatch):
    """PlateSegmenter.raw works a few rows at a time; strips of 3 rows (the last one of 1) give
    the whole-image float colour test, for the defaults and for edge-case settings."""
    from tracker_core.segmentation import background
    from tracker_core.segmentation.background import _as_float, _channel_dot

    rng = np.random.default_rng(13)
    h, w = 37, 53
    monkeypatch.setattr(background, "_STRIP_PX", 3 * w + 5)
    plate = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    plate[:5] = 0                      # black plate: |B| = 0
    plate[5:9] = 255
    plate[9:14] = (120, 120, 120)      # |B|^2 even: alpha = 0.5 falls on a whole I . B
    scale = rng.uniform(0.2, 1.8, (h, w, 1))
    image = np.clip(plate * scale + rng.normal(0, 6, (h, w, 3)), 0, 255).astype(np.uint8)
    configs = [SegmentationConfig(), SegmentationConfig(median_px=0),
               SegmentationConfig(median_px=0, noise_floor=0.0, chroma_floor=0.0,
                                  highlight_max_ratio=1.0, shadow_min_ratio=0.99),
               SegmentationConfig(median_px=0, chroma_threshold=1.2, noise_floor=40.0,
                                  shadow_min_ratio=0.123, highlight_max_ratio=2.7)]
    for config in configs:
        pf, imf = _as_float(plate, config.median_px), _as_float(image, config.median_px)
        expected = colour_foreground(imf, pf, _channel_dot(pf, pf), config)
        np.testing.assert_array_equal(PlateSegmenter(plate, config).raw(image), expected)


def test_brightness_bound_search_is_exact_whatever_the_guess():
    """The per-pixel threshold search returns the first whole number where the test fails,
    also where the guess is far off (the full search) or outside the range."""
    from tracker_core.segmentation.background import _first_false

    rng = np.random.default_rng(14)
    n = 2000
    top = rng.integers(1, 200_000, n).astype(np.float32)
    answer = np.minimum(np.floor(rng.uniform(0, 1.01, n) * top), top).astype(np.float32)
    near = answer + rng.integers(-1, 2, n)
    guess = np.round(np.where(np.arange(n) % 2 == 0, near, rng.uniform(-3e5, 3e5, n))).astype(np.float32)

    def holds(d, index):
        return d < (answer if index is None else answer[index])

    np.testing.assert_array_equal(_first_false(holds, guess, top), answer)


def test_hole_filling_fills_small_enclosed_holes_only():
    """Small holes, also a 4-connected pocket reached from outside only diagonally, are filled;
    a large hole and a notch open to the image edge stay background."""
    raw = np.zeros((60, 80), bool)
    raw[0:45, 5:55] = True               # touches the top edge
    raw[0:4, 20:23] = False              # notch open to the edge: not a hole
    raw[30:40, 30:40] = False            # 100 px hole: too large
    raw[10:12, 10:12] = False            # 4 px hole
    raw[20:26, 40:46] = False            # 36 px hole
    raw[44, 5] = False                   # a bottom-left corner pixel: outer background
    raw[43, 6] = raw[42, 7] = False      # a diagonal chain from it: three 1 px holes
    cfg = SegmentationConfig(open_px=0, close_px=0, max_hole_area_fraction=0.01,
                             min_area_fraction=0.01, max_components=4)
    # 0.01 * 4800 = 48 px: the holes of 1, 4 and 36 px are filled (together 43 px, and the
    # 100 px hole makes 143 px of holes: each one is measured on its own).
    expected = np.zeros((60, 80), bool)
    expected[0:45, 5:55] = True
    expected[0:4, 20:23] = False
    expected[30:40, 30:40] = False
    expected[44, 5] = False
    np.testing.assert_array_equal(clean_mask(raw, cfg), expected)
    # Without the large hole, all holes are small: the same fill.
    raw[30:40, 30:40] = True
    expected[30:40, 30:40] = True
    np.testing.assert_array_equal(clean_mask(raw, cfg), expected)


def test_the_largest_components_are_kept_up_to_max_components():
    """Four people-sized blocks of 400, 300, 200 and 100 px: the largest ones are kept, as many
    as max_components allows and only those of at least min_area_fraction of the image."""
    raw = np.zeros((100, 120), bool)
    blocks = [(slice(5, 25), slice(5, 25)),      # 400 px
              (slice(5, 20), slice(40, 60)),     # 300 px
              (slice(50, 60), slice(5, 25)),     # 200 px
              (slice(70, 80), slice(70, 80))]    # 100 px
    for b in blocks:
        raw[b] = True
    masks = []
    for keep in range(5):
        m = np.zeros_like(raw)
        for b in blocks[:keep]:
            m[b] = True
        masks.append(m)
    bare = dict(open_px=0, close_px=0, max_hole_area_fraction=0.0)
    for k in (1, 2, 3, 4):
        out = clean_mask(raw, SegmentationConfig(**bare, min_area_fraction=0.0, max_components=k))
        np.testing.assert_array_equal(out, masks[k])
    # 250 / 12000 px: only the 400 and 300 px blocks are large enough, whatever max_components.
    out = clean_mask(raw, SegmentationConfig(**bare, min_area_fraction=250 / 12000, max_components=4))
    np.testing.assert_array_equal(out, masks[2])
