#!/usr/bin/env python3
"""How long the workbench takes to redraw after moving to another frame.

On the demo recording (4 cameras, 640x480; built on first use) with ``--frames`` tracked
frames (tracked here unless ``--track`` holds a track), it times
:meth:`WorkbenchServer.redraw` after :meth:`set_frame` -- everything the server does for a
new frame: decode (or the display cache), the model projection and forces per camera, the
overlays, JPEG encoding of the large view and the 4 frustum images, mesh vertex updates --
for

- ``image`` view, frames already in the display cache (what scrubbing and playback see once
  the prefetcher has run),
- ``image`` view, cold: the frame decoded first (a seek),
- ``field`` view with the frame's observation computed (the heat map, both contours, forces).

``--browser`` also measures slider-to-image in Debian's chromium (headless, software WebGL):
the page clock from typing a frame into the slider's box to the camera image changing.

    python benchmarks/workbench_redraw.py [--track DIR] [--browser]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tracker_core.recording import load_recording  # noqa: E402
from workbench.app import WorkbenchServer, has_track  # noqa: E402
from workbench.demo_recording import ensure_demo_recording  # noqa: E402


def timed_redraw(app: WorkbenchServer, frame: int) -> tuple[float, float]:
    """(wall, CPU) milliseconds of the redraw after moving to ``frame``; the CPU time is this
    thread's, which other processes on the machine do not inflate."""
    app.set_frame(frame)
    with app.lock:
        changes = app.state.take_changes()
    c0 = time.thread_time()
    wall = app.redraw(changes) * 1e3
    return wall, (time.thread_time() - c0) * 1e3


def summary(name: str, runs: list[tuple[float, float]]) -> str:
    wall, cpu = [r[0] for r in runs], [r[1] for r in runs]
    return (f"{name:<34} wall median {statistics.median(wall):6.1f} ms, max {max(wall):6.1f} ms;"
            f"  CPU median {statistics.median(cpu):6.1f} ms  (n = {len(runs)})")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--recording", type=Path, default=None, help="recording (default: the demo)")
    p.add_argument("--track", type=Path, default=None, help="a track folder to show")
    p.add_argument("--frames", type=int, default=40, help="frames to track when there is no track")
    p.add_argument("--browser", action="store_true", help="also measure in chromium")
    args = p.parse_args(argv)
    path = args.recording or ensure_demo_recording()[0]
    recording = load_recording(path)
    app = WorkbenchServer(recording, track_dir=args.track, port=0)
    try:
        n = min(args.frames, recording.n_frames)
        if args.track is None or not has_track(args.track):
            print(f"tracking frames 0-{n - 1} ...", flush=True)
            app.set_flag("follow_tracking", False)
            app.track_range(0, n)
            app.jobs.wait_idle(timeout=3600)
        cams = recording.rig
        print(f"{recording.name}: {len(cams)} cameras {cams[0].width}x{cams[0].height}, "
              f"{len(app.state.results)} tracked frames; display {app.frames.width} px, "
              f"frustums {app.frustum_width} px")
        frames = [f for f in range(1, n, 3)]
        for f in frames:
            app.frames.get(f)
        warm = [timed_redraw(app, f) for f in frames]
        print(summary("image view, cached frames", warm))
        cold = [timed_redraw(app, f) for f in range(2, n, 3) if f not in app.frames]
        if cold:
            print(summary("image view, decoded first (seek)", cold))
        app.set_view("field")
        field = []
        for f in frames:
            app.engine.observe(f, app.state.config)
            field.append(timed_redraw(app, f))
        print(summary("field view, observation computed", field))
        if args.browser:
            from workbench.app.browser import launch_chromium, open_workbench, slider_to_image_ms

            app.set_view("image")
            # When the server hears of each new frame and finishes its redraw (epoch seconds),
            # to split the page's figure into browser -> server, server, server -> image.
            heard: dict[int, float] = {}
            drawn: list[float] = []
            set_frame, redraw = app.set_frame, app.redraw

            def heard_frame(frame: int) -> None:
                heard.setdefault(int(frame), time.time())
                set_frame(frame)

            def timed(changes=None):
                out = redraw(changes)
                drawn.append(time.time())
                return out

            app.set_frame, app.redraw = heard_frame, timed
            app.start()
            with launch_chromium(viewport=(1280, 800)) as context:
                page = open_workbench(context, app.url)
                time.sleep(2.0)
                ms, to_server, server, to_image = [], [], [], []
                for f in frames[:8]:
                    time.sleep(0.5)
                    origin = page.evaluate("() => performance.timeOrigin")
                    ms.append(slider_to_image_ms(page, app, f))
                    t_input = (origin + page.evaluate("() => window.__fieldtrackInput")) / 1e3
                    t_image = t_input + ms[-1] / 1e3
                    done = min((t for t in drawn if t >= heard.get(f, math.inf)), default=math.nan)
                    to_server.append((heard.get(f, math.nan) - t_input) * 1e3)
                    server.append((done - heard.get(f, math.nan)) * 1e3)
                    to_image.append((t_image - done) * 1e3)
            print(f"{'browser: slider -> new image':<34} median {statistics.median(ms):6.1f} ms, "
                  f"max {max(ms):6.1f} ms  (n = {len(ms)})")
            print(f"{'  of which page -> server':<34} median {statistics.median(to_server):6.1f} ms")
            print(f"{'  server: redraw and send':<34} median {statistics.median(server):6.1f} ms")
            print(f"{'  server -> image shown':<34} median {statistics.median(to_image):6.1f} ms "
                  f"(websocket, decoding, software WebGL)")
    finally:
        app.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
