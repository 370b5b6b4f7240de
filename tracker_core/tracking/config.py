"""The tracker's one configuration: every stage's settings, each default in its own dataclass.

:class:`TrackerConfig` gathers the image stages' configs (:class:`SegmentationConfig`,
:class:`AdaptiveConfig`, :class:`ContourConfig`, :class:`FieldConfig`, :class:`SkinConfig`),
the fit's (:class:`FitConfig`) and the pipeline's own (:class:`ObserveConfig`,
:class:`ClutterConfig`, :class:`BodyConfig`, :class:`InitConfig`, :class:`PredictionConfig`,
:class:`DivergenceConfig`, :class:`RecoveryConfig`). Nothing here has a default anywhere else; a changed copy is
:func:`dataclasses.replace`.

TOML form (``fieldtrack track --config tracker.toml``): one table per field of
:class:`TrackerConfig`, keys as the dataclass fields, nested tables for nested dataclasses
(``[fit.gains]``); anything left out keeps its default::

    [field]
    backend = "edt"

    [fit]
    max_iterations = 20

    [fit.gains]
    knee = 0.5

    [divergence]
    residual_jump_factor = 4.0

:func:`load_tracker_config` rejects unknown keys and wrong types with an
:class:`~tracker_core.errors.InputError` naming the file and the dotted key
(``"tracker.toml: fit.gains.kneee: unknown key, expected one of ..."``);
:func:`tracker_config_to_dict` / :func:`save_tracker_config` write the same form back.
"""

from __future__ import annotations

import math
import tomllib
import types
import typing
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

import tomli_w

from tracker_core.contour import ContourConfig
from tracker_core.errors import InputError
from tracker_core.field import FieldConfig
from tracker_core.fitting.config import FitConfig
from tracker_core.io import write_text_atomic
from tracker_core.segmentation import AdaptiveConfig, SegmentationConfig, SkinConfig

__all__ = [
    "BodyConfig",
    "ClutterConfig",
    "DivergenceConfig",
    "InitConfig",
    "ObserveConfig",
    "PredictionConfig",
    "RecoveryConfig",
    "TrackerConfig",
    "load_tracker_config",
    "save_tracker_config",
    "tracker_config_from_dict",
    "tracker_config_to_dict",
]

_BACKGROUNDS = ("auto", "plate", "adaptive")
_POSTURES = ("standing", "sitting", "stride_right", "stride_left")


def _check(source: str, ok: bool, name: str, value: object, expected: str) -> None:
    if not ok:
        raise InputError(source, name, f"got {value!r}", expected)


def _is_number(value: object) -> bool:
    return (not isinstance(value, bool) and isinstance(value, (int, float))
            and math.isfinite(value))


