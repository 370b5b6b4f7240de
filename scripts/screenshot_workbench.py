#!/usr/bin/env python3
"""Screenshot of the workbench for the README (``docs/workbench.png``), taken in a real browser.

Serves the workbench on the demo recording (built on first use, like ``fieldtrack demo``),
tracks the first ``--frames`` frames unless the demo's track is cached, moves to ``--frame``,
shows ``--view`` and saves a screenshot of Debian's chromium driven by Playwright. It also
prints the measured redraw latency (server side, and slider-to-image in the browser).

    python scripts/screenshot_workbench.py                     # -> docs/workbench.png
    python scripts/screenshot_workbench.py --recording REC --out /tmp/wb.png --view image
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tracker_core.recording import load_recording  # noqa: E402
from workbench.app import WorkbenchServer, has_track  # noqa: E402
from workbench.app.browser import (  # noqa: E402
    dismiss_notifications,
    launch_chromium,
    open_workbench,
    slider_to_image_ms,
)
from workbench.app.state import VIEWS  # noqa: E402
from workbench.demo_recording import ensure_demo_recording  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--recording", type=Path, default=None, help="recording (default: the demo)")
    p.add_argument("--track", type=Path, default=None, help="track folder (default: the demo's)")
    p.add_argument("--frames", type=int, default=30, help="frames to track when there is no track")
    p.add_argument("--frame", type=int, default=20, help="frame to show")
    p.add_argument("--camera", default=None, help="camera in the large view (default: the first)")
    p.add_argument("--view", choices=VIEWS, default="field")
    p.add_argument("--out", type=Path, default=REPO / "docs" / "workbench.png")
    p.add_argument("--size", default="1600x1000", help="browser viewport WxH")
    args = p.parse_args(argv)

    if args.recording is None:
        path, _ = ensure_demo_recording()
        track = args.track or path.with_name(f"{path.name}-track")
    else:
        path, track = args.recording, args.track
    recording = load_recording(path)
    app = WorkbenchServer(recording, track_dir=track, port=0).start()
    try:
        if track is None or not has_track(track):
            print(f"tracking frames 0-{args.frames - 1} ...", flush=True)
            app.set_frame(0)
            app.state.set_flag("follow_tracking", False)
            app.track_range(0, min(args.frames, recording.n_frames))
            app.jobs.wait_idle(timeout=1800)
            app.state.set_flag("follow_tracking", True)
        app.set_frame(min(args.frame, recording.n_frames - 1))
        if args.camera:
            app.set_camera(args.camera)
        app.set_view(args.view)
        width, height = (int(v) for v in args.size.split("x"))
        with launch_chromium(viewport=(width, height)) as context:
            page = open_workbench(context, app.url)
            n = recording.n_frames
            latencies = [slider_to_image_ms(page, app, f) for f in sorted({n // 4, n // 2, (3 * n) // 4, n - 1})]
            app.set_frame(min(args.frame, recording.n_frames - 1))
            app.set_view(args.view)
            deadline = time.time() + 60
            while (app.engine.cached_observation(app.state.frame, app.state.config) is None
                   and time.time() < deadline):
                time.sleep(0.2)
            app.wake()
            dismiss_notifications(page)
            time.sleep(3.0)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(args.out))
        secs = sorted(app.redraw_secs)
        print(f"screenshot: {args.out}")
        if secs:
            print(f"server redraw: median {1e3 * secs[len(secs) // 2]:.1f} ms, "
                  f"max {1e3 * secs[-1]:.1f} ms over {len(secs)} redraws")
        print("browser slider -> new image: " + ", ".join(f"{v:.0f} ms" for v in latencies))
    finally:
        app.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
