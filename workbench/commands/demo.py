"""``fieldtrack demo``: build the demo recording if it is missing and summarise it."""

from __future__ import annotations

import argparse
import time

from tracker_core.recording import format_inspect, load_recording
from workbench.demo_recording import ensure_demo_recording


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="build (first run) and summarise the demo recording", description=__doc__)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    path, built = ensure_demo_recording()
    took = time.perf_counter() - t0
    print(f"demo recording: {path}" + (f" (built in {took:.1f} s)" if built else " (cached)"))
    print(format_inspect(load_recording(path)))
    return 0
