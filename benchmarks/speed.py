"""``fieldtrack bench speed``: milliseconds per stage and frames per second, one core.

Not a timed test: it prints a table. Every case tracks a short cached synthetic recording
through the real pipeline (:class:`~tracker_core.tracking.Observer` and
:func:`~tracker_core.tracking.track_step`), starting from the ground-truth poses of the
first frame (initialisation and re-initialisation are not per-frame work: they are off;
the girths and segment lengths are calibrated at the start-up, untimed, as ``fieldtrack
track`` does, so the figures are steady-state tracking), and reports per frame: decode,
segmentation, contour, distance field; per fit iteration: model contour, forces, update (everything else
of an iteration: kinematics, skin pulls, the paper's or the least-squares step); iterations
per frame; frames per second end to end. The **floor** of a case is the per-pixel work no
tracker can avoid, timed alone on the same frames: decode, plate segmentation and one exact
distance transform (OpenCV's) per camera; ``x floor`` is the tracking cost over it.

Single-threaded: :func:`main` re-executes itself with ``OPENBLAS_NUM_THREADS=1``,
``OMP_NUM_THREADS=1``, ``MKL_NUM_THREADS=1`` set before numpy is imported, and sets
``cv2.setNumThreads(1)``.

Scenes: one person ``walk``, two persons ``two-people``; four persons is a benchmark-only
scene (:func:`four_people_recording`) composing two ``two-people`` motions of different
seeds (``tracker_core.synth`` offers at most two), rendered by the synthetic writer. Each
scene has 8 cameras; a case with n cameras uses the first n (decoding only those).

Run from the repository root::

    python benchmarks/speed.py --quick      # 11 cases x 28 timed frames x 3 rounds
    python benchmarks/speed.py --rounds 1   # full grid: 48 cases x 14 timed frames, once

Every case is started up once and timed ``--rounds`` times (default 3), a round timing every
case in turn; each figure is the median over the rounds (:func:`run_speed_benchmark`).

The full grid is every camera count x person count x size with coarse-to-fine, plus the
other two backends end to end with 2 and 4 cameras x 1 person at every size; the field
stage of every backend is also timed alone at every size (:func:`run_field_comparison`).
Recordings (30 frames, 8 cameras) are synthesised once and cached under the fieldtrack
cache. Stage columns are wall time as the pipeline records it; ``cpu ms`` is the process's
CPU time per frame, which is what one core costs even when other processes share the
machine (on an idle machine the two agree); targets are judged on it.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterator, Sequence

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

SINGLE_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

import cv2  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["SpeedCase", "SpeedRow", "FieldRow", "run_speed_benchmark", "format_speed_table",
           "run_field_comparison", "format_field_table", "quick_cases", "full_cases",
           "four_people_recording", "main"]

BACKENDS = ("fmm", "coarse_to_fine", "edt")
SIZES = ((320, 240), (640, 480), (1280, 960))
CAMERAS = (1, 2, 4, 8)
PERSONS = (1, 2, 4)
SCENE_CAMERAS = 8
RECORDING_FRAMES = 30
"""Frames of every cached synthetic recording (quick and full share them)."""
FULL_TRACKED, QUICK_TRACKED = 16, 30
"""Frames tracked per case (the first ``WARMUP_FRAMES`` of them not timed)."""
QUICK_FRAMES = FULL_FRAMES = RECORDING_FRAMES
WARMUP_FRAMES = 2
FIT_STAGES = ("model_contour", "forces", "update")
FRAME_STAGES = ("decode", "segmentation", "contour", "field", "skin")


@dataclass(frozen=True)
class SpeedCase:
    """One benchmark case.

    Attributes
    ----------
    n_cameras, n_persons : int
    width, height : int
        Image size, px.
    backend : str
        Distance-field backend (``FieldConfig.backend``).
    """

    n_cameras: int
    n_persons: int
    width: int
    height: int
    backend: str = "coarse_to_fine"

    @property
    def size(self) -> str:
        return f"{self.width}x{self.height}"


@dataclass(frozen=True)
class SpeedRow:
    """Timings of one case.

    Attributes
    ----------
    case : SpeedCase
    n_frames : int
        Frames timed (after the warm-up).
    frame_ms : dict of str to float
        Per frame and over all cameras, ms: ``decode``, ``segmentation``, ``contour``,
        ``field``, ``skin``, ``fit`` (the whole fit), ``total`` (wall time per frame), all
        wall time as the pipeline records it; ``cpu`` (CPU time of the process per frame:
        what one core costs, unaffected by other processes on a busy machine).
    iteration_ms : dict of str to float
        Per fit iteration over all cameras and persons, ms: ``model_contour``, ``forces``,
        ``update`` (the rest of the iteration).
    iterations : float
        Mean fit iterations per frame.
    fps : float
        Frames per second end to end (1000 / ``frame_ms["total"]``).
    floor_ms : float
        Decode + segmentation + one exact distance transform per camera, timed alone, ms/frame.
    floor_cpu_ms : float
        The same in CPU time of this process, ms/frame.
    note : str
        Why the case did not run, if it did not.
    """

    case: SpeedCase
    n_frames: int = 0
    frame_ms: dict = field(default_factory=dict)
    iteration_ms: dict = field(default_factory=dict)
    iterations: float = math.nan
    fps: float = math.nan
    floor_ms: float = math.nan
    note: str = ""
    floor_cpu_ms: float = math.nan

    @property
    def fps_cpu(self) -> float:
        """Frames per second one core would give (CPU time of this process per frame)."""
        cpu = self.frame_ms.get("cpu", math.nan)
        return 1e3 / cpu if cpu > 0 else math.nan

    @property
    def over_floor(self) -> float:
        """Tracking cost over the floor in CPU time, unitless."""
        cpu = self.frame_ms.get("cpu", math.nan)
        return cpu / self.floor_cpu_ms if self.floor_cpu_ms > 0 else math.nan


# ----- cases -------------------------------------------------------------------------------

def quick_cases() -> list[SpeedCase]:
    """The representative subset: the targets' cases at 640x480, every backend once, sizes once."""
    cases = [SpeedCase(c, p, 640, 480) for c, p in ((1, 1), (2, 1), (2, 2), (4, 1), (4, 2), (8, 1))]
    cases += [SpeedCase(2, 1, 640, 480, b) for b in ("fmm", "edt")]
    cases += [SpeedCase(2, 1, w, h) for w, h in ((320, 240), (1280, 960))]
    cases += [SpeedCase(4, 4, 640, 480)]
    return cases