@dataclass(frozen=True)
class ClutterConfig:
    """Static foreground clutter: objects absent from the plate but present in every frame.

    A pixel is *static foreground* when it is foreground in at least
    ``min_foreground_fraction`` of ``sample_frames`` frames spread over the sequence and it
    mostly looks the same: each of its colour channels lies in one ``mode_width_levels``
    wide window in at least ``min_mode_fraction`` of them.
    A chair that is missing from the plate, a checkerboard left on the floor: their pixels
    pass both tests. So do the pixels of a person who sits perfectly still, which is why the
    mask is not subtracted blindly (see :mod:`tracker_core.tracking.observe`): a static
    pixel showing its usual look is kept where the track's anchor says it is the person's,
    and elsewhere it is background and the view is unsure there.

    Attributes
    ----------
    enabled : bool
        Learn and apply the mask (recordings with a plate only).
    sample_frames : int
        Frames sampled evenly over the recording to learn it.
    min_frames : int
        Recordings shorter than this are not searched for clutter: over a second or two a
        person hardly moves (one walking towards a camera covers much the same pixels all
        along), and "usually looks the same" means nothing. At 30 (the benchmark's 1 s
        speed clips) the torso of such a walker was learnt as clutter and the track lost a
        foot (2 cameras: 54 mm against 41 mm without).
    min_foreground_fraction : float
        Fraction of the sampled frames a pixel must be foreground in, in (0, 1].
    max_std : float
        Largest temporal standard deviation of the grey level of a pixel that never changes
        (``StaticClutter.still``: it tells a still person from a moving one before any model
        exists), 8-bit units.
    min_mode_fraction : float
        Fraction of the sampled frames that must show the pixel's usual look, in (0, 1]:
        a chair somebody sits in front of for less than half the clip is still learnt.
    mode_width_levels : float
        Width of the window of that usual look in each colour channel, 8-bit levels (> 0).
    model_margin_px : int
        Before any model exists (the first frame), static pixels within this distance of
        the silhouette's moving part are kept, px.
    unsure_margin_px : int
        Once the track's anchor is known, static pixels showing the clutter's look outside
        it, grown by this, are where the view is unsure (no force from there), px.
    moving_fraction : float
        A silhouette at least this fraction of which is not static shows a moving person:
        there, static pixels outside the (closed, hole-filled) moving part are clutter even
        before any model exists. Below it (a person who sits still), only static
        components without a single moving pixel are dropped until the model is known,
        unitless.
    first_frame_unsure : bool
        Before any model exists, the static pixels dropped for showing the clutter's look
        away from the moving part (beyond ``model_margin_px``) are unsure too (no force from
        there, as once the anchor is known): a person's planted feet look as static as the
        chair, and a fit that took the cut as their outline pulled the legs up and into the
        chair (see :mod:`tracker_core.tracking.observe`).
    """

    enabled: bool = True
    sample_frames: int = 40
    min_frames: int = 90
    min_foreground_fraction: float = 0.95
    max_std: float = 6.0
    min_mode_fraction: float = 0.5
    mode_width_levels: float = 24.0
    model_margin_px: int = 6
    unsure_margin_px: int = 2
    moving_fraction: float = 0.4
    first_frame_unsure: bool = True

    def __post_init__(self) -> None:
        s = "ClutterConfig"
        _check(s, isinstance(self.sample_frames, int) and self.sample_frames >= 3,
               "sample_frames", self.sample_frames, "an integer >= 3")
        _check(s, isinstance(self.min_frames, int) and self.min_frames >= 3,
               "min_frames", self.min_frames, "an integer >= 3")
        _check(s, _is_number(self.min_foreground_fraction)
               and 0 < self.min_foreground_fraction <= 1,
               "min_foreground_fraction", self.min_foreground_fraction, "in (0, 1]")
        _check(s, _is_number(self.max_std) and self.max_std >= 0, "max_std", self.max_std, ">= 0")
        _check(s, _is_number(self.min_mode_fraction) and 0 < self.min_mode_fraction <= 1,
               "min_mode_fraction", self.min_mode_fraction, "in (0, 1]")
        _check(s, _is_number(self.mode_width_levels) and self.mode_width_levels > 0,
               "mode_width_levels", self.mode_width_levels, "> 0")
        _check(s, isinstance(self.model_margin_px, int) and self.model_margin_px >= 0,
               "model_margin_px", self.model_margin_px, "an integer >= 0")
        _check(s, isinstance(self.unsure_margin_px, int) and self.unsure_margin_px >= 0,
               "unsure_margin_px", self.unsure_margin_px, "an integer >= 0")
        _check(s, _is_number(self.moving_fraction) and 0 <= self.moving_fraction <= 1,
               "moving_fraction", self.moving_fraction, "in [0, 1]")


