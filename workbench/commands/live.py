"""``--live [SRC ...]``: ``fieldtrack track`` and ``fieldtrack serve`` on live sources.

::

    fieldtrack track RECORDING --live [SRC ...] --out OUT [--seconds S] [--source-fps R]
    fieldtrack serve RECORDING --live [SRC ...] [--keep N] [--seconds S] [--source-fps R]
                     [--config tracker.toml] [--init POSE.json] [--persons N]

The calibration and the background plates come from RECORDING (the folder ``fieldtrack
track`` reads); its videos are not read. The images come from the SOURCES instead, one per
calibrated camera in rig order (``fieldtrack inspect`` lists it): camera indices (``0``),
RTSP/HTTP URLs, or video files played at their own frame rate (or ``--source-fps``). With
``--live`` and no SOURCES, the recording's own ``videos/`` are played as live sources.
Write the sources after RECORDING (``--live`` takes every word up to the next option).

The tracker initialises on the first frame (automatically, or from ``--init POSE.json``),
then tracks the newest frame of every source each time it is ready; frames that arrived
meanwhile are dropped and counted (:mod:`tracker_core.live.track`). It stops at the end of
a file, after ``--seconds``, or on Ctrl-C (``track`` then writes what it tracked and exits
with 130). ``track`` writes the offline files, their frame numbers being the live indices of
the tracked frames, and ``diagnostics.csv`` has the dropped frames and the source frame of
every row too; it prints the frames tracked and dropped, the tracking rate and the sources'.
``serve`` shows the frames as they are tracked and keeps the last ``--keep`` scrubbable
(:mod:`workbench.app.live`).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import cv2

from tracker_core.body import DEFAULT_SKELETON
from tracker_core.errors import InputError
from tracker_core.live import (
    LiveFrames,
    LiveTracker,
    live_observer,
    load_live_setup,
    open_capture,
    recording_videos,
    write_live_outputs,
)
from tracker_core.tracking import TrackerConfig, load_tracker_config, poses_from_file

__all__ = ["add_live_arguments", "run_live"]

log = logging.getLogger(__name__)

DEFAULT_KEEP = 600  # the same as workbench.app.live.DEFAULT_KEEP (not imported: viser)


def add_live_arguments(parser: argparse.ArgumentParser, *, serve: bool = False) -> None:
    """``--live``, ``--seconds``, ``--source-fps`` (and ``--keep`` for ``serve``)."""
    g = parser.add_argument_group(
        "live", "track as frames arrive: RECORDING gives the calibration and background plates, "
                "the SOURCES the images (write them after RECORDING)")
    g.add_argument("--live", nargs="*", default=None, metavar="SRC",
                   help="track live: one source per camera in rig order (camera index, URL or "
                        "video file); none: play the recording's videos in real time")
    g.add_argument("--seconds", type=float, default=None, metavar="S",
                   help="stop live tracking after S seconds (default: when a source ends)")
    g.add_argument("--source-fps", type=float, default=None, metavar="R",
                   help="play video-file sources at R frames/s (default: each file's own rate)")
    if serve:  # track has these options of its own
        g.add_argument("--keep", type=int, default=DEFAULT_KEEP, metavar="N",
                       help="live frames kept scrubbable (default: %(default)s)")
        g.add_argument("--config", type=Path, default=None,
                       help="tracker TOML for live tracking (default: built-in defaults)")
        g.add_argument("--init", type=Path, default=None, metavar="POSE.json",
                       help="initial pose per person (default: found automatically)")
        g.add_argument("--persons", type=int, default=None, metavar="N",
                       help="people to track (default: the recording's, or the --init file's)")
    parser.set_defaults(live_command="serve" if serve else "track")


def _check(args: argparse.Namespace) -> None:
    if args.seconds is not None and not args.seconds > 0:
        raise InputError("--seconds", None, f"{args.seconds:g}", "a duration > 0 s")
    if args.source_fps is not None and not args.source_fps > 0:
        raise InputError("--source-fps", None, f"{args.source_fps:g}", "a frame rate > 0")
    if getattr(args, "frames", (None, None)) != (None, None):
        raise InputError("--frames", None, "given with --live",
                         "no --frames: live tracking takes the frames as they come (--seconds stops it)")
    if getattr(args, "rrd", None):
        raise InputError("--rrd", None, "given with --live", "no --rrd: not written live yet")


def _sources(args: argparse.Namespace, setup) -> list:
    specs = list(args.live) if args.live else recording_videos(setup)
    if len(specs) != len(setup.rig):
        raise InputError("--live", None,
                         f"{len(specs)} source(s) for the {len(setup.rig)} calibrated cameras "
                         f"({', '.join(setup.rig.names)})",
                         "one source per camera, in that order")
    for spec in specs:  # a mistyped file now, not once the server runs
        text = str(spec)
        if not text.isdigit() and "://" not in text and not Path(text).is_file():
            raise InputError("--live", text, "no such file",
                             "an existing video file, a camera index or an URL")
    return specs


def run_live(args: argparse.Namespace) -> int:
    """Run ``track --live`` or ``serve --live`` (module docstring); the exit status."""
    _check(args)
    if args.live_command == "serve":
        return _serve(args)
    return _track(args)


def _prepare(args: argparse.Namespace):
    """Config, setup, sources, observer, init poses and persons of ``track``/``serve --live``."""
    config = load_tracker_config(args.config) if args.config is not None else TrackerConfig()
    if args.persons is not None and args.persons < 1:
        raise InputError("--persons", None, f"{args.persons}", "at least 1")
    setup = load_live_setup(args.recording)
    specs = _sources(args, setup)
    observer = live_observer(setup.rig, setup.plates, config)
    init_poses = poses_from_file(args.init, DEFAULT_SKELETON, args.persons) if args.init else None
    n_persons = args.persons or (len(init_poses) if init_poses is not None else setup.persons)
    return config, setup, specs, observer, init_poses, n_persons


def scene_fps(source_fps: float | None, specs: list, setup) -> float | None:
    """The rate of the sources' scene time when ``--source-fps`` paces video files: the
    first file's own rate (else ``recording.toml``'s); None otherwise (the sources' pace)."""
    first = str(specs[0])
    if source_fps is None or first.isdigit() or "://" in first:
        return None
    cap = open_capture(first)
    try:
        native = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    finally:
        cap.release()
    return native if native > 0 else setup.fps


def _track(args: argparse.Namespace) -> int:
    config, setup, specs, observer, init_poses, n_persons = _prepare(args)
    show = sys.stderr.isatty() if args.progress is None else args.progress
    results = []
    interrupted = False
    bar = None
    with LiveFrames(specs, names=setup.rig.names, fps=args.source_fps) as frames:
        tracker = LiveTracker(frames, observer, config, n_persons=n_persons, init_poses=init_poses,
                              source_fps=scene_fps(args.source_fps, specs, setup),
                              max_seconds=args.seconds)
        if show:
            from tqdm import tqdm

            bar = tqdm(unit="frame", desc="tracking live", file=sys.stderr)
        try:
            for live in tracker:
                results.append(live.light())
                if live.index == 0 and tracker.init is not None:
                    print(f"initialised {n_persons} person(s) automatically "
                          f"({', '.join(tracker.init.postures)}) in {tracker.init_seconds:.1f} s, "
                          f"residual {tracker.init.residual_px:.2f} px", file=sys.stderr)
                if bar is not None:
                    bar.set_postfix(residual=f"{live.result.residual_px:.2f}px",
                                    dropped=sum(frames.dropped), refresh=False)
                    bar.update(1)
                if live.result.reinitialised or live.result.event:
                    log.info("live frame %d: %s", live.index, live.result.event)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.close()
    summary = tracker.summary()   # once the readers have stopped: final counts
    if not results:
        why = "interrupted" if interrupted else "the sources ended"
        print(f"fieldtrack track --live: {why} before anybody was tracked, nothing written "
              f"({summary.skipped} frame(s) without everybody in view)", file=sys.stderr)
        return 130 if interrupted else 1
    paths = write_live_outputs(args.out, skeleton=DEFAULT_SKELETON, dims=[b.dims for b in tracker.bodies],
                               results=results, source_fps=tracker.source_fps, camera_names=setup.rig.names,
                               config=config)
    n_reinit = sum(r.result.reinitialised for r in results)
    print(f"{setup.name} live: {summary.format()}, {n_reinit} re-initialisation(s)")
    for path in (*paths.trc, paths.poses, paths.diagnostics):
        print(f"  wrote {path}")
    if interrupted:
        print("fieldtrack track --live: interrupted, wrote the frames tracked so far", file=sys.stderr)
        return 130
    return 0


def _serve(args: argparse.Namespace) -> int:
    from workbench.app import WorkbenchServer, has_track  # viser is imported only when serving
    from workbench.app.live import LiveFeed, LiveRecording
    from workbench.commands.serve import check_port

    check_port(args.port)
    if args.track is not None and Path(args.track).exists() and not Path(args.track).is_dir():
        raise InputError(args.track, None, "is not a folder", "a track folder (or a new path)")
    if args.track is not None and has_track(args.track):
        raise InputError(args.track, None, "holds a track already",
                         "a new folder with --live (where \"Save track\" writes the live frames)")
    config, setup, specs, observer, init_poses, n_persons = _prepare(args)
    recording = LiveRecording(setup, keep=args.keep, persons=n_persons)
    app = WorkbenchServer(recording, track_dir=args.track, host=args.host, port=args.port, config=config)
    feed = LiveFeed(app, recording, lambda: LiveFrames(specs, names=setup.rig.names, fps=args.source_fps),
                    observer, config, n_persons=n_persons, init_poses=init_poses,
                    source_fps=scene_fps(args.source_fps, specs, setup), max_seconds=args.seconds)
    print(f"fieldtrack workbench on {recording.name}: {app.url}  (Ctrl-C to stop)", flush=True)
    app.start()
    feed.start()
    app.serve_forever()
    if feed.summary is not None:
        print(f"{setup.name} live: {feed.summary.format()}")
    return 0