def full_cases() -> list[SpeedCase]:
    """Every camera count x person count x size with the default backend; the other backends
    end to end with 2 and 4 cameras x 1 person at every size (the backend only changes the
    field stage, which :func:`run_field_comparison` times alone at every size)."""
    sizes = sorted(SIZES, key=lambda s: s != (640, 480))  # the targets' size first
    cases = [SpeedCase(c, p, w, h) for (w, h) in sizes for p in PERSONS for c in CAMERAS]
    cases += [SpeedCase(c, 1, w, h, b) for (w, h) in sizes for c in (2, 4) for b in ("fmm", "edt")]
    return cases


# ----- recordings --------------------------------------------------------------------------

def _synth_config(n_persons: int, width: int, height: int, n_frames: int):
    from tracker_core.synth import SynthConfig

    motion = {1: "walk", 2: "two-people", 4: "two-people"}[n_persons]
    return SynthConfig(motion=motion, n_cameras=SCENE_CAMERAS, width=width, height=height,
                       n_frames=n_frames, fps=30.0, seed=600 + n_persons,
                       name=f"speed-{n_persons}p-{width}x{height}")


def four_people_recording(width: int, height: int, n_frames: int) -> Path:
    """A cached 4-person recording: two ``two-people`` motions of different seeds, composed.

    ``tracker_core.synth`` offers at most two people; this benchmark-only scene renders the
    two pairs (each on its own concentric loops, random yaw) together with the synthetic
    writer. Cached under the fieldtrack cache like the demo recordings.
    """
    from tracker_core.synth import make_motion
    from tracker_core.synth.actor import build_actor
    from tracker_core.synth.motions import Motion
    from tracker_core.synth.writer import SynthScene, _write_all
    from workbench.demo_recording import cache_root, config_key

    config = _synth_config(4, width, height, n_frames)
    path = cache_root() / f"speed-4p-{width}x{height}-{config_key(config)}"
    if (path / "recording.toml").is_file():
        return path
    base = SynthScene.from_config(config)
    other = make_motion("two-people", n_frames=n_frames, fps=config.fps, seed=config.seed + 1000)
    motion = Motion("four-people", config.fps,
                    tuple(a + b for a, b in zip(base.motion.poses, other.poses)),
                    base.motion.dims + other.dims)
    actors = tuple(build_actor(base.skeleton, d, person=p) for p, d in enumerate(motion.dims))
    scene = replace(base, motion=motion, actors=actors)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        _write_all(tmp, scene)
        os.replace(tmp, path)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        if not (path / "recording.toml").is_file():
            raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path