@dataclass(frozen=True)
class ObserveConfig:
    """How one camera's frame becomes an observation (silhouette -> contour -> field -> skin).

    Attributes
    ----------
    background : str
        ``"auto"`` (the plate when the recording has one, else the adaptive model),
        ``"plate"`` (a camera without a plate is an error) or ``"adaptive"`` (ignore plates).
    plateless : str
        How a camera without a plate is segmented: ``"sequence_median"`` (the per-pixel
        median of frames sampled over the recording is its plate) or ``"online"``
        (:class:`~tracker_core.segmentation.AdaptiveSegmenter` with ``TrackerConfig.adaptive``,
        warmed up on those frames, then updated every frame).
    adaptive_warmup_frames : int
        Plate-less cameras: frames sampled evenly over the recording that warm the
        adaptive model up before tracking starts (for ``AdaptiveConfig.method="median"``
        their per-pixel median *is* the plate).
    min_silhouette_fraction : float
        A camera whose silhouette covers less than this fraction of the image is left out
        of that frame (nobody in view), unitless.
    skin : bool
        Detect skin-colour blobs inside the silhouette (Eq. 12-17).
    skin_max_blob_fraction : float
        Skin blobs larger than this fraction of the silhouette are dropped: a hand or a face
        is a few percent of a person, a blob of half the torso is clothing of a skin-like
        colour (a red shirt passes the YCrCb box), unitless.
    cameras : tuple of str
        Use only these cameras (names of the rig); empty: all.
    """

    background: str = "auto"
    plateless: str = "sequence_median"
    adaptive_warmup_frames: int = 60
    min_silhouette_fraction: float = 0.001
    skin: bool = True
    skin_max_blob_fraction: float = 0.05
    cameras: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        s = "ObserveConfig"
        _check(s, self.background in _BACKGROUNDS, "background", self.background,
               " or ".join(repr(b) for b in _BACKGROUNDS))
        _check(s, self.plateless in ("sequence_median", "online"), "plateless", self.plateless,
               "'sequence_median' or 'online'")
        _check(s, isinstance(self.adaptive_warmup_frames, int) and self.adaptive_warmup_frames >= 1,
               "adaptive_warmup_frames", self.adaptive_warmup_frames, "an integer >= 1")
        _check(s, _is_number(self.min_silhouette_fraction) and 0 <= self.min_silhouette_fraction < 1,
               "min_silhouette_fraction", self.min_silhouette_fraction, "in [0, 1)")
        _check(s, _is_number(self.skin_max_blob_fraction) and 0 < self.skin_max_blob_fraction <= 1,
               "skin_max_blob_fraction", self.skin_max_blob_fraction, "in (0, 1]")
        object.__setattr__(self, "cameras", tuple(self.cameras))


