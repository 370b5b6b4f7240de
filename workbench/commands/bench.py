"""``fieldtrack bench accuracy``: how well the tracker follows known motion, and real footage.

Synthesises (once, cached beside the demo recording) four-camera 640x480 recordings of 5 s
(150 frames at 30 fps; ``--quick`` tracks the first second of the same clips) of a walk, sitting down and standing up, a wave, a CMU motion-capture walk
(``../shared/data/cmu-mocap/131_01.bvh`` relative to the repository, skipped with a reason
when absent) and two people walking past each other; tracks each with the first 1, 2 and
all 4 cameras (``cam01``; ``cam01`` + ``cam02``, 90 degrees apart; all); and prints the mean
joint error over the 15 markers, its 95th percentile and the lost frames (mean error over
100 mm) against the ground truth, with the targets. Then it tracks the real
``../shared/data/uu-sitting`` footage (skipped when absent) and prints, per camera, the IoU of
the projected model with the segmented silhouette.

``--seeds K`` renders every clip K times with other seeds (other actors, paths and
proportions; variant 0 is the standard clip) and prints, per clip and camera count, the
median over the variants with each variant's mean: tracks are chaotic (a small change can
move one clip by tens of mm either way), so comparing two settings on one variant each
says little. ``--cameras`` limits the camera counts.

The logic lives here rather than in ``benchmarks/`` because the command must work from an
installed package, which ships ``tracker_core`` and ``workbench`` only. The subcommand
structure leaves room for ``bench speed``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from tracker_core.body import DEFAULT_SKELETON, forward_kinematics
from tracker_core.errors import FieldtrackError
from tracker_core.io import read_trc
from tracker_core.recording import load_recording
from tracker_core.synth import SynthConfig
from tracker_core.tracking import (
    RecordingTracker,
    TrackerConfig,
    accuracy_report,
    expected_masks,
    load_tracker_config,
    marker_tracks,
    model_silhouette,
    silhouette_iou,
    write_outputs,
)
from workbench.demo_recording import ensure_demo_recording

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO.parent / "shared" / "data"
CMU_BVH = SHARED_DATA / "cmu-mocap" / "131_01.bvh"
UU_SITTING = SHARED_DATA / "uu-sitting"

CAMERA_COUNTS = (1, 2, 4)
CLIP_FRAMES = 150
"""Every clip is 5 s at 30 fps (the procedural motions scale their phases to the clip)."""
FULL_FRAMES, QUICK_FRAMES = 150, 30
"""Frames tracked: the whole clip, or (``--quick``) its first second."""
UU_FULL_FRAMES, UU_QUICK_FRAMES = 150, 30
UU_IOU_EVERY = 5
IOU_TARGET = 0.85


@dataclass(frozen=True)
class Motion:
    """One synthetic clip of the benchmark."""

    name: str
    spec: str
    seed: int
    persons: int = 1
    variant: int = 0
    """0: the standard clip; k > 0: the same motion rendered with seed ``seed + 1000 k``."""

    def with_variant(self, k: int) -> "Motion":
        return replace(self, variant=k)

    @property
    def clip_seed(self) -> int:
        return self.seed + 1000 * self.variant

    @property
    def clip_name(self) -> str:
        return f"bench-{self.name}" + (f"-v{self.variant}" if self.variant else "")


MOTIONS = (
    Motion("walk", "walk", 11),
    Motion("sit", "sit", 12),
    Motion("wave", "wave", 13),
    Motion("cmu-walk", f"bvh:{CMU_BVH}", 14),
    Motion("two-people", "two-people", 15, persons=2),
)


def target_mm(motion: Motion, n_cameras: int) -> tuple[float | None, bool]:
    """(largest acceptable mean error in mm or None, whether lost frames fail it)."""
    if motion.persons > 1:
        return (40.0, False) if n_cameras == 4 else (None, False)
    return {4: (30.0, True), 2: (45.0, False)}.get(n_cameras, (None, False))


def synth_config(motion: Motion, n_frames: int) -> SynthConfig:
    return SynthConfig(motion=motion.spec, n_cameras=4, width=640, height=480, n_frames=n_frames,
                       fps=30.0, seed=motion.clip_seed, name=motion.clip_name)


@dataclass(frozen=True)
class CaseResult:
    motion: str
    n_cameras: int
    n_frames: int
    mean_mm: float
    p95_mm: float
    lost: int
    reinits: int
    seconds: float
    target: float | None
    no_lost: bool
    note: str = ""
    variant: int = 0

    @property
    def passed(self) -> bool | None:
        if self.target is None or not math.isfinite(self.mean_mm):
            return None
        return self.mean_mm <= self.target and (not self.no_lost or self.lost == 0)


def _camera_subset(names: tuple[str, ...], n: int) -> tuple[str, ...]:
    return names if n >= len(names) else names[:n]


def run_case(recording_path: str, motion: Motion, n_cameras: int, config: TrackerConfig,
             out: str | None, n_frames: int | None = None) -> CaseResult:
    """Track one recording with its first ``n_cameras`` cameras and compare with the truth.

    A fieldtrack error (say, nobody found to initialise) becomes the row's note, so that one
    failing case does not hide the others (and exceptions need not cross processes).
    """
    try:
        return _run_case(recording_path, motion, n_cameras, config, out, n_frames)
    except FieldtrackError as exc:
        target, no_lost = target_mm(motion, n_cameras)
        return CaseResult(motion.name, n_cameras, 0, math.nan, math.nan, 0, 0, 0.0, target,
                          no_lost, note=f"failed: {exc}", variant=motion.variant)


def _run_case(recording_path: str, motion: Motion, n_cameras: int, config: TrackerConfig,
              out: str | None, n_frames: int | None) -> CaseResult:
    t0 = time.perf_counter()
    rec = load_recording(recording_path)
    cams = _camera_subset(rec.rig.names, n_cameras)
    cfg = replace(config, observe=replace(config.observe, cameras=cams))
    target, no_lost = target_mm(motion, n_cameras)
    tracker = RecordingTracker(rec, cfg, n_persons=motion.persons, stop=n_frames)
    results = list(tracker)
    dims = [b.dims for b in tracker.bodies]
    tracks = marker_tracks(DEFAULT_SKELETON, dims, results)
    truth = [read_trc(p).positions_in_world[: len(results)] for p in rec.ground_truth_trc]
    report = accuracy_report(tracks, truth)
    if out:
        write_outputs(Path(out) / f"{motion.clip_name[6:]}-{n_cameras}cam", skeleton=DEFAULT_SKELETON,
                      dims=dims, results=results, fps=rec.fps, camera_names=rec.rig.names,
                      config=cfg)
    rec.close()
    return CaseResult(motion.name, n_cameras, len(results), report.mean_mm, report.p95_mm,
                      report.lost_frames, sum(r.reinitialised for r in results),
                      time.perf_counter() - t0, target, no_lost, variant=motion.variant)


@dataclass(frozen=True)
class IouResult:
    n_frames: int
    clean: dict
    raw: dict
    seconds: float
    postures: tuple
    note: str = ""


def run_uu_sitting(n_frames: int, config: TrackerConfig, out: str | None) -> IouResult | str:
    """Track the real seated recording; IoU of the model with the silhouette per camera.

    Returns the error message instead when tracking fails with a fieldtrack error.
    """
    try:
        return _run_uu_sitting(n_frames, config, out)
    except FieldtrackError as exc:
        return f"failed: {exc}"


def _run_uu_sitting(n_frames: int, config: TrackerConfig, out: str | None) -> IouResult:
    t0 = time.perf_counter()
    rec = load_recording(UU_SITTING)
    tracker = RecordingTracker(rec, config, stop=min(n_frames, rec.n_frames), n_persons=1)
    cameras = [rec.rig[n] for n in tracker.observer.camera_names]
    clean = {c.name: [] for c in cameras}
    raw = {c.name: [] for c in cameras}
    results = []
    for result in tracker:
        results.append(result)
        k = len(results) - 1
        if k % UU_IOU_EVERY and k != len(tracker) - 1:
            continue
        # The views the fit saw this frame: clutter handled with the model predicted for it,
        # which after the step is the fitted pose itself (no velocity is applied to the IoU).
        keep = expected_masks(replace(tracker.state, fitted=True), cameras, config)
        obs = tracker.observer.observe(result.frame, rec.frames.frame(result.frame), keep_masks=keep)
        kins = [forward_kinematics(DEFAULT_SKELETON, b.dims, p) for b, p in zip(tracker.bodies, result.poses)]
        meshes = [b.mesh for b in tracker.bodies]
        for view in obs.views:
            model = model_silhouette(view.camera, meshes, kins)
            clean[view.name].append(silhouette_iou(model, view.silhouette))
            raw[view.name].append(silhouette_iou(model, view.raw_silhouette))
    if out:
        write_outputs(Path(out) / "uu-sitting", skeleton=DEFAULT_SKELETON,
                      dims=[b.dims for b in tracker.bodies], results=results, fps=rec.fps,
                      camera_names=rec.rig.names, config=config)
    postures = tracker.init.postures if tracker.init is not None else ()
    rec.close()
    return IouResult(len(results), {k: float(np.mean(v)) for k, v in clean.items()},
                     {k: float(np.mean(v)) for k, v in raw.items()}, time.perf_counter() - t0,
                     postures)


def _ensure(motion: Motion) -> str:
    path, _ = ensure_demo_recording(synth_config(motion, CLIP_FRAMES))
    return str(path)


def _fmt(v: float, digits: int = 1) -> str:
    return f"{v:.{digits}f}" if math.isfinite(v) else "-"


def format_table(rows: list[CaseResult]) -> str:
    head = ["motion", "cams", "frames", "mean mm", "p95 mm", "lost", "reinit", "target", "result", "secs"]
    body, notes = [], []
    for r in rows:
        if r.note:
            notes.append(f"[{len(notes) + 1}] {r.motion}, {r.n_cameras} camera(s): {r.note}")
            body.append([r.motion, str(r.n_cameras) if r.n_cameras else "-", "-", "-", "-", "-", "-",
                         "-", f"[{len(notes)}]", "-"])
            continue
        target = "reported" if r.target is None else (f"<= {r.target:g}" + (", 0 lost" if r.no_lost else ""))
        verdict = {None: "", True: "ok", False: "MISSED"}[r.passed]
        body.append([r.motion, str(r.n_cameras), str(r.n_frames), _fmt(r.mean_mm), _fmt(r.p95_mm),
                     str(r.lost), str(r.reinits), target, verdict, _fmt(r.seconds, 0)])
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths]), *(line(b) for b in body), *notes])


def format_variant_table(rows: list[CaseResult]) -> str:
    """One line per clip and camera count: the median over the variants of the mean and p95
    error, the lost frames of all variants, and each variant's mean (variant order)."""
    groups: dict[tuple[str, int], list[CaseResult]] = {}
    for r in rows:
        groups.setdefault((r.motion, r.n_cameras), []).append(r)
    head = ["motion", "cams", "variants", "median mean mm", "median p95 mm", "lost", "target", "result",
            "mean mm per variant"]
    body = []
    for (motion, cams), rs in groups.items():
        rs = sorted(rs, key=lambda r: r.variant)
        means = [r.mean_mm for r in rs]
        finite = [m for m in means if math.isfinite(m)]
        med = float(np.median(finite)) if len(finite) == len(means) and finite else math.nan
        p95 = [r.p95_mm for r in rs if math.isfinite(r.p95_mm)]
        target = rs[0].target
        t = "reported" if target is None else (f"<= {target:g}" + (", 0 lost" if rs[0].no_lost else ""))
        lost = sum(r.lost for r in rs)
        ok = None if target is None or not math.isfinite(med) else (
            med <= target and (not rs[0].no_lost or lost == 0))
        body.append([motion, str(cams) if cams else "-", str(len(rs)), _fmt(med),
                     _fmt(float(np.median(p95)) if p95 else math.nan), str(lost), t,
                     {None: "", True: "ok", False: "MISSED"}[ok],
                     " ".join(_fmt(m, 0) for m in means)])
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths]), *(line(b) for b in body)])


