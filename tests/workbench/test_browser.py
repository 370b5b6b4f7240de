"""The workbench in a real browser: Debian's chromium driven by Playwright.

The server runs in this process on a free port of 127.0.0.1; the page must connect, follow the
frame slider, run "Step one iteration", keep serving a second browser when the first one
leaves, and let a track started from the page run on.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON, save_poses_json
from tracker_core.recording import load_recording
from tracker_core.synth import SynthConfig, load_ground_truth_poses, synthesize
from workbench.app.browser import (
    chromium_available,
    click_button,
    launch_chromium,
    open_workbench,
    set_control_number,
    slider_to_image_ms,
)

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not chromium_available(), reason="needs /usr/bin/chromium and playwright"),
]


def wait_until(predicate, timeout_s=30.0, what="condition"):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def image_changes(page) -> int:
    return len(page.evaluate("() => window.__fieldtrackImages || []"))


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    from workbench.app import WorkbenchServer

    folder = tmp_path_factory.mktemp("browser") / "walk"
    synthesize(folder, SynthConfig(motion="walk", n_cameras=2, width=160, height=120, n_frames=10,
                                   fps=10, seed=1))
    recording = load_recording(folder)
    server = WorkbenchServer(recording, port=0).start()
    truth = load_ground_truth_poses(folder / "ground_truth" / "poses.json", DEFAULT_SKELETON)
    save_poses_json(folder.parent / "truth4.json", DEFAULT_SKELETON, truth[4])
    server.set_frame(4)
    server.load_pose(str(folder.parent / "truth4.json"))
    server.set_frame(0)
    yield server
    server.stop()
    recording.close()


@pytest.fixture(scope="module")
def context():
    """One browser for the module (launching one takes seconds); each test opens its pages."""
    with launch_chromium(viewport=(1024, 720)) as ctx:
        yield ctx


@pytest.fixture(scope="module")
def page(app, context):
    return open_workbench(context, app.url)


def test_slider_step_iteration_and_screenshot(app, page, tmp_path):
    assert page.get_by_text("Connected").is_visible()
    # The frame slider, typed into as a user would: the server follows, the image changes.
    seen = image_changes(page)
    set_control_number(page, "frame", 4)
    wait_until(lambda: app.state.frame == 4, what="the server at frame 4")
    wait_until(lambda: image_changes(page) > seen, what="a new camera image")
    # ... and moved with the keyboard on the slider itself.
    slider = page.get_by_role("slider").first
    slider.focus()
    page.keyboard.press("ArrowLeft")
    wait_until(lambda: app.state.frame == 3, what="the slider's arrow key")
    page.keyboard.press("ArrowRight")
    wait_until(lambda: app.state.frame == 4, what="the slider's arrow key")
    # "Step one iteration" moves the frame's pose on the server and says so on the page.
    before = app.state.poses_at(4)[0]
    click_button(page, "Step one iteration")
    wait_until(lambda: 4 in app.state.steps, what="the step")
    after = app.state.poses_at(4)[0]
    assert not (np.array_equal(after.root_position, before.root_position)
                and np.array_equal(after.angles, before.angles))
    page.get_by_text("stepped 1x by hand").wait_for(timeout=20_000)
    assert slider_to_image_ms(page, app, 6) < 10_000
    page.screenshot(path=str(tmp_path / "workbench.png"))
    assert (tmp_path / "workbench.png").stat().st_size > 20_000


def test_two_browsers_one_leaves_the_track_runs_on(app, context, page):
    first = open_workbench(context, app.url)
    second = page
    wait_until(lambda: len(app.server.get_clients()) == 2, what="two clients")
    app.set_frame(4)
    # Started from the first browser. On a loaded machine a click made while the fresh page
    # is still syncing its GUI can be lost: click again only when nothing has started (or
    # already finished: the six frames are tracked in well under a second when idle).
    tracked = list(range(4, 10))
    for _ in range(3):
        click_button(first, "Track from here")
        try:
            wait_until(lambda: app.jobs.busy != "" or sorted(app.state.results) == tracked,
                       timeout_s=10, what="the track to start")
            break
        except AssertionError:
            continue
    else:
        raise AssertionError("three clicks on 'Track from here' started no track")
    first.close()                                      # ... which then leaves
    wait_until(lambda: len(app.server.get_clients()) == 1, what="one client left")
    assert app.jobs.wait_idle(120)
    assert sorted(app.state.results) == tracked, app.state.status
    seen = image_changes(second)
    app.set_frame(5)                                   # the remaining browser still follows
    wait_until(lambda: image_changes(second) > seen, what="the second browser's image")
    assert second.get_by_text("Connected").is_visible()