@dataclass(frozen=True)
class BodyConfig:
    """The tracked body model's dimensions.

    Attributes
    ----------
    dimensions_file : str
        A dimensions file (:func:`~tracker_core.body.load_dimensions`, TOML or JSON) used for
        every person; empty: scale standard proportions by ``height_m``.
    height_m : float
        Stature of the model, metres; 0 estimates it per person at initialisation from the
        silhouettes (head top and floor contact triangulated), clamped to
        [``min_height_m``, ``max_height_m``]; used only without ``dimensions_file``.
    min_height_m, max_height_m : float
        Plausible statures, metres.
    girth_rounds : int
        At initialisation, rounds of fit + girth update that match the model's torso, arm
        and leg girths to the silhouettes (clothes make people look thicker than standard
        proportions); 0 keeps the dimensions as they are.
    min_girth_factor, max_girth_factor : float
        Bounds of each group's girth relative to the starting dimensions, unitless.
    max_torso_girth_ratio : float
        The torso's breadth factor stays within this ratio of its depth factor, either way
        (:func:`~tracker_core.tracking.girths.scaled_girths`), unitless.
    length_frames : int
        Frames the segment lengths are calibrated on (:mod:`~tracker_core.tracking.proportions`),
        spread over the first ``length_span_frames`` of a recording, which are tracked once
        with the starting model and then again with the calibrated one; 0 keeps standard
        proportions. Only offline (:class:`~tracker_core.tracking.RecordingTracker`), not
        with ``dimensions_file`` nor with an adaptive background (it cannot see frames twice).
    length_span_frames : int
        Frames from the start the sampled frames spread over: two seconds, as many as the
        start race tracks anyway (``init.hypothesis_frames``), so that the calibration takes
        its frames from the kept start's run and sees more postures than in one second (4
        cameras, ``fieldtrack bench accuracy --seeds 3 --cameras 4``: two people 41.5 ->
        38.3 mm, the CMU walk 67.0 -> 63.4, uu-sitting's cam3 0.847 -> 0.841).
    length_min_cameras : int
        Fewest tracked cameras the lengths are calibrated with: with two views 90 degrees
        apart the silhouettes do not tell the lengths apart (the benchmark's walk on its
        first two cameras took shanks 1.1 and a torso 0.9 times the actor's, 52 -> 80 mm).
    length_steps : tuple of float
        One coordinate-search round per step: each length group tries ``1 +- step`` times
        its factor, unitless.
    length_fit_iterations : int
        Fit iterations per sampled frame when a candidate is scored.
    length_min_gain : float
        Least relative fall of the score a change must bring to be taken (the score of
        lengths the silhouettes do not tell apart wanders by about 1%), unitless.
    min_length_factor, max_length_factor : float
        Bounds of each length group's factor against standard proportions, unitless.
    """

    dimensions_file: str = ""
    height_m: float = 0.0
    min_height_m: float = 1.5
    max_height_m: float = 2.0
    girth_rounds: int = 3
    min_girth_factor: float = 0.7
    max_girth_factor: float = 1.9
    max_torso_girth_ratio: float = 1.25
    length_frames: int = 4
    length_span_frames: int = 60
    length_min_cameras: int = 3
    length_steps: tuple[float, ...] = (0.1, 0.05)
    length_fit_iterations: int = 6
    length_min_gain: float = 0.01
    min_length_factor: float = 0.7
    max_length_factor: float = 1.5

    def __post_init__(self) -> None:
        s = "BodyConfig"
        _check(s, _is_number(self.height_m) and (self.height_m == 0 or 0.5 <= self.height_m <= 2.5),
               "height_m", self.height_m, "0 (estimate) or a stature in [0.5, 2.5] m")
        _check(s, _is_number(self.min_height_m) and _is_number(self.max_height_m)
               and 0.5 <= self.min_height_m < self.max_height_m <= 2.5,
               "min_height_m/max_height_m", (self.min_height_m, self.max_height_m),
               "0.5 <= min < max <= 2.5 m")
        _check(s, isinstance(self.girth_rounds, int) and not isinstance(self.girth_rounds, bool)
               and self.girth_rounds >= 0, "girth_rounds", self.girth_rounds, "an integer >= 0")
        _check(s, _is_number(self.min_girth_factor) and _is_number(self.max_girth_factor)
               and 0 < self.min_girth_factor <= 1 <= self.max_girth_factor,
               "min_girth_factor/max_girth_factor", (self.min_girth_factor, self.max_girth_factor),
               "0 < min <= 1 <= max")
        _check(s, _is_number(self.max_torso_girth_ratio) and self.max_torso_girth_ratio >= 1,
               "max_torso_girth_ratio", self.max_torso_girth_ratio, "a ratio >= 1")
        for name in ("length_frames", "length_span_frames", "length_fit_iterations",
                     "length_min_cameras"):
            value = getattr(self, name)
            _check(s, isinstance(value, int) and not isinstance(value, bool) and value >= 0,
                   name, value, "an integer >= 0")
        _check(s, self.length_frames <= max(self.length_span_frames, 1), "length_frames",
               self.length_frames, f"at most length_span_frames ({self.length_span_frames})")
        _check(s, isinstance(self.length_steps, tuple)
               and all(_is_number(v) and 0 < v < 1 for v in self.length_steps),
               "length_steps", self.length_steps, "a list of steps in (0, 1)")
        _check(s, _is_number(self.length_min_gain) and 0 <= self.length_min_gain < 1,
               "length_min_gain", self.length_min_gain, "a fraction in [0, 1)")
        _check(s, _is_number(self.min_length_factor) and _is_number(self.max_length_factor)
               and 0 < self.min_length_factor <= 1 <= self.max_length_factor,
               "min_length_factor/max_length_factor",
               (self.min_length_factor, self.max_length_factor), "0 < min <= 1 <= max")


