"""Drive the workbench in a real browser: Debian's chromium through Playwright.

Used by the browser tests and ``scripts/screenshot_workbench.py``; needs the ``playwright``
Python package (the test extra) and ``/usr/bin/chromium``, and imports Playwright only when
called. The browser runs headless with a fresh profile, without a GPU (SwiftShader WebGL),
and resolves no host but 127.0.0.1, so it can reach nothing but the workbench.

- :func:`launch_chromium` opens a browser context;
- :func:`open_workbench` loads the page and waits for "Connected" and the controls;
- :func:`set_control_number` types a value into a control's number box (a slider's too),
  as a user would;
- :func:`slider_to_image_ms` measures, in the page's own clock, the time from moving the
  frame slider to the camera image changing: browser -> server -> redraw -> browser.
"""

from __future__ import annotations

import contextlib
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
    "slider_to_image_ms",
]

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = (
    "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--no-first-run", "--disable-quic", "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)

# Records when any <img> gets a new src (viser's GUI image swaps blob URLs), in page time.
_IMAGE_PROBE = """() => {
  if (window.__fieldtrackImages) return;
  window.__fieldtrackImages = [];
  new MutationObserver((records) => {
    for (const r of records) {
      const t = r.target;
      if (t.tagName === 'IMG' && t.src.startsWith('blob:') && t.width > 64)
        window.__fieldtrackImages.push(performance.now());
      for (const n of r.addedNodes || [])
        if (n.tagName === 'IMG' && n.src.startsWith('blob:')) window.__fieldtrackImages.push(performance.now());
    }
  }).observe(document.body, {subtree: true, childList: true, attributes: true, attributeFilter: ['src']});
}"""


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


_INPUT_PROBE = """() => {
  window.__fieldtrackInput = null;
  document.addEventListener('input', () => {
    if (window.__fieldtrackInput === null) window.__fieldtrackInput = performance.now();
  }, {capture: true});
}"""


def slider_to_image_ms(page: Any, app: Any, frame: int, *, timeout_s: float = 10.0) -> float:
    """Move the frame slider to ``frame`` in the page; milliseconds (page clock) from the
    input event that changes the frame box (the page sends the value as it is typed) to the
    camera image changing. The clock starts in the page, so Playwright's own click-and-type
    round trips are not counted. Also waits until the server's state is at ``frame``."""
    page.evaluate(_INPUT_PROBE)
    set_control_number(page, "frame", frame)
    t0 = page.evaluate("() => window.__fieldtrackInput")
    if t0 is None:
        raise RuntimeError("typing the frame into its box raised no input event in the page")
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        times = page.evaluate("() => window.__fieldtrackImages || []")
        later = [t for t in times if t > t0]
        if later and app.state.frame == frame:
            return float(later[0] - t0)
        time.sleep(0.01)
    raise TimeoutError(f"the camera image did not change within {timeout_s} s of moving to frame {frame}")
