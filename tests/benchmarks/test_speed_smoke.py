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
    assert cmd[1].endswith("benchmarks/speed.py") and cmd[2:] == ["--quick", "--frames", "12"]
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
