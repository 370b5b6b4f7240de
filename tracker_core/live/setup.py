"""What live tracking takes from a recording folder: the calibration and the empty-scene plates.

Live tracking reads its images from live sources (:mod:`~tracker_core.live.sources`), not from
the recording's footage, but it needs the same calibration and background plates as
``fieldtrack track``. :func:`load_live_setup` reads exactly those parts of a recording folder
(Pose2Sim layout)::

    RECORDING/
      calibration/...                the rig (any format the calibration loader detects)
      background/<cam>.png|.mp4|...  one empty-scene plate per camera (required live)
      recording.toml                 optional: fps, up_axis, persons, name
      videos/<cam>.mp4|.avi          optional: played as live sources when no source is given

``videos/`` (or ``images/``) may be absent: nothing of the footage is opened unless
:func:`recording_videos` is asked for it. :func:`live_observer` builds the tracker's
:class:`~tracker_core.tracking.observe.Observer` from the plates alone: a live stream has
no footage to sample in advance, so plate-less cameras (``sequence_median``/``online``
backgrounds) and the learnt static clutter of the offline tracker are not available live.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from tracker_core.errors import InputError, RecordingError
from tracker_core.geometry.rig import CameraRig
from tracker_core.recording.background import DEFAULT_PLATE_FRAMES, load_plate
from tracker_core.recording.layout import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, natural_sorted
from tracker_core.recording.meta import META_FILENAME, RecordingMeta, load_meta
from tracker_core.recording.recording import load_recording_rig
from tracker_core.segmentation import PlateSegmenter
from tracker_core.tracking.config import TrackerConfig
from tracker_core.tracking.observe import Observer

__all__ = ["LiveSetup", "live_observer", "load_live_setup", "recording_videos"]


@dataclass(frozen=True, eq=False)
class LiveSetup:
    """The calibration, plates and metadata of a recording folder, without its footage.

    Attributes
    ----------
    root : Path
        The recording folder (absolute).
    meta : RecordingMeta
        ``recording.toml`` (or the defaults).
    rig : CameraRig
        Calibrated cameras, world metres, Z up, rig order (the order live sources are given in).
    plates : mapping of str to ndarray of shape (H, W, 3) and dtype uint8, or None
        Camera name -> empty-scene plate (RGB, read-only), None where ``background/`` has none.
    """

    root: Path
    meta: RecordingMeta
    rig: CameraRig
    plates: Mapping[str, np.ndarray | None] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """``recording.toml``'s name, else the folder's name."""
        return self.meta.name or self.root.name

    @property
    def persons(self) -> int:
        return self.meta.persons

    @property
    def fps(self) -> float | None:
        """``recording.toml``'s frame rate, frames per second (None when it gives none)."""
        return self.meta.fps


def _plate_paths(root: Path) -> dict[str, Path]:
    folder = root / "background"
    if not folder.is_dir():
        return {}
    found: dict[str, Path] = {}
    for p in natural_sorted([p for p in folder.iterdir() if p.is_file()]):
        if p.name.startswith(".") or p.suffix.lower() not in IMAGE_EXTENSIONS + VIDEO_EXTENSIONS:
            continue
        if p.stem in found:
            raise RecordingError(folder, p.stem, f"two background files for one camera "
                                 f"({found[p.stem].name}, {p.name})", "one plate per camera")
        found[p.stem] = p
    return found


