"""A recording: calibrated cameras, their synchronised frames, plates and ground truth.

``load_recording(folder)`` checks everything that can be checked without decoding the whole
footage twice (each video is decoded once, with ``grab()``, to count its frames) and raises a
``RecordingError`` naming the file, the field and what was expected for each problem. It never
writes into the recording folder.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tracker_core.errors import RecordingError
from tracker_core.geometry.rig import CameraRig
from tracker_core.recording.background import DEFAULT_PLATE_FRAMES, load_plate
from tracker_core.recording.frames import FrameSource, ImageFolderFrames, VideoFrames, probe_video, read_image
from tracker_core.recording.layout import IMAGE_EXTENSIONS, RecordingLayout, find_layout
from tracker_core.recording.meta import META_FILENAME, RecordingMeta, load_meta
from tracker_core.recording.multiview import FPS_TOLERANCE, MultiViewFrames


@dataclass(frozen=True, eq=False)
class Recording:
    """One loaded recording folder.

    Attributes
    ----------
    root : Path
        The recording folder (absolute).
    meta : RecordingMeta
        ``recording.toml`` (or the defaults).
    rig : CameraRig
        Calibrated cameras, world metres, Z up; their order is the order of every per-camera tuple.
    frames : MultiViewFrames
        Synchronised frames, (H, W, 3) uint8 RGB per camera.
    layout : RecordingLayout
        Where each file is.
    fps : float
        Frames per second: ``recording.toml``'s fps, else the videos'.
    ground_truth_trc : tuple of Path
        ``ground_truth/joints.trc`` or ``joints_P1.trc``... (one per person), possibly empty.
    ground_truth_poses : Path or None
        ``ground_truth/poses.json`` if present.
    max_plate_frames : int
        Frames sampled from a background video for its median plate.

    Built by ``load_recording``; ``close()`` (or ``with``) releases the decoders.
    """

    root: Path
    meta: RecordingMeta
    rig: CameraRig
    frames: MultiViewFrames
    layout: RecordingLayout
    fps: float
    ground_truth_trc: tuple[Path, ...] = ()
    ground_truth_poses: Path | None = None
    max_plate_frames: int = DEFAULT_PLATE_FRAMES
    _plates: dict[str, np.ndarray] = field(default_factory=dict, init=False, repr=False)
    _plates_lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    @property
    def name(self) -> str:
        """``recording.toml``'s name, else the folder's name."""
        return self.meta.name or self.root.name

    @property
    def n_frames(self) -> int:
        return self.frames.n_frames

    @property
    def duration_secs(self) -> float:
        return self.n_frames / self.fps

    @property
    def persons(self) -> int:
        return self.meta.persons

    @property
    def camera_names(self) -> tuple[str, ...]:
        return self.rig.names

    @property
    def background_paths(self) -> dict[str, Path]:
        """Camera name -> plate file, for the cameras that have one."""
        return dict(self.layout.backgrounds)

    def background(self, camera: str) -> np.ndarray | None:
        """Camera ``camera``'s empty-scene plate, (H, W, 3) uint8 RGB read-only, or None.

        A video plate is the per-pixel median of up to ``max_plate_frames`` evenly spaced
        frames, computed on first use and kept.
        """
        if camera not in self.rig.names:
            raise KeyError(f"camera {camera!r} not in recording {list(self.rig.names)}")
        path = self.layout.backgrounds.get(camera)
        if path is None:
            return None
        with self._plates_lock:
            if camera not in self._plates:
                self._plates[camera] = load_plate(
                    path, expected_size=self.rig[camera].size, camera=camera, max_frames=self.max_plate_frames
                )
            return self._plates[camera]

    @property
    def backgrounds(self) -> dict[str, np.ndarray | None]:
        """Camera name -> plate or None, every camera in rig order (computes missing medians)."""
        return {name: self.background(name) for name in self.rig.names}

    def close(self) -> None:
        """Release the video decoders."""
        self.frames.close()

    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"Recording({self.name!r}, {len(self.rig)} cameras {list(self.rig.names)}, "
            f"{self.n_frames} frames at {self.fps:g} fps, {self.persons} person(s))"
        )


# recording.toml's up_axis -> load_calibration's flip_up ("y" is rotated here, after loading).
_FLIP_UP: dict[str, bool | str] = {"z": False, "-z": True, "y": False, "auto": "auto"}


def load_recording_rig(calibration: Path, meta: RecordingMeta,
                       image_sizes: dict[str, tuple[int, int]] | None = None) -> CameraRig:
    """A recording's calibrated cameras, world Z up: ``load_calibration`` of ``calibration``
    with ``recording.toml``'s ``up_axis`` applied (``"y"`` rotated to Z up after loading).
    Shared by :func:`load_recording` and the live setup (which reads no footage)."""
    from tracker_core.calibration import load_calibration  # lazily: a sibling package

    rig = load_calibration(calibration, image_sizes=image_sizes, flip_up=_FLIP_UP[meta.up_axis])
    return rig_with_y_up_made_z_up(rig) if meta.up_axis == "y" else rig


def rig_with_y_up_made_z_up(rig: CameraRig) -> CameraRig:
    """The rig in a world rotated +90 degrees about X, so that the old +Y (up) becomes +Z.

    ``p_new = R p_old`` with ``R = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]``: (x, y, z) -> (x, -z, y);
    right-handed, and a Y-up floor y = 0 becomes z = 0. ``camera_from_new = camera_from_old @ old_from_new``.
    """
    old_from_new = np.eye(4)
    old_from_new[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]).T
    return CameraRig(tuple(c.with_pose(c.camera_from_world @ old_from_new) for c in rig))


def _open_sources(layout: RecordingLayout, meta: RecordingMeta) -> dict[str, FrameSource]:
    sources: dict[str, FrameSource] = {}
    try:
        for name in layout.camera_names:
            path = layout.frame_path(name)
            sources[name] = VideoFrames(path) if layout.videos else ImageFolderFrames(path, fps=meta.fps)
    except BaseException:
        for s in sources.values():
            s.close()
        raise
    return sources


def _check_cameras(layout: RecordingLayout, rig: CameraRig, sizes: dict[str, tuple[int, int]]) -> None:
    folder = layout.root / layout.kind
    found, calibrated = set(layout.camera_names), set(rig.names)
    if found != calibrated:
        only_frames = sorted(found - calibrated)
        only_calib = sorted(calibrated - found)
        detail = []
        if only_frames:
            detail.append(f"not calibrated: {only_frames}")
        if only_calib:
            detail.append(f"calibrated but without footage: {only_calib}")
        raise RecordingError(
            folder, "cameras",
            f"{layout.kind}/ has {list(layout.camera_names)} but {layout.calibration} has {list(rig.names)} "
            f"({'; '.join(detail)})",
            "the same camera names in both",
        )
    for cam in rig:
        if sizes[cam.name] != cam.size:
            w, h = sizes[cam.name]
            raise RecordingError(
                layout.frame_path(cam.name), "size", f"{w}x{h} px",
                f"{cam.width}x{cam.height} px, the size of camera {cam.name!r} in the calibration",
            )
    extra = sorted(set(layout.backgrounds) - calibrated)
    if extra:
        raise RecordingError(
            layout.root / "background", "cameras", f"plates for {extra}, which are not in the calibration {list(rig.names)}",
            "background/<camera>.png|.jpg|.mp4|.avi named like the cameras",
        )


def _probe_plates(layout: RecordingLayout, rig: CameraRig) -> dict[str, np.ndarray]:
    """Check every plate's size now (cheaply); return the still plates, already decoded."""
    stills: dict[str, np.ndarray] = {}
    for name, path in layout.backgrounds.items():
        if path.suffix.lower() in IMAGE_EXTENSIONS:
            plate = read_image(path)
            size = (int(plate.shape[1]), int(plate.shape[0]))
            plate.setflags(write=False)
            stills[name] = plate
        else:
            _, size, _ = probe_video(path)
        if size != rig[name].size:
            raise RecordingError(
                path, "size", f"{size[0]}x{size[1]} px",
                f"{rig[name].width}x{rig[name].height} px (the image size of camera {name!r})",
            )
    return stills


