"""Errors raised on bad input, each naming the file, the field and what was expected.

Every loader in the core raises one of these instead of letting a bare numpy or OpenCV
traceback escape. The message format is ``"<file>: <field>: <problem>, expected <what>"``,
for example ``"calibration/Calib.toml: cam02.matrix: shape (3, 4), expected (3, 3)"``.
"""

from __future__ import annotations

from pathlib import Path


class FieldtrackError(Exception):
    """Base class of every error this project raises on purpose."""


class InputError(FieldtrackError, ValueError):
    """A file or value given to fieldtrack is malformed.

    Parameters
    ----------
    source : str or Path or None
        The file (or a short description of the input) that is wrong.
    field : str or None
        The field inside it, dotted (``"cam02.matrix"``), or None for the whole input.
    problem : str
        What is wrong, e.g. ``"shape (3, 4)"``.
    expected : str or None
        What was expected instead, e.g. ``"(3, 3)"``.
    """

    def __init__(
        self,
        source: str | Path | None,
        field: str | None,
        problem: str,
        expected: str | None = None,
    ) -> None:
        self.source = None if source is None else str(source)
        self.field = field
        self.problem = problem
        self.expected = expected
        parts = [p for p in (self.source, field) if p]
        text = problem if expected is None else f"{problem}, expected {expected}"
        super().__init__(": ".join([*parts, text]))


class CalibrationError(InputError):
    """A calibration file is missing, malformed or inconsistent."""


class RecordingError(InputError):
    """A recording folder (videos, images, background, recording.toml) is malformed."""


class BodyModelError(InputError):
    """A body-dimension, pose or TRC file is malformed."""