def load_live_setup(folder: str | Path, *, image_sizes: Mapping[str, tuple[int, int]] | None = None,
                    max_plate_frames: int = DEFAULT_PLATE_FRAMES) -> LiveSetup:
    """Read a recording folder's calibration, plates and ``recording.toml`` (module docstring).

    Parameters
    ----------
    folder : str or Path
    image_sizes : mapping of str to (int, int), keyword-only, optional
        (width, height) px per camera, for calibration formats that do not store them.
    max_plate_frames : int, keyword-only
        Frames sampled from a background video for its median plate.

    Returns
    -------
    LiveSetup

    Raises
    ------
    RecordingError
        The folder or its ``calibration/`` is missing, ``recording.toml`` is malformed, or a
        plate is unreadable, of the wrong size or of an uncalibrated camera.
    CalibrationError
        The calibration is malformed.
    """
    root = Path(folder).expanduser().resolve()
    if not root.is_dir():
        raise RecordingError(root, None, "folder not found",
                             "a recording folder (calibration/ and background/)")
    if not (root / "calibration").is_dir():
        raise RecordingError(root / "calibration", None, "folder missing",
                             "calibration/ holding Calib.toml or another calibration format")
    meta_file = root / META_FILENAME
    meta = load_meta(meta_file) if meta_file.is_file() else RecordingMeta()
    rig = load_recording_rig(root / "calibration", meta, image_sizes)
    paths = _plate_paths(root)
    extra = sorted(set(paths) - set(rig.names))
    if extra:
        raise RecordingError(root / "background", "cameras",
                             f"plates for {extra}, which are not in the calibration {list(rig.names)}",
                             "background/<camera>.png|.jpg|.mp4|.avi named like the cameras")
    plates = {n: (load_plate(paths[n], expected_size=rig[n].size, camera=n, max_frames=max_plate_frames)
                  if n in paths else None) for n in rig.names}
    return LiveSetup(root, meta, rig, plates)


def recording_videos(setup: LiveSetup) -> list[Path]:
    """The folder's own ``videos/<cam>.*``, one per rig camera, rig order (``--live`` alone).

    Raises
    ------
    RecordingError
        ``videos/`` is missing or lacks a video of some camera.
    """
    folder = setup.root / "videos"
    found: dict[str, Path] = {}
    if folder.is_dir():
        for p in natural_sorted([p for p in folder.iterdir() if p.is_file()]):
            if not p.name.startswith(".") and p.suffix.lower() in VIDEO_EXTENSIONS:
                found.setdefault(p.stem, p)
    missing = [n for n in setup.rig.names if n not in found]
    if missing:
        raise RecordingError(folder, "cameras", f"no video of {missing}",
                             "videos/<camera>.mp4|.avi for every calibrated camera to play them "
                             "live, or live SOURCES (camera indices, URLs, video files)")
    return [found[n] for n in setup.rig.names]


def live_observer(rig: CameraRig, plates: Mapping[str, np.ndarray | None],
                  config: TrackerConfig) -> Observer:
    """The observer of live frames: plate subtraction per observed camera, nothing sampled.

    Parameters
    ----------
    rig : CameraRig
    plates : mapping of str to ndarray of shape (H, W, 3) and dtype uint8, or None
        Camera name -> empty-scene plate, RGB.
    config : TrackerConfig
        ``observe.cameras`` chooses the cameras (default all); ``segmentation`` the
        subtraction.

    Returns
    -------
    Observer
        ``background_kinds`` ``"plate"`` for every camera; no static clutter.

    Raises
    ------
    InputError
        ``observe.cameras`` names an unknown camera, ``observe.background`` is
        ``"adaptive"``, or an observed camera has no plate.
    """
    oc = config.observe
    names: Sequence[str] = oc.cameras or rig.names
    unknown = [n for n in names if n not in rig.names]
    if unknown:
        raise InputError("observe.cameras", None, f"unknown cameras {unknown}",
                         f"names among {list(rig.names)}")
    if oc.background == "adaptive":
        raise InputError("observe.background", None, "'adaptive' with live sources",
                         "'plate' or 'auto' (live tracking subtracts background/<cam> plates)")
    lacking = [n for n in names if plates.get(n) is None]
    if lacking:
        raise InputError("background", None, f"no plate for cameras {lacking}",
                         "background/<cam>.png (an image of the empty scene) for every camera "
                         "tracked live: a live stream has no footage to learn a background from")
    segmenters = {n: PlateSegmenter(plates[n], config.segmentation) for n in names}
    return Observer(rig, config, segmenters, background_kinds=dict.fromkeys(names, "plate"))
