"""Body dimensions: proportions, rest geometry, TOML/JSON files and their errors."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, fields

import numpy as np
import pytest

from tracker_core.body.dimensions import (
    FIELD_NAMES,
    BodyDimensions,
    load_dimensions,
    rest_joint_offsets,
    rest_landmarks,
    save_dimensions,
)
from tracker_core.body.skeleton import DEFAULT_SKELETON as SK
from tracker_core.errors import BodyModelError


def test_default_is_a_175_m_adult():
    d = BodyDimensions()
    ref = BodyDimensions.from_height(1.75)
    assert d.height == 1.75
    for f in fields(d):
        assert getattr(d, f.name) == pytest.approx(getattr(ref, f.name), abs=1e-6)


def test_from_height_uses_winter_ratios():
    h = 1.6
    d = BodyDimensions.from_height(h)
    # Winter Fig 4.1: hip 0.530 H, knee 0.285 H, ankle 0.039 H, shoulder 0.818 H, upper arm 0.186 H.
    assert d.hip_height == pytest.approx(0.530 * h)
    assert d.ankle_height + d.shank_length == pytest.approx(0.285 * h)
    assert d.hip_height + d.torso_length - d.shoulder_drop == pytest.approx(0.818 * h)
    assert d.upper_arm_length == pytest.approx(0.186 * h)
    top = rest_landmarks(d)["head_top"][2] + d.hip_height
    assert top == pytest.approx(h)


def test_from_height_scales_linearly():
    a, b = BodyDimensions.from_height(1.5), BodyDimensions.from_height(3.0)
    for name in FIELD_NAMES:
        assert getattr(b, name) == pytest.approx(2 * getattr(a, name))


def test_rest_joint_offsets_known_values():
    d = BodyDimensions()
    off = rest_joint_offsets(SK, d)
    assert off.shape == (SK.n_joints, 3)
    row = lambda name: off[SK.joint_index(name)]  # noqa: E731
    np.testing.assert_allclose(row("r_elbow"), [0, 0, -d.upper_arm_length])
    np.testing.assert_allclose(row("l_wrist"), [0, 0, -d.forearm_length])
    np.testing.assert_allclose(row("r_knee"), [0, 0, -d.thigh_length])
    np.testing.assert_allclose(row("l_ankle"), [0, 0, -d.shank_length])
    np.testing.assert_allclose(row("r_hip"), [0, -d.hip_width / 2, 0])
    np.testing.assert_allclose(row("spine"), [0, 0, d.lumbar_height])
    np.testing.assert_allclose(row("neck"), [0, 0, d.torso_length - d.lumbar_height])
    np.testing.assert_allclose(
        row("l_shoulder"),
        [0, d.shoulder_width / 2, d.torso_length - d.shoulder_drop - d.lumbar_height])


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_save_load_round_trip(tmp_path, suffix):
    d = BodyDimensions.from_height(1.62)
    path = tmp_path / f"body{suffix}"
    save_dimensions(path, d)
    assert load_dimensions(path) == d
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temp file left


def test_missing_fields_follow_the_files_height(tmp_path):
    path = tmp_path / "body.toml"
    path.write_text("height = 1.9\nforearm_length = 0.3\n")
    d = load_dimensions(path)
    ref = BodyDimensions.from_height(1.9)
    assert d.forearm_length == 0.3
    assert d.thigh_length == pytest.approx(ref.thigh_length)


@pytest.mark.parametrize("text, field, problem", [
    ("height = 1.8\ntail_length = 0.5\n", "tail_length", "unknown field"),
    ("height = nan\n", "height", "nan"),
    ("thigh_length = -0.4\n", "thigh_length", "-0.4"),
    ("thigh_length = 0\n", "thigh_length", "0.0"),
    ('thigh_length = "long"\n', "thigh_length", "not a number"),
    ("thigh_length = true\n", "thigh_length", "not a number"),
    ("lumbar_height = 0.6\n", "lumbar_height", "less than torso_length"),
])
def test_bad_toml_values_name_file_and_field(tmp_path, text, field, problem):
    path = tmp_path / "body.toml"
    path.write_text(text)
    with pytest.raises(BodyModelError, match=problem) as err:
        load_dimensions(path)
    assert err.value.source == str(path) and err.value.field == field
    assert str(err.value).startswith(f"{path}: {field}: ")


def test_bad_json_nan_and_syntax(tmp_path):
    path = tmp_path / "body.json"
    path.write_text(json.dumps({**asdict(BodyDimensions()), "shank_length": math.nan}))
    with pytest.raises(BodyModelError, match="shank_length"):
        load_dimensions(path)
    path.write_text("{height: 1.7")
    with pytest.raises(BodyModelError, match="not valid JSON"):
        load_dimensions(path)
    path.write_text("[1.7]")
    with pytest.raises(BodyModelError, match="top level"):
        load_dimensions(path)


def test_bad_toml_syntax_extension_and_missing_file(tmp_path):
    path = tmp_path / "body.toml"
    path.write_text("height = = 1\n")
    with pytest.raises(BodyModelError, match="not valid TOML"):
        load_dimensions(path)
    with pytest.raises(BodyModelError, match="extension"):
        load_dimensions(tmp_path / "body.yaml")
    with pytest.raises(BodyModelError, match="extension"):
        save_dimensions(tmp_path / "body.txt", BodyDimensions())
    with pytest.raises(BodyModelError, match="cannot be read"):
        load_dimensions(tmp_path / "missing.toml")


def test_constructor_rejects_non_positive_and_nan():
    with pytest.raises(BodyModelError, match="BodyDimensions: hip_width"):
        BodyDimensions(hip_width=0.0)
    with pytest.raises(BodyModelError, match="forearm_radius"):
        BodyDimensions(forearm_radius=float("nan"))
    with pytest.raises(BodyModelError, match="height"):
        BodyDimensions.from_height(-1.0)
