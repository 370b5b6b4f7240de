"""Skin colour: known skin and non-skin colours, blob centroids and areas."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.segmentation import SkinConfig, detect_skin, skin_blobs

# Expected YCrCb (BT.601, 8-bit): Cr = 128 + 0.713 (R - Y), Cb = 128 + 0.564 (B - Y),
# Y = 0.299 R + 0.587 G + 0.114 B.  HSV: hue = 60 (G - B) / (max - min) when R is max.
SKIN = {
    "light": (224, 172, 138),   # Cr 156.8, Cb 102.2; hue 23.7 deg, S 0.38, V 0.88
    "medium": (190, 140, 100),  # Cr 156.2, Cb  99.6; hue 26.7 deg, S 0.47, V 0.75
}
NOT_SKIN = {
    "grey": (128, 128, 128),    # Cr 128 < 133; S 0
    "green": (60, 160, 60),     # Cr  86
    "blue": (40, 60, 200),      # Cr 101, Cb 188
    "white": (250, 250, 250),   # Cr 128; S 0
    "black": (5, 5, 5),         # Cr 128; V 0.02
}


def patch(rgb, size=(8, 8)):
    return np.broadcast_to(np.array(rgb, np.uint8), (*size, 3)).copy()


@pytest.mark.parametrize("model", ["ycrcb", "hsv"])
@pytest.mark.parametrize("name", sorted(SKIN))
def test_skin_colours_detected(model, name):
    assert detect_skin(patch(SKIN[name]), SkinConfig(model=model, open_px=0)).all()


@pytest.mark.parametrize("model", ["ycrcb", "hsv"])
@pytest.mark.parametrize("name", sorted(NOT_SKIN))
def test_non_skin_colours_rejected(model, name):
    assert not detect_skin(patch(NOT_SKIN[name]), SkinConfig(model=model, open_px=0)).any()


def test_hsv_hue_interval_wraps_through_zero():
    pinkish = (220, 150, 170)  # hue = 360 - 60 * 20 / 70 = 342.9 deg, S 0.32, V 0.86
    assert not detect_skin(patch(pinkish), SkinConfig(model="hsv", open_px=0)).any()
    assert detect_skin(patch(pinkish), SkinConfig(model="hsv", hue_deg=(340.0, 50.0), open_px=0)).all()


def scene():
    image = np.zeros((120, 160, 3), np.uint8)
    image[:] = NOT_SKIN["blue"]
    image[20:40, 30:50] = SKIN["light"]      # 400 px, centroid (39.5, 29.5)
    image[70:80, 100:130] = SKIN["medium"]   # 300 px, centroid (114.5, 74.5)
    image[5, 150] = SKIN["light"]            # single pixel: removed by the opening
    return image


def test_blobs_have_known_centroids_and_areas():
    skin = detect_skin(scene())
    assert not skin[5, 150]
    blobs = skin_blobs(skin, min_area=SkinConfig().min_blob_area_px)
    # The 3 px elliptical opening is a 3x3 cross: it removes the 4 corner pixels of each
    # rectangle and keeps the centroid (the loss is symmetric).
    assert [b.area for b in blobs] == [396, 296]
    np.testing.assert_allclose(blobs[0].centroid, [39.5, 29.5])
    np.testing.assert_allclose(blobs[1].centroid, [114.5, 74.5])
    assert blobs[0].bbox == (30, 20, 20, 20) and blobs[1].bbox == (100, 70, 30, 10)
    assert [b.area for b in skin_blobs(skin, min_area=350)] == [396]


def test_mask_restricts_detection():
    silhouette = np.zeros((120, 160), bool)
    silhouette[:, :80] = True
    blobs = skin_blobs(detect_skin(scene(), mask=silhouette), min_area=1)
    assert len(blobs) == 1 and blobs[0].area == 396


def test_errors():
    with pytest.raises(InputError, match="SkinConfig: model: got 'lab'"):
        SkinConfig(model="lab")
    with pytest.raises(InputError, match="cr_range"):
        SkinConfig(cr_range=(173.0, 133.0))
    with pytest.raises(InputError, match=r"detect_skin: mask: shape \(10, 10\)"):
        detect_skin(scene(), mask=np.ones((10, 10), bool))
    with pytest.raises(InputError, match="skin_blobs: mask: dtype uint8"):
        skin_blobs(np.ones((10, 10), np.uint8), min_area=1)


def _blobs_of_whole_image(mask, min_area):
    import cv2

    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    blobs = [(tuple(centroids[i]), int(stats[i, 4]), tuple(int(x) for x in stats[i, :4]))
             for i in range(1, n) if stats[i, 4] >= min_area]
    return sorted(blobs, key=lambda b: -b[1])


def test_blobs_equal_the_whole_image_labelling():
    """skin_blobs labels a crop; areas, boxes, centroids and order are the whole image's."""
    rng = np.random.default_rng(13)
    for k in range(150):
        h, w = (int(v) for v in rng.integers(3, 120, 2))
        mask = rng.random((h, w)) < rng.uniform(0.0, 0.5)
        for min_area in (1, 5):
            got = [(tuple(b.centroid), b.area, b.bbox) for b in skin_blobs(mask, min_area)]
            assert got == _blobs_of_whole_image(mask, min_area)


def test_masked_detection_equals_detection_then_mask():
    import cv2

    rng = np.random.default_rng(14)
    for k in range(60):
        h, w = (int(v) for v in rng.integers(3, 100, 2))
        image = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        mask = np.zeros((h, w), dtype=bool)
        y, x = rng.integers(0, h), rng.integers(0, w)
        mask[y:y + rng.integers(1, 60), x:x + rng.integers(1, 60)] = True
        for config in (SkinConfig(), SkinConfig(model="hsv"), SkinConfig(open_px=5), SkinConfig(open_px=0)):
            skin = detect_skin(image, config, mask=mask)
            # the whole image's: test, mask, then the opening
            unmasked = detect_skin(image, SkinConfig(**{**config.__dict__, "open_px": 0}))
            expected = unmasked & mask
            if config.open_px > 1:
                kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (config.open_px,) * 2)
                expected = cv2.morphologyEx(expected.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)
            np.testing.assert_array_equal(skin, expected)


def test_a_shaded_red_shirt_is_skin_to_the_ycrcb_box_not_to_hsv():
    """The benchmark's first actor wears a red shirt (albedo 0.78, 0.16, 0.14); half lit it is
    (100, 20, 18): Y = 43.7, Cr = 128 + 0.713 (100 - 43.7) = 168.1 and Cb = 128 + 0.564
    (18 - 43.7) = 113.5, inside the YCrCb box; its HSV saturation (100 - 18) / 100 = 0.82 is
    above 0.68. So the default model joins shirt, face and hands into one blob (too large to
    keep; python -m benchmarks.skin_detection counts them)."""
    shirt = patch((100, 20, 18))
    assert detect_skin(shirt, SkinConfig(model="ycrcb", open_px=0)).all()
    assert not detect_skin(shirt, SkinConfig(model="hsv", open_px=0)).any()
