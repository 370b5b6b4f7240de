"""Background plates: evenly spaced sampling, the temporal median, still images, size checks."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.errors import RecordingError
from tracker_core.recording import ImageFolderFrames, load_plate, median_plate, plate_frame_indices


def test_indices_known_values():
    np.testing.assert_array_equal(plate_frame_indices(5, 50), [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(plate_frame_indices(101, 5), [0, 25, 50, 75, 100])
    idx = plate_frame_indices(133, 50)
    assert len(idx) == 50 and idx[0] == 0 and idx[-1] == 132 and np.all(np.diff(idx) >= 2)
    with pytest.raises(ValueError):
        plate_frame_indices(0)


def _scene(h=48, w=64):
    """A static RGB scene: horizontal and vertical ramps (smooth: survives MJPG)."""
    y, x = np.mgrid[0:h, 0:w]
    return np.dstack([40 + 2 * x, 60 + 3 * y, np.full_like(x, 120)]).astype(np.uint8)


def _with_walker(scene, i, n):
    """The scene with a bright 8x8 block crossing it: each pixel is covered in at most 2 of n frames."""
    img = scene.copy()
    x = int(round(i * (scene.shape[1] - 8) / (n - 1)))
    img[20:28, x:x + 8] = (255, 0, 255)
    return img


def test_median_of_image_folder_removes_passer_by_exactly(tmp_path):
    scene, n = _scene(), 29
    folder = tmp_path / "bg"
    folder.mkdir()
    for i in range(n):
        cv2.imwrite(str(folder / f"{i}.png"), cv2.cvtColor(_with_walker(scene, i, n), cv2.COLOR_RGB2BGR))
    plate = median_plate(ImageFolderFrames(folder), max_frames=50)
    np.testing.assert_array_equal(plate, scene)  # lossless frames: the median is the empty scene


def test_video_plate_close_to_empty_scene(tmp_path):
    scene, n = _scene(), 60
    path = tmp_path / "cam01.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    for i in range(n):
        w.write(cv2.cvtColor(_with_walker(scene, i, n), cv2.COLOR_RGB2BGR))
    w.release()
    plate = load_plate(path, expected_size=(64, 48), max_frames=20)
    assert plate.shape == (48, 64, 3) and plate.dtype == np.uint8 and not plate.flags.writeable
    err = np.abs(plate.astype(int) - scene)
    assert err.max() <= 12 and err.mean() < 2.0  # the magenta block is gone; only JPEG error remains


def test_still_plate_exact(tmp_path):
    scene = _scene()
    cv2.imwrite(str(tmp_path / "cam01.png"), cv2.cvtColor(scene, cv2.COLOR_RGB2BGR))
    np.testing.assert_array_equal(load_plate(tmp_path / "cam01.png"), scene)


def test_plate_size_mismatch(tmp_path):
    cv2.imwrite(str(tmp_path / "cam01.png"), np.zeros((10, 20, 3), np.uint8))
    with pytest.raises(RecordingError, match=r"cam01\.png: size: 20x10 px, expected 64x48 px \(the image size of camera 'cam01'\)"):
        load_plate(tmp_path / "cam01.png", expected_size=(64, 48), camera="cam01")


def test_plate_that_does_not_decode(tmp_path):
    (tmp_path / "cam01.jpg").write_bytes(b"no jpeg")
    with pytest.raises(RecordingError, match=r"cam01\.jpg: image: failed to decode"):
        load_plate(tmp_path / "cam01.jpg")
    (tmp_path / "cam02.avi").write_bytes(b"no avi")
    with pytest.raises(RecordingError, match=r"cam02\.avi: video: OpenCV cannot open it"):
        load_plate(tmp_path / "cam02.avi")
