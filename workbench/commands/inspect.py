"""``fieldtrack inspect RECORDING``: print the cameras, frame counts, fps and persons."""

from __future__ import annotations

import argparse
from pathlib import Path

from tracker_core.recording import format_inspect, load_recording


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("inspect", help="describe a recording folder", description=__doc__)
    p.add_argument("recording", type=Path, help="recording folder (Pose2Sim trial layout)")
    p.add_argument("--trim", action="store_true",
                   help="accept cameras with different frame counts, using the shortest")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    print(format_inspect(load_recording(args.recording, trim=args.trim)))
    return 0