@dataclass(frozen=True)
class InitConfig:
    """Automatic initialisation (no ``--init POSE.json``).

    Attributes
    ----------
    postures : tuple of str
        Candidate postures, among ``"standing"`` (rest pose, feet on the floor),
        ``"sitting"`` (hips and knees flexed ~90 degrees, hands on the knees) and
        ``"stride_right"`` / ``"stride_left"`` (mid-stride, that leg forward by
        ``stride_hip_pitch``, the other back, the arms swinging against the legs).
    yaw_candidates : int
        Facing directions tried per posture, evenly spaced over the full turn.
    candidate_iterations : int
        Fit iterations per candidate before the candidates are compared.
    refine_iterations : int
        Fit iterations of each refinement of the chosen candidates (and of every round of
        the girth calibration).
    sitting_hip_flexion, sitting_knee_flexion : float
        The sitting candidate's hip pitch and knee flexion, radians (positive hip pitch
        swings the thigh forward in this skeleton: a seated hip is at about +90 degrees).
    stride_hip_pitch : float
        Hip pitch of the stride candidates' forward leg (the back leg: minus this), radians.
    motion_frames : int
        The silhouette centroids of the frame this many frames after the first are
        triangulated too, to find each person's direction of travel; 0 disables it.
    motion_min_speed_m_s : float
        Slower than this, the direction of travel is not used, m/s: people walk at 1 m/s
        and more, but step back at up to 0.4 m/s to sit down.
    motion_spread_rad : float
        With a direction of travel, the candidate yaws are that direction and this much
        either side of it (a walker faces the way they go; a silhouette alone hardly tells
        front from back), radians.
    min_component_fraction : float
        Silhouette components smaller than this fraction of the image are ignored when the
        people are located, unitless.
    alternative_margin : float
        Beyond the paper: candidates that face more than ``alternative_min_turn_deg`` away
        from the chosen one and score within this fraction of it are kept as alternatives
        (``InitResult.alternatives``): one frame's silhouettes hardly tell front from back
        (the wave's third rendering: 2.30 against 2.31 px, the wrong one first).
    alternative_min_turn_deg : float
        How far an alternative must face from the chosen candidate, degrees.
    max_alternatives : int
        Most alternatives kept per person.
    mirror_alternative : bool
        Beyond the paper: with no direction of travel, the chosen start's front/back mirror
        (:func:`~tracker_core.body.symmetry.front_back_mirror` of its short fit, fitted as
        briefly again) is the first alternative, whatever it scores. The short fits from a
        45-degree grid of yaws rarely put the right facing within ``alternative_margin`` of
        a wrong one that fits its stride better (the sitting clip's second rendering: the
        best candidate facing the right way scored 27% worse), while the mirror of the
        chosen fit has nearly its outline; only the motion that follows tells them apart.
    swap_alternative : bool
        Beyond the paper: with a direction of travel, the chosen start's left-for-right swap
        (its joint angles mirrored by :func:`~tracker_core.body.symmetry.sagittal_mirror_angles`,
        the root kept, fitted as briefly again) is the first alternative. A walker seen from
        the front or the back has nearly the same outline with the legs (and the swinging
        arms) traded; the two-person clip's second walker started with them traded, its
        ankles 420 mm off for 30 frames.
    hypothesis_frames : int
        :class:`~tracker_core.tracking.RecordingTracker` tracks the chosen start and each
        alternative over the first this many frames and keeps the one whose sampled frames
        (``body.length_frames`` of them, at least 3) match the silhouettes best; 0 keeps
        the first frame's choice. Offline only, and not with an adaptive background.
        Two seconds, because only motion tells a start from its front/back mirror: on the
        sitting clip the wrong facing scored 2.45 against 2.60 px over the first 30 frames
        (the person only starts to sit at frame 17), and 3.60 against 2.71 over 60.
    """

    postures: tuple[str, ...] = _POSTURES
    yaw_candidates: int = 8
    candidate_iterations: int = 12
    refine_iterations: int = 40
    sitting_hip_flexion: float = 1.5
    sitting_knee_flexion: float = 1.5
    stride_hip_pitch: float = 0.35
    motion_frames: int = 8
    motion_min_speed_m_s: float = 0.6
    motion_spread_rad: float = 0.4
    min_component_fraction: float = 0.0015
    alternative_margin: float = 0.05
    alternative_min_turn_deg: float = 90.0
    max_alternatives: int = 2
    mirror_alternative: bool = True
    swap_alternative: bool = True
    hypothesis_frames: int = 60

    def __post_init__(self) -> None:
        s = "InitConfig"
        _check(s, _is_number(self.alternative_margin) and 0 <= self.alternative_margin < 1,
               "alternative_margin", self.alternative_margin, "a fraction in [0, 1)")
        _check(s, _is_number(self.alternative_min_turn_deg)
               and 0 <= self.alternative_min_turn_deg <= 180, "alternative_min_turn_deg",
               self.alternative_min_turn_deg, "an angle in [0, 180] degrees")
        for name in ("max_alternatives", "hypothesis_frames"):
            value = getattr(self, name)
            _check(s, isinstance(value, int) and not isinstance(value, bool) and value >= 0,
                   name, value, "an integer >= 0")
        for name in ("mirror_alternative", "swap_alternative"):
            _check(s, isinstance(getattr(self, name), bool), name, getattr(self, name),
                   "true or false")
        object.__setattr__(self, "postures", tuple(self.postures))
        _check(s, len(self.postures) >= 1 and all(p in _POSTURES for p in self.postures),
               "postures", self.postures, f"a non-empty list among {', '.join(_POSTURES)}")
        for name, low in (("yaw_candidates", 1), ("candidate_iterations", 1),
                          ("refine_iterations", 0), ("motion_frames", 0)):
            value = getattr(self, name)
            _check(s, isinstance(value, int) and not isinstance(value, bool) and value >= low,
                   name, value, f"an integer >= {low}")
        for name in ("sitting_hip_flexion", "sitting_knee_flexion", "stride_hip_pitch", "motion_min_speed_m_s",
                     "motion_spread_rad", "min_component_fraction"):
            value = getattr(self, name)
            _check(s, _is_number(value) and value >= 0, name, value, "a number >= 0")


