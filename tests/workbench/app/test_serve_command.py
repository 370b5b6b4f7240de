"""``fieldtrack serve`` and ``fieldtrack demo`` as real processes: URL printed, page served,
the demo tracked in the background and saved, Ctrl-C stops cleanly."""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from tracker_core.errors import InputError
from workbench.commands import demo, serve
from workbench.demo_recording import demo_recording_path, demo_track_path

REPO = Path(__file__).resolve().parents[3]
# The lead wires serve into workbench/cli.py; until then run the command module directly.
RUNNER = ("import argparse, sys\n"
          "from workbench.commands import demo, serve\n"
          "p = argparse.ArgumentParser(); sub = p.add_subparsers(required=True)\n"
          "serve.add_parser(sub); demo.add_parser(sub)\n"
          "a = p.parse_args(sys.argv[1:])\n"
          "try:\n    sys.exit(a.run(a))\nexcept KeyboardInterrupt:\n    sys.exit(130)\n")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers()
    serve.add_parser(sub)
    demo.add_parser(sub)
    return p


def test_serve_arguments_default_to_this_machine():
    args = parser().parse_args(["serve", "rec", "--track", "out"])
    assert (args.recording, args.track, args.host, args.port) == (Path("rec"), Path("out"), "127.0.0.1", 8080)
    assert parser().parse_args(["demo"]).host == "127.0.0.1"


def test_bad_port_is_one_clear_error(walk_folder):
    args = parser().parse_args(["serve", str(walk_folder), "--port", "70000"])
    with pytest.raises(InputError, match="--port: 70000, expected a port number"):
        args.run(args)


class Running:
    """A ``fieldtrack`` process whose output is drained by a thread (so it never blocks)."""

    def __init__(self, *argv: str, env: dict | None = None) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", RUNNER, *argv], cwd=REPO, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     env={**os.environ, "PYTHONPATH": str(REPO), **(env or {})})
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def url(self, timeout_s: float = 60.0) -> str:
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            m = re.search(r"workbench.*: (http://127\.0\.0\.1:\d+)", self.output)
            if m:
                return m.group(1)
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError("no URL printed:\n" + self.output)

    def stop(self) -> int:
        """Ctrl-C, as a user would; the exit status."""
        self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=30)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            self._reader.join(timeout=5)
            self.proc.stdout.close()


def test_serve_prints_the_url_and_serves_the_page(walk_folder):
    run = Running("serve", str(walk_folder), "--port", "0")
    try:
        page = urllib.request.urlopen(run.url(), timeout=10).read().decode()
        assert "<html" in page.lower()
    finally:
        code = run.stop()
    assert code in (0, 130), run.output
    assert "Traceback" not in run.output


def test_demo_tracks_in_the_background_and_saves_the_track(walk_folder, tmp_path):
    # A cached "demo" recording: the small walk where the demo's cache would keep it.
    env = {"FIELDTRACK_CACHE": str(tmp_path)}
    old = os.environ.get("FIELDTRACK_CACHE")
    os.environ["FIELDTRACK_CACHE"] = str(tmp_path)
    try:
        cached = demo_recording_path()
    finally:
        if old is None:
            del os.environ["FIELDTRACK_CACHE"]
        else:
            os.environ["FIELDTRACK_CACHE"] = old
    shutil.copytree(walk_folder, cached)
    run = Running("demo", "--port", "0", env=env)
    track = demo_track_path(cached)
    assert track.parent == cached.parent and track.name.startswith(cached.name + "-track-")
    try:
        url = run.url()
        assert "tracking in the background" in run.output
        deadline = time.time() + 90
        while not (track / "poses.json").is_file() and time.time() < deadline:
            time.sleep(0.2)
        assert (track / "poses.json").is_file() and (track / "joints.trc").is_file(), run.output
        assert "<html" in urllib.request.urlopen(url, timeout=10).read().decode().lower()
    finally:
        run.stop()
    again = Running("demo", "--port", "0", env=env)      # the second run shows the saved track
    try:
        again.url()
        assert "(cached)" in again.output and "tracking in the background" not in again.output
    finally:
        assert again.stop() in (0, 130)