def scene_recording(n_persons: int, width: int, height: int, n_frames: int) -> Path:
    """The cached 8-camera recording of a case's scene (built on first use)."""
    if n_persons == 4:
        return four_people_recording(width, height, n_frames)
    if n_persons not in (1, 2):
        raise ValueError(f"n_persons={n_persons}: expected 1, 2 or 4")
    from workbench.demo_recording import ensure_demo_recording

    return ensure_demo_recording(_synth_config(n_persons, width, height, n_frames))[0]


# ----- timing ------------------------------------------------------------------------------

class _FitTimers:
    """Accumulates the seconds spent in the fit's model contour and forces."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(("model_contour", "forces"), 0.0)
        self.calls = 0


@contextmanager
def _timed_fit_stages() -> Iterator[_FitTimers]:
    """Time ``project_model_contour`` and ``contour_forces`` as the fit calls them."""
    from tracker_core.fitting import fit as fit_module

    timers = _FitTimers()
    originals = (fit_module.project_model_contour, fit_module.contour_forces)

    def contour(*args, **kwargs):
        t = time.perf_counter()
        try:
            return originals[0](*args, **kwargs)
        finally:
            timers.seconds["model_contour"] += time.perf_counter() - t
            timers.calls += 1

    def forces(*args, **kwargs):
        t = time.perf_counter()
        try:
            return originals[1](*args, **kwargs)
        finally:
            timers.seconds["forces"] += time.perf_counter() - t

    fit_module.project_model_contour, fit_module.contour_forces = contour, forces
    try:
        yield timers
    finally:
        fit_module.project_model_contour, fit_module.contour_forces = originals


def _floor_ms(rec, names: Sequence[str], frames: Sequence[int], config) -> tuple[float, float]:
    """Decode + plate segmentation + one exact EDT per camera, (wall, CPU) ms per frame."""
    from tracker_core.segmentation import PlateSegmenter

    segs = {n: PlateSegmenter(rec.background(n), config.segmentation) for n in names}
    total = cpu = 0.0
    for i in frames:
        t0, c0 = time.perf_counter(), time.process_time()
        for n in names:
            image = rec.frames.sources[n].read(i)
            sil = segs[n](image)
            cv2.distanceTransform((~sil).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        total += time.perf_counter() - t0
        cpu += time.process_time() - c0
    n = max(1, len(frames))
    return 1e3 * total / n, 1e3 * cpu / n


@dataclass
class _Prepared:
    """A case after its start-up: the recording, its config and the state to time from."""

    case: SpeedCase
    rec: object
    cfg: object
    observer: object
    state: object
    names: tuple
    cameras: list
    sources: list
    index: dict


def prepare_case(case: SpeedCase, *, n_frames: int = RECORDING_FRAMES, config=None) -> _Prepared:
    """Open the case's scene and run the tracker's start-up (untimed); the caller closes
    ``prepared.rec``."""
    from tracker_core.recording import load_recording
    from tracker_core.synth.writer import load_ground_truth_poses
    from tracker_core.tracking import TrackerConfig
    from tracker_core.tracking.recording_tracker import RecordingTracker

    rec = load_recording(scene_recording(case.n_persons, case.width, case.height, n_frames))
    try:
        names = rec.rig.names[: case.n_cameras]
        base = config or TrackerConfig()
        # Steady-state tracking: the start-up (girth and length calibration, untimed) is the
        # product's, so the model fits the actor as it would; no re-initialisation (not
        # per-frame work; it would be timed as a frame). Uncalibrated girths left 10-17 % of
        # the 2-camera walk's silhouette unexplained, and the limb search then ran on most
        # frames: half the fit's time, none of it steady-state tracking.
        cfg = replace(base, field=replace(base.field, backend=case.backend),
                      observe=replace(base.observe, cameras=tuple(names)),
                      divergence=replace(base.divergence, enabled=False))
        truth = load_ground_truth_poses(rec.ground_truth_poses)
        tracker = RecordingTracker(rec, cfg, n_persons=case.n_persons, init_poses=truth[0])
    except BaseException:
        rec.close()
        raise
    observer = tracker.observer
    return _Prepared(case, rec, cfg, observer, tracker.state, tuple(names),
                     [rec.rig[n] for n in observer.camera_names],
                     [rec.frames.sources[n] for n in names],
                     {n: k for k, n in enumerate(rec.rig.names)})


def time_case(prep: _Prepared, *, track_frames: int | None = None) -> SpeedRow:
    """Track the prepared case once from its start-up state, timing every stage, then time
    its floor on the same frames (the tracking is deterministic: every call tracks the same)."""
    from tracker_core.tracking import expected_masks, track_step

    rec, cfg, observer, state = prep.rec, prep.cfg, prep.observer, prep.state
    names, cameras, sources, index = prep.names, prep.cameras, prep.sources, prep.index
    stages = dict.fromkeys((*FRAME_STAGES, "fit", "total", "cpu"), 0.0)
    iterations = 0
    timed = 0
    with _timed_fit_stages() as timers:
        last = rec.n_frames if track_frames is None else min(rec.n_frames, int(track_frames))
        for i in range(last):
            if i == WARMUP_FRAMES:
                stages = dict.fromkeys(stages, 0.0)
                timers.seconds = dict.fromkeys(timers.seconds, 0.0)
                timers.calls, iterations, timed = 0, 0, 0
            t0, c0 = time.perf_counter(), time.process_time()
            images: list = [None] * len(rec.rig)
            for n, src in zip(names, sources):
                images[index[n]] = src.read(i)
            decode = time.perf_counter() - t0
            keep = expected_masks(state, cameras, cfg) if observer.static_masks else None
            obs = observer.observe(i, images, decode_secs=decode, keep_masks=keep)
            state, result = track_step(state, obs, cfg)
            stages["total"] += time.perf_counter() - t0
            stages["cpu"] += time.process_time() - c0
            for s in (*FRAME_STAGES, "fit"):
                stages[s] += result.seconds.get(s, 0.0)
            iterations += result.iterations
            timed += 1
    frames = list(range(WARMUP_FRAMES, last))
    floor = _floor_ms(rec, names, frames, cfg)
    frame_ms = {k: 1e3 * v / timed for k, v in stages.items()}
    # Fit-iteration calls per camera: projections / cameras (measure_residual included).
    n_iter = max(1, timers.calls // max(1, len(names)))
    per_iter = {k: 1e3 * v / n_iter for k, v in timers.seconds.items()}
    per_iter["update"] = max(0.0, 1e3 * stages["fit"] / n_iter - sum(per_iter.values()))
    return SpeedRow(prep.case, timed, frame_ms, per_iter, iterations / timed,
                    1e3 / frame_ms["total"], floor[0], floor_cpu_ms=floor[1])


def median_row(rows: Sequence[SpeedRow]) -> SpeedRow:
    """One row from several timings of the same case: every figure the median over them
    (``fps`` from the median total), ``n_frames`` their sum."""
    if len(rows) == 1:
        return rows[0]
    first = rows[0]

    def med(values) -> float:
        return float(np.median(np.asarray(list(values), dtype=np.float64)))

    frame_ms = {k: med(r.frame_ms[k] for r in rows) for k in first.frame_ms}
    iteration_ms = {k: med(r.iteration_ms[k] for r in rows) for k in first.iteration_ms}
    return SpeedRow(first.case, sum(r.n_frames for r in rows), frame_ms, iteration_ms,
                    med(r.iterations for r in rows), 1e3 / frame_ms["total"],
                    med(r.floor_ms for r in rows), floor_cpu_ms=med(r.floor_cpu_ms for r in rows))


def run_case(case: SpeedCase, *, n_frames: int = RECORDING_FRAMES, track_frames: int | None = None,
             config=None, rounds: int = 1) -> SpeedRow:
    """Track the case's scene with its cameras and backend ``rounds`` times, timing every
    stage; the median row (:func:`median_row`)."""
    prep = prepare_case(case, n_frames=n_frames, config=config)
    try:
        return median_row([time_case(prep, track_frames=track_frames) for _ in range(rounds)])
    finally:
        prep.rec.close()


def run_speed_benchmark(quick: bool, *, cases: Sequence[SpeedCase] | None = None,
                        n_frames: int | None = None, track_frames: int | None = None,
                        config=None, progress=None, on_row=None, rounds: int = 1) -> list[SpeedRow]:
    """Run the benchmark cases in this process, ``rounds`` times interleaved.

    Parameters
    ----------
    quick : bool
        :func:`quick_cases` (True) or :func:`full_cases`, unless ``cases`` is given.
    cases : sequence of SpeedCase, keyword-only, optional
    n_frames : int, keyword-only, optional
        Frames of each synthetic recording (default ``RECORDING_FRAMES``).
    track_frames : int, keyword-only, optional
        Frames tracked per case, the first ``WARMUP_FRAMES`` not timed (default
        ``QUICK_TRACKED`` or ``FULL_TRACKED``, at most ``n_frames``).
    config : TrackerConfig, keyword-only, optional
    progress : callable(str), keyword-only, optional
        Called with a line after each case's first timing.
    on_row : callable(list of SpeedRow), keyword-only, optional
        Called with the rows so far after each case's first timing (e.g. to save a partial
        table).
    rounds : int, keyword-only
        Every case is started up once and timed ``rounds`` times, a round being one timing
        of every case in turn; each row is the median over the rounds (:func:`median_row`).
        A slow spell of a shared machine then lands in one round of the cases it overlaps
        instead of in all of one case's timings, and the median drops it.

    Returns
    -------
    list of SpeedRow
        In case order. Run it single-threaded (:func:`main` does) for the figures to mean
        "one core".
    """
    cv2.setNumThreads(1)
    cases = list(cases) if cases is not None else (quick_cases() if quick else full_cases())
    n_frames = n_frames or RECORDING_FRAMES
    track_frames = track_frames or (QUICK_TRACKED if quick else FULL_TRACKED)
    rounds = max(1, int(rounds))
    from tracker_core.errors import FieldtrackError

    preps: list[_Prepared | None] = []
    timings: list[list[SpeedRow]] = []
    try:
        for case in cases:
            try:
                prep = prepare_case(case, n_frames=n_frames, config=config)
                timings.append([time_case(prep, track_frames=track_frames)])
            except FieldtrackError as exc:
                prep = None
                timings.append([SpeedRow(case, note=f"failed: {exc}"[:100])])
            preps.append(prep)
            if rounds == 1 and prep is not None:
                prep.rec.close()
                preps[-1] = None
            row = timings[-1][0]
            if on_row is not None:
                on_row([t[0] for t in timings])
            if progress is not None:
                progress(f"{case.n_cameras} cam x {case.n_persons} person(s) {case.size} "
                         f"{case.backend}: {row.fps_cpu:.1f} fps one core, {row.fps:.1f} wall")
        for r in range(1, rounds):
            for prep, rows in zip(preps, timings):
                if prep is not None:
                    rows.append(time_case(prep, track_frames=track_frames))
            if progress is not None:
                progress(f"round {r + 1} of {rounds} timed")
    finally:
        for prep in preps:
            if prep is not None:
                prep.rec.close()
    return [median_row(rows) for rows in timings]


@dataclass(frozen=True)
class FieldRow:
    """Coarse-to-fine against full-grid FMM on real silhouettes of one size.

    Attributes
    ----------
    width, height : int
    n_fields : int
        Fields compared (frames x cameras).
    ms : dict of str to float
        CPU ms per field, per backend.
    band_mean_px, band_max_px : float
        Mean and largest ``|T_c2f - T_fmm|`` inside the fine band (``|T| <= band_px``), px.
    """

    width: int
    height: int
    n_fields: int
    ms: dict
    band_mean_px: float
    band_max_px: float


def run_field_comparison(width: int, height: int, *, n_frames: int = QUICK_FRAMES,
                         frames: int = 4, cameras: int = 2, config=None) -> FieldRow:
    """Time every backend on the 1-person scene's silhouettes and compare c2f with FMM."""
    from tracker_core.contour import contour_from_silhouette
    from tracker_core.field import BACKENDS as ALL, compute_distance_field, field_difference_in_band
    from tracker_core.recording import load_recording
    from tracker_core.segmentation import PlateSegmenter
    from tracker_core.tracking import TrackerConfig

    cfg = config or TrackerConfig()
    rec = load_recording(scene_recording(1, width, height, n_frames))
    ms = dict.fromkeys(ALL, 0.0)
    diffs, worst, count = [], 0.0, 0
    try:
        for name in rec.rig.names[:cameras]:
            seg = PlateSegmenter(rec.background(name), cfg.segmentation)
            for i in np.linspace(WARMUP_FRAMES, rec.n_frames - 1, frames).round().astype(int):
                sil = seg(rec.frames.sources[name].read(int(i)))
                if not sil.any():
                    continue
                phi = contour_from_silhouette(sil, cfg.contour).phi
                fields = {}
                for b in ALL:
                    c0 = time.process_time()
                    fields[b] = compute_distance_field(phi, replace(cfg.field, backend=b))
                    ms[b] += 1e3 * (time.process_time() - c0)
                c2f = fields["coarse_to_fine"]
                bmax, bmean = field_difference_in_band(c2f, fields["fmm"], band=c2f.band_mask)
                diffs.append(bmean)
                worst = max(worst, bmax)
                count += 1
    finally:
        rec.close()
    n = max(1, count)
    return FieldRow(width, height, count, {b: v / n for b, v in ms.items()},
                    float(np.mean(diffs)) if diffs else math.nan, worst)


