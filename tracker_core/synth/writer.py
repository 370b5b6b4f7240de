"""Synthetic recordings: render the actors in the room for every camera and write the layout.

::

    OUT/
      videos/<cam>.mp4                   mp4v, RGB frames written as BGR
      background/<cam>.png               the empty room, with its own noise draw
      calibration/Calib.toml             Pose2Sim format (with the lens distortion if any)
      recording.toml                     name, fps, up_axis = "z", persons, [synth] = the config
      ground_truth/joints.trc            (joints_P1.trc, joints_P2.trc... for several persons)
      ground_truth/poses.json            per-frame DOF of every person
      ground_truth/dimensions.toml       the actor's BodyDimensions (dimensions_P1.toml...)

:class:`SynthScene` holds everything static (cameras, lens warps, noise-free plates, actors,
chair) and renders one frame at a time, with the label images that say which person, link or
prop each pixel shows. :func:`synthesize` writes into a temporary folder beside ``OUT`` and
renames it into place, so ``OUT`` is either complete or absent. The same config gives the same
bytes for every PNG, TRC, JSON and TOML; sensor noise is drawn from generators seeded by
(seed, camera, frame), so it does not depend on rendering order.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import tomli_w

from tracker_core.body.dimensions import save_dimensions
from tracker_core.body.kinematics import forward_kinematics
from tracker_core.body.markers import MARKER_NAMES
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import DEFAULT_SKELETON, Skeleton
from tracker_core.calibration import write_calib_toml
from tracker_core.errors import InputError
from tracker_core.geometry.rig import CameraRig
from tracker_core.io import trc_paths_for_persons, write_text_atomic, write_trc
from tracker_core.synth.actor import Actor, build_actor
from tracker_core.synth.config import SynthConfig
from tracker_core.synth.motions import Motion, make_motion
from tracker_core.synth.raster import LensWarp, Mesh, face_normals, lambert, render_layer
from tracker_core.synth.rig_layout import rig_for_config
from tracker_core.synth.scene import Plate, Room, chair_mesh, render_plate, shadow_map

_PLATE_STREAM = 0x504C  # noise stream of the plates ("PL"); frames use stream 0


def noisy_uint8(rgb: np.ndarray, sigma: float, *, seed: int, camera: int, frame: int, stream: int = 0) -> np.ndarray:
    """(H, W, 3) float [0, 1] -> uint8 RGB with Gaussian noise of ``sigma`` levels, rounded and clipped.

    The noise generator is seeded from (seed, stream, camera, frame) alone, so a frame's noise
    does not depend on what was drawn before. OpenCV's ``randn`` is used for speed (4x numpy's);
    its generator state is set right before each draw.
    """
    levels = np.asarray(rgb, dtype=np.float32) * np.float32(255.0)
    if sigma > 0:
        state = np.random.SeedSequence([int(seed), int(stream), int(camera), int(frame)]).generate_state(1)[0]
        noise = np.empty_like(levels)
        cv2.setRNGSeed(int(state) & 0x7FFFFFFF)
        cv2.randn(noise.reshape(noise.shape[0], -1), 0.0, float(sigma))  # one channel: every sample
        levels += noise
    return np.clip(levels + np.float32(0.5), 0.0, 255.0).astype(np.uint8)


@dataclass(frozen=True)
class RenderedView:
    """One camera's frame: ``image`` (H, W, 3) uint8 RGB and ``labels`` (H, W) int32 (see raster.person_label)."""

    image: np.ndarray
    labels: np.ndarray


