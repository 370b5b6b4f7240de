"""The speed benchmark's machinery on one tiny case: the table's structure, no timings."""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _speed():
    if "speed_bench" in sys.modules:
        return sys.modules["speed_bench"]
    spec = importlib.util.spec_from_file_location("speed_bench", REPO / "benchmarks" / "speed.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["speed_bench"] = module  # dataclasses resolve their module by name
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_one_tiny_case_gives_a_complete_row_and_table(tmp_path, monkeypatch):
    monkeypatch.setenv("FIELDTRACK_CACHE", str(tmp_path / "cache"))
    speed = _speed()
    case = speed.SpeedCase(n_cameras=1, n_persons=1, width=320, height=240, backend="edt")
    rows = speed.run_speed_benchmark(True, cases=[case], n_frames=5)
    assert len(rows) == 1
    row = rows[0]
    assert row.case == case and row.note == ""
    assert row.n_frames == 5 - speed.WARMUP_FRAMES
    assert set(row.frame_ms) == {*speed.FRAME_STAGES, "fit", "total", "cpu"}
    assert set(row.iteration_ms) == set(speed.FIT_STAGES)
    for v in (*row.frame_ms.values(), *row.iteration_ms.values(), row.floor_ms, row.floor_cpu_ms, row.fps):
        assert math.isfinite(v) and v >= 0
    assert row.iterations >= 1
    assert row.fps == pytest.approx(1e3 / row.frame_ms["total"])
    table = speed.format_speed_table(rows).splitlines()
    assert table[0].split() == [h for cell in speed.HEADER for h in cell.split()]
    assert set(table[1].replace(" ", "")) == {"-"}
    cells = table[2].split()
    assert cells[:4] == ["1", "1", "320x240", "edt"]
    assert len(cells) == len(speed.HEADER)


@pytest.mark.slow
def test_rounds_time_every_case_again_and_take_medians(tmp_path, monkeypatch):
    monkeypatch.setenv("FIELDTRACK_CACHE", str(tmp_path / "cache"))
    speed = _speed()
    case = speed.SpeedCase(n_cameras=1, n_persons=1, width=320, height=240, backend="edt")
    rows = speed.run_speed_benchmark(True, cases=[case], n_frames=5, rounds=2)
    assert len(rows) == 1 and rows[0].n_frames == 2 * (5 - speed.WARMUP_FRAMES)
    assert all(math.isfinite(v) and v >= 0 for v in rows[0].frame_ms.values())


def test_median_row_takes_every_figure_over_the_rounds():
    speed = _speed()
    case = speed.SpeedCase(2, 1, 640, 480)

    def row(total, fit, it, floor):
        return speed.SpeedRow(case, 10, {"total": total, "fit": fit, "cpu": total},
                              {"update": it}, it, 1e3 / total, floor, floor_cpu_ms=floor)

    med = speed.median_row([row(100.0, 50.0, 9.0, 20.0), row(400.0, 300.0, 11.0, 80.0),
                            row(120.0, 60.0, 10.0, 22.0)])
    assert med.frame_ms == {"total": 120.0, "fit": 60.0, "cpu": 120.0}
    assert med.iteration_ms == {"update": 10.0} and med.iterations == 10.0
    assert med.fps == pytest.approx(1e3 / 120.0) and med.floor_cpu_ms == 22.0
    assert med.n_frames == 30


def test_case_lists_cover_the_grid():
    speed = _speed()
    full = speed.full_cases()
    assert {(c.n_cameras, c.n_persons, c.width) for c in full} == {
        (c, p, w) for c in (1, 2, 4, 8) for p in (1, 2, 4) for w in (320, 640, 1280)}
    assert {c.backend for c in full} == {"fmm", "coarse_to_fine", "edt"}
    quick = speed.quick_cases()
    assert set(quick) <= set(full) and len(quick) < len(full) / 4
    assert len(set(full)) == len(full)


def test_a_row_that_did_not_run_shows_its_note():
    speed = _speed()
    row = speed.SpeedRow(speed.SpeedCase(2, 4, 640, 480), note="skipped: why")
    assert "skipped: why" in speed.format_speed_table([row])


def test_bench_speed_parser_builds_the_single_threaded_command():
    from workbench.commands.bench_speed import SINGLE_THREAD_ENV, add_speed_parser, speed_command

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="bench")
    add_speed_parser(sub)
    args = parser.parse_args(["speed", "--quick", "--frames", "12"])
    cmd = speed_command(args)
    assert cmd[1].endswith("benchmarks/speed.py")
    assert cmd[2:] == ["--quick", "--frames", "12"]
    assert speed_command(parser.parse_args(["speed", "--rounds", "1"]))[2:] == ["--rounds", "1"]
    assert set(SINGLE_THREAD_ENV.values()) == {"1"}


@pytest.mark.slow
def test_field_comparison_reports_every_backend(tmp_path, monkeypatch):
    monkeypatch.setenv("FIELDTRACK_CACHE", str(tmp_path / "cache"))
    speed = _speed()
    row = speed.run_field_comparison(320, 240, n_frames=5, frames=2, cameras=1)
    assert set(row.ms) == {"fmm", "coarse_to_fine", "edt"} and row.n_fields >= 1
    assert 0 <= row.band_mean_px <= row.band_max_px
    text = speed.format_field_table([row])
    assert "320x240" in text and "coarse_to_fine" in text