def format_field_table(rows: Sequence[FieldRow]) -> str:
    """Field backends per size: CPU ms per field, speed-up, difference inside the band."""
    out = ["distance field per camera (CPU ms), coarse-to-fine vs full-grid FMM inside the fine band:"]
    for r in rows:
        speedup = r.ms["fmm"] / r.ms["coarse_to_fine"] if r.ms["coarse_to_fine"] > 0 else math.nan
        ok = speedup >= 5 and r.band_mean_px <= 0.5
        out.append(f"  {r.width}x{r.height} ({r.n_fields} fields): fmm {r.ms['fmm']:.1f} ms, "
                   f"coarse_to_fine {r.ms['coarse_to_fine']:.1f} ms ({speedup:.1f}x, target >= 5), "
                   f"edt {r.ms['edt']:.1f} ms; band mean |diff| {r.band_mean_px:.3f} px "
                   f"(max {r.band_max_px:.2f}, target mean <= 0.5) {'ok' if ok else 'MISSED'}")
    return "\n".join(out)


# ----- table -------------------------------------------------------------------------------

HEADER = ("cams", "pers", "size", "field backend", "decode", "segm", "contour", "field", "skin",
          "mcont/it", "force/it", "upd/it", "it/fr", "fit", "wall ms", "wall fps", "cpu ms",
          "cpu fps", "floor cpu", "x floor")