def _resolve_fps(layout: RecordingLayout, meta: RecordingMeta, frames: MultiViewFrames) -> float:
    if meta.fps is not None and frames.fps is not None and layout.videos:
        if abs(frames.fps / meta.fps - 1.0) > FPS_TOLERANCE:
            raise RecordingError(
                meta.source, "fps", f"{meta.fps:g} but the videos run at {frames.fps:g} fps",
                f"the videos' rate within {100 * FPS_TOLERANCE:g}% (or leave fps out)",
            )
    fps = meta.fps if meta.fps is not None else frames.fps
    if fps is None or not math.isfinite(fps):
        raise RecordingError(
            layout.root / META_FILENAME, "fps", f"not given, and {layout.kind}/ carries no frame rate",
            "fps = <frames per second> in recording.toml",
        )
    return float(fps)


def _check_ground_truth(layout: RecordingLayout, meta: RecordingMeta) -> None:
    trc = layout.ground_truth_trc
    if trc and len(trc) != meta.persons:
        raise RecordingError(
            layout.root / "ground_truth", "joints*.trc",
            f"{len(trc)} file(s) ({', '.join(p.name for p in trc)}) for {meta.persons} person(s)",
            "one TRC per person (joints.trc, or joints_P1.trc ... joints_P<persons>.trc), "
            "or set persons in recording.toml",
        )