@dataclass(frozen=True)
class PredictionConfig:
    """Prediction of the next frame's pose from the last two (constant velocity).

    Attributes
    ----------
    method : str
        ``"constant_velocity"`` or ``"none"`` (start every fit from the last pose).
    damping : float
        Fraction of the last frame-to-frame change carried forward, in [0, 1]
        (1: pure constant velocity).
    """

    method: str = "constant_velocity"
    damping: float = 1.0

    def __post_init__(self) -> None:
        s = "PredictionConfig"
        _check(s, self.method in ("constant_velocity", "none"), "method", self.method,
               "'constant_velocity' or 'none'")
        _check(s, _is_number(self.damping) and 0 <= self.damping <= 1, "damping", self.damping,
               "in [0, 1]")


@dataclass(frozen=True)
class DivergenceConfig:
    """When a frame's fit counts as lost, so that the person is initialised again.

    Attributes
    ----------
    enabled : bool
    residual_jump_factor : float
        Lost when the mean residual exceeds this factor times the running median of the
        residuals of the last ``window_frames`` accepted frames, unitless.
    min_residual_px : float
        ...and exceeds this absolute residual too (a tiny median must not trigger), px.
    window_frames : int
        Length of the running median, frames.
    min_history_frames : int
        Accepted frames needed before the residual test applies.
    floor_z_m : float
        Lost when any marker is below this height, metres (a limb through the floor).
    redetect_factor : float
        A slower failure: when the median residual of the last ``min_history_frames``
        frames exceeds this factor times the track's baseline (the median of its first
        ``window_frames`` residuals after each start), every person is found afresh
        (:func:`~tracker_core.tracking.initialise.initialise`, every facing and posture)
        and the fresh poses replace the track's when they match the silhouettes clearly
        better; 0 disables it, unitless (beyond the paper).
    redetect_every_frames : int
        Frames between two such searches while the residual stays high.
    redetect_gain : float
        The fresh poses replace the track's when their :func:`symmetric_score` (summed
        over the persons) is below this fraction of the track's, in (0, 1].
    """

    enabled: bool = True
    residual_jump_factor: float = 3.0
    min_residual_px: float = 4.0
    window_frames: int = 15
    min_history_frames: int = 5
    floor_z_m: float = -0.05
    redetect_factor: float = 1.6
    redetect_every_frames: int = 15
    redetect_gain: float = 0.7

    def __post_init__(self) -> None:
        s = "DivergenceConfig"
        _check(s, _is_number(self.residual_jump_factor) and self.residual_jump_factor > 1,
               "residual_jump_factor", self.residual_jump_factor, "a number > 1")
        _check(s, _is_number(self.min_residual_px) and self.min_residual_px >= 0,
               "min_residual_px", self.min_residual_px, ">= 0")
        for name in ("window_frames", "min_history_frames", "redetect_every_frames"):
            value = getattr(self, name)
            _check(s, isinstance(value, int) and not isinstance(value, bool) and value >= 1,
                   name, value, "an integer >= 1")
        _check(s, _is_number(self.floor_z_m), "floor_z_m", self.floor_z_m, "a height in metres")
        _check(s, _is_number(self.redetect_factor)
               and (self.redetect_factor == 0 or self.redetect_factor > 1),
               "redetect_factor", self.redetect_factor, "0 (off) or a number > 1")
        _check(s, _is_number(self.redetect_gain) and 0 < self.redetect_gain <= 1,
               "redetect_gain", self.redetect_gain, "in (0, 1]")


