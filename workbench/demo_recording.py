"""The demo recording: generated deterministically on first use and cached, never committed.

The cache lives in ``$FIELDTRACK_CACHE`` if set, else ``$XDG_CACHE_HOME/fieldtrack``, else
``~/.cache/fieldtrack``. Its folder name carries a hash of the synthesis config and of
``DEMO_VERSION``, so a changed config or renderer builds a new recording instead of reusing a
stale one. Building goes through :func:`tracker_core.synth.synthesize`, which writes into a
temporary folder and renames it into place, so a half-built demo is never seen; when two
processes race, the loser's copy is discarded.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
from pathlib import Path

from tracker_core.synth import SynthConfig, synthesize

log = logging.getLogger(__name__)

#: Bump when the renderer or motions change in a way that changes the demo's pixels.
DEMO_VERSION = 1

#: Four cameras on a ring, 640x480, a 5 s walk that turns, at 30 fps.
DEMO_CONFIG = SynthConfig(
    motion="walk", n_cameras=4, width=640, height=480, n_frames=150, fps=30.0, seed=2007, name="demo-walk"
)


def cache_root() -> Path:
    """Folder holding fieldtrack's generated data (created on demand)."""
    if os.environ.get("FIELDTRACK_CACHE"):
        return Path(os.environ["FIELDTRACK_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "fieldtrack"


def config_key(config: SynthConfig) -> str:
    """A short stable hash of ``config`` and ``DEMO_VERSION``."""
    text = json.dumps({"version": DEMO_VERSION, "config": config.to_dict()}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def demo_recording_path(config: SynthConfig = DEMO_CONFIG) -> Path:
    """Where the recording for ``config`` is (or will be) cached."""
    return cache_root() / f"{config.name or 'recording'}-{config_key(config)}"


TRACK_VERSION = 6
"""Bumped when the tracker's code changes what the demo track would be (2: the backward term,
segment lengths and the front-or-back choice of December 2026; 3: the compiled link moments,
which sum in another order; 4: the front/back mirror; 5: the left-for-right swap and the
length calibration's own frames over two seconds; 6: the first frame's dropped clutter is
unsure)."""


def demo_track_path(recording: Path) -> Path:
    """Where the demo's track of ``recording`` is kept: beside it, named by a hash of the
    default tracker config and :data:`TRACK_VERSION`, so that a track made by another
    config or an older tracker is not shown as this one's."""
    from tracker_core.tracking import TrackerConfig, tracker_config_to_dict

    text = json.dumps({"version": TRACK_VERSION, "config": tracker_config_to_dict(TrackerConfig())},
                      sort_keys=True, default=str)
    return recording.with_name(f"{recording.name}-track-{hashlib.sha256(text.encode()).hexdigest()[:12]}")


def ensure_demo_recording(config: SynthConfig = DEMO_CONFIG) -> tuple[Path, bool]:
    """Build the recording for ``config`` unless it is cached.

    Returns
    -------
    path : Path
        The recording folder.
    built : bool
        True when this call built it.
    """
    path = demo_recording_path(config)
    if (path / "recording.toml").is_file():
        return path, False
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = path.with_name(f".{path.name}.{os.getpid()}")
    if staging.exists():
        shutil.rmtree(staging)
    log.info("building the demo recording in %s (first run only)", path)
    synthesize(staging, config)
    try:
        os.replace(staging, path)
    except OSError:
        # Another process finished first: keep theirs.
        shutil.rmtree(staging, ignore_errors=True)
        if not (path / "recording.toml").is_file():
            raise
    return path, True