def format_iou(res: IouResult) -> str:
    names = list(res.clean)
    head = ["uu-sitting", *names]
    rows = [["IoU (clutter handled)", *(f"{res.clean[n]:.3f}" for n in names)],
            ["IoU (raw silhouette)", *(f"{res.raw[n]:.3f}" for n in names)],
            ["target", *([f">= {IOU_TARGET}"] * len(names))],
            ["result", *("ok" if res.clean[n] >= IOU_TARGET else "MISSED" for n in names)]]
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    posture = ", ".join(res.postures) or "from file"
    return "\n".join([f"uu-sitting: {res.n_frames} frames in {res.seconds:.0f} s, "
                      f"initialised as {posture}; IoU every {UU_IOU_EVERY}th frame",
                      line(head), *(line(r) for r in rows)])


def run_accuracy(args: argparse.Namespace) -> int:
    config = load_tracker_config(args.config) if args.config else TrackerConfig()
    n_frames = QUICK_FRAMES if args.quick else FULL_FRAMES
    jobs = max(1, args.jobs or (os.cpu_count() or 1))
    out = str(args.out) if args.out else None
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    camera_counts = tuple(sorted(set(args.cameras))) if args.cameras else CAMERA_COUNTS
    motions = [m.with_variant(k) for m in MOTIONS if not args.only or m.name in args.only
               for k in range(args.seeds)]
    rows: list[CaseResult] = []
    runnable = []
    for m in motions:
        if m.spec.startswith("bvh:") and not CMU_BVH.is_file():
            rows.append(CaseResult(m.name, 0, 0, math.nan, math.nan, 0, 0, 0.0, None, False,
                                   note=f"skipped: {CMU_BVH} not found"))
        else:
            runnable.append(m)
    print(f"bench accuracy: {len(runnable)} synthetic clips, {n_frames} of {CLIP_FRAMES} frames at 640x480, "
          f"cameras {', '.join(map(str, camera_counts))}, {jobs} process(es)", file=sys.stderr)
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        paths = dict(zip((m.clip_name for m in runnable), pool.map(_ensure, runnable)))
        print(f"  recordings ready after {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        cases = [(m, n) for m in runnable for n in sorted(camera_counts, reverse=True)]
        futures = [pool.submit(run_case, paths[m.clip_name], m, n, config, out, n_frames) for m, n in cases]
        uu = None
        if not args.no_real and UU_SITTING.is_dir():
            uu = pool.submit(run_uu_sitting, UU_QUICK_FRAMES if args.quick else UU_FULL_FRAMES,
                             config, out)
        for f in futures:
            r = f.result()
            print(f"  {r.motion}{f' (variant {r.variant})' if r.variant else ''} with {r.n_cameras} camera(s): {_fmt(r.mean_mm)} mm "
                  f"({r.seconds:.0f} s)", file=sys.stderr)
            rows.append(r)
        uu_result = uu.result() if uu is not None else None
    order = {m.name: i for i, m in enumerate(MOTIONS)}
    rows.sort(key=lambda r: (order.get(r.motion, 99), r.n_cameras, r.variant))
    table = format_table(rows) if args.seeds == 1 else format_variant_table(rows)
    text = [table, ""]
    if isinstance(uu_result, str):
        text.append(f"uu-sitting: {uu_result}")
    elif uu_result is not None:
        text.append(format_iou(uu_result))
    elif not args.no_real:
        text.append(f"uu-sitting: skipped: {UU_SITTING} not found")
    took = time.perf_counter() - t0
    text.append("")
    text.append(f"total {took:.0f} s ({'quick' if args.quick else 'full'} run, {jobs} process(es))")
    report = "\n".join(text)
    print(report)
    if args.out:
        (args.out / "accuracy.txt").write_text(report + "\n", encoding="utf-8")
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text}")
    return value


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks (accuracy, speed)", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    bench_sub = p.add_subparsers(dest="bench", required=True, metavar="BENCHMARK")
    acc = bench_sub.add_parser("accuracy", help="joint error on synthetic clips, IoU on real footage",
                               description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    acc.add_argument("--quick", action="store_true",
                     help=f"track the first {QUICK_FRAMES} frames of each clip instead of all {FULL_FRAMES}")
    acc.add_argument("--out", type=Path, default=None,
                     help="also write every track (TRC, JSON, CSV) and accuracy.txt here")
    acc.add_argument("--config", type=Path, default=None, help="tracker TOML (default: built-in)")
    acc.add_argument("--jobs", type=int, default=None,
                     help="processes tracking at once (default: the CPU count)")
    acc.add_argument("--only", nargs="+", default=None, metavar="MOTION",
                     help=f"only these clips ({', '.join(m.name for m in MOTIONS)})")
    acc.add_argument("--no-real", action="store_true", help="skip the uu-sitting footage")
    acc.add_argument("--cameras", type=int, nargs="+", default=None, choices=CAMERA_COUNTS,
                     help="only these camera counts (default: 1 2 4)")
    acc.add_argument("--seeds", type=_positive_int, default=1, metavar="K",
                     help="render every clip K times with other seeds and report the median "
                          "over them (default 1: the standard clips)")
    acc.set_defaults(run=run_accuracy)
    from workbench.commands.bench_speed import add_speed_parser

    add_speed_parser(bench_sub)
