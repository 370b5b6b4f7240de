"""``format_inspect(recording)``: the plain-text summary ``fieldtrack inspect`` prints.

It only reads what loading already found (no plate medians are computed, nothing is decoded),
so inspecting a recording costs no more than loading it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tracker_core.recording.recording import Recording


def format_table(header: Sequence[str], rows: Sequence[Sequence[str]], *, right: Sequence[bool]) -> list[str]:
    """Rows of text cells as aligned lines, two spaces between columns (``right``: right-align)."""
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows)]

    def line(cells: Sequence[str]) -> str:
        out = [str(c).rjust(w) if r else str(c).ljust(w) for c, w, r in zip(cells, widths, right)]
        return "  ".join(out).rstrip()

    return [line(header), line(["-" * w for w in widths]), *(line(r) for r in rows)]


def _relative(recording: Recording, path) -> str:
    try:
        return str(path.relative_to(recording.root))
    except ValueError:
        return str(path)


def format_inspect(recording: Recording) -> str:
    """A multi-line description of ``recording``: one row per camera, then the recording facts.

    Per camera: name, image size (px), focal lengths fx, fy (px), optical centre in world metres
    (x, y, z; Z up), decoded frame count, background plate file. Then fps (and where it came
    from), persons, frame count and duration, plates and ground truth present.
    """
    counts = recording.frames.counts
    rows = []
    for cam in recording.rig:
        c = np.round(cam.centre_in_world, 3) + 0.0  # + 0.0 turns -0.0 into 0.0
        plate = recording.layout.backgrounds.get(cam.name)
        rows.append([
            cam.name,
            f"{cam.width}x{cam.height}",
            f"{cam.fx:.1f}",
            f"{cam.fy:.1f}",
            f"{c[0]:+.3f}",
            f"{c[1]:+.3f}",
            f"{c[2]:+.3f}",
            str(counts[cam.name]),
            "-" if plate is None else _relative(recording, plate),
        ])
    header = ["camera", "size px", "fx px", "fy px", "centre x m", "centre y m", "centre z m", "frames", "background"]
    table = format_table(header, rows, right=[False, False, True, True, True, True, True, True, False])

    fps_from = "recording.toml" if recording.meta.fps is not None else recording.layout.kind
    n = recording.n_frames
    frames_note = f"{n} ({recording.duration_secs:.2f} s)"
    if recording.frames.trimmed:
        frames_note += f", trimmed to the shortest camera (counts {min(counts.values())}-{max(counts.values())})"
    plates = recording.layout.backgrounds
    plates_note = f"{len(plates)} of {len(recording.rig)} cameras"
    gt = [_relative(recording, p) for p in (*recording.ground_truth_trc, recording.ground_truth_poses) if p is not None]
    facts = [
        ("recording", recording.name),
        ("folder", str(recording.root)),
        ("calibration", _relative(recording, recording.layout.calibration) + "/"),
        ("footage", f"{recording.layout.kind}/, {len(recording.rig)} cameras"),
        ("fps", f"{recording.fps:g} (from {fps_from})"),
        ("persons", str(recording.persons)),
        ("frames", frames_note),
        ("up axis", recording.meta.up_axis),
        ("backgrounds", plates_note),
        ("ground truth", ", ".join(gt) if gt else "none"),
    ]
    key_width = max(len(k) for k, _ in facts)
    lines = [f"{k.ljust(key_width)}  {v}" for k, v in facts[:4]]
    lines += ["", *table, ""]
    lines += [f"{k.ljust(key_width)}  {v}" for k, v in facts[4:]]
    return "\n".join(lines) + "\n"
