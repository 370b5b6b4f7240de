"""What a synthetic recording is made of: one frozen config with every default in one place.

``SynthConfig`` is plain data (numbers, strings, tuples), so it round-trips through the
``[synth]`` table of ``recording.toml`` (:meth:`SynthConfig.to_dict` / :meth:`SynthConfig.from_dict`);
a changed copy is made with :func:`dataclasses.replace`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

from tracker_core.errors import InputError

_SOURCE = "SynthConfig"
_MOTIONS = ("walk", "sit", "wave", "two-people")


@dataclass(frozen=True)
class CameraPlacement:
    """One camera of an explicit layout.

    Attributes
    ----------
    centre_m : (x, y, z), metres, world
        Optical centre.
    target_m : (x, y, z), metres, world
        Point the optical axis goes through.
    hfov_deg : float
        Horizontal field of view in degrees (sets the focal length for the image width).
    """

    centre_m: tuple[float, float, float]
    target_m: tuple[float, float, float] = (0.0, 0.0, 1.0)
    hfov_deg: float = 60.0


@dataclass(frozen=True)
class SynthConfig:
    """Everything that defines a synthetic recording; same config, same output.

    Attributes
    ----------
    motion : str
        ``"walk"``, ``"sit"``, ``"wave"``, ``"two-people"`` or ``"bvh:PATH"``.
    n_cameras, width, height : int
        Number of cameras (ring layout) and image size in pixels.
    n_frames : int
    fps : float
        Frames per second.
    seed : int
        Seeds the motion and every noise draw.
    name : str
        Recording name; empty means ``"synth-<motion>"``.
    layout : str
        ``"ring"`` (cameras evenly spaced on a circle round the origin) or ``"explicit"``
        (``cameras`` gives each placement).
    ring_radius_m, ring_height_m : float
        Ring radius and camera height, metres.
    ring_height_step_m : float
        Odd-numbered cameras sit this much higher than even ones (vertical baseline).
    ring_start_deg : float
        Azimuth of cam01 on the ring, degrees from the world x axis, counter-clockwise.
    target_height_m : float
        Ring cameras look at (0, 0, target_height_m).
    hfov_deg : float
        Horizontal field of view of ring cameras, degrees.
    cameras : tuple of CameraPlacement
        Used when ``layout == "explicit"``.
    distortion : bool
        Give every camera lens distortion (written into the calibration).
    distortion_coefficients : tuple of 5 float
        OpenCV (k1, k2, p1, p2, k3) of the cameras when ``distortion`` is on.
    distortion_jitter : float
        Relative per-camera random variation of those coefficients (seeded).
    noise_sigma : float
        Gaussian sensor noise, standard deviation in 8-bit intensity levels (0 = none).
    light_direction : (x, y, z)
        Direction the (directional) light travels, world frame; z must be negative.
    ambient : float in [0, 1]
        Ambient fraction of the Lambert shading.
    shadow_strength : float in [0, 1]
        How much the floor darkens in the actor's full shadow.
    shadow_softness_m : float
        Standard deviation of the shadow's blur on the floor, metres.
    room_half_size_m, room_height_m : float
        The room: floor and walls at |x|, |y| = half size, a ceiling at room height.
    floor_tile_m : float
        Edge of the floor's checker tiles, metres.
    plate_supersampling : int
        Samples per pixel side when ray-casting the static background (anti-aliasing).
    """

    motion: str = "walk"
    n_cameras: int = 4
    width: int = 640
    height: int = 480
    n_frames: int = 150
    fps: float = 30.0
    seed: int = 0
    name: str = ""
    layout: str = "ring"
    ring_radius_m: float = 4.5
    ring_height_m: float = 2.0
    ring_height_step_m: float = 0.3
    ring_start_deg: float = 0.0
    target_height_m: float = 1.0
    hfov_deg: float = 60.0
    cameras: tuple[CameraPlacement, ...] = ()
    distortion: bool = False
    distortion_coefficients: tuple[float, float, float, float, float] = (-0.12, 0.035, 0.0006, -0.0004, 0.0)
    distortion_jitter: float = 0.2
    noise_sigma: float = 2.0
    light_direction: tuple[float, float, float] = (0.35, 0.25, -1.0)
    ambient: float = 0.4
    shadow_strength: float = 0.45
    shadow_softness_m: float = 0.04
    room_half_size_m: float = 7.0
    room_height_m: float = 4.0
    floor_tile_m: float = 0.5
    plate_supersampling: int = 2

    def __post_init__(self) -> None:
        def bad(field: str, problem: str, expected: str) -> InputError:
            return InputError(_SOURCE, field, problem, expected)

        base = self.motion.split(":", 1)[0]
        if base not in (*_MOTIONS, "bvh") or (base == "bvh" and not self.motion[4:]):
            raise bad("motion", f"{self.motion!r}", f"one of {', '.join(_MOTIONS)} or 'bvh:PATH'")
        for name in ("n_cameras", "width", "height", "n_frames", "plate_supersampling"):
            if int(getattr(self, name)) < 1:
                raise bad(name, f"{getattr(self, name)}", "a positive integer")
        if self.width < 16 or self.height < 16:
            raise bad("width/height", f"{self.width}x{self.height}", "at least 16x16 pixels")
        for name in ("fps", "ring_radius_m", "ring_height_m", "hfov_deg", "room_half_size_m", "room_height_m",
                     "floor_tile_m", "shadow_softness_m"):
            if not float(getattr(self, name)) > 0.0:
                raise bad(name, f"{getattr(self, name)}", "a positive number")
        if not 0.0 < self.hfov_deg < 170.0:
            raise bad("hfov_deg", f"{self.hfov_deg}", "between 0 and 170 degrees")
        if self.layout not in ("ring", "explicit"):
            raise bad("layout", f"{self.layout!r}", "'ring' or 'explicit'")
        if self.layout == "explicit" and not self.cameras:
            raise bad("cameras", "empty with layout 'explicit'", "at least one CameraPlacement")
        if self.layout == "ring" and self.ring_radius_m >= self.room_half_size_m:
            raise bad("ring_radius_m", f"{self.ring_radius_m} m", f"less than room_half_size_m ({self.room_half_size_m} m)")
        if len(self.distortion_coefficients) != 5:
            raise bad("distortion_coefficients", f"{len(self.distortion_coefficients)} values", "5 (k1, k2, p1, p2, k3)")
        if len(self.light_direction) != 3 or not self.light_direction[2] < 0.0:
            raise bad("light_direction", f"{self.light_direction}", "(x, y, z) with z < 0 (light from above)")
        for name in ("ambient", "shadow_strength"):
            if not 0.0 <= float(getattr(self, name)) <= 1.0:
                raise bad(name, f"{getattr(self, name)}", "a number in [0, 1]")
        if self.noise_sigma < 0.0:
            raise bad("noise_sigma", f"{self.noise_sigma}", "a number >= 0")

    @property
    def recording_name(self) -> str:
        """``name``, or ``"synth-<motion>"`` when it is empty."""
        return self.name or f"synth-{self.motion.split(':', 1)[0]}"

    @property
    def camera_count(self) -> int:
        """Number of cameras the layout gives."""
        return len(self.cameras) if self.layout == "explicit" else self.n_cameras

    def to_dict(self) -> dict[str, Any]:
        """Plain TOML-ready data (tuples as lists, placements as tables)."""
        data = asdict(self)
        data["cameras"] = [{k: list(v) if isinstance(v, tuple) else v for k, v in c.items()} for c in data["cameras"]]
        return {k: list(v) if isinstance(v, tuple) else v for k, v in data.items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SynthConfig":
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InputError(_SOURCE, None, f"unknown keys {unknown}", f"a subset of {sorted(known)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        if "cameras" in values:
            values["cameras"] = tuple(
                CameraPlacement(tuple(c["centre_m"]), tuple(c.get("target_m", (0.0, 0.0, 1.0))), c.get("hfov_deg", 60.0))
                for c in values["cameras"]
            )
        return cls(**values)
