"""``fieldtrack serve RECORDING``: the browser workbench on a recording.

Serves a viser workbench (3D scene, camera views with the silhouette, distance field, contours
and forces, playback, tracking controls, pose editing, export) on ``--host``/``--port`` and
prints its URL. ``--track OUT`` names a track folder: shown when it holds a track
(``fieldtrack track``'s ``poses.json``), and where "Save track" writes by default.
With ``--live [SRC ...]`` it shows live sources as they are tracked
(:mod:`workbench.commands.live`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tracker_core.errors import InputError
from tracker_core.recording import load_recording
from workbench.commands.live import add_live_arguments, run_live

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


def add_server_arguments(p: argparse.ArgumentParser) -> None:
    """``--host`` and ``--port`` (shared with ``fieldtrack demo``)."""
    p.add_argument("--host", default=DEFAULT_HOST,
                   help="address to listen on (default: %(default)s, this machine only; "
                        "0.0.0.0 for every interface)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help="port (default: %(default)s; the next free one if taken)")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="open the browser workbench on a recording", description=__doc__)
    p.add_argument("recording", type=Path, help="recording folder (Pose2Sim trial layout)")
    p.add_argument("--track", type=Path, default=None, metavar="OUT",
                   help="track folder to show (if it holds one) and to save to")
    p.add_argument("--trim", action="store_true",
                   help="accept cameras with different frame counts, using the shortest")
    add_server_arguments(p)
    add_live_arguments(p, serve=True)
    p.set_defaults(run=run)


def check_port(port: int) -> None:
    if not 0 <= port <= 65535:
        raise InputError("--port", None, f"{port}", "a port number in 0..65535")


def run(args: argparse.Namespace) -> int:
    if args.live is not None:
        return run_live(args)
    from workbench.app import WorkbenchServer  # viser is imported only when serving

    check_port(args.port)
    if args.track is not None and args.track.exists() and not args.track.is_dir():
        raise InputError(args.track, None, "is not a folder", "a track folder (or a new path)")
    recording = load_recording(args.recording, trim=args.trim)
    app = WorkbenchServer(recording, track_dir=args.track, host=args.host, port=args.port)
    print(f"fieldtrack workbench on {recording.name}: {app.url}  (Ctrl-C to stop)", flush=True)
    app.serve_forever()
    return 0
