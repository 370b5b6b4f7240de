"""Drive the workbench in a real browser: Debian's chromium through Playwright.

Used by the browser tests and ``scripts/screenshot_workbench.py``; needs the ``playwright``
Python package (the test extra) and ``/usr/bin/chromium``, and imports Playwright only when
called. The browser runs headless with a fresh profile, without a GPU (SwiftShader WebGL),
and resolves no host but 127.0.0.1, so it can reach nothing but the workbench.

- :func:`launch_chromium` opens a browser context;
- :func:`open_workbench` loads the page and waits for "Connected" and the controls;
- :func:`set_control_number` types a value into a control's number box (a slider's too),
  as a user would;
- :func:`slider_timings` measures, in the page's own clock, the time from moving the frame
  slider to the camera image changing, being on screen, and the 3D scene being drawn:
  browser -> server -> redraw -> browser; :func:`slider_to_image_ms` returns the image's.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator

__all__ = [
    "CHROMIUM",
    "CHROMIUM_ARGS",
    "chromium_available",
    "click_button",
    "control_id",
    "dismiss_notifications",
    "launch_chromium",
    "open_workbench",
    "set_control_number",
    "slider_timings",
    "slider_to_image_ms",
]

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = (
    "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic", "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)

# Records when any <img> gets a new src (viser's GUI image swaps blob URLs), in page time,
# and when that image is on screen: loaded, then the end of the next frame's main-thread work
# (the frame that paints it; a task posted from requestAnimationFrame runs after that frame's
# paint and commit, which on software WebGL includes reading the 3D canvas back; the
# compositor rasterises and draws it a few ms later).
_IMAGE_PROBE = """() => {
  if (window.__fieldtrackImages) return;
  window.__fieldtrackImages = [];
  window.__fieldtrackPainted = [];
  const seen = (img) => {
    const now = performance.now();
    window.__fieldtrackImages.push(now);
    img.addEventListener('load', () => requestAnimationFrame(() => {
      const ch = new MessageChannel();
      ch.port1.onmessage = () => window.__fieldtrackPainted.push([now, performance.now()]);
      ch.port2.postMessage(null);
    }), {once: true});
  };
  new MutationObserver((records) => {
    for (const r of records) {
      const t = r.target;
      if (t.tagName === 'IMG' && t.src.startsWith('blob:') && t.width > 64) seen(t);
      for (const n of r.addedNodes || [])
        if (n.tagName === 'IMG' && n.src.startsWith('blob:')) seen(n);
    }
  }).observe(document.body, {subtree: true, childList: true, attributes: true, attributeFilter: ['src']});
}"""

# Installed before the page's scripts: wraps Worker to see the batches viser's websocket worker
# hands to the page (arrival time, message count, whether they touch the 3D scene) and when
# the frame that applies a scene batch has been drawn (r3f drains its queue in that frame).
_BATCH_PROBE = """(() => {
  const batches = window.__fieldtrackBatches = [];
  const drawn = window.__fieldtrackSceneDrawn = [];
  const Original = window.Worker;
  if (!Original) return;
  function Wrapped(url, options) {
    const w = new Original(url, options);
    w.addEventListener('message', (e) => {
      const d = e.data;
      if (!d || d.type !== 'message_batch') return;
      const now = performance.now();
      const scene = d.messages.some((m) => !/^(Gui|SetGuiPanel|Notification|RemoveNotification)/.test(m.type));
      batches.push([now, d.messages.length, scene]);
      if (scene) requestAnimationFrame(() => {
        const ch = new MessageChannel();
        ch.port1.onmessage = () => drawn.push([now, performance.now()]);
        ch.port2.postMessage(null);
      });
    });
    return w;
  }
  Wrapped.prototype = Original.prototype;
  window.Worker = Wrapped;
})();"""


def chromium_available() -> bool:
    """Whether Debian's chromium and the Playwright package are installed."""
    import importlib.util

    return Path(CHROMIUM).is_file() and importlib.util.find_spec("playwright") is not None


@contextlib.contextmanager
def launch_chromium(*, viewport: tuple[int, int] = (1600, 1000)) -> Iterator[Any]:
    """A headless chromium context with a fresh, temporary profile (module docstring)."""
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory(prefix="fieldtrack-chromium-") as profile, sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True,
            viewport={"width": int(viewport[0]), "height": int(viewport[1])})
        try:
            yield context
        finally:
            context.close()


def open_workbench(context: Any, url: str, *, timeout_s: float = 60.0) -> Any:
    """A new page on the workbench at ``url``, connected, with its controls shown."""
    page = context.new_page()
    page.add_init_script(_BATCH_PROBE)
    page.goto(url)
    page.get_by_text("Connected").wait_for(timeout=timeout_s * 1e3)
    page.get_by_role("button", name="Step one iteration").wait_for(timeout=timeout_s * 1e3)
    page.evaluate(_IMAGE_PROBE)
    return page


