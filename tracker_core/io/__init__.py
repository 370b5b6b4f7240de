"""File formats at the core's boundary (TRC), and the atomic write they all share.

Every writer in the core writes to a temporary file beside the target and renames it over
the target with :func:`os.replace`, so a reader never sees a half-written file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically.

    The parent folder must exist. On any failure the target is left as it was. A new file
    gets mode 0644; an existing one keeps its mode.
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode & 0o777
    except FileNotFoundError:
        mode = 0o644
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, mode)
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


from tracker_core.io.trc import TrcData, read_trc, trc_paths_for_persons, write_trc  # noqa: E402

__all__ = ["TrcData", "read_trc", "trc_paths_for_persons", "write_text_atomic", "write_trc"]
