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
- ``field`` view with the frame's observation computed (the heat map, both contours, forces),

without the pause ``redraw`` leaves between its two flushes for the page (``scene_gap_s``).

``--browser`` also measures slider-to-image in Debian's chromium (headless, software WebGL):
the page clock from typing a frame into the slider's box to the new camera image being on
screen (loaded and the following frame painted), split into its legs with the server's
clock, and to the 3D scene's frame with the new frame's meshes and frustums drawn.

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


_FRAME_PROBE = """() => {
  const out = window.__fieldtrackFrames = [];
  const loop = () => { out.push(performance.now()); if (out.length < 2000) requestAnimationFrame(loop); };
  requestAnimationFrame(loop);
}"""


def browser_rows(app: WorkbenchServer, frames: list[int]) -> None:
    """Slider-to-image in chromium, split into its legs by the server's and the page's clocks."""
    from workbench.app.browser import launch_chromium, open_workbench, slider_timings

    app.set_view("image")
    # When the server hears of each new frame, flushes messages and finishes its redraw (epoch s).
    heard: dict[int, float] = {}
    flushed: list[float] = []
    drawn: list[float] = []
    set_frame, redraw, flush = app.set_frame, app.redraw, app.server.flush

    def heard_frame(frame: int) -> None:
        heard.setdefault(int(frame), time.time())
        set_frame(frame)

    def timed(changes=None):
        out = redraw(changes)
        drawn.append(time.time())
        return out

    def timed_flush() -> None:
        flushed.append(time.time())
        flush()

    app.set_frame, app.redraw, app.server.flush = heard_frame, timed, timed_flush
    app.start()
    keys = ("shown", "image", "scene", "to_server", "to_flush", "to_page", "to_src", "to_shown",
            "server", "batches", "messages")
    rows: dict[str, list[float]] = {k: [] for k in keys}
    with launch_chromium(viewport=(1280, 800)) as context:
        page = open_workbench(context, app.url)
        time.sleep(2.0)
        for f in frames:
            time.sleep(0.6)
            origin = page.evaluate("() => performance.timeOrigin")
            t = slider_timings(page, app, f, scene=True)
            t_input = (origin + t["input"]) / 1e3
            h = heard.get(f, math.nan)
            done = min((d for d in drawn if d >= h), default=math.nan)
            first_flush = min((d for d in flushed if d >= h), default=math.nan)
            ms = lambda epoch: (epoch - t_input) * 1e3  # noqa: E731 - epoch s -> page ms since input
            mine = [b for b in t["batches"] if b[0] >= ms(h)]
            first = next((b[0] for b in mine if b[0] >= ms(first_flush) - 1.0), math.nan)
            for key, value in (("shown", t["shown"]), ("image", t["image"]), ("scene", t["scene"]),
                               ("to_server", ms(h)), ("to_flush", ms(first_flush) - ms(h)),
                               ("to_page", first - ms(first_flush)), ("to_src", t["image"] - first),
                               ("to_shown", t["shown"] - t["image"]), ("server", ms(done) - ms(h)),
                               ("batches", len(mine)), ("messages", sum(b[1] for b in mine))):
                rows[key].append(value)
        # The page's frame time while viser renders the 3D scene (software WebGL): frame
        # intervals in the quarter second after each scene batch (viser keeps rendering then).
        page.evaluate(_FRAME_PROBE)
        for f in frames[:4]:
            app.set_frame(f + 1)
            time.sleep(0.8)
        ticks = page.evaluate("() => window.__fieldtrackFrames")
        got = page.evaluate("() => window.__fieldtrackBatches.filter(b => b[2]).map(b => b[0])")[-4:]
        busy = [b - a for a, b in zip(ticks, ticks[1:]) if any(0 <= a - s < 250 for s in got)]
        idle = [b - a for a, b in zip(ticks, ticks[1:]) if all(a - s > 600 for s in got if s <= a)]

    def med(key: str) -> float:
        vals = [v for v in rows[key] if math.isfinite(v)]
        return statistics.median(vals) if vals else math.nan

    n = len(rows["shown"])
    print(f"{'browser: slider -> image shown':<34} median {med('shown'):6.1f} ms, "
          f"max {max(rows['shown']):6.1f} ms  (n = {n})")
    print(f"{'  of which page -> server':<34} median {med('to_server'):6.1f} ms")
    print(f"{'  server: camera view out':<34} median {med('to_flush'):6.1f} ms  (composed, JPEG, flushed)")
    print(f"{'  server -> page':<34} median {med('to_page'):6.1f} ms  (send, websocket worker)")
    print(f"{'  page: messages -> image src set':<34} median {med('to_src'):6.1f} ms")
    print(f"{'  page: src set -> image on screen':<34} median {med('to_shown'):6.1f} ms  (load, next frame)")
    print(f"{'browser: slider -> image src set':<34} median {med('image'):6.1f} ms  (the end point before)")
    print(f"{'browser: slider -> 3D scene drawn':<34} median {med('scene'):6.1f} ms")
    print(f"{'  server: whole redraw':<34} median {med('server'):6.1f} ms  ({med('batches'):.0f} batches, "
          f"{med('messages'):.0f} messages per redraw)")
    if busy and idle:
        print(f"{'page frame, 3D scene rendering':<34} median {statistics.median(busy):6.1f} ms; "
              f"idle page {statistics.median(idle):.1f} ms  (software WebGL, 1280x800)")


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
        # In process, time the work alone: not the pause the server leaves between sending the
        # camera view and the 3D scene for the page's sake (WorkbenchServer.redraw).
        scene_gap_s, app.scene_gap_s = app.scene_gap_s, 0.0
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
        app.scene_gap_s = scene_gap_s
        if args.browser:
            browser_rows(app, frames[:8])
    finally:
        app.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
