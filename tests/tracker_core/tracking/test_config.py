"""TrackerConfig: TOML round trip, and errors that name the file and the dotted key."""

from __future__ import annotations

from dataclasses import replace

import pytest

from tracker_core.errors import InputError
from tracker_core.field import FieldConfig
from tracker_core.fitting import FitConfig, GroupGains
from tracker_core.tracking import (
    ClutterConfig,
    DivergenceConfig,
    ObserveConfig,
    TrackerConfig,
    load_tracker_config,
    save_tracker_config,
    tracker_config_from_dict,
    tracker_config_to_dict,
)


def changed_config() -> TrackerConfig:
    """Defaults changed in every kind of field: nested, tuple, bool, int, float, str."""
    base = TrackerConfig()
    return replace(
        base,
        field=FieldConfig(backend="edt"),
        fit=replace(base.fit, gains=replace(GroupGains(), knee=0.25), update="levenberg_marquardt",
                    active_groups=("root_translation", "hip", "knee")),
        observe=ObserveConfig(cameras=("cam02", "cam01"), skin=False),
        divergence=DivergenceConfig(residual_jump_factor=4.5, window_frames=9),
    )


def test_defaults_round_trip_through_a_dict():
    config = TrackerConfig()
    assert tracker_config_from_dict(tracker_config_to_dict(config)) == config


def test_changed_config_round_trips_through_a_toml_file(tmp_path):
    config = changed_config()
    path = tmp_path / "tracker.toml"
    save_tracker_config(path, config)
    loaded = load_tracker_config(path)
    assert loaded == config
    assert loaded.fit.gains.knee == 0.25
    assert loaded.observe.cameras == ("cam02", "cam01")  # a tuple again, order kept


def test_missing_keys_keep_their_defaults(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text("[fit.gains]\nhip = 0.1\n[divergence]\nfloor_z_m = -0.2\n", encoding="utf-8")
    config = load_tracker_config(path)
    assert config.fit.gains.hip == 0.1
    assert config.fit.gains.knee == GroupGains().knee
    assert config.fit.max_iterations == FitConfig().max_iterations
    assert config.divergence.floor_z_m == -0.2


def test_an_int_is_accepted_where_a_float_is_expected(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text("[divergence]\nresidual_jump_factor = 5\n", encoding="utf-8")
    value = load_tracker_config(path).divergence.residual_jump_factor
    assert value == 5.0 and isinstance(value, float)


@pytest.mark.parametrize("text, key, problem", [
    ("[fit.gains]\nkneee = 0.5\n", "fit.gains.kneee", "unknown key"),
    ("[fitt]\nupdate = 'paper'\n", "fitt", "unknown key"),
    ("[observe]\nskin = 'yes'\n", "observe.skin", "wrong type"),
    ("[fit]\nmax_iterations = 2.5\n", "fit.max_iterations", "wrong type"),
    ("[skin]\ncr_range = [1.0, 2.0, 3.0]\n", "skin.cr_range", "3 values"),
    ("[observe]\ncameras = ['cam01', 2]\n", "observe.cameras[1]", "wrong type"),
    ("fit = 3\n", "fit", "wrong type"),
])
def test_errors_name_the_file_and_the_dotted_key(tmp_path, text, key, problem):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as err:
        load_tracker_config(path)
    message = str(err.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert problem in message


def test_a_value_a_sub_config_rejects_names_the_dotted_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[field]\nbackend = 'magic'\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"bad\.toml: field\.backend: got 'magic'"):
        load_tracker_config(path)


def test_unreadable_and_invalid_files_are_clear_errors(tmp_path):
    with pytest.raises(InputError, match="cannot be read"):
        load_tracker_config(tmp_path / "absent.toml")
    bad = tmp_path / "x.toml"
    bad.write_text("[fit\n", encoding="utf-8")
    with pytest.raises(InputError, match="not valid TOML"):
        load_tracker_config(bad)


@pytest.mark.parametrize("make", [
    lambda: ObserveConfig(background="plates"),
    lambda: ObserveConfig(plateless="mog"),
    lambda: DivergenceConfig(residual_jump_factor=1.0),
    lambda: DivergenceConfig(window_frames=0),
    lambda: DivergenceConfig(redetect_factor=0.9),
    lambda: DivergenceConfig(redetect_gain=0.0),
    lambda: DivergenceConfig(redetect_every_frames=0),
    lambda: ClutterConfig(min_mode_fraction=0.0),
    lambda: ClutterConfig(mode_width_levels=0.0),
    lambda: ClutterConfig(unsure_margin_px=-1),
])
def test_pipeline_configs_validate_their_values(make):
    with pytest.raises(InputError):
        make()
