"""The display-frame cache and its prefetcher."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from tracker_core.errors import InputError
from workbench.app.frames import DisplayFrames, Prefetcher


class Source:
    """Frames whose pixels say their index; counts decodes."""

    def __init__(self, n=12, size=(160, 120)):
        self.n, self.size, self.calls = n, size, []
        self.lock = threading.Lock()

    def __call__(self, i):
        with self.lock:
            self.calls.append(i)
        w, h = self.size
        return (np.full((h, w, 3), i, np.uint8), np.full((h, w, 3), 100 + i, np.uint8))


def test_get_downsizes_caches_and_keeps_rig_order():
    src = Source()
    frames = DisplayFrames(src, src.n, width=80)
    images, scales = frames.get(3)
    assert [im.shape for im in images] == [(60, 80, 3)] * 2
    assert images[0][0, 0, 0] == 3 and images[1][0, 0, 0] == 103
    assert scales[0].sx == 0.5
    frames.get(3)
    assert src.calls == [3]
    assert not images[0].flags.writeable


def test_byte_budget_evicts_least_recently_used():
    src = Source()
    per_frame = 2 * 60 * 80 * 3
    frames = DisplayFrames(src, src.n, width=80, max_bytes=3 * per_frame)
    for f in (0, 1, 2):
        frames.get(f)
    frames.get(0)            # 0 is now the most recent
    frames.get(5)            # evicts 1
    assert 1 not in frames and 0 in frames and 5 in frames
    assert frames.nbytes == 3 * per_frame and frames.full


def test_put_keeps_a_frame_decoded_elsewhere():
    src = Source()
    frames = DisplayFrames(src, src.n, width=80)
    frames.put(7, src(7))
    src.calls.clear()
    frames.get(7)
    assert src.calls == []


def test_out_of_range_and_bad_arguments():
    frames = DisplayFrames(Source(), 12, width=80)
    with pytest.raises(IndexError, match="frame 12 out of range"):
        frames.get(12)
    with pytest.raises(InputError, match="width"):
        DisplayFrames(Source(), 12, width=4)


def test_prefetcher_fills_every_frame_from_the_origin_and_pauses():
    src = Source(n=12)
    frames = DisplayFrames(src, src.n, width=80)
    paused = threading.Event()
    paused.set()
    pre = Prefetcher(frames, origin=lambda: 8, paused=paused.is_set)
    pre.start()
    try:
        time.sleep(0.3)
        assert src.calls == []          # paused: nothing decoded
        paused.clear()
        pre.poke()
        deadline = time.time() + 10
        while len(src.calls) < 12 and time.time() < deadline:
            time.sleep(0.01)
        assert src.calls[:4] == [8, 9, 10, 11] and sorted(src.calls) == list(range(12))
    finally:
        pre.stop()
