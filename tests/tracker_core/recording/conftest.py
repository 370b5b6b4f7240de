"""Real footage for the recording tests: small videos and image folders whose frames say their index.

Each frame ``i`` carries its index twice: as 8 binary cells across the top 16 rows (black = 0,
white = 1, least significant bit first) and as a solid grey level ``10 * (i % 25)`` in the rest
of the image. Both survive mp4v/MJPG compression, so ``frame_index(image)`` tells which frame a
decoder really returned.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

W, H = 64, 48
BITS = 8


def pattern(i: int, size: tuple[int, int] = (W, H)) -> np.ndarray:
    """Frame ``i`` as (H, W, 3) uint8 RGB."""
    w, h = size
    img = np.full((h, w, 3), 10 * (i % 25), np.uint8)
    cell = w // BITS
    for b in range(BITS):
        img[:16, b * cell:(b + 1) * cell] = 255 if (i >> b) & 1 else 0
    return img


def frame_index(img: np.ndarray) -> int:
    """The index ``pattern`` wrote into ``img`` (read back from the binary cells)."""
    cell = img.shape[1] // BITS
    bits = [img[2:14, b * cell + 1:(b + 1) * cell - 1].mean() > 128 for b in range(BITS)]
    return sum(1 << b for b, on in enumerate(bits) if on)


def write_video(path: Path, n: int, *, size=(W, H), fps: float = 25.0, first: int = 0) -> Path:
    """A real video of frames ``first .. first + n - 1``: 'mp4v' for .mp4, 'MJPG' for .avi."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fourcc = cv2.VideoWriter_fourcc(*("mp4v" if path.suffix == ".mp4" else "MJPG"))
    writer = cv2.VideoWriter(str(path), fourcc, fps, size)
    assert writer.isOpened(), f"cannot write {path}"
    for i in range(first, first + n):
        writer.write(cv2.cvtColor(pattern(i, size), cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def write_images(folder: Path, n: int, *, size=(W, H), ext: str = ".png", name="frame{}") -> Path:
    """An image folder of frames 0 .. n-1 named ``frame0.png`` ... (unpadded: natural order matters)."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        cv2.imwrite(str(folder / (name.format(i) + ext)), cv2.cvtColor(pattern(i, size), cv2.COLOR_RGB2BGR))
    return folder


def calib_toml_text(cameras: list[tuple[str, tuple[int, int] | None]], *, focal: float = 50.0) -> str:
    """Pose2Sim Calib.toml text. Camera k stands at (k, -3, 1.5) m looking along +Y (horizontal).

    R = R_x(+90 deg) (camera x = world x, camera y = world -z, camera z = world y), so
    t = -R c = (-k, 1.5, 3). ``size`` None leaves the size out (the images must supply it).
    """
    out = []
    for k, (name, size) in enumerate(cameras):
        w, h = size if size is not None else (W, H)
        out.append(f"[cam_{k + 1:02d}]")
        out.append(f'name = "{name}"')
        if size is not None:
            out.append(f"size = [ {float(w)}, {float(h)}]")
        out.append(f"matrix = [ [ {focal}, 0.0, {(w - 1) / 2}], [ 0.0, {focal}, {(h - 1) / 2}], [ 0.0, 0.0, 1.0]]")
        out.append("distortions = [ 0.0, 0.0, 0.0, 0.0]")
        out.append(f"rotation = [ {math.pi / 2!r}, 0.0, 0.0]")
        out.append(f"translation = [ {-float(k)}, 1.5, 3.0]")
        out.append("fisheye = false")
        out.append("")
    out += ["[metadata]", "adjusted = false", "error = 0.0", ""]
    return "\n".join(out)


def make_recording(
    root: Path,
    *,
    cameras=("cam01", "cam02", "cam03"),
    n_frames=30,
    ext=".mp4",
    images=False,
    fps=25.0,
    calib_cameras=None,
) -> Path:
    """A complete recording folder: Calib.toml + one video (or image folder) per camera."""
    (root / "calibration").mkdir(parents=True, exist_ok=True)
    calib = calib_cameras if calib_cameras is not None else [(c, (W, H)) for c in cameras]
    (root / "calibration" / "Calib.toml").write_text(calib_toml_text(calib))
    for cam in cameras:
        if images:
            write_images(root / "images" / cam, n_frames)
        else:
            write_video(root / "videos" / f"{cam}{ext}", n_frames, fps=fps)
    return root


def snapshot(root: Path) -> dict[str, tuple]:
    """Every path under ``root`` with (size, mtime_ns) for files, None for folders."""
    return {
        str(p.relative_to(root)): (None if p.is_dir() else (p.stat().st_size, p.stat().st_mtime_ns))
        for p in sorted(root.rglob("*"))
    }


class Footage:
    """The helpers above, handed to tests as one fixture."""

    W, H = W, H
    pattern = staticmethod(pattern)
    frame_index = staticmethod(frame_index)
    write_video = staticmethod(write_video)
    write_images = staticmethod(write_images)
    calib_toml_text = staticmethod(calib_toml_text)
    make_recording = staticmethod(make_recording)
    snapshot = staticmethod(snapshot)


@pytest.fixture
def footage() -> type[Footage]:
    return Footage


UU_SITTING = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "uu-sitting"


@pytest.fixture(scope="session")
def uu_sitting() -> Path:
    """The real uu-sitting recording (../shared/data/uu-sitting from the repo root)."""
    if not (UU_SITTING / "videos").is_dir():
        pytest.skip(f"uu-sitting data absent ({UU_SITTING})")
    return UU_SITTING
