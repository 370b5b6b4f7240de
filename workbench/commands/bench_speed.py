"""``fieldtrack bench speed``: milliseconds per stage and frames per second on one core.

Runs ``benchmarks/speed.py`` (the logic; see its docstring for what each column means) in a
subprocess with ``OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1`` set before
numpy is imported, and ``cv2.setNumThreads(1)``. ``--quick`` runs a representative subset
(about 6 minutes with the default 3 rounds); without it, the full grid (1/2/4/8 cameras x
1/2/4 persons x 320x240 / 640x480 / 1280x960, every distance-field backend; about 30 min
with one round, ``--rounds 1``, once the synthetic recordings are cached under
``~/.cache/fieldtrack``). ``--rounds K`` times every case K times, interleaved, and reports
medians.

Hooked into ``fieldtrack bench`` by ``add_speed_parser(bench_sub)`` in
``workbench/commands/bench.py``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from tracker_core.errors import InputError

REPO = Path(__file__).resolve().parents[2]
SPEED_SCRIPT = REPO / "benchmarks" / "speed.py"
SINGLE_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

__all__ = ["add_speed_parser", "run_speed", "speed_command"]


def speed_command(args: argparse.Namespace) -> list[str]:
    """The subprocess command line for ``args``."""
    cmd = [sys.executable, str(SPEED_SCRIPT)]
    if args.quick:
        cmd.append("--quick")
    if args.frames is not None:
        cmd += ["--frames", str(args.frames)]
    if args.track_frames is not None:
        cmd += ["--track-frames", str(args.track_frames)]
    if args.rounds is not None:
        cmd += ["--rounds", str(args.rounds)]
    if args.out is not None:
        cmd += ["--out", str(args.out)]
    return cmd


def run_speed(args: argparse.Namespace) -> int:
    """Run the speed benchmark single-threaded in a subprocess; its exit code."""
    import os

    if not SPEED_SCRIPT.is_file():
        raise InputError(str(SPEED_SCRIPT), None, "not found",
                         "a source checkout of fieldtrack (benchmarks/ is not installed)")
    env = {**os.environ, **SINGLE_THREAD_ENV}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.call(speed_command(args), env=env, cwd=str(REPO))


def add_speed_parser(bench_subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``speed`` to the ``fieldtrack bench`` subcommands."""
    p = bench_subparsers.add_parser("speed", help="ms per stage and fps on one core",
                                    description=__doc__,
                                    formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="a representative subset (a few minutes)")
    p.add_argument("--frames", type=int, default=None,
                   help="frames per synthetic recording (default 30)")
    p.add_argument("--track-frames", type=int, default=None,
                   help="frames tracked per case (default 30 quick, 16 full)")
    p.add_argument("--rounds", type=int, default=None,
                   help="time every case this many times, interleaved, and report medians "
                        "(default 3)")
    p.add_argument("--out", type=Path, default=None, help="also write the table to this file")
    p.set_defaults(run=run_speed)
    return p