def _f(v: float, digits: int = 1) -> str:
    return f"{v:.{digits}f}" if isinstance(v, (int, float)) and math.isfinite(v) else "-"


def _targets(rows: Sequence[SpeedRow]) -> list[str]:
    def find(c, p, b="coarse_to_fine", w=640):
        for r in rows:
            k = r.case
            if (k.n_cameras, k.n_persons, k.backend, k.width) == (c, p, b, w) and not r.note:
                return r
        return None

    out = []

    def verdict(ok: bool) -> str:
        return "ok" if ok else "MISSED"

    r = find(2, 1)
    if r:
        out.append(f"2 cams x 1 person 640x480: {r.fps_cpu:.1f} fps one core (wall {r.fps:.1f}) "
                   f"(target >= 60) {verdict(r.fps_cpu >= 60)}")
    r = find(4, 2)
    if r:
        out.append(f"4 cams x 2 persons 640x480: {r.fps_cpu:.1f} fps one core (wall {r.fps:.1f}) "
                   f"(target >= 30) {verdict(r.fps_cpu >= 30)}")
    for c, p in ((2, 1), (4, 2)):
        r = find(c, p)
        if r:
            out.append(f"{c} cams x {p} person(s) 640x480: {r.over_floor:.2f} x floor "
                       f"(target <= 2) {verdict(r.over_floor <= 2)}")
    fmm, c2f = find(2, 1, "fmm"), find(2, 1)
    if fmm and c2f and c2f.frame_ms["field"] > 0:
        ratio = fmm.frame_ms["field"] / c2f.frame_ms["field"]
        out.append(f"field stage in the pipeline, 2 cams 640x480: full-grid FMM / coarse-to-fine "
                   f"= {ratio:.1f}x (wall time of separate runs; the >= 5x target is judged on "
                   f"the CPU-timed field table below)")
    for c in (2, 4):
        one, two = find(c, 1), find(c, 2)
        if one and two:
            ratio = two.frame_ms["cpu"] / one.frame_ms["cpu"]
            out.append(f"{c} cams 640x480, 2 persons / 1 person: {ratio:.2f}x (target <= 1.3) "
                       f"{verdict(ratio <= 1.3)}")
    return out


