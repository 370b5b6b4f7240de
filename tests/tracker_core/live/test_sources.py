"""Live sources: real video files written with cv2.VideoWriter, played in real time."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.live import LiveFrames, LiveSource

FPS = 50.0
SIZE = (64, 48)  # (W, H)


def write_video(path, n_frames: int, fps: float = FPS, *, value_step: int = 1) -> None:
    """Frame k is a uniform grey of level (k * value_step) % 256, so a frame tells its index."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, SIZE)
    assert w.isOpened()
    for k in range(n_frames):
        w.write(np.full((SIZE[1], SIZE[0], 3), (k * value_step) % 256, np.uint8))
    w.release()


def frame_number(image: np.ndarray, value_step: int) -> int:
    return int(round(float(image.mean()) / value_step))


@pytest.fixture()
def videos(tmp_path):
    paths = []
    for k in range(2):
        p = tmp_path / f"cam{k + 1:02d}.avi"
        write_video(p, 60, value_step=4)
        paths.append(p)
    return paths


def test_fast_consumer_gets_every_frame_in_order_at_the_file_rate(videos):
    t0 = time.monotonic()
    with LiveFrames(videos) as live:
        frames = list(live)
        assert live.names == ("cam01", "cam02")
    took = time.monotonic() - t0
    seqs = [f.sequences[0] for f in frames]
    assert seqs == sorted(seqs)
    # 60 frames at 50 fps: ~1.2 s in real time, not as fast as decoding allows.
    assert took >= 0.9 * 60 / FPS
    assert len(frames) >= 55
    assert sum(sum(f.dropped) for f in frames) <= 2 * (60 - len(frames))
    first = frames[0]
    assert first.images[0].shape == (SIZE[1], SIZE[0], 3) and first.images[0].dtype == np.uint8


def test_slow_consumer_sees_drops_counted_and_never_lags_more_than_one_frame(videos):
    step = 4
    with LiveFrames(videos) as live:
        got = []
        while True:
            frame = live.next(timeout=2.0)
            if frame is None:
                break
            # Newest frame now vs the one returned: at most one newer arrived since the take.
            for k, s in enumerate(live.sources):
                assert s.sequence - frame.sequences[k] <= 1
            got.append(frame)
            time.sleep(3.0 / FPS)  # a consumer three times slower than the cameras
        totals = live.dropped
    assert 10 <= len(got) <= 30
    # Every frame read was either returned or counted as dropped.
    for k in range(2):
        last_seq = got[-1].sequences[k]
        assert sum(f.dropped[k] for f in got) + len(got) == pytest.approx(last_seq, abs=1)
        assert totals[k] >= 30
    # The images are the frames they claim to be (decoded content matches the sequence).
    for f in got:
        assert abs(frame_number(f.images[0], step) - (f.sequences[0] - 1)) <= 1
    assert all(sum(f.dropped) > 0 for f in got[1:-1])


def test_file_is_paced_to_the_requested_fps(tmp_path):
    p = tmp_path / "v.avi"
    write_video(p, 20)
    t0 = time.monotonic()
    src = LiveSource(p, fps=100.0)
    try:
        while not src.ended:
            time.sleep(0.01)
    finally:
        src.close()
    took = time.monotonic() - t0
    assert src.produced == 20
    assert 0.15 <= took <= 1.5


def test_loop_restarts_the_file(tmp_path):
    p = tmp_path / "v.avi"
    write_video(p, 5)
    src = LiveSource(p, fps=200.0, loop=True)
    try:
        time.sleep(0.2)
        assert src.produced > 5 and not src.ended
    finally:
        src.close()


def test_missing_file_names_it(tmp_path):
    with pytest.raises(InputError, match="nope.mp4.*no such file"):
        LiveFrames([tmp_path / "nope.mp4"])


def test_names_must_match_sources(videos):
    with pytest.raises(InputError, match="1 names for 2 sources"):
        LiveFrames(videos, names=["a"])


def test_bad_fps_is_rejected(videos):
    with pytest.raises(InputError, match="fps"):
        LiveSource(videos[0], fps=-1.0)
