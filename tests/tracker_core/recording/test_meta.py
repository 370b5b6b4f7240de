"""recording.toml: defaults, known values, round trip, and one test per bad input."""

from __future__ import annotations

import pytest

from tracker_core.errors import RecordingError
from tracker_core.recording import RecordingMeta, load_meta, write_meta


def _meta_file(tmp_path, text):
    p = tmp_path / "recording.toml"
    p.write_text(text)
    return p


def test_defaults():
    m = RecordingMeta()
    assert (m.fps, m.up_axis, m.persons, m.name) == (None, "auto", 1, None)


def test_known_values(tmp_path):
    m = load_meta(_meta_file(tmp_path, 'name = "walk"\nfps = 50\nup_axis = "-z"\npersons = 2\n'))
    assert m == RecordingMeta(fps=50.0, up_axis="-z", persons=2, name="walk", source=m.source)
    assert isinstance(m.fps, float)
    assert m.source.endswith("recording.toml")


def test_empty_file_gives_defaults(tmp_path):
    m = load_meta(_meta_file(tmp_path, ""))
    assert (m.fps, m.up_axis, m.persons, m.name) == (None, "auto", 1, None)


def test_round_trip(tmp_path):
    m = RecordingMeta(fps=29.97, up_axis="y", persons=3, name="three")
    write_meta(tmp_path / "recording.toml", m)
    back = load_meta(tmp_path / "recording.toml")
    assert (back.fps, back.up_axis, back.persons, back.name) == (29.97, "y", 3, "three")


def test_round_trip_writes_only_non_defaults(tmp_path):
    write_meta(tmp_path / "recording.toml", RecordingMeta(fps=25.0))
    assert (tmp_path / "recording.toml").read_text().strip() == "fps = 25.0"


def test_unknown_key_names_file_and_key(tmp_path):
    with pytest.raises(RecordingError, match=r"recording\.toml: fsp: unknown key, expected one of fps, up_axis"):
        load_meta(_meta_file(tmp_path, "fsp = 50\n"))


@pytest.mark.parametrize(
    "text, field, problem",
    [
        ('fps = "50"', "fps", "str '50', expected a number"),
        ("fps = true", "fps", "bool True, expected a number"),
        ("fps = 0", "fps", "0, expected a positive number"),
        ("fps = -25.0", "fps", "-25.0, expected a positive"),
        ("fps = nan", "fps", "nan, expected a positive"),
        ("fps = inf", "fps", "inf, expected a positive"),
        ("persons = 1.5", "persons", "float 1.5, expected an integer"),
        ("persons = 0", "persons", "0, expected at least 1"),
        ('persons = "2"', "persons", "str '2', expected an integer"),
        ('up_axis = "x"', "up_axis", "'x', expected one of 'z', '-z', 'y', 'auto'"),
        ("up_axis = 3", "up_axis", "3, expected one of"),
        ('name = ""', "name", "'', expected a non-empty string"),
        ("name = 7", "name", "7, expected a non-empty string"),
    ],
)
def test_bad_value_names_file_field_and_expectation(tmp_path, text, field, problem):
    with pytest.raises(RecordingError, match=rf"recording\.toml: {field}: ") as info:
        load_meta(_meta_file(tmp_path, text + "\n"))
    assert problem in str(info.value)
    assert info.value.field == field


def test_invalid_toml(tmp_path):
    with pytest.raises(RecordingError, match=r"recording\.toml: invalid TOML"):
        load_meta(_meta_file(tmp_path, "fps = = 3\n"))


def test_missing_file(tmp_path):
    with pytest.raises(RecordingError, match=r"recording\.toml: file not found"):
        load_meta(tmp_path / "recording.toml")


def test_not_utf8(tmp_path):
    p = tmp_path / "recording.toml"
    p.write_bytes(b"name = '\xff\xfe'\n")
    with pytest.raises(RecordingError, match=r"recording\.toml: not UTF-8"):
        load_meta(p)


def test_constructor_validates_too():
    with pytest.raises(RecordingError, match=r"defaults: persons: -1, expected at least 1"):
        RecordingMeta(persons=-1)


def test_synth_table_is_kept_as_provenance(tmp_path):
    # Regression: a synthetic recording's [synth] table made loading fail with "unknown key".
    path = tmp_path / "recording.toml"
    path.write_text('fps = 30.0\n\n[synth]\nmotion = "walk"\nn_cameras = 2\n')
    meta = load_meta(path)
    assert meta.synth == {"motion": "walk", "n_cameras": 2}
    path.write_text('fps = 30.0\nsynth = 3\n')
    with pytest.raises(RecordingError, match=r"recording.toml: synth: int, expected a table"):
        load_meta(path)