def load_recording(
    folder: str | Path,
    *,
    trim: bool = False,
    cache_frames: int = 8,
    workers: int | None = None,
    max_plate_frames: int = DEFAULT_PLATE_FRAMES,
) -> Recording:
    """Load a recording folder (Pose2Sim trial layout, see ``layout.py``).

    Parameters
    ----------
    folder : str or Path
        The recording folder.
    trim : bool
        False (default, strict): cameras with different frame counts are an error.
        True: truncate all to the shortest and log a warning.
    cache_frames : int
        Multi-view frames kept in the LRU cache (the workbench scrubs back and forth).
    workers : int or None
        Decoding threads (None: one per camera, at most the CPU count).
    max_plate_frames : int
        Frames sampled from a background video for its median plate.

    Raises
    ------
    RecordingError
        Missing parts, unreadable footage, cameras that differ between footage and calibration
        (in names, sizes, frame counts or rates), a bad ``recording.toml``, mismatched plates.
    CalibrationError
        The calibration itself is malformed (from ``tracker_core.calibration``).
    """
    layout = find_layout(folder)
    meta = load_meta(layout.meta_file) if layout.meta_file is not None else RecordingMeta()
    _check_ground_truth(layout, meta)
    sources = _open_sources(layout, meta)
    try:
        sizes = {name: s.size for name, s in sources.items()}
        rig = load_recording_rig(layout.calibration, meta, sizes)
        _check_cameras(layout, rig, sizes)
        stills = _probe_plates(layout, rig)
        frames = MultiViewFrames(
            {name: sources[name] for name in rig.names}, trim=trim, cache_frames=cache_frames, workers=workers
        )
        fps = _resolve_fps(layout, meta, frames)
    except BaseException:
        for s in sources.values():
            s.close()
        raise
    recording = Recording(
        root=layout.root,
        meta=meta,
        rig=rig,
        frames=frames,
        layout=layout,
        fps=fps,
        ground_truth_trc=layout.ground_truth_trc,
        ground_truth_poses=layout.ground_truth_poses,
        max_plate_frames=max_plate_frames,
    )
    recording._plates.update(stills)
    return recording
