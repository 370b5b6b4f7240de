"""The tracker configs behind the README's benchmark figures load and say what they claim."""

from __future__ import annotations

from pathlib import Path

from tracker_core.tracking import TrackerConfig, load_tracker_config

CONFIGS = Path(__file__).resolve().parents[2] / "benchmarks" / "configs"


def test_real_footage_config_keeps_deep_shadows_and_fringes_out():
    config = load_tracker_config(CONFIGS / "real-footage.toml")  # unknown keys would raise
    default = TrackerConfig().segmentation
    assert config.segmentation.shadow_min_ratio < default.shadow_min_ratio
    assert config.segmentation.chroma_floor > default.chroma_floor
    assert config.fit == TrackerConfig().fit


def test_paper_update_config_changes_only_the_update():
    config = load_tracker_config(CONFIGS / "paper-update.toml")
    assert config.fit.update == "paper" and TrackerConfig().fit.update == "levenberg_marquardt"
    assert config.segmentation == TrackerConfig().segmentation


def test_skin_hsv_config_changes_only_the_skin_model():
    config = load_tracker_config(CONFIGS / "skin-hsv.toml")
    assert config.skin.model == "hsv" and TrackerConfig().skin.model == "ycrcb"
    assert config.fit == TrackerConfig().fit and config.observe == TrackerConfig().observe
