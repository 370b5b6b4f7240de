"""The skin-detection benchmark's counting on a small rendered clip."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.synth import SynthConfig
from tracker_core.synth.raster import link_of_label
from tracker_core.synth.writer import SynthScene
from tracker_core.tracking import TrackerConfig

REPO = Path(__file__).resolve().parents[2]


def _bench():
    spec = importlib.util.spec_from_file_location("skin_bench", REPO / "benchmarks" / "skin_detection.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["skin_bench"] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_counts_add_up_on_a_rendered_walk():
    bench = _bench()
    scene = SynthScene.from_config(SynthConfig(motion="walk", n_cameras=4, width=320, height=240,
                                               n_frames=3, fps=30.0, seed=11, name="skin"))
    out = bench.evaluate(scene, TrackerConfig(), every=1)
    assert set(out) == set(bench.MODELS)
    # Visible hands counted here from the label images, link by link.
    r, l = SK.link_index("r_hand"), SK.link_index("l_hand")
    expected = sum(int((link_of_label(v.labels) == h).sum() >= bench.HAND_MIN_PX)
                   for f in range(scene.n_frames) for v in scene.render(f) for h in (r, l))
    assert expected > 0
    assert {c["hands"] for c in out.values()} == {expected}
    for c in out.values():
        assert c["on_hand"] + c["on_head"] + c["elsewhere"] == c["blobs"]
        assert 0 <= c["found"] <= min(c["hands"], c["on_hand"] * 2)
