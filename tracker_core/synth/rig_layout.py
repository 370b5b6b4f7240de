"""Where the synthetic cameras stand: evenly on a ring round the capture area, or as given.

Cameras are named ``cam01``, ``cam02``, ... in layout order, look at their target with image up
= world up (``Camera.look_at``), and have a focal length set by the horizontal field of view:
``focal_px = (width / 2) / tan(hfov / 2)``, square pixels, principal point at the image centre.
"""

from __future__ import annotations

import numpy as np

from tracker_core.geometry.camera import Camera
from tracker_core.geometry.rig import CameraRig
from tracker_core.synth.config import CameraPlacement, SynthConfig


def camera_name(index: int) -> str:
    """``cam01`` for index 0, ``cam02`` for 1, ..."""
    return f"cam{index + 1:02d}"


def focal_from_hfov(width: int, hfov_deg: float) -> float:
    """Focal length in pixels giving a horizontal field of view of ``hfov_deg`` over ``width`` px."""
    return (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)


def ring_placements(
    n_cameras: int,
    *,
    radius_m: float,
    height_m: float,
    target_height_m: float,
    hfov_deg: float,
    height_step_m: float = 0.0,
    start_deg: float = 0.0,
) -> tuple[CameraPlacement, ...]:
    """``n_cameras`` placements evenly spaced on a circle of ``radius_m`` round the world z axis.

    Camera i stands at azimuth ``start_deg + 360 i / n`` (counter-clockwise from +x), at height
    ``height_m`` (+ ``height_step_m`` for odd i), looking at (0, 0, target_height_m).
    """
    out = []
    for i in range(n_cameras):
        azimuth = np.radians(start_deg) + 2.0 * np.pi * i / n_cameras
        z = height_m + (height_step_m if i % 2 else 0.0)
        centre = (float(radius_m * np.cos(azimuth)), float(radius_m * np.sin(azimuth)), float(z))
        out.append(CameraPlacement(centre, (0.0, 0.0, float(target_height_m)), float(hfov_deg)))
    return tuple(out)


def distortion_for(index: int, coefficients: tuple[float, ...], *, jitter: float, seed: int) -> np.ndarray:
    """Distortion (5,) of camera ``index``: ``coefficients`` scaled by 1 + U(-jitter, jitter) each (seeded)."""
    rng = np.random.default_rng([int(seed), 7919, int(index)])
    return np.asarray(coefficients, dtype=np.float64) * (1.0 + rng.uniform(-jitter, jitter, size=len(coefficients)))


def rig_from_placements(
    placements: tuple[CameraPlacement, ...],
    *,
    width: int,
    height: int,
    distortions: tuple[np.ndarray, ...] | None = None,
) -> CameraRig:
    """A rig of ``width`` x ``height`` cameras at ``placements`` (optionally with distortion each)."""
    cameras = []
    for i, p in enumerate(placements):
        dist = np.zeros(5) if distortions is None else np.asarray(distortions[i], dtype=np.float64)
        if np.linalg.norm(np.subtract(p.target_m, p.centre_m)) < 1e-6:
            raise ValueError(f"camera {camera_name(i)}: centre_m equals target_m {p.centre_m}, expected distinct points")
        cameras.append(
            Camera.look_at(
                camera_name(i),
                width,
                height,
                centre_in_world=np.asarray(p.centre_m, dtype=np.float64),
                target_in_world=np.asarray(p.target_m, dtype=np.float64),
                focal_px=focal_from_hfov(width, p.hfov_deg),
                dist=dist,
            )
        )
    return CameraRig(tuple(cameras))


def rig_for_config(config: SynthConfig) -> CameraRig:
    """The cameras a config asks for (ring or explicit, with distortion when enabled)."""
    if config.layout == "explicit":
        placements = config.cameras
    else:
        placements = ring_placements(
            config.n_cameras,
            radius_m=config.ring_radius_m,
            height_m=config.ring_height_m,
            target_height_m=config.target_height_m,
            hfov_deg=config.hfov_deg,
            height_step_m=config.ring_height_step_m,
            start_deg=config.ring_start_deg,
        )
    distortions = None
    if config.distortion:
        distortions = tuple(
            distortion_for(i, config.distortion_coefficients, jitter=config.distortion_jitter, seed=config.seed)
            for i in range(len(placements))
        )
    return rig_from_placements(placements, width=config.width, height=config.height, distortions=distortions)
