"""Overlays drawn on camera images: known values from the drawing geometry, error paths."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.errors import InputError
from workbench.app.overlays import (
    DisplayScale,
    colourise_field,
    downsize,
    draw_forces,
    draw_label,
    draw_polylines,
    draw_segments,
    encode_jpeg,
    resize_field,
    silhouette_view,
)


def grey(h=120, w=160, level=100) -> np.ndarray:
    return np.full((h, w, 3), level, np.uint8)


def test_downsize_scale_and_pixel_centre_mapping():
    small, scale = downsize(grey(480, 640), 320)
    assert small.shape == (240, 320, 3)
    assert (scale.sx, scale.sy) == (0.5, 0.5)
    # Pixel centres: source pixel 0 covers display [-0.25, 0.25]; the image's far corners map.
    np.testing.assert_allclose(scale.pixels([[0.0, 0.0], [639.0, 479.0], [-0.5, -0.5]]),
                               [[-0.25, -0.25], [319.25, 239.25], [-0.5, -0.5]])
    np.testing.assert_allclose(scale.vectors([[4.0, -2.0]]), [[2.0, -1.0]])


def test_downsize_never_enlarges():
    small, scale = downsize(grey(), 480)
    assert small.shape == (120, 160, 3) and scale == DisplayScale()


def test_colourise_field_signs_and_contour():
    T = np.array([[-30.0, -10.0, 0.0, 10.0, 30.0]], np.float32)
    rgb = colourise_field(T, clip_px=30.0, iso_px=0.0).astype(int)
    inside, on, outside = rgb[0, 0], rgb[0, 2], rgb[0, 4]
    assert inside[2] > inside[0] + 100           # blue inside
    assert outside[0] > outside[2] + 100         # red outside
    assert on.min() > 230                        # white on the contour
    assert rgb[0, 1, 2] > rgb[0, 1, 0] and rgb[0, 3, 0] > rgb[0, 3, 2]


def test_colourise_field_iso_lines_every_iso_px():
    # A ramp of T from 0 to 29 px: darker bins exactly near 5, 10, 15, 20, 25 px.
    T = np.linspace(0.0, 29.0, 2901, dtype=np.float32)[None, :]
    plain = colourise_field(T, clip_px=30.0, iso_px=0.0).astype(int).sum(axis=2)[0]
    lined = colourise_field(T, clip_px=30.0, iso_px=5.0).astype(int).sum(axis=2)[0]
    dark = T[0][lined < plain]
    assert dark.size > 0
    nearest = np.abs(dark - 5.0 * np.round(dark / 5.0))
    assert nearest.max() < 0.5 and set(np.round(dark / 5.0).astype(int)) == {1, 2, 3, 4, 5}


def test_resize_field_keeps_values():
    T = np.full((120, 160), 7.5, np.float32)
    assert resize_field(T, (80, 60)).shape == (60, 80)
    assert np.all(resize_field(T, (80, 60)) == 7.5)


def test_silhouette_view_whitens_the_mask_and_dims_the_rest():
    mask = np.zeros((120, 160), bool)
    mask[40:80, 60:100] = True
    out = silhouette_view(grey(level=100), mask)
    assert out[60, 80].min() >= 0.35 * 100 + 0.65 * 255 - 1
    assert out[0, 0].max() <= 36
    assert silhouette_view(grey(60, 80), mask).shape == (60, 80, 3)  # mask resampled


def test_silhouette_view_tints_the_clutter_and_the_unsure_region_outside_the_silhouette():
    from workbench.app.overlays import CLUTTER_RGB, UNSURE_RGB

    mask = np.zeros((120, 160), bool)
    mask[40:80, 60:100] = True
    clutter = np.zeros_like(mask)
    clutter[90:110, 10:50] = True
    clutter[50:60, 70:80] = True                    # under the silhouette: stays white
    unsure = np.zeros_like(mask)
    unsure[100:115, 30:60] = True                   # overlaps the clutter: drawn on top
    out = silhouette_view(grey(level=100), mask, clutter=clutter, unsure=unsure)
    dim = 0.35 * 100
    np.testing.assert_allclose(out[95, 20], 0.5 * dim + 0.5 * np.array(CLUTTER_RGB), atol=1)
    np.testing.assert_allclose(out[105, 40], 0.5 * dim + 0.5 * np.array(UNSURE_RGB), atol=1)
    np.testing.assert_allclose(out[112, 55], 0.5 * dim + 0.5 * np.array(UNSURE_RGB), atol=1)
    assert out[55, 75].min() >= dim + 0.65 * 255 - 1    # the person
    assert out[0, 0].max() <= 36                          # the room
    with pytest.raises(InputError, match="unsure"):
        silhouette_view(grey(level=100), mask, unsure=np.zeros((3, 3, 3), bool))


def test_draw_forces_draws_from_the_point_along_the_force():
    img = np.zeros((100, 100, 3), np.uint8)
    draw_forces(img, [[20.0, 50.0]], [[40.0, 0.0]], DisplayScale(), (255, 255, 0))
    row = img[50, :, 0]
    lit = np.flatnonzero(row > 100)
    assert lit.min() <= 21 and 58 <= lit.max() <= 61   # 20 .. 60 px
    assert img[20:40, :, 0].max() == 0 and img[:, :15, 0].max() == 0


def test_draw_polylines_and_segments_scale_coordinates():
    img = np.zeros((60, 80, 3), np.uint8)
    square = np.array([[20.0, 20.0], [140.0, 20.0], [140.0, 100.0], [20.0, 100.0]])
    draw_polylines(img, [square], DisplayScale(0.5, 0.5), (0, 255, 0))
    assert img[10, 40, 1] > 100 and img[30, 40, 1] == 0   # top edge at row 10 after halving
    img2 = np.zeros((60, 80, 3), np.uint8)
    draw_segments(img2, np.array([[[0.0, 30.0], [79.0, 30.0]]]), DisplayScale(), (255, 0, 0))
    assert img2[30, 40, 0] > 100


def test_label_and_jpeg_round_trip():
    img = grey(120, 160, 128)
    draw_label(img, "cam01 frame 3")
    assert img[2, 2].max() < 40  # dark band
    data = encode_jpeg(img, 85)
    back = cv2.cvtColor(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    assert back.shape == img.shape and np.abs(back.astype(int) - img).mean() < 3


def test_overlays_reject_non_rgb_images():
    with pytest.raises(InputError, match=r"overlays: image: shape \(4, 4\) dtype float64, expected"):
        downsize(np.zeros((4, 4)), 2)
    with pytest.raises(InputError, match="clip_px"):
        colourise_field(np.zeros((2, 2)), clip_px=0.0)
