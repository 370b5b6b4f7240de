"""VideoFrames and ImageFolderFrames on real files: the RIGHT frame for every access pattern."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from tracker_core.errors import RecordingError
from tracker_core.recording import FrameSource, ImageFolderFrames, VideoFrames, probe_video, read_image


@pytest.fixture(params=[".mp4", ".avi"], ids=["mp4v", "mjpg"])
def video(request, tmp_path, footage):
    """A 60-frame video (mp4v has key frames every 12: seeks land between key frames)."""
    return footage.write_video(tmp_path / f"cam01{request.param}", 60, fps=25.0)


def test_is_a_frame_source(video, tmp_path, footage):
    assert isinstance(VideoFrames(video), FrameSource)
    assert isinstance(ImageFolderFrames(footage.write_images(tmp_path / "im", 2)), FrameSource)


def test_probe_known_values(video, footage):
    v = VideoFrames(video)
    assert (v.n_frames, v.size, v.fps) == (60, (footage.W, footage.H), 25.0)


def test_sequential_reads_are_rgb_and_in_order(video, footage):
    v = VideoFrames(video)
    for i in range(v.n_frames):
        img = v.read(i)
        assert img.shape == (footage.H, footage.W, 3) and img.dtype == np.uint8
        assert footage.frame_index(img) == i
        # the grey body is within compression error of the pattern, in RGB channel order
        assert np.abs(img[16:].astype(int) - footage.pattern(i)[16:]).max() <= 6


def test_channel_order_is_rgb(tmp_path, footage):
    """A red frame written through OpenCV (BGR) must come back red in channel 0."""
    path = tmp_path / "red.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (32, 32))
    for _ in range(3):
        w.write(np.dstack([np.zeros((32, 32)), np.zeros((32, 32)), np.full((32, 32), 255)]).astype(np.uint8))
    w.release()
    img = VideoFrames(path).read(1)
    assert img[..., 0].mean() > 240 and img[..., 2].mean() < 15


@pytest.mark.parametrize(
    "order",
    [
        [30, 0, 59, 1, 58, 12, 11, 13, 24, 23, 47],  # jumps both ways, around key frames
        [5, 6, 7, 3, 4, 5, 40, 41, 42, 20],  # sequential runs broken by backwards jumps
        [0, 2, 5, 9, 14, 20, 27, 35, 44, 54, 59],  # forward skips growing past the grab-ahead limit
        list(range(59, -1, -1)),  # stepping backwards through the whole video (read-behind)
        [40, 39, 38, 45, 44, 20, 19, 18, 17, 18, 19, 16, 15, 14, 13, 12, 11, 10, 9, 30],  # mixed steps
    ],
)
def test_random_access_returns_the_right_frame(video, footage, order):
    v = VideoFrames(video)
    for i in order:
        assert footage.frame_index(v.read(i)) == i, f"asked for {i}"


@pytest.mark.parametrize("read_behind", [1, 8])
def test_stepping_back_gives_fresh_writable_copies(video, footage, read_behind):
    v = VideoFrames(video, read_behind=read_behind)
    v.read(30)
    a = v.read(29)
    a[:] = 0  # must not corrupt what the source keeps
    assert footage.frame_index(v.read(28)) == 28 and footage.frame_index(v.read(29)) == 29
    assert a.flags.writeable


def test_random_access_after_sequential_matches_sequential_decode(video, footage):
    v = VideoFrames(video)
    sequential = [v.read(i) for i in range(v.n_frames)]
    rng = np.random.default_rng(7)
    for i in rng.permutation(v.n_frames):
        np.testing.assert_array_equal(v.read(int(i)), sequential[i])


def _truncated_avi(src, dst, keep):
    """Copy of MJPG ``src`` cut just before its frame chunk ``keep``: the header still counts all."""
    data = src.read_bytes()
    movi = data.index(b"movi")
    starts = [i for i in range(movi, len(data)) if data.startswith(b"00dc", i)]
    dst.write_bytes(data[: starts[keep]])
    return dst


def test_count_is_decoded_frames_not_header(tmp_path, footage):
    full = footage.write_video(tmp_path / "full.avi", 30)
    cut = _truncated_avi(full, tmp_path / "cut.avi", 17)
    cap = cv2.VideoCapture(str(cut))
    header = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    assert header == 30  # the container lies, as uu-sitting's does (428 vs 426)
    v = VideoFrames(cut)
    assert v.n_frames == 17
    assert footage.frame_index(v.read(16)) == 16
    with pytest.raises(IndexError, match=r"frame 17 out of range, expected 0 <= frame < 17"):
        v.read(17)


def test_probe_is_cached_per_path_mtime_and_size(tmp_path, footage):
    path = footage.write_video(tmp_path / "c.avi", 10)
    first = probe_video(path)
    assert probe_video(path) is first  # memoised
    footage.write_video(path, 14)  # rewritten: new size/mtime
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert probe_video(path)[0] == 14


def test_index_errors(video):
    v = VideoFrames(video)
    with pytest.raises(IndexError, match="frame -1 out of range"):
        v.read(-1)
    with pytest.raises(TypeError, match="expected an int"):
        v.read(1.0)


def test_video_that_does_not_open(tmp_path):
    bad = tmp_path / "cam01.mp4"
    bad.write_bytes(b"not a video" * 100)
    with pytest.raises(RecordingError, match=r"cam01\.mp4: video: OpenCV cannot open it, expected a video file"):
        VideoFrames(bad)


def test_missing_video(tmp_path):
    with pytest.raises(RecordingError, match=r"gone\.mp4: video: file not found"):
        VideoFrames(tmp_path / "gone.mp4")


def test_read_after_close(video):
    v = VideoFrames(video)
    v.close()
    with pytest.raises(RecordingError, match="read after close"):
        v.read(0)


# ----- image folders ----------------------------------------------------------------------------
def test_image_folder_natural_order_png_and_jpg(tmp_path, footage):
    folder = footage.write_images(tmp_path / "cam01", 12)  # frame0.png .. frame11.png
    for i in (3, 7):  # a few frames as jpg: both extensions count, in one natural order
        (folder / f"frame{i}.png").unlink()
        cv2.imwrite(str(folder / f"frame{i}.jpg"), cv2.cvtColor(footage.pattern(i), cv2.COLOR_RGB2BGR))
    (folder / ".DS_Store").write_bytes(b"junk")
    (folder / "notes.txt").write_text("ignored")
    src = ImageFolderFrames(folder, fps=30.0)
    assert (src.n_frames, src.size, src.fps) == (12, (footage.W, footage.H), 30.0)
    assert [footage.frame_index(src.read(i)) for i in [11, 0, 10, 2, 3, 7]] == [11, 0, 10, 2, 3, 7]
    np.testing.assert_array_equal(src.read(5), footage.pattern(5))  # png is lossless, and RGB


def test_empty_image_folder(tmp_path):
    (tmp_path / "cam01").mkdir()
    with pytest.raises(RecordingError, match=r"cam01: images: no frame images, expected one .png"):
        ImageFolderFrames(tmp_path / "cam01")


def test_first_image_fails_to_decode(tmp_path):
    (tmp_path / "cam01").mkdir()
    (tmp_path / "cam01" / "0.png").write_bytes(b"\x89PNG broken")
    with pytest.raises(RecordingError, match=r"0\.png: image: failed to decode"):
        ImageFolderFrames(tmp_path / "cam01")


def test_later_image_fails_to_decode_when_read(tmp_path, footage):
    folder = footage.write_images(tmp_path / "cam01", 5)
    (folder / "frame3.png").write_bytes(b"truncated")
    src = ImageFolderFrames(folder)
    assert footage.frame_index(src.read(4)) == 4
    with pytest.raises(RecordingError, match=r"frame3\.png: image: failed to decode"):
        src.read(3)


def test_image_of_another_size(tmp_path, footage):
    folder = footage.write_images(tmp_path / "cam01", 3)
    cv2.imwrite(str(folder / "frame2.png"), np.zeros((10, 20, 3), np.uint8))
    with pytest.raises(RecordingError, match=r"frame2\.png: size: 20x10 px, expected 64x48 px like frame0\.png"):
        ImageFolderFrames(folder).read(2)


def test_read_image_grey_becomes_rgb(tmp_path):
    cv2.imwrite(str(tmp_path / "g.png"), np.full((4, 6), 77, np.uint8))
    img = read_image(tmp_path / "g.png")
    assert img.shape == (4, 6, 3) and np.all(img == 77)
