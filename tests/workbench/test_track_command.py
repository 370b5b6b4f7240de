"""``fieldtrack track``: end to end on a tiny recording, and its argument errors."""

from __future__ import annotations

import argparse
import csv
import json

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.errors import InputError
from tracker_core.io import read_trc
from tracker_core.synth.writer import load_ground_truth_poses
from workbench.cli import build_parser
from workbench.commands import bench, track


@pytest.fixture(scope="module")
def recording(two_view_walk):
    return two_view_walk(6)


def run(*argv: str) -> int:
    """The command through fieldtrack's own parser, errors raised rather than reported."""
    args = build_parser().parse_args(list(argv))
    return args.run(args)


def test_track_writes_all_three_files(recording, tmp_path, capsys):
    out = tmp_path / "out"
    assert run("track", str(recording), "--out", str(out), "--frames", "1:5", "--no-progress") == 0
    said = capsys.readouterr()
    assert "tracked 4 frames" in said.out and "initialised 1 person(s) automatically" in said.err
    trc = read_trc(out / "joints.trc")
    assert trc.positions_in_world.shape == (4, 15, 3)
    np.testing.assert_array_equal(trc.frame_numbers, [2, 3, 4, 5])
    assert np.isfinite(trc.positions_in_world).all()
    doc = json.loads((out / "poses.json").read_text())
    assert [f["frame"] for f in doc["frames"]] == [1, 2, 3, 4]
    with (out / "diagnostics.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and rows[0]["n_cameras"] == "2"
    assert float(rows[0]["secs_init"]) > 0 and float(rows[1]["secs_init"]) == 0
    assert (out / "tracker.toml").is_file()


def test_track_from_an_init_file_with_a_config(recording, tmp_path):
    truth = load_ground_truth_poses(recording / "ground_truth" / "poses.json")
    init = tmp_path / "pose.json"
    init.write_text(json.dumps({"persons": [truth[0][0].to_dict(SK)]}), encoding="utf-8")
    config = tmp_path / "tracker.toml"
    config.write_text("[fit]\nmax_iterations = 5\n[body]\ngirth_rounds = 0\n", encoding="utf-8")
    out = tmp_path / "out"
    assert run("track", str(recording), "--out", str(out), "--init", str(init), "--config",
               str(config), "--frames", ":3", "--persons", "1", "--no-progress") == 0
    trc = read_trc(out / "joints.trc")
    assert trc.positions_in_world.shape == (3, 15, 3)
    with (out / "diagnostics.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    # The fit's own steps obey the config; a limb search or a re-initialisation (named in the
    # row's event) adds its refinement's steps on top.
    plain = [r for r in rows if not r["event"] and r["reinitialised"] == "0"]
    assert plain and all(int(r["iterations"]) <= 5 for r in plain)


def test_bad_arguments_are_clear_errors(recording, tmp_path):
    with pytest.raises(SystemExit):
        run("track", str(recording), "--out", str(tmp_path), "--frames", "5:2")
    with pytest.raises(InputError, match="--frames"):
        run("track", str(recording), "--out", str(tmp_path), "--frames", "2:99", "--no-progress")
    bad = tmp_path / "bad.toml"
    bad.write_text("[fit]\nmax_iterationz = 5\n", encoding="utf-8")
    with pytest.raises(InputError, match="fit.max_iterationz: unknown key"):
        run("track", str(recording), "--out", str(tmp_path), "--config", str(bad))


def test_parse_frames():
    assert track.parse_frames("3:10") == (3, 10)
    assert track.parse_frames(":10") == (None, 10)
    assert track.parse_frames("4:") == (4, None)
    for text in ("10", "a:b", "5:5", "-1:3"):
        with pytest.raises(argparse.ArgumentTypeError):
            track.parse_frames(text)


def test_bench_table_marks_targets():
    rows = [bench.CaseResult("walk", 4, 30, 25.0, 40.0, 0, 0, 3.0, 30.0, True),
            bench.CaseResult("walk", 2, 30, 50.0, 90.0, 2, 1, 2.0, 45.0, False),
            bench.CaseResult("walk", 1, 30, 80.0, 150.0, 9, 0, 1.0, None, False),
            bench.CaseResult("cmu-walk", 0, 0, float("nan"), float("nan"), 0, 0, 0.0, None, False,
                             note="skipped: no file")]
    table = bench.format_table(rows).splitlines()
    assert table[2].split()[-2] == "ok"
    assert "MISSED" in table[3] and "reported" in table[4] and table[5].split()[-2] == "[1]"
    assert table[6] == "[1] cmu-walk, 0 camera(s): skipped: no file"
    assert bench.target_mm(bench.MOTIONS[0], 4) == (30.0, True)
    assert bench.target_mm(bench.MOTIONS[-1], 4) == (40.0, False)
    assert bench.target_mm(bench.MOTIONS[0], 1) == (None, False)


def test_bench_variants_report_the_median_and_every_variant():
    walk = bench.MOTIONS[0]
    assert walk.with_variant(0).clip_name == "bench-walk" and walk.with_variant(0).clip_seed == walk.seed
    assert walk.with_variant(2).clip_name == "bench-walk-v2" and walk.with_variant(2).clip_seed == walk.seed + 2000
    rows = [bench.CaseResult("walk", 4, 150, mean, 2 * mean, lost, 0, 1.0, 30.0, True, variant=k)
            for k, (mean, lost) in enumerate([(40.0, 3), (20.0, 0), (25.0, 0)])]
    rows += [bench.CaseResult("sit", 4, 150, mean, 1.5 * mean, 0, 0, 1.0, 30.0, True, variant=k)
             for k, mean in enumerate([20.0, 28.0, 10.0])]
    table = bench.format_variant_table(rows).splitlines()
    walk_row, sit_row = table[2].split(), table[3].split()
    # median of 40, 20, 25 is 25 mm (under 30) but 3 frames were lost: missed
    assert walk_row[:4] == ["walk", "4", "3", "25.0"] and walk_row[4] == "50.0" and walk_row[5] == "3"
    assert "MISSED" in walk_row and walk_row[-3:] == ["40", "20", "25"]
    assert sit_row[:4] == ["sit", "4", "3", "20.0"] and "ok" in sit_row and sit_row[-3:] == ["20", "28", "10"]