@dataclass(frozen=True)
class RecoveryConfig:
    """The search for a lost arm (:mod:`tracker_core.tracking.recover`).

    Attributes
    ----------
    enabled : bool
    unexplained_fraction : float
        Search when, in some camera, more than this fraction of the silhouette lies beyond
        ``margin_px`` of the projected model, unitless.
    margin_px : int
        Silhouette pixels this close to the model count as explained, px.
    min_gain : float
        A posture must raise the mean silhouette IoU by this much to be taken, unitless.
    refit_iterations : int
        Fit iterations after a posture was taken.
    """

    enabled: bool = True
    unexplained_fraction: float = 0.06
    margin_px: int = 3
    min_gain: float = 0.01
    refit_iterations: int = 15

    def __post_init__(self) -> None:
        s = "RecoveryConfig"
        _check(s, _is_number(self.unexplained_fraction) and 0 < self.unexplained_fraction < 1,
               "unexplained_fraction", self.unexplained_fraction, "in (0, 1)")
        _check(s, isinstance(self.margin_px, int) and self.margin_px >= 0, "margin_px",
               self.margin_px, "an integer >= 0")
        _check(s, _is_number(self.min_gain) and self.min_gain >= 0, "min_gain", self.min_gain, ">= 0")
        _check(s, isinstance(self.refit_iterations, int) and self.refit_iterations >= 1,
               "refit_iterations", self.refit_iterations, "an integer >= 1")


@dataclass(frozen=True)
class TrackerConfig:
    """Everything ``fieldtrack track`` can be told, one frozen value.

    Attributes
    ----------
    segmentation : SegmentationConfig
        Plate subtraction and mask clean-up.
    adaptive : AdaptiveConfig
        Background model of cameras without a plate.
    clutter : ClutterConfig
        Static foreground clutter (objects missing from the plate).
    contour : ContourConfig
    field : FieldConfig
    skin : SkinConfig
    fit : FitConfig
        One frame's fit.
    observe : ObserveConfig
        Which background, which cameras, when a camera is left out.
    body : BodyConfig
    init : InitConfig
    prediction : PredictionConfig
    divergence : DivergenceConfig
    recovery : RecoveryConfig
        The search for a lost arm.
    """

    segmentation: SegmentationConfig = SegmentationConfig()
    adaptive: AdaptiveConfig = AdaptiveConfig()
    clutter: ClutterConfig = ClutterConfig()
    contour: ContourConfig = ContourConfig()
    field: FieldConfig = FieldConfig()
    skin: SkinConfig = SkinConfig()
    fit: FitConfig = FitConfig()
    observe: ObserveConfig = ObserveConfig()
    body: BodyConfig = BodyConfig()
    init: InitConfig = InitConfig()
    prediction: PredictionConfig = PredictionConfig()
    divergence: DivergenceConfig = DivergenceConfig()
    recovery: RecoveryConfig = RecoveryConfig()


# ----- dataclass <-> plain data ------------------------------------------------------------

