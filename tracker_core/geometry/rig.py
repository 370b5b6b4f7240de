"""A rig: the cameras of one recording, in a fixed order, addressable by index or name."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from tracker_core.geometry.camera import Camera


@dataclass(frozen=True)
class CameraRig:
    """An ordered, immutable set of cameras with unique names."""

    cameras: tuple[Camera, ...]

    def __post_init__(self) -> None:
        cams = tuple(self.cameras)
        names = [c.name for c in cams]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"camera rig: duplicate camera names {dupes}, expected unique names")
        object.__setattr__(self, "cameras", cams)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)

    def __getitem__(self, key: int | str) -> Camera:
        if isinstance(key, str):
            for c in self.cameras:
                if c.name == key:
                    return c
            raise KeyError(f"camera {key!r} not in rig {list(self.names)}")
        return self.cameras[key]

    def subset(self, names: list[str] | tuple[str, ...]) -> "CameraRig":
        """The rig restricted to ``names``, in that order."""
        return CameraRig(tuple(self[n] for n in names))