@dataclass(frozen=True, eq=False)
class SynthScene:
    """Everything static about a synthetic recording, ready to render frames.

    Attributes
    ----------
    config : SynthConfig
    rig : CameraRig
    motion : Motion
        Poses [frame][person] and the actors' dimensions.
    skeleton : Skeleton
    actors : tuple of Actor, one per person
    props : Mesh or None
        The chair (``motion.props["chair"]``), or None.
    room : Room
    warps : tuple of LensWarp, one per camera
    plates : tuple of Plate, one per camera (noise-free)
    """

    config: SynthConfig
    rig: CameraRig
    motion: Motion
    skeleton: Skeleton
    actors: tuple[Actor, ...]
    props: Mesh | None
    room: Room
    warps: tuple[LensWarp, ...]
    plates: tuple[Plate, ...]

    @classmethod
    def from_config(cls, config: SynthConfig, *, skeleton: Skeleton = DEFAULT_SKELETON) -> "SynthScene":
        """Build the motion, cameras, actors, chair and plates a config asks for."""
        motion = make_motion(config.motion, n_frames=config.n_frames, fps=config.fps, seed=config.seed, skeleton=skeleton)
        rig = rig_for_config(config)
        actors = tuple(build_actor(skeleton, dims, person=p) for p, dims in enumerate(motion.dims))
        chair = motion.props.get("chair") if motion.props else None
        props = None
        if chair is not None:
            size = {k: float(chair[k]) for k in ("seat_depth", "seat_width") if k in chair}
            props = chair_mesh(tuple(chair["position"]), float(chair["yaw"]), float(chair["seat_height"]), **size)
        room = Room.from_config(config)
        warps = tuple(LensWarp.for_camera(cam) for cam in rig)
        plates = tuple(render_plate(w, room, supersampling=config.plate_supersampling) for w in warps)
        return cls(config, rig, motion, skeleton, actors, props, room, warps, plates)

    @property
    def n_frames(self) -> int:
        return len(self.motion.poses)

    def world_from_link(self, frame: int) -> list[np.ndarray]:
        """Link frames (L, 4, 4) of every person at ``frame``."""
        return [forward_kinematics(self.skeleton, dims, pose).world_from_link
                for dims, pose in zip(self.motion.dims, self.motion.poses[frame])]

    def foreground(self, frame: int) -> Mesh:
        """Every actor (posed at ``frame``) and the props, as one world mesh."""
        meshes = [a.posed(w) for a, w in zip(self.actors, self.world_from_link(frame))]
        return Mesh.concatenate(meshes + ([self.props] if self.props is not None else []))

    def plate_image(self, camera: int) -> np.ndarray:
        """The background plate of camera ``camera`` as written: (H, W, 3) uint8 RGB, own noise draw."""
        c = self.config
        return noisy_uint8(self.plates[camera].rgb, c.noise_sigma, seed=c.seed, camera=camera, frame=0, stream=_PLATE_STREAM)

    def render(self, frame: int) -> tuple[RenderedView, ...]:
        """Frame ``frame`` in every camera (noisy uint8 RGB images and label images)."""
        c = self.config
        mesh = self.foreground(frame)
        rgb = lambert(mesh.albedo, face_normals(mesh.vertices, mesh.faces), self.room.light_direction, ambient=c.ambient)
        shadow = shadow_map(mesh.vertices, mesh.faces, self.room.light_direction, softness_m=c.shadow_softness_m)
        out = []
        for k, (warp, plate) in enumerate(zip(self.warps, self.plates)):
            background = plate.rgb * (1.0 - c.shadow_strength * shadow.sample(plate.floor_xy))[..., None]
            layer = render_layer(warp, mesh.vertices, mesh.faces, rgb, mesh.labels)
            image = noisy_uint8(layer.over(background), c.noise_sigma, seed=c.seed, camera=k, frame=frame)
            out.append(RenderedView(image, layer.labels))
        return tuple(out)


@dataclass(frozen=True)
class SynthSummary:
    """What :func:`synthesize` wrote and how long it took.

    Attributes
    ----------
    out_folder : Path
    videos, backgrounds : tuple of Path, one per camera
    calibration, recording_toml, poses : Path
    trc, dimensions : tuple of Path, one per person
    n_frames, n_cameras, n_persons : int
    seconds_total : float
        Wall time of the whole call, seconds.
    seconds_render : float
        Rendering the frames (not the plates, not encoding), seconds.
    seconds_encode : float
        Writing video frames, seconds.
    """

    out_folder: Path
    videos: tuple[Path, ...]
    backgrounds: tuple[Path, ...]
    calibration: Path
    recording_toml: Path
    trc: tuple[Path, ...]
    poses: Path
    dimensions: tuple[Path, ...]
    n_frames: int
    n_cameras: int
    n_persons: int
    seconds_total: float
    seconds_render: float
    seconds_encode: float

    @property
    def render_seconds_per_frame(self) -> float:
        """Rendering time per frame (all cameras), seconds."""
        return self.seconds_render / max(self.n_frames, 1)

    @property
    def seconds_per_frame(self) -> float:
        """Total wall time per frame, seconds."""
        return self.seconds_total / max(self.n_frames, 1)


def poses_document(skeleton: Skeleton, motion: Motion) -> dict:
    """The ``ground_truth/poses.json`` document: fps, DOF names and every frame's poses per person."""
    return {
        "fps": float(motion.fps),
        "dof_names": list(skeleton.dof_names),
        "frames": [{"frame": i, "persons": [p.to_dict(skeleton) for p in poses]} for i, poses in enumerate(motion.poses)],
    }


