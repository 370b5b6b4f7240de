"""Find the parts of a recording folder (Pose2Sim's trial layout) without opening any of them.

::

    RECORDING/
      calibration/Calib.toml               (or anipose / EasyMocap / per-camera OpenCV files)
      videos/<cam>.mp4|.avi                or images/<cam>/<frame>.png|.jpg
      background/<cam>.png|.jpg|.mp4|.avi  optional empty-scene plate per camera
      recording.toml                       optional (see meta.py)
      ground_truth/joints.trc              optional; joints_P1.trc, joints_P2.trc... for several persons
      ground_truth/poses.json              optional

Camera names are the video file stems (``videos/cam1.avi`` -> ``"cam1"``) or the image
sub-folder names. Hidden files and files with other extensions are ignored. Nothing here
reads pixels or writes anything.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from tracker_core.errors import RecordingError
from tracker_core.recording.meta import META_FILENAME

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg")
_TRC_PATTERN = re.compile(r"^joints(_P\d+)?\.trc$", re.IGNORECASE)


def natural_key(text: str) -> tuple:
    """Sort key putting ``frame2`` before ``frame10`` (digit runs compare as integers)."""
    parts = re.split(r"(\d+)", text)
    return tuple(int(p) if i % 2 else p.lower() for i, p in enumerate(parts))


def natural_sorted(paths: list[Path]) -> list[Path]:
    """``paths`` sorted by file name in natural order."""
    return sorted(paths, key=lambda p: natural_key(p.name))


def list_images(folder: Path) -> list[Path]:
    """The .png/.jpg/.jpeg files directly in ``folder``, in natural order (hidden files skipped)."""
    return natural_sorted(
        [p for p in folder.iterdir() if p.is_file() and not p.name.startswith(".")
         and p.suffix.lower() in IMAGE_EXTENSIONS]
    )


@dataclass(frozen=True)
class RecordingLayout:
    """Where each part of a recording folder is; every path is absolute.

    Attributes
    ----------
    root : Path
        The recording folder.
    calibration : Path
        The ``calibration/`` folder (the calibration loader detects the format inside).
    videos : dict of str to Path
        Camera name -> video file; empty when the frames are image folders.
    image_folders : dict of str to Path
        Camera name -> folder of frames; empty when the frames are videos.
    backgrounds : dict of str to Path
        Camera name -> background plate (still image or video); cameras without one are absent.
    meta_file : Path or None
        ``recording.toml`` if present.
    ground_truth_trc : tuple of Path
        ``joints.trc`` or ``joints_P1.trc``, ``joints_P2.trc``... in natural order.
    ground_truth_poses : Path or None
        ``ground_truth/poses.json`` if present.
    """

    root: Path
    calibration: Path
    videos: dict[str, Path]
    image_folders: dict[str, Path]
    backgrounds: dict[str, Path]
    meta_file: Path | None
    ground_truth_trc: tuple[Path, ...]
    ground_truth_poses: Path | None

    @property
    def kind(self) -> str:
        """``"videos"`` or ``"images"``."""
        return "videos" if self.videos else "images"

    @property
    def camera_names(self) -> tuple[str, ...]:
        """Camera names found in videos/ or images/, in natural order."""
        names = self.videos or self.image_folders
        return tuple(sorted(names, key=natural_key))

    def frame_path(self, camera: str) -> Path:
        """The video file or image folder of ``camera``."""
        return (self.videos or self.image_folders)[camera]


def _by_stem(folder: Path, extensions: tuple[str, ...], what: str) -> dict[str, Path]:
    """Camera name -> file for the files in ``folder`` with one of ``extensions``."""
    found: dict[str, Path] = {}
    for p in natural_sorted([p for p in folder.iterdir() if p.is_file()]):
        if p.name.startswith(".") or p.suffix.lower() not in extensions:
            continue
        if p.stem in found:
            raise RecordingError(
                folder, p.stem, f"two {what} files for one camera ({found[p.stem].name}, {p.name})",
                f"one {what} file per camera",
            )
        found[p.stem] = p
    return found


def find_layout(folder: str | Path) -> RecordingLayout:
    """Locate the parts of the recording folder ``folder``.

    Raises
    ------
    RecordingError
        The folder or its calibration/ is missing, or it has neither videos nor image folders,
        or both, or a camera has two video/background files, or the ground truth is ambiguous.
    """
    root = Path(folder).expanduser().resolve()
    if not root.is_dir():
        raise RecordingError(root, None, "folder not found", "a recording folder (calibration/, videos/ or images/)")
    calibration = root / "calibration"
    if not calibration.is_dir():
        raise RecordingError(
            calibration, None, "folder missing",
            "calibration/ holding Calib.toml or another calibration format",
        )

    videos: dict[str, Path] = {}
    if (root / "videos").is_dir():
        videos = _by_stem(root / "videos", VIDEO_EXTENSIONS, "video")
    image_folders: dict[str, Path] = {}
    if (root / "images").is_dir():
        image_folders = {
            p.name: p
            for p in natural_sorted([p for p in (root / "images").iterdir() if p.is_dir()])
            if not p.name.startswith(".")
        }
    if not videos and not image_folders:
        raise RecordingError(
            root, "videos", "no videos/ with " + "/".join(VIDEO_EXTENSIONS) + " files and no images/<camera>/ folders",
            "videos/<camera>.mp4|.avi or images/<camera>/<frame>.png|.jpg",
        )
    if videos and image_folders:
        raise RecordingError(
            root, "videos", "both videos/ and images/ hold cameras",
            "only one of them (move the other out of the recording folder)",
        )

    backgrounds: dict[str, Path] = {}
    if (root / "background").is_dir():
        backgrounds = _by_stem(root / "background", IMAGE_EXTENSIONS + VIDEO_EXTENSIONS, "background")

    meta_file = root / META_FILENAME
    gt = root / "ground_truth"
    trc: tuple[Path, ...] = ()
    poses: Path | None = None
    if gt.is_dir():
        trc = tuple(natural_sorted([p for p in gt.iterdir() if p.is_file() and _TRC_PATTERN.match(p.name)]))
        if len(trc) > 1 and any(p.name.lower() == "joints.trc" for p in trc):
            raise RecordingError(
                gt, "joints.trc", "present together with per-person joints_P<k>.trc files",
                "either joints.trc (one person) or joints_P1.trc, joints_P2.trc...",
            )
        if (gt / "poses.json").is_file():
            poses = gt / "poses.json"
    return RecordingLayout(
        root=root,
        calibration=calibration,
        videos=videos,
        image_folders=image_folders,
        backgrounds=backgrounds,
        meta_file=meta_file if meta_file.is_file() else None,
        ground_truth_trc=trc,
        ground_truth_poses=poses,
    )