def dismiss_notifications(page: Any, *, wait_s: float = 3.0) -> int:
    """Close the notifications shown (viser's "software WebGL" notice, which covers the
    scene, comes a moment after connecting); waits up to ``wait_s`` for one. Returns how many."""
    closed = 0
    deadline = time.time() + wait_s
    while time.time() < deadline:
        buttons = page.locator(".mantine-Notification-closeButton")
        if buttons.count() == 0:
            if closed:
                break
            time.sleep(0.1)
            continue
        with contextlib.suppress(Exception):
            buttons.first.click(timeout=1000)
            closed += 1
    return closed


def control_id(page: Any, label: str) -> str:
    """The element id of the control labelled ``label`` (viser labels its inputs)."""
    ident = page.evaluate(
        "(label) => { const l = Array.from(document.querySelectorAll('label'))"
        ".find(l => l.innerText.trim() === label); return l ? l.htmlFor : null; }", label)
    if not ident:
        raise LookupError(f"no control labelled {label!r} on the page")
    return ident


def set_control_number(page: Any, label: str, value: float) -> None:
    """Type ``value`` into the number box of the control labelled ``label`` and press Enter."""
    ident = control_id(page, label)
    box = page.locator(f'[id="{ident}"]').locator("xpath=..").locator("input:not([type=hidden])").first
    box.click()
    box.fill(str(value))
    box.press("Enter")


def click_button(page: Any, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click()


# Resets the time of the next input event (one listener, however often it is called).
_INPUT_PROBE = """() => {
  window.__fieldtrackInput = null;
  if (window.__fieldtrackInputListening) return;
  window.__fieldtrackInputListening = true;
  document.addEventListener('input', () => {
    if (window.__fieldtrackInput === null) window.__fieldtrackInput = performance.now();
  }, {capture: true});
}"""


def slider_timings(page: Any, app: Any, frame: int, *, scene: bool = False,
                   timeout_s: float = 10.0) -> dict[str, Any]:
    """Move the frame slider to ``frame`` in the page and time what follows, in milliseconds
    of the page clock from the input event that changes the frame box (the page sends the
    value as it is typed; Playwright's own click-and-type round trips are not counted):

    - ``image``: the camera image's ``src`` changed (React committed the new picture);
    - ``shown``: that image is on screen (loaded, and the next frame's paint and commit done);
    - ``scene``: the first frame that applied a 3D-scene batch of messages has been drawn
      (NaN if none came, or :func:`open_workbench` did not install the batch probe);
    - ``batches``: ``(ms, messages, touches the scene)`` per batch the page got from the server;
    - ``input``: the input event's page time (``performance.now()``), to relate server clocks.

    Waits until the image is shown, the server's state is at ``frame`` and, when a scene batch
    came (with ``scene``: until one came), its frame is drawn.
    """
    page.evaluate(_INPUT_PROBE)
    set_control_number(page, "frame", frame)
    t0 = page.evaluate("() => window.__fieldtrackInput")
    if t0 is None:
        raise RuntimeError("typing the frame into its box raised no input event in the page")
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        got = page.evaluate("() => [window.__fieldtrackImages || [], window.__fieldtrackPainted || [],"
                            " window.__fieldtrackBatches || [], window.__fieldtrackSceneDrawn || []]")
        images = [t for t in got[0] if t > t0]
        shown = [p for s, p in got[1] if s > t0]
        batches = [(b[0] - t0, int(b[1]), bool(b[2])) for b in got[2] if b[0] > t0]
        drawn = [p - t0 for s, p in got[3] if s > t0]
        scene_pending = (scene or any(b[2] for b in batches)) and not drawn
        if images and shown and app.state.frame == frame and not scene_pending:
            return {"image": float(images[0] - t0), "shown": float(shown[0] - t0),
                    "scene": float(drawn[0]) if drawn else math.nan, "batches": batches,
                    "input": float(t0)}
        time.sleep(0.01)
    raise TimeoutError(f"the camera image was not shown within {timeout_s} s of moving to frame {frame}")


def slider_to_image_ms(page: Any, app: Any, frame: int, *, timeout_s: float = 10.0) -> float:
    """Move the frame slider to ``frame`` in the page; milliseconds (page clock) from the
    input event that changes the frame box to the new camera image being on screen
    (``shown`` of :func:`slider_timings`). Also waits until the server's state is at ``frame``."""
    return slider_timings(page, app, frame, timeout_s=timeout_s)["shown"]