def load_ground_truth_poses(path: str | Path, skeleton: Skeleton = DEFAULT_SKELETON) -> list[list[Pose]]:
    """Read ``ground_truth/poses.json``: poses [frame][person]."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        frames = data["frames"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InputError(path, "frames", f"unreadable ({exc})", "the JSON written by synthesize") from None
    return [[Pose.from_dict(skeleton, p, source=f"{path}: frames[{i}].persons[{k}]") for k, p in enumerate(f["persons"])]
            for i, f in enumerate(frames)]


def _check_target(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out}: exists and is not a folder, expected a folder path for the recording")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise FileExistsError(f"{out}: folder is not empty, expected an empty or new folder (or overwrite=True)")


def _write_all(tmp: Path, scene: SynthScene) -> tuple[float, float]:
    """Write the whole layout into ``tmp``; returns (render seconds, encode seconds)."""
    c, rig, motion, skeleton = scene.config, scene.rig, scene.motion, scene.skeleton
    for sub in ("videos", "background", "calibration", "ground_truth"):
        (tmp / sub).mkdir()
    write_calib_toml(tmp / "calibration" / "Calib.toml", rig)
    for k, cam in enumerate(rig):
        if not cv2.imwrite(str(tmp / "background" / f"{cam.name}.png"), cv2.cvtColor(scene.plate_image(k), cv2.COLOR_RGB2BGR)):
            raise OSError(f"{tmp / 'background' / cam.name}.png: cv2.imwrite failed")
    n_persons = len(motion.dims)
    meta = {"name": c.recording_name, "fps": float(c.fps), "up_axis": "z", "persons": n_persons, "synth": c.to_dict()}
    write_text_atomic(tmp / "recording.toml", tomli_w.dumps(meta))
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")
    writers = []
    for cam in rig:
        w = cv2.VideoWriter(str(tmp / "videos" / f"{cam.name}.mp4"), fourcc, float(c.fps), (cam.width, cam.height))
        if not w.isOpened():
            raise RuntimeError(f"{tmp / 'videos' / cam.name}.mp4: cv2.VideoWriter cannot open codec mp4v, expected an OpenCV build with FFmpeg")
        writers.append(w)
    markers = np.zeros((n_persons, scene.n_frames, len(MARKER_NAMES), 3))
    t_render = t_encode = 0.0
    try:
        for i in range(scene.n_frames):
            t0 = time.perf_counter()
            views = scene.render(i)
            for p, (dims, pose) in enumerate(zip(motion.dims, motion.poses[i])):
                markers[p, i] = forward_kinematics(skeleton, dims, pose).markers
            t1 = time.perf_counter()
            for w, view in zip(writers, views):
                w.write(cv2.cvtColor(view.image, cv2.COLOR_RGB2BGR))
            t_render, t_encode = t_render + t1 - t0, t_encode + time.perf_counter() - t1
    finally:
        for w in writers:
            w.release()
    gt = tmp / "ground_truth"
    for p, path in enumerate(trc_paths_for_persons(gt, n_persons)):
        write_trc(path, MARKER_NAMES, markers[p], c.fps)
    for p, path in enumerate(_dimension_paths(gt, n_persons)):
        save_dimensions(path, motion.dims[p])
    write_text_atomic(gt / "poses.json", json.dumps(poses_document(skeleton, motion), indent=1) + "\n")
    return t_render, t_encode


def _dimension_paths(folder: Path, n_persons: int) -> tuple[Path, ...]:
    if n_persons == 1:
        return (folder / "dimensions.toml",)
    return tuple(folder / f"dimensions_P{i}.toml" for i in range(1, n_persons + 1))


def synthesize(out_folder: str | Path, config: SynthConfig = SynthConfig(), *, overwrite: bool = False,
               skeleton: Skeleton = DEFAULT_SKELETON) -> SynthSummary:
    """Render and write a synthetic recording (layout in the module docstring).

    Parameters
    ----------
    out_folder : str or Path
        The recording folder to create; it must not exist or be empty unless ``overwrite``.
    config : SynthConfig
    overwrite : bool, keyword-only
        Replace an existing non-empty ``out_folder`` (only once the new one is complete).
    skeleton : Skeleton, keyword-only

    Raises
    ------
    FileExistsError
        ``out_folder`` is a file, or a non-empty folder and ``overwrite`` is False.
    """
    t_start = time.perf_counter()
    out = Path(out_folder).expanduser().absolute()
    _check_target(out, overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    scene = SynthScene.from_config(config, skeleton=skeleton)
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        t_render, t_encode = _write_all(tmp, scene)
        _check_target(out, overwrite)
        old = None
        if out.is_dir():
            old = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
            out.rename(old)
        tmp.rename(out)
        if old is not None:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    n_persons = len(scene.motion.dims)
    names = scene.rig.names
    return SynthSummary(
        out_folder=out,
        videos=tuple(out / "videos" / f"{n}.mp4" for n in names),
        backgrounds=tuple(out / "background" / f"{n}.png" for n in names),
        calibration=out / "calibration" / "Calib.toml",
        recording_toml=out / "recording.toml",
        trc=trc_paths_for_persons(out / "ground_truth", n_persons),
        poses=out / "ground_truth" / "poses.json",
        dimensions=_dimension_paths(out / "ground_truth", n_persons),
        n_frames=scene.n_frames,
        n_cameras=len(scene.rig),
        n_persons=n_persons,
        seconds_total=time.perf_counter() - t_start,
        seconds_render=t_render,
        seconds_encode=t_encode,
    )
