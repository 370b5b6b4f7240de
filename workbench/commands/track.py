"""``fieldtrack track RECORDING --out OUT``: track the people of a recording, write TRC/JSON/CSV.

Writes ``OUT/joints.trc`` (``joints_P1.trc``... for several persons), ``OUT/poses.json``,
``OUT/diagnostics.csv`` and ``OUT/tracker.toml`` (see :mod:`tracker_core.tracking.outputs`);
with ``--rrd FILE`` also a Rerun recording of every tracker stage (:mod:`workbench.rerun_sink`).
Interrupted with Ctrl-C, it writes the frames tracked so far and exits with status 130.
With ``--live [SRC ...]`` it tracks live sources as their frames arrive
(:mod:`workbench.commands.live`).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from tracker_core.body import DEFAULT_SKELETON
from tracker_core.errors import InputError
from tracker_core.recording import load_recording
from tracker_core.tracking import (
    RecordingTracker,
    TrackerConfig,
    load_tracker_config,
    poses_from_file,
    write_outputs,
)
from workbench.commands.live import add_live_arguments, run_live

log = logging.getLogger(__name__)


def parse_frames(text: str) -> tuple[int | None, int | None]:
    """``"A:B"`` -> (A, B), 0-based, B exclusive; either side may be empty (``":100"``, ``"20:"``)."""
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"frames {text!r}: expected A:B, e.g. 0:150")
    try:
        a, b = (int(p) if p.strip() else None for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"frames {text!r}: expected integers A:B, e.g. 0:150") from None
    if (a is not None and a < 0) or (b is not None and b < 1) or (a is not None and b is not None and b <= a):
        raise argparse.ArgumentTypeError(f"frames {text!r}: expected 0 <= A < B")
    return a, b


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("track", help="track the people in a recording", description=__doc__)
    p.add_argument("recording", type=Path, help="recording folder (Pose2Sim trial layout)")
    p.add_argument("--out", type=Path, required=True, help="output folder (created if missing)")
    p.add_argument("--config", type=Path, default=None, help="tracker TOML (default: built-in defaults)")
    p.add_argument("--init", type=Path, default=None, metavar="POSE.json",
                   help="initial pose per person (default: found automatically)")
    p.add_argument("--frames", type=parse_frames, default=(None, None), metavar="A:B",
                   help="track frames A to B-1, 0-based (default: all)")
    p.add_argument("--persons", type=int, default=None, metavar="N",
                   help="people to track (default: the recording's, or the --init file's)")
    p.add_argument("--rrd", type=Path, default=None, metavar="FILE",
                   help="write a Rerun recording of every tracker stage")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="show a progress bar (default: when stderr is a terminal)")
    add_live_arguments(p)
    p.set_defaults(run=run)


def _rerun_sink(path: Path, recording, tracker: RecordingTracker, config: TrackerConfig):
    """A :class:`~workbench.rerun_sink.RerunSink` on ``path`` (``--rrd``), fed by ``tracker``'s
    per-frame hook with every frame's observation, images and fit iterations (after any hook
    already set)."""
    import tomli_w

    from tracker_core.tracking import tracker_config_to_dict
    from workbench.rerun_sink import RerunSink  # imports rerun: only with --rrd

    path.parent.mkdir(parents=True, exist_ok=True)
    sink = RerunSink(path, recording.rig, DEFAULT_SKELETON,
                     tomli_w.dumps(tracker_config_to_dict(config)), bodies=tracker.bodies)
    before = tracker.on_frame

    def hook(result, obs, images) -> None:
        if before is not None:
            before(result, obs, images)
        sink.on_frame(result, obs, images, records=result.records)

    tracker.on_frame = hook
    return sink


def run(args: argparse.Namespace) -> int:
    if args.live is not None:
        return run_live(args)
    config = load_tracker_config(args.config) if args.config is not None else TrackerConfig()
    if args.persons is not None and args.persons < 1:
        raise InputError("--persons", None, f"{args.persons}", "at least 1")
    recording = load_recording(args.recording)
    init_poses = poses_from_file(args.init, DEFAULT_SKELETON, args.persons) if args.init else None
    start, stop = args.frames
    t0 = time.perf_counter()
    tracker = RecordingTracker(recording, config, start=start or 0, stop=stop,
                               n_persons=args.persons, init_poses=init_poses)
    if tracker.init is not None:
        postures = ", ".join(tracker.init.postures)
        print(f"initialised {tracker.n_persons} person(s) automatically ({postures}) "
              f"in {tracker.init_seconds:.1f} s, residual {tracker.init.residual_px:.2f} px",
              file=sys.stderr)
    if tracker.start_note:
        print(tracker.start_note, file=sys.stderr)
    sink = _rerun_sink(args.rrd, recording, tracker, config) if args.rrd is not None else None
    show = sys.stderr.isatty() if args.progress is None else args.progress
    results = []
    interrupted = False
    iterator = iter(tracker)
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=len(tracker), unit="frame", desc="tracking", file=sys.stderr)
    try:
        for result in iterator:
            results.append(result)
            if bar is not None:
                bar.set_postfix(residual=f"{result.residual_px:.2f}px",
                                cams=len(result.cameras_used), refresh=False)
                bar.update(1)
            if result.reinitialised or result.event:
                log.info("frame %d: %s", result.frame, result.event)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if sink is not None:
            sink.close()
    if not results:
        print("fieldtrack track: interrupted before the first frame, nothing written", file=sys.stderr)
        return 130
    paths = write_outputs(args.out, skeleton=DEFAULT_SKELETON, dims=[b.dims for b in tracker.bodies],
                          results=results, fps=recording.fps, camera_names=recording.rig.names,
                          config=config)
    took = time.perf_counter() - t0
    n_reinit = sum(r.reinitialised for r in results)
    print(f"tracked {len(results)} frames of {recording.name} in {took:.1f} s "
          f"({len(results) / took:.1f} frames/s), {n_reinit} re-initialisation(s)")
    rrd = (sink.path,) if sink is not None else ()
    for path in (*paths.trc, paths.poses, paths.diagnostics, *rrd):
        print(f"  wrote {path}")
    if interrupted:
        print("fieldtrack track: interrupted, wrote the frames tracked so far", file=sys.stderr)
        return 130
    return 0
