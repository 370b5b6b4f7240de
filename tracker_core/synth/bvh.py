"""BVH motion files: a parser and forward kinematics of the BVH hierarchy.

A BVH file is a joint tree (``HIERARCHY``: ``ROOT``/``JOINT`` blocks with an ``OFFSET`` from the
parent and a list of ``CHANNELS``, plus ``End Site`` leaves) followed by ``MOTION``: a frame count,
a frame time and one line of channel values per frame. Everything here stays in the file's own
units and axes (CMU files: Y up, lengths in units of about 5.6 cm, angles in degrees); converting
to the world frame (metres, Z up) is :mod:`tracker_core.synth.retarget`'s job.

Kinematics convention (the usual one, used by CMU, Blender and MotionBuilder exports): a joint's
local transform is ``translate(offset + position channels) @ R``, with ``R`` the product of the
rotation channels *in the order listed*, e.g. ``Zrotation Yrotation Xrotation`` gives
``R = Rz(z) @ Ry(y) @ Rx(x)``; ``parent_from_joint`` maps joint coordinates to parent coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracker_core.errors import InputError

_POSITION = ("Xposition", "Yposition", "Zposition")
_ROTATION = ("Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True)
class Bvh:
    """A parsed BVH file.

    Attributes
    ----------
    source : str
        The file it came from (for error messages).
    names : tuple of str, length J
        Joint names in file order (parents come before children).
    parents : tuple of int, length J
        Index of each joint's parent, -1 for a root.
    offsets : ndarray of shape (J, 3), float64, file units
        Each joint's offset from its parent, in the parent's frame.
    channels : tuple of tuple of str, length J
        Each joint's channel names, e.g. ``("Zrotation", "Yrotation", "Xrotation")``.
    end_sites : tuple of (int, ndarray of shape (3,))
        ``(joint index, offset in that joint's frame)`` of every ``End Site`` leaf.
    frame_time : float, seconds
    motion : ndarray of shape (F, C), float64
        Channel values per frame, columns in joint order then channel order; degrees for
        rotations, file units for positions.
    """

    source: str
    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: tuple[tuple[int, np.ndarray], ...]
    frame_time: float
    motion: np.ndarray

    @property
    def n_joints(self) -> int:
        return len(self.names)

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def channel_starts(self) -> tuple[int, ...]:
        """Column of each joint's first channel in :attr:`motion`."""
        starts, c = [], 0
        for ch in self.channels:
            starts.append(c)
            c += len(ch)
        return tuple(starts)

    def index(self, name: str) -> int:
        """Index of the joint called ``name`` (KeyError naming the known joints otherwise)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"{self.source}: no joint {name!r}, expected one of {self.names}") from None


class _Tokens:
    """Whitespace-separated tokens of the hierarchy part, each with its 1-based line number."""

    def __init__(self, source: str, lines: list[str]) -> None:
        self.source = source
        self.items = [(tok, n + 1) for n, line in enumerate(lines) for tok in line.split()]
        self.pos = 0

    def line(self) -> int:
        return self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1

    def error(self, problem: str, expected: str | None = None) -> InputError:
        return InputError(self.source, f"line {self.line()}", problem, expected)

    def next(self, expected: str) -> str:
        if self.pos >= len(self.items):
            raise self.error("file ends early", expected)
        tok = self.items[self.pos][0]
        self.pos += 1
        return tok

    def expect(self, word: str) -> None:
        tok = self.next(repr(word))
        if tok != word:
            self.pos -= 1
            raise self.error(f"found {tok!r}", repr(word))

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            return float(tok)
        except ValueError:
            self.pos -= 1
            raise self.error(f"{what} is {tok!r}", "a number") from None


def _parse_joint(tok: _Tokens, parent: int, out: dict) -> None:
    """Parse one ``ROOT``/``JOINT`` block body (name onwards) and its children into ``out``."""
    name = tok.next("a joint name")
    index = len(out["names"])
    out["names"].append(name)
    out["parents"].append(parent)
    tok.expect("{")
    tok.expect("OFFSET")
    out["offsets"].append([tok.number("OFFSET value") for _ in range(3)])
    tok.expect("CHANNELS")
    count_tok = tok.next("a channel count")
    if not count_tok.isdigit():
        tok.pos -= 1
        raise tok.error(f"channel count is {count_tok!r}", "a non-negative integer")
    chans = []
    for _ in range(int(count_tok)):
        ch = tok.next("a channel name")
        if ch not in _POSITION + _ROTATION:
            tok.pos -= 1
            raise tok.error(f"unknown channel {ch!r}", f"one of {_POSITION + _ROTATION}")
        chans.append(ch)
    out["channels"].append(tuple(chans))
    while True:
        word = tok.next("'JOINT', 'End' or '}'")
        if word == "}":
            return
        if word == "JOINT":
            _parse_joint(tok, index, out)
        elif word == "End":
            tok.expect("Site")
            tok.expect("{")
            tok.expect("OFFSET")
            site = np.array([tok.number("End Site OFFSET value") for _ in range(3)])
            tok.expect("}")
            out["end_sites"].append((index, site))
        else:
            tok.pos -= 1
            raise tok.error(f"found {word!r}", "'JOINT', 'End Site' or '}'")


def parse_bvh(text: str, source: str = "<bvh>") -> Bvh:
    """Parse BVH ``text``; ``source`` names it in errors. See :func:`load_bvh`."""
    lines = text.splitlines()
    motion_line = next((n for n, l in enumerate(lines) if l.strip() == "MOTION"), None)
    if motion_line is None:
        raise InputError(source, f"line {len(lines)}", "no 'MOTION' section", "'MOTION' after the HIERARCHY")
    tok = _Tokens(source, lines[:motion_line])
    tok.expect("HIERARCHY")
    out: dict = {"names": [], "parents": [], "offsets": [], "channels": [], "end_sites": []}
    while tok.pos < len(tok.items):
        tok.expect("ROOT")
        _parse_joint(tok, -1, out)
    if not out["names"]:
        raise InputError(source, f"line {motion_line + 1}", "no joints", "a ROOT block")
    n_channels = sum(len(c) for c in out["channels"])

    def header(k: int, label: str) -> str:
        line = lines[k].strip() if k < len(lines) else ""
        if not line.startswith(label):
            raise InputError(source, f"line {k + 1}", f"found {line!r}", f"'{label} <value>'")
        return line[len(label):].strip()

    frames_txt = header(motion_line + 1, "Frames:")
    time_txt = header(motion_line + 2, "Frame Time:")
    try:
        n_frames = int(frames_txt)
        frame_time = float(time_txt)
    except ValueError:
        raise InputError(source, f"lines {motion_line + 2}-{motion_line + 3}",
                         f"frame count {frames_txt!r} / frame time {time_txt!r}",
                         "an integer and a number of seconds") from None
    if n_frames < 1 or not frame_time > 0:
        raise InputError(source, f"line {motion_line + 2}", f"{n_frames} frames of {frame_time} s",
                         "at least 1 frame and a positive frame time")
    rows = []
    for k in range(motion_line + 3, len(lines)):
        if not lines[k].strip():
            continue
        vals = lines[k].split()
        if len(vals) != n_channels:
            raise InputError(source, f"line {k + 1}", f"{len(vals)} values", f"{n_channels} (one per channel)")
        try:
            rows.append([float(v) for v in vals])
        except ValueError:
            raise InputError(source, f"line {k + 1}", "a value is not a number", "numbers") from None
    if len(rows) != n_frames:
        raise InputError(source, f"line {len(lines)}", f"{len(rows)} frame lines", f"{n_frames} (the 'Frames:' count)")
    return Bvh(
        source=source,
        names=tuple(out["names"]),
        parents=tuple(out["parents"]),
        offsets=np.asarray(out["offsets"], dtype=np.float64).reshape(-1, 3),
        channels=tuple(out["channels"]),
        end_sites=tuple(out["end_sites"]),
        frame_time=frame_time,
        motion=np.asarray(rows, dtype=np.float64).reshape(n_frames, n_channels),
    )


def load_bvh(path: str | Path) -> Bvh:
    """Read a BVH file.

    Raises
    ------
    InputError
        Naming the file and line, if the file is missing, unreadable or malformed.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(p, None, f"cannot be read ({exc.strerror or exc})", "a readable BVH file") from None
    return parse_bvh(text, str(p))


def _axis_rotations(axis: str, degrees: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations by ``degrees`` (F,) about the file axis named ``axis`` ('X'/'Y'/'Z')."""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros((a.shape[0], 3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    out[:, i, i] = 1.0
    out[:, j, j], out[:, j, k] = c, -s
    out[:, k, j], out[:, k, k] = s, c
    return out


def bvh_world_transforms(bvh: Bvh, frames: np.ndarray | slice | None = None) -> np.ndarray:
    """World transforms ``file_from_joint`` of every joint.

    Parameters
    ----------
    frames : index array, slice or None
        Frames to evaluate (all when None).

    Returns
    -------
    ndarray of shape (F, J, 4, 4), float64, file units and axes
    """
    motion = bvh.motion if frames is None else np.atleast_2d(bvh.motion[frames])
    n = motion.shape[0]
    out = np.zeros((n, bvh.n_joints, 4, 4))
    for j, (chans, start) in enumerate(zip(bvh.channels, bvh.channel_starts)):
        local = np.tile(np.eye(4), (n, 1, 1))
        local[:, :3, 3] = bvh.offsets[j]
        for c, ch in enumerate(chans):
            vals = motion[:, start + c]
            if ch in _POSITION:
                local[:, "XYZ".index(ch[0]), 3] += vals
            else:
                local[:, :3, :3] = local[:, :3, :3] @ _axis_rotations(ch[0], vals)
        parent = bvh.parents[j]
        out[:, j] = local if parent < 0 else out[:, parent] @ local
    return out


def bvh_joint_positions(bvh: Bvh, frames: np.ndarray | slice | None = None) -> np.ndarray:
    """Joint positions from forward kinematics of the hierarchy.

    Returns
    -------
    ndarray of shape (F, J, 3), float64, file units and axes
    """
    return bvh_world_transforms(bvh, frames)[:, :, :3, 3]


def bvh_end_site_positions(bvh: Bvh, frames: np.ndarray | slice | None = None) -> np.ndarray:
    """Positions of the ``End Site`` leaves, in :attr:`Bvh.end_sites` order.

    Returns
    -------
    ndarray of shape (F, S, 3), float64, file units and axes
    """
    world = bvh_world_transforms(bvh, frames)
    if not bvh.end_sites:
        return np.zeros((world.shape[0], 0, 3))
    idx = np.array([j for j, _ in bvh.end_sites])
    off = np.stack([o for _, o in bvh.end_sites])
    sel = world[:, idx]
    return np.einsum("fsij,sj->fsi", sel[:, :, :3, :3], off) + sel[:, :, :3, 3]
