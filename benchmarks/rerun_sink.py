"""Cost of the Rerun sink: tracking with and without it, and memory over a long run.

Run from the repository root::

    python -m benchmarks.rerun_sink RECORDING [--frames 300] [--rrd OUT.rrd] [--skip-plain]

1. Tracks ``--frames`` frames of RECORDING with :class:`RecordingTracker` and no sink
   (wall and CPU milliseconds per frame).
2. Tracks them again with a :class:`~workbench.rerun_sink.RerunSink` logging every frame
   with every fit iteration (what ``fieldtrack track --rrd`` does), sampling the process's
   RSS every 10 frames; prints the sink's own cost per frame, the slow-down, the RSS growth
   and the file size.

Until the tracker hands a sink its observations and fit records itself, this script gets
them by wrapping ``Observer.observe`` on the tracker's observer and the tracker module's
``fit_frame`` (with ``record=True``, which costs the fit nothing: it keeps the records it
makes anyway). CPU time counts every thread, Rerun's writer included; on a shared machine
it is the steadier of the two measures.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import psutil
import tomli_w

import tracker_core.tracking.tracker as tracker_module
from tracker_core.fitting import fit_frame
from tracker_core.recording import load_recording
from tracker_core.tracking import TrackerConfig, tracker_config_to_dict
from workbench.rerun_sink import RerunSink


def _track(recording, config, frames: int, rrd: Path | None) -> dict:
    """Track ``frames`` frames, with a sink writing ``rrd`` unless None; timings and RSS."""
    tracker = tracker_module.RecordingTracker(recording, config, start=0, stop=frames)
    seen: dict = {}
    sink = None
    original_fit = tracker_module.fit_frame
    if rrd is not None:
        observe = tracker.observer.observe

        def spy(i, images, **kw):
            seen["obs"], seen["images"] = observe(i, images, **kw), images
            return seen["obs"]

        def recording_fit(*a, **kw):
            seen["fit"] = fit_frame(*a, **{**kw, "record": True})
            return seen["fit"]

        tracker.observer.observe = spy
        tracker_module.fit_frame = recording_fit
        sink = RerunSink(rrd, recording.rig, tracker.skeleton,
                         tomli_w.dumps(tracker_config_to_dict(config)), bodies=tracker.bodies)
    proc = psutil.Process()
    out = {"rss": [], "sink_wall": 0.0, "sink_cpu": 0.0}
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        for k, result in enumerate(tracker):
            if sink is not None:
                t1, c1 = time.perf_counter(), time.process_time()
                fit = seen.pop("fit", None)
                sink.on_frame(result, seen.pop("obs"), seen.pop("images"),
                              records=fit.records if fit is not None else ())
                out["sink_wall"] += time.perf_counter() - t1
                out["sink_cpu"] += time.process_time() - c1
            if k % 10 == 0:
                out["rss"].append(proc.memory_info().rss / 2**20)
        if sink is not None:
            sink.close()
        out["wall"], out["cpu"] = time.perf_counter() - t0, time.process_time() - c0
    finally:
        tracker_module.fit_frame = original_fit
    out["rss"].append(proc.memory_info().rss / 2**20)
    for key in ("wall", "cpu", "sink_wall", "sink_cpu"):
        out[key] *= 1e3 / frames  # ms per frame
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--rrd", type=Path, default=Path("rerun_sink_bench.rrd"))
    parser.add_argument("--skip-plain", action="store_true", help="only the run with the sink")
    args = parser.parse_args()
    recording = load_recording(args.recording)
    frames = min(args.frames, recording.n_frames)
    config = TrackerConfig()
    cam = recording.rig[0]
    print(f"{recording.name}: {frames} frames, {len(recording.rig)} cameras {cam.width}x{cam.height}")
    plain = None
    if not args.skip_plain:
        plain = _track(recording, config, frames, None)
        print(f"without sink: {plain['wall']:.0f} ms/frame wall, {plain['cpu']:.0f} ms/frame CPU, "
              f"RSS {plain['rss'][0]:.0f} -> {plain['rss'][-1]:.0f} MiB")
    run = _track(recording, config, frames, args.rrd)
    print(f"with sink:    {run['wall']:.0f} ms/frame wall, {run['cpu']:.0f} ms/frame CPU; the sink "
          f"itself {run['sink_wall']:.1f} ms/frame wall, {run['sink_cpu']:.1f} ms/frame CPU")
    if plain is not None:
        print(f"slow-down:    x{run['wall'] / plain['wall']:.2f} wall, x{run['cpu'] / plain['cpu']:.2f} CPU")
    rss = run["rss"]
    print(f"RSS (MiB, every 10 frames): {' '.join(f'{r:.0f}' for r in rss)}")
    k = min(3, len(rss) - 1)
    print(f"RSS growth after frame {10 * k}: {rss[-1] - rss[k]:+.0f} MiB; max {max(rss):.0f} MiB")
    size = os.path.getsize(args.rrd) / 2**20
    print(f"{args.rrd}: {size:.1f} MiB ({size / frames * 1024:.0f} KiB/frame)")


if __name__ == "__main__":
    main()