def format_speed_table(rows: Sequence[SpeedRow]) -> str:
    """The table: one line per case, ms per stage; then the targets that the rows cover."""
    body = []
    for r in rows:
        k = r.case
        head = [str(k.n_cameras), str(k.n_persons), k.size, k.backend]
        if r.note:
            body.append(head + [r.note] + [""] * (len(HEADER) - 5))
            continue
        fm, it = r.frame_ms, r.iteration_ms
        body.append(head + [_f(fm["decode"]), _f(fm["segmentation"]), _f(fm["contour"]),
                            _f(fm["field"]), _f(fm["skin"]), _f(it["model_contour"], 2),
                            _f(it["forces"], 2), _f(it["update"], 2), _f(r.iterations),
                            _f(fm["fit"]), _f(fm["total"]), _f(r.fps), _f(fm["cpu"]),
                            _f(r.fps_cpu), _f(r.floor_cpu_ms), _f(r.over_floor, 2)])
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h)
              for i, h in enumerate(HEADER)]

    def line(cells):
        return "  ".join(c.rjust(w) if i >= 4 else c.ljust(w)
                         for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    lines = [line(HEADER), line(["-" * w for w in widths]), *(line(b) for b in body)]
    lines += ["", "ms per frame over all cameras (decode..skin, fit, wall, cpu); ms per fit "
              "iteration (mcont, force, upd); stage columns are wall time; cpu = CPU time of "
              "the process per frame (one core's cost; on an idle machine wall ~ cpu); "
              "floor = decode + segmentation + one EDT per camera, CPU time; targets judged "
              "on cpu fps"]
    lines += _targets(rows)
    return "\n".join(lines)


# ----- command line ------------------------------------------------------------------------

def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    return p.parse_args(argv)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The benchmark's options (shared with ``fieldtrack bench speed``)."""
    p.add_argument("--quick", action="store_true", help="a representative subset (a few minutes)")
    p.add_argument("--frames", type=int, default=None,
                   help=f"frames per synthetic recording (default {RECORDING_FRAMES})")
    p.add_argument("--track-frames", type=int, default=None,
                   help=f"frames tracked per case (default {QUICK_TRACKED} quick, {FULL_TRACKED} full)")
    p.add_argument("--rounds", type=int, default=3,
                   help="time every case this many times, interleaved, and report medians "
                        "(default 3; a slow spell of a shared machine then lands in one round)")
    p.add_argument("--out", type=Path, default=None, help="also write the table to this file")


def _single_threaded() -> bool:
    return all(os.environ.get(k) == v for k, v in SINGLE_THREAD_ENV.items())


def reexec_single_threaded(argv: Sequence[str]) -> int:
    """Run this file in a subprocess with one BLAS/OpenMP thread; its exit code."""
    env = {**os.environ, **SINGLE_THREAD_ENV}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.call([sys.executable, str(Path(__file__).resolve()), *argv], env=env)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not _single_threaded():
        return reexec_single_threaded(argv)
    args = _parse(argv)
    t0 = time.perf_counter()
    rows = run_speed_benchmark(args.quick, n_frames=args.frames, track_frames=args.track_frames,
                               rounds=args.rounds,
                               progress=lambda s: print("  " + s, file=sys.stderr, flush=True),
                               on_row=(lambda rs: args.out.write_text(
                                   format_speed_table(rs) + "\n\n(partial)\n", encoding="utf-8"))
                               if args.out else None)
    sizes = [(640, 480)] if args.quick else list(SIZES)
    fields = [run_field_comparison(w, h, n_frames=args.frames or RECORDING_FRAMES) for w, h in sizes]
    table = format_speed_table(rows) + "\n\n" + format_field_table(fields)
    table += (f"\n\n{'quick' if args.quick else 'full'} run, one thread, {args.rounds} "
              f"round(s) (medians), {time.perf_counter() - t0:.0f} s")
    print(table)
    if args.out:
        args.out.write_text(table + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
