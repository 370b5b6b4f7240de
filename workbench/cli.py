"""The ``fieldtrack`` command: one console entry point with subcommands.

Each subcommand lives in ``workbench/commands/<name>.py`` and provides ``add_parser(subparsers)``
and ``run(args) -> int``. Errors that fieldtrack raises on purpose (:class:`FieldtrackError`)
are printed as one line and exit with status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from tracker_core.errors import FieldtrackError
from workbench.commands import bench, demo, inspect, serve, synth, track

_COMMANDS = (synth, inspect, track, serve, demo, bench)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fieldtrack",
        description="Model-based 3D human motion tracking from several calibrated cameras.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in _COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    try:
        return int(args.run(args) or 0)
    except FieldtrackError as exc:
        print(f"fieldtrack {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"fieldtrack {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