def _describe(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_describe(args[0])}"
        return f"a list of {len(args)} values ({', '.join(_describe(a) for a in args)})"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in typing.get_args(tp) if a is not type(None))
    if is_dataclass(tp):
        return f"a table ({tp.__name__})"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def _convert(source: str, key: str, tp: Any, value: Any) -> Any:
    """``value`` (TOML data) as type ``tp``, or an InputError naming ``source`` and ``key``."""
    def wrong() -> InputError:
        shown = repr(value) if not isinstance(value, dict) else "a table"
        return InputError(source, key, f"{shown} has the wrong type", _describe(tp))

    origin = typing.get_origin(tp)
    if is_dataclass(tp):
        if not isinstance(value, dict):
            raise wrong()
        return _from_dict(source, key, tp, value)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(tp):
            if arg is type(None):
                continue
            try:
                return _convert(source, key, arg, value)
            except InputError:
                pass
        raise wrong()
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise wrong()
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(source, f"{key}[{i}]", args[0], v) for i, v in enumerate(value))
        if len(value) != len(args):
            raise InputError(source, key, f"{len(value)} values", _describe(tp))
        return tuple(_convert(source, f"{key}[{i}]", a, v) for i, (a, v) in enumerate(zip(args, value)))
    if tp is bool:
        if not isinstance(value, bool):
            raise wrong()
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong()
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise wrong()
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise wrong()
        return value
    raise InputError(source, key, f"field of unsupported type {tp!r}", "a TOML-representable field")


def _from_dict(source: str, prefix: str, cls: type, data: dict) -> Any:
    hints = typing.get_type_hints(cls)
    known = [f.name for f in fields(cls) if f.init]
    for name in data:
        if name not in known:
            key = f"{prefix}.{name}" if prefix else name
            raise InputError(source, key, "unknown key", f"one of {', '.join(known)}")
    values = {name: _convert(source, f"{prefix}.{name}" if prefix else name, hints[name], v)
              for name, v in data.items()}
    try:
        return cls(**values)
    except InputError as exc:
        # The sub-config's own validation names itself; name the file and the dotted key.
        sub = exc.field or ""
        key = ".".join(p for p in (prefix, sub) if p)
        raise InputError(source, key or None, exc.problem, exc.expected) from None


def _to_plain(value: Any) -> Any:
    if is_dataclass(value):
        out = {}
        for f in fields(value):
            if not f.init:
                continue
            plain = _to_plain(getattr(value, f.name))
            if plain is not None:  # TOML has no null: a None field is left out (its default)
                out[f.name] = plain
        return out
    if isinstance(value, (tuple, list)):
        return [_to_plain(v) for v in value]
    return value


def tracker_config_to_dict(config: TrackerConfig) -> dict[str, Any]:
    """Plain TOML-ready data (nested dicts, lists, numbers, strings, booleans) of ``config``."""
    if not isinstance(config, TrackerConfig):
        raise InputError("tracker_config_to_dict", "config", f"a {type(config).__name__}",
                         "a TrackerConfig")
    return _to_plain(config)


def tracker_config_from_dict(data: dict[str, Any], *, source: str = "tracker config") -> TrackerConfig:
    """Inverse of :func:`tracker_config_to_dict`; missing keys keep their defaults.

    Raises
    ------
    InputError
        Naming ``source`` and the dotted key of an unknown key, a wrong type or a value a
        sub-config rejects.
    """
    if not isinstance(data, dict):
        raise InputError(source, None, f"a {type(data).__name__}", "a table")
    return _from_dict(source, "", TrackerConfig, data)


def load_tracker_config(path: str | Path) -> TrackerConfig:
    """Read a tracker TOML file (module docstring); missing keys keep their defaults.

    Raises
    ------
    InputError
        The file cannot be read or parsed, or has an unknown key or a wrong type (the message
        names the file and the dotted key).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(path, None, f"cannot be read ({exc.strerror})", "a TOML file") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(path, None, f"not valid TOML ({exc})", "a TOML file") from None
    return tracker_config_from_dict(data, source=str(path))


def save_tracker_config(path: str | Path, config: TrackerConfig) -> None:
    """Write ``config`` as TOML to ``path`` (every key, so the file documents the run), atomically."""
    text = "# fieldtrack tracker configuration\n" + tomli_w.dumps(tracker_config_to_dict(config))
    write_text_atomic(Path(path), text)
