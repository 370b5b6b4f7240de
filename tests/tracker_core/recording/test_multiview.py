"""MultiViewFrames: synchronised random access, the LRU cache, threads vs serial, count/rate checks."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from tracker_core.errors import RecordingError
from tracker_core.recording import ImageFolderFrames, MultiViewFrames, VideoFrames


def _views(tmp_path, footage, counts=(40, 40, 40), fps=(25.0, 25.0, 25.0), first=(0, 0, 0)):
    """Camera k's video shows frames first[k] .. (so each camera is told apart by its offset)."""
    return {
        f"cam{k}": VideoFrames(footage.write_video(tmp_path / f"cam{k}.mp4", n, fps=f, first=o))
        for k, (n, f, o) in enumerate(zip(counts, fps, first))
    }


def test_frame_is_one_image_per_camera_in_source_order(tmp_path, footage):
    srcs = _views(tmp_path, footage, first=(0, 100, 200))
    mv = MultiViewFrames({k: srcs[k] for k in ("cam2", "cam0", "cam1")})
    assert mv.camera_names == ("cam2", "cam0", "cam1")
    assert (mv.n_frames, mv.fps, len(mv)) == (40, 25.0, 40)
    for i in (17, 3, 39, 0, 18):
        assert [footage.frame_index(im) for im in mv.frame(i)] == [200 + i, i, 100 + i]


def test_iter_frames_sequential(tmp_path, footage):
    mv = MultiViewFrames(_views(tmp_path, footage, first=(0, 50, 100)))
    got = [(i, [footage.frame_index(im) for im in ims]) for i, ims in mv.iter_frames(5, 12)]
    assert got == [(i, [i, 50 + i, 100 + i]) for i in range(5, 12)]
    assert [i for i, _ in mv.iter_frames(37)] == [37, 38, 39]
    assert [i for i, _ in mv.iter_frames(0, 10_000)][-1] == 39


def test_threads_and_serial_agree(tmp_path, footage):
    srcs_a = _views(tmp_path / "a", footage)
    srcs_b = {k: VideoFrames(s.path) for k, s in srcs_a.items()}
    threaded, serial = MultiViewFrames(srcs_a, workers=3), MultiViewFrames(srcs_b, workers=1)
    for i in (0, 1, 2, 30, 10, 11, 39):
        for a, b in zip(threaded.frame(i), serial.frame(i)):
            np.testing.assert_array_equal(a, b)
    threaded.close()


def test_lru_cache(tmp_path, footage):
    mv = MultiViewFrames(_views(tmp_path, footage), cache_frames=3)
    a = mv.frame(1)
    mv.frame(2), mv.frame(3)
    assert mv.frame(1) is a  # hit: same objects
    assert mv.cached() == (2, 3, 1)  # 1 is now the most recently used
    mv.frame(4)
    assert mv.cached() == (3, 1, 4)  # 2, least recently used, evicted
    assert mv.frame(2) is not None and mv.cached() == (1, 4, 2)
    uncached = MultiViewFrames(_views(tmp_path / "u", footage), cache_frames=0)
    uncached.frame(5)
    assert uncached.cached() == ()


def test_images_are_read_only(tmp_path, footage):
    mv = MultiViewFrames(_views(tmp_path, footage))
    img = mv.frame(0)[0]
    with pytest.raises(ValueError, match="read-only"):
        img[0, 0, 0] = 1


def test_frame_index_errors(tmp_path, footage):
    mv = MultiViewFrames(_views(tmp_path, footage))
    with pytest.raises(IndexError, match="frame 40 out of range, expected 0 <= frame < 40"):
        mv.frame(40)
    with pytest.raises(TypeError):
        mv.frame("3")


def test_shorter_camera_is_an_error_naming_it_and_the_difference(tmp_path, footage):
    srcs = _views(tmp_path, footage, counts=(40, 34, 40))
    with pytest.raises(
        RecordingError,
        match=r"cam1\.mp4: frame count: camera 'cam1' has 34 frames, 6 fewer than the 40 of cam0, cam2, "
        r"expected the same number .* trim=True to cut all to 34",
    ):
        MultiViewFrames(srcs)


def test_trim_truncates_to_shortest_and_warns(tmp_path, footage, caplog):
    srcs = _views(tmp_path, footage, counts=(40, 34, 37))
    with caplog.at_level(logging.WARNING, logger="tracker_core.recording"):
        mv = MultiViewFrames(srcs, trim=True)
    assert mv.n_frames == 34 and mv.trimmed
    assert mv.counts == {"cam0": 40, "cam1": 34, "cam2": 37}
    assert "trimming all to the shortest, 34 frames" in caplog.text
    assert [footage.frame_index(im) for im in mv.frame(33)] == [33, 33, 33]
    with pytest.raises(IndexError):
        mv.frame(34)


def test_frame_rate_disagreement(tmp_path, footage):
    srcs = _views(tmp_path, footage, fps=(25.0, 25.0, 30.0))
    with pytest.raises(RecordingError, match=r"cam2\.mp4: fps: camera 'cam2' runs at 30 fps, 20\.0% off the 25 fps of 'cam0'"):
        MultiViewFrames(srcs)


def test_frame_rates_within_one_percent_agree(tmp_path, footage):
    mv = MultiViewFrames(_views(tmp_path, footage, fps=(30.0, 29.97, 30.0)))
    assert mv.fps == 30.0


def test_image_folders_without_fps(tmp_path, footage):
    srcs = {c: ImageFolderFrames(footage.write_images(tmp_path / c, 4)) for c in ("a", "b")}
    mv = MultiViewFrames(srcs)
    assert mv.fps is None and mv.n_frames == 4


def test_close_releases(tmp_path, footage):
    mv = MultiViewFrames(_views(tmp_path, footage))
    mv.frame(0)
    mv.close()
    with pytest.raises(RecordingError, match="read after close"):
        mv.frame(1)
