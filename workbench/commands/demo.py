"""``fieldtrack demo``: build the demo recording (first run), track it and open the workbench.

The recording is synthesised on first use and cached (see :mod:`workbench.demo_recording`);
its track is kept next to it (``<recording>-track-<key>``, the key a hash of the tracker's
default config and version: :func:`~workbench.demo_recording.demo_track_path`). The first run tracks in the background
while the workbench is already being served, and saves the track when done; later runs show
the saved track at once. ``--no-serve`` only builds and summarises the recording.
"""

from __future__ import annotations

import argparse
import time

from tracker_core.recording import format_inspect, load_recording
from workbench.commands.serve import add_server_arguments, check_port
from workbench.demo_recording import demo_track_path, ensure_demo_recording


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="build, track and show the demo recording in the workbench",
                       description=__doc__)
    add_server_arguments(p)
    p.add_argument("--no-serve", action="store_true",
                   help="only build (first run) and summarise the demo recording")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    check_port(args.port)
    t0 = time.perf_counter()
    path, built = ensure_demo_recording()
    took = time.perf_counter() - t0
    print(f"demo recording: {path}" + (f" (built in {took:.1f} s)" if built else " (cached)"))
    recording = load_recording(path)
    print(format_inspect(recording))
    if args.no_serve:
        return 0
    from workbench.app import WorkbenchServer, has_track  # viser only when serving

    track_dir = demo_track_path(path)
    tracked = has_track(track_dir)
    app = WorkbenchServer(recording, track_dir=track_dir, host=args.host, port=args.port)
    if tracked:
        print(f"track: {track_dir} (cached)")
    else:
        app.track_recording(save_to=track_dir)
        print(f"tracking in the background; the track will be saved to {track_dir}")
    print(f"fieldtrack workbench: {app.url}  (Ctrl-C to stop)", flush=True)
    app.serve_forever()
    return 0
