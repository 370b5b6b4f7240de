"""``recording.toml``: the few facts about a recording that its files do not say.

The file is optional and every key in it is optional::

    name = "uu-sitting"     # shown by `fieldtrack inspect`; default: the folder's name
    fps = 50.0              # frames per second; default: the videos' rate (required for images/)
    up_axis = "auto"        # world up in the calibration: "z", "-z", "y" or "auto"
    persons = 1             # number of people to track (>= 1)

Unknown keys, wrong types and impossible values are errors naming the file and the key, so a
typo (``fsp = 50``) is not silently ignored. Defaults live only in ``RecordingMeta``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import tomli_w

from tracker_core.errors import RecordingError

META_FILENAME = "recording.toml"
UP_AXES = ("z", "-z", "y", "auto")


@dataclass(frozen=True)
class RecordingMeta:
    """What ``recording.toml`` says about a recording; defaults for whatever it leaves out.

    Parameters
    ----------
    fps : float or None
        Frame rate in frames per second (> 0); None: take it from the videos.
    up_axis : {"z", "-z", "y", "auto"}
        Which world axis of the calibration points up; "auto" lets the calibration loader decide.
    persons : int
        Number of persons in the scene (>= 1).
    name : str or None
        Display name; None: the recording folder's name.
    synth : dict or None
        The ``[synth]`` table of a synthetic recording: the config that generated it
        (provenance only; loading does not interpret it).
    source : str
        Where these values came from (a file path, or ``"defaults"``); used in error messages.
    """

    fps: float | None = None
    up_axis: str = "auto"
    persons: int = 1
    name: str | None = None
    synth: dict[str, Any] | None = None
    source: str = "defaults"

    def __post_init__(self) -> None:
        src = self.source
        if self.fps is not None:
            if isinstance(self.fps, bool) or not isinstance(self.fps, (int, float)):
                raise RecordingError(src, "fps", f"{type(self.fps).__name__} {self.fps!r}", "a number")
            if not math.isfinite(self.fps) or self.fps <= 0:
                raise RecordingError(src, "fps", f"{self.fps!r}", "a positive number of frames per second")
            object.__setattr__(self, "fps", float(self.fps))
        if not isinstance(self.up_axis, str) or self.up_axis not in UP_AXES:
            raise RecordingError(src, "up_axis", f"{self.up_axis!r}", "one of " + ", ".join(map(repr, UP_AXES)))
        if isinstance(self.persons, bool) or not isinstance(self.persons, int):
            raise RecordingError(src, "persons", f"{type(self.persons).__name__} {self.persons!r}", "an integer")
        if self.persons < 1:
            raise RecordingError(src, "persons", f"{self.persons}", "at least 1")
        if self.name is not None and (not isinstance(self.name, str) or not self.name.strip()):
            raise RecordingError(src, "name", f"{self.name!r}", "a non-empty string")
        if self.synth is not None and not isinstance(self.synth, dict):
            raise RecordingError(src, "synth", f"{type(self.synth).__name__}", "a table")

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str | Path = "recording.toml") -> "RecordingMeta":
        """From the parsed TOML table; unknown keys are an error naming ``source`` and the key."""
        allowed = [f.name for f in fields(cls) if f.name != "source"]
        for key in data:
            if key not in allowed:
                raise RecordingError(source, key, "unknown key", "one of " + ", ".join(allowed))
        return cls(**data, source=str(source))

    def to_dict(self) -> dict[str, Any]:
        """The keys that differ from the defaults, ready for ``tomli_w``."""
        default = RecordingMeta()
        return {
            k: v
            for k, v in asdict(self).items()
            if k != "source" and v is not None and v != getattr(default, k)
        }


def load_meta(path: str | Path) -> RecordingMeta:
    """Read and validate a ``recording.toml``.

    Raises
    ------
    RecordingError
        The file cannot be read, is not valid TOML, or has an unknown key or a bad value.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RecordingError(path, None, "file not found", "a recording.toml file") from None
    except UnicodeDecodeError as exc:
        raise RecordingError(path, None, f"not UTF-8 text ({exc.reason})", "a TOML text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise RecordingError(path, None, f"invalid TOML ({exc})", "key = value lines") from None
    return RecordingMeta.from_dict(data, source=path)


def write_meta(path: str | Path, meta: RecordingMeta) -> None:
    """Write ``meta`` as a ``recording.toml`` (only the non-default keys)."""
    Path(path).write_text(tomli_w.dumps(meta.to_dict()), encoding="utf-8")
