"""Gather per-iteration rows per entity over a few frames and send each entity's at once.

``RecordingStream.log`` costs about 50-100 us of Python per call whatever the payload; a
frame of 15 fit iterations with 4 cameras and 15 posed mesh links is some 400 calls. And
every send makes at least one chunk per entity, whose entry in the file's footer manifest
stays in memory until the file is closed. :class:`ColumnBatch` collects the rows as arrays
and sends them with one ``send_columns`` per entity (Rerun's columnar API), on both
timelines, so both costs are paid once per entity per batch. Rows of one entity keep the
order they were added in: on the ``frame`` timeline, where every row of a frame shares one
time, the last row added wins.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

__all__ = ["ColumnBatch"]


class ColumnBatch:
    """Rows for ``send_columns``, keyed by entity path, with a time on two timelines.

    Parameters
    ----------
    frame_timeline, tick_timeline : str
        The two sequence timelines every row has a value on.
    """

    def __init__(self, frame_timeline: str, tick_timeline: str) -> None:
        self.frame_timeline, self.tick_timeline = frame_timeline, tick_timeline
        self._rows: dict[str, tuple[type, list[tuple[int, int]], dict[str, list[np.ndarray]]]] = {}

    def __len__(self) -> int:
        return sum(len(times) for _, times, _ in self._rows.values())

    def add(self, path: str, archetype: type, frame: int, tick: int, **fields: Any) -> None:
        """One row of ``archetype`` at ``path``, at ``frame`` and ``tick``.

        Every field is an array whose first axis counts the row's instances (the same count
        for every field of the row, e.g. ``positions (N, 2)`` and ``colors (N, 3)``; a
        single Transform3D is ``translation (1, 3)``, ``mat3x3 (1, 3, 3)``). An entity's rows
        must all name the same fields.
        """
        arch, times, columns = self._rows.setdefault(path, (archetype, [], {}))
        if arch is not archetype or (columns and set(columns) != set(fields)):
            raise ValueError(f"ColumnBatch: {path}: rows of {archetype.__name__} with fields "
                             f"{sorted(fields)}, expected {arch.__name__} with {sorted(columns)}")
        times.append((int(frame), int(tick)))
        for name, value in fields.items():
            columns.setdefault(name, []).append(np.asarray(value))

    def send(self, stream: rr.RecordingStream) -> None:
        """Send every entity's rows (one ``send_columns`` each) and empty the batch."""
        for path, (archetype, times, columns) in self._rows.items():
            lengths = [len(a) for a in next(iter(columns.values()))]
            data = archetype.columns(**{k: np.concatenate(v) for k, v in columns.items()})
            frames, ticks = np.asarray(times, np.int64).T
            indexes = [rr.TimeColumn(self.frame_timeline, sequence=frames),
                       rr.TimeColumn(self.tick_timeline, sequence=ticks)]
            stream.send_columns(path, indexes=indexes, columns=data.partition(lengths))
        self._rows.clear()
