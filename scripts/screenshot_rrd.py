"""Screenshot a Rerun recording in Rerun's web viewer, headless and offline.

    python scripts/screenshot_rrd.py FILE.rrd [--out docs/rerun.png] [--wait-secs 60]

Starts ``rerun FILE.rrd --web-viewer`` (the viewer binary shipped in rerun-sdk's
``rerun_cli`` package, on 127.0.0.1 and free ports, with analytics disabled and ``HOME`` in a
temporary folder), opens the viewer in Debian's ``/usr/bin/chromium`` through Playwright
(software WebGL via SwiftShader, a fresh profile, every host but 127.0.0.1 unresolvable, so
nothing leaves the machine), waits for it to load and decode the images, saves a PNG and
stops both. The recording's own blueprint sets the layout and follows the last frame.

Needs ``pip install playwright`` (the Python package only: Debian's chromium is the browser,
no ``playwright install``). Software rendering is slow: a 300-frame, 4-camera recording
needs about a minute before the camera images are decoded.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
]


def rerun_binary() -> Path:
    """The viewer binary inside rerun-sdk (the ``rerun`` script only wraps it in a subprocess)."""
    import rerun_cli

    path = Path(rerun_cli.__file__).parent / "rerun"
    if not path.exists():
        raise SystemExit(f"{path}: not found, expected rerun-sdk's bundled viewer binary")
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for_http(url: str, timeout_secs: float) -> None:
    deadline = time.monotonic() + timeout_secs
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            time.sleep(0.3)
    raise SystemExit(f"{url}: the web viewer did not answer within {timeout_secs:.0f} s")


def screenshot(rrd: Path, out: Path, *, wait_secs: float, width: int, height: int) -> None:
    from playwright.sync_api import sync_playwright

    home = Path(tempfile.mkdtemp(prefix="rerun-home-"))
    profile = Path(tempfile.mkdtemp(prefix="chromium-profile-"))
    env = {**os.environ, "HOME": str(home)}
    binary = rerun_binary()
    subprocess.run([str(binary), "analytics", "disable"], env=env, capture_output=True, check=False)
    web_port, grpc_port = free_port(), free_port()
    server = subprocess.Popen(
        [str(binary), str(rrd), "--web-viewer", "--bind", "127.0.0.1",
         "--web-viewer-port", str(web_port), "--port", str(grpc_port)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_for_http(f"http://127.0.0.1:{web_port}/", 30)
        proxy = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
        with sync_playwright() as p:
            browser = p.chromium.launch_persistent_context(
                str(profile), executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
                viewport={"width": width, "height": height})
            try:
                page = browser.new_page()
                page.goto(f"http://127.0.0.1:{web_port}/?url={proxy}")
                page.wait_for_selector("canvas", timeout=60_000)
                time.sleep(wait_secs)
                out.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(out), timeout=300_000)  # software GL: slow frames
            finally:
                browser.close()
    finally:
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
        shutil.rmtree(home, ignore_errors=True)
        shutil.rmtree(profile, ignore_errors=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("rrd", type=Path)
    parser.add_argument("--out", type=Path, default=Path("docs/rerun.png"))
    parser.add_argument("--wait-secs", type=float, default=60.0,
                        help="time for the viewer to load and decode the images")
    parser.add_argument("--size", default="1600x1000", help="browser viewport WxH")
    args = parser.parse_args()
    if not args.rrd.is_file():
        print(f"{args.rrd}: no such file, expected a .rrd recording", file=sys.stderr)
        return 2
    if not Path(CHROMIUM).exists():
        print(f"{CHROMIUM}: not found, expected Debian's chromium (apt-get install chromium)",
              file=sys.stderr)
        return 2
    width, height = (int(v) for v in args.size.lower().split("x"))
    screenshot(args.rrd.resolve(), args.out, wait_secs=args.wait_secs, width=width, height=height)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
