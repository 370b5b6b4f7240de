"""Per frame and camera: silhouette -> contour -> distance field -> skin blobs (steps 1-3, 6).

:class:`Observer` turns one multi-view frame into a :class:`FrameObservation`: one
:class:`CameraView` per camera with its silhouette, contour, distance field and skin blobs,
and the seconds each stage took. A camera whose silhouette is (nearly) empty that frame,
nobody in view, is **left out of that frame** (``used=False``, with the reason); the other
cameras carry on, and the camera is used again as soon as someone is back in view.

Silhouettes
-----------
- With a plate (``background/<cam>``): shadow-robust plate subtraction
  (:class:`~tracker_core.segmentation.PlateSegmenter`).
- Without one, by ``ObserveConfig.plateless``:

  ``"sequence_median"`` (default): the per-pixel median of ``adaptive_warmup_frames``
  frames spread evenly over the recording is used as the plate. Where somebody keeps
  moving, every pixel shows the background in most frames and the median is a clean plate
  (synthetic walk, 4 cameras: silhouette IoU with the true plate's 0.97-0.99). Where
  somebody stays put (sitting, standing and waving), the pixels they cover for more than
  half the sequence are learnt into the plate and drop out of the silhouette: a seated
  person loses their legs and torso; it does not work for them.

  ``"online"``: :class:`~tracker_core.segmentation.AdaptiveSegmenter` (OpenCV MOG2/KNN or a
  rolling median, ``TrackerConfig.adaptive``), warmed up on the same sampled frames and then
  updated frame by frame. It follows lighting changes but slowly absorbs a person who stands
  still; it needs ``AdaptiveConfig.warmup_frames`` frames before it gives any mask.

Static clutter
--------------
Objects that are missing from the plate but present all the time (a chair, a checkerboard)
are foreground in every frame. :func:`learn_static_clutter` finds the pixels that are
foreground in nearly every sampled frame and mostly look the same, and that usual look: a
chair somebody sits in front of for less than half the clip is learnt with the chair's
look. A still person passes the same test, and so do feet planted for the whole clip, so the
clutter is not simply cut out:

- Before any model exists (the first frame), a static pixel far (beyond
  ``ClutterConfig.model_margin_px``) from the silhouette's moving part
  (:func:`person_region`, judged from the pixels that never change) is foreground only
  when it differs from the empty plate *and* from the clutter's usual look; near it the
  plate alone decides. A still person's silhouette is kept whole, clutter and all, except
  for static components that hardly anything moving touches. What is dropped there for
  showing the clutter's look is unsure (below; ``ClutterConfig.first_frame_unsure``): a
  moving person's planted feet are dropped with the chair, and a fit that took the cut as
  their outline pulled the legs up into the seat (``fieldtrack bench accuracy --seeds 3``,
  sitting down and standing up, 4 cameras: 65, 61 and 60 mm before, 37, 39 and 50 mm with).
- Once the tracker knows where the person's static pixels are (``keep_masks``: the track's
  anchor, the static pixels that showed their usual look inside the first tracked frame's
  model, :class:`~tracker_core.tracking.tracker.TrackState`), a static pixel showing its
  usual look is the person's inside that mask and background elsewhere, whatever the model
  does now; a pixel that differs from it (the person in front of the chair, sitting on it)
  is foreground. Where it shows the usual look outside the mask, the image cannot tell a
  chair leg from a shin behind it: that region, grown by ``unsure_margin_px``, is
  ``CameraView.unsure``, and the distance field's gradient is zeroed there, so model contour
  points on it take no force (the fit's contour is cut there, not pulled to the cut).
  Keeping whatever the predicted model covered instead made a straying model claim the
  chair and stray further (``fieldtrack bench accuracy --seeds 3``, sitting down and
  standing up, 4 cameras: 115, 323 and 214 mm before, 60, 310 and 98 mm with this rule
  alone, before :func:`~tracker_core.tracking.tracker.redetect`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import cv2
import numpy as np

from tracker_core.contour import Contour, contour_from_silhouette, fill_holes
from tracker_core.errors import InputError, RecordingError
from tracker_core.field import DistanceField, compute_distance_field
from tracker_core.fitting import CameraObservation
from tracker_core.geometry.camera import Camera
from tracker_core.geometry.rig import CameraRig
from tracker_core.segmentation import (
    AdaptiveSegmenter,
    Blob,
    PlateSegmenter,
    clean_mask,
    detect_skin,
    skin_blobs,
    temporal_median_plate,
)
from tracker_core.tracking.config import ClutterConfig, TrackerConfig

__all__ = [
    "STAGES",
    "CameraView",
    "FrameObservation",
    "Observer",
    "ClutterLookTest",
    "StaticClutter",
    "clutter_zone",
    "learn_static_clutter",
    "unsure_region",
    "person_region",
    "sample_indices",
]

STAGES = ("decode", "segmentation", "contour", "field", "skin")
"""Stages timed per frame by the observer (``"fit"`` is added by the tracker)."""


def sample_indices(start: int, stop: int, count: int) -> np.ndarray:
    """Up to ``count`` frame indices spread evenly over ``[start, stop)``, unique, sorted."""
    if stop <= start:
        raise InputError("sample_indices", "range", f"[{start}, {stop})", "a non-empty frame range")
    return np.unique(np.linspace(start, stop - 1, max(1, count)).round().astype(int))


@dataclass(frozen=True, eq=False)
class CameraView:
    """One camera's observation of one frame.

    Attributes
    ----------
    camera : Camera
    silhouette : ndarray of shape (H, W) and dtype bool
        The segmented person(s), static clutter away from them compared with its own
        appearance (see the module docstring).
    raw_silhouette : ndarray of shape (H, W) and dtype bool
        The segmentation against the empty plate alone, clutter and all (the same array as
        ``silhouette`` when the camera has no static clutter).
    contour : Contour or None
        None when the camera is left out.
    field : DistanceField or None
        None when the camera is left out.
    skin_blobs : tuple of Blob
        Skin-colour blobs inside the silhouette, largest first.
    used : bool
        False: left out of this frame (``reason`` says why).
    reason : str
        Empty when used.
    looks_static : ndarray of shape (H, W) and dtype bool, or None
        Static-clutter pixels that differ from the plate but show the clutter's usual look
        this frame (a chair, or a person who keeps still there); None for a camera without
        static clutter. The tracker's ``TrackState.anchor`` keeps those its first model
        covers.
    unsure : ndarray of shape (H, W) and dtype bool, or None
        Where the image cannot tell the person from static clutter (:func:`unsure_region`):
        the distance field's gradient is zero there, so the fit takes no force from it.
        None when there is no such pixel (or no model was given to the observer).
    """

    camera: Camera
    silhouette: np.ndarray
    raw_silhouette: np.ndarray
    contour: Contour | None
    field: DistanceField | None
    skin_blobs: tuple[Blob, ...]
    used: bool
    reason: str = ""
    looks_static: np.ndarray | None = None
    unsure: np.ndarray | None = None

    @property
    def name(self) -> str:
        return self.camera.name

    def to_observation(self) -> CameraObservation:
        """The fit's input for this camera (only for a used view)."""
        if not self.used or self.field is None:
            raise InputError("CameraView", self.name, f"left out ({self.reason})",
                             "a used view")
        return CameraObservation(self.camera, self.field, self.skin_blobs)


@dataclass(frozen=True, eq=False)
class FrameObservation:
    """Every camera's observation of one frame.

    Attributes
    ----------
    frame : int
        0-based frame index in the recording.
    views : tuple of CameraView
        One per camera, in rig order, used or not.
    seconds : mapping of str to float
        Wall time of each stage in :data:`STAGES` over all cameras, seconds.
    """

    frame: int
    views: tuple[CameraView, ...]
    seconds: Mapping[str, float] = field(default_factory=dict)

    @property
    def used_views(self) -> tuple[CameraView, ...]:
        return tuple(v for v in self.views if v.used)

    @property
    def cameras_used(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.views if v.used)

    def observations(self) -> tuple[CameraObservation, ...]:
        """The fit's inputs of the used cameras, rig order."""
        return tuple(v.to_observation() for v in self.views if v.used)


# ----- static clutter ----------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class StaticClutter:
    """One camera's static foreground.

    Attributes
    ----------
    mask : ndarray of shape (H, W) and dtype bool
        Pixels foreground in nearly every frame that mostly look the same.
    appearance : ndarray of shape (H, W, 3) and dtype uint8
        Their usual colour (mean of the sampled frames that show it), RGB; elsewhere the
        plate.
    still : ndarray of shape (H, W) and dtype bool
        Foreground in nearly every frame and never changing (grey-level standard deviation
        at most ``ClutterConfig.max_std``): what :func:`person_region` judges motion by.
    """

    mask: np.ndarray
    appearance: np.ndarray
    still: np.ndarray


def learn_static_clutter(silhouettes: Sequence[np.ndarray], images: Sequence[np.ndarray],
                         plate: np.ndarray,
                         config: ClutterConfig = ClutterConfig()) -> StaticClutter:
    """Pixels that are foreground in nearly every frame and mostly look the same, and their look.

    A pixel is static clutter when it is foreground in at least ``min_foreground_fraction``
    of the frames and its colour stays within one ``mode_width_levels`` wide window per
    channel (the densest one of each) in at least ``min_mode_fraction`` of them. Its
    appearance is the mean colour of those frames. Requiring a *majority* look rather than
    one that never changes also learns the parts of a chair that somebody sits in front of
    for a while (the seat under the thighs, the legs behind the shins): their usual look is
    the chair's. ``StaticClutter.still`` keeps the stricter test (grey-level standard
    deviation at most ``max_std``), for judging motion before any model exists.

    Parameters
    ----------
    silhouettes : sequence of ndarray of shape (H, W) and dtype bool
        One camera's silhouettes of frames sampled over the sequence.
    images : sequence of ndarray of shape (H, W, 3) and dtype uint8
        The same frames, RGB.
    plate : ndarray of shape (H, W, 3) and dtype uint8
        The camera's empty plate.
    config : ClutterConfig
        ``min_foreground_fraction``, ``min_mode_fraction`` and ``mode_width_levels``.

    Returns
    -------
    StaticClutter
    """
    if len(silhouettes) != len(images) or len(images) < 2:
        raise InputError("learn_static_clutter", "frames",
                         f"{len(silhouettes)} silhouettes, {len(images)} images",
                         "as many silhouettes as images, at least 2")
    shape = np.asarray(silhouettes[0]).shape
    count = np.zeros(shape, np.int32)
    s1 = np.zeros(shape, np.float64)
    s2 = np.zeros(shape, np.float64)
    stack = np.empty((len(images), *shape, 3), np.uint8)
    for k, (mask, image) in enumerate(zip(silhouettes, images)):
        mask = np.asarray(mask)
        if mask.shape != shape or image.shape[:2] != shape:
            raise InputError("learn_static_clutter", f"frames[{k}]",
                             f"shapes {mask.shape}, {image.shape}", f"{shape} like frame 0")
        count += mask
        stack[k] = image
        g = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY).astype(np.float64)
        s1 += g
        s2 += g * g
    n = len(images)
    std = np.sqrt(np.maximum(s2 / n - (s1 / n) ** 2, 0.0))
    # Per colour channel, the densest window of three bins of a third of the mode width each
    # (a histogram per pixel, bins x H x W counts, summed over neighbouring bins); the
    # frames inside the window of all three channels show the usual look.
    bin_levels = max(config.mode_width_levels / 3.0, 1.0)
    n_bins = int(np.ceil(256.0 / bin_levels))
    flat = np.arange(int(np.prod(shape)))
    members = np.ones((n, *shape), bool)
    # Bin of every 8-bit level, looked up rather than divided (the same integers).
    lut = np.minimum((np.arange(256) / bin_levels).astype(np.intp), n_bins - 1).astype(np.int16)
    for c in range(3):
        bins = lut[stack[..., c]]                                        # (n, H, W) int16
        hist = np.zeros((n_bins + 2, flat.size), np.int16)
        for b in bins:
            hist[b.ravel() + 1, flat] += 1
        window = hist[:-2] + hist[1:-1] + hist[2:]
        centre = np.argmax(window, axis=0).reshape(shape).astype(np.int16)
        low, high = centre - 1, centre + 1
        members &= (bins >= low) & (bins <= high)
    support = members.sum(axis=0)
    always = count >= config.min_foreground_fraction * n
    static = always & (support >= config.min_mode_fraction * n)
    still = always & (std <= config.max_std)
    colour_sum = np.zeros((*shape, 3), np.float64)
    for k in range(n):
        colour_sum += np.where(members[k][..., None], stack[k], 0)
    mean = colour_sum / np.maximum(support, 1)[..., None]
    appearance = np.where(static[..., None], np.clip(np.rint(mean), 0, 255), plate)
    return StaticClutter(static, appearance.astype(np.uint8), still)


_ALIVE_FRACTION = 0.05
"""A silhouette component at least this fraction of which moves holds a person (the static
checkerboard of uu-sitting flickers on 1 % of its pixels; the still person there, 15-19 %)."""


def person_region(silhouette: np.ndarray, static: np.ndarray, *,
                  moving_fraction: float = 0.4, whole_components: bool = True) -> np.ndarray:
    """Where the person is, judged from the silhouette's motion alone.

    Parameters
    ----------
    silhouette, static : ndarray of shape (H, W) and dtype bool
    moving_fraction : float, keyword-only
        See :class:`~tracker_core.tracking.config.ClutterConfig`.
    whole_components : bool, keyword-only
        For a still person: return their whole components (True, before any model exists)
        or only the moving pixels (False, when the model says where the rest is).

    Returns
    -------
    ndarray of shape (H, W) and dtype bool
        When at least ``moving_fraction`` of the silhouette is not static (a moving person),
        its moving part, closed by an 11 px disc and hole-filled. Otherwise (a person who
        keeps still looks as static as a chair) every silhouette component at least 5 %
        of which moves, whole, or just the moving pixels.
    """
    moving = silhouette & ~static
    n_sil = int(np.count_nonzero(silhouette))
    if n_sil and np.count_nonzero(moving) >= moving_fraction * n_sil:
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (11, 11))
        closed = cv2.morphologyEx(moving.view(np.uint8), cv2.MORPH_CLOSE, disc).view(bool)
        return fill_holes(closed)
    if not whole_components:
        return moving
    n, labels = cv2.connectedComponents(silhouette.view(np.uint8), connectivity=8)
    total = np.bincount(labels.ravel(), minlength=n)
    alive = np.bincount(labels[moving], minlength=n) >= _ALIVE_FRACTION * np.maximum(total, 1)
    alive[0] = False
    return alive[labels]


def unsure_region(looks_static: np.ndarray, margin_px: int) -> np.ndarray:
    """Where the image cannot tell the person from static clutter, (H, W) bool.

    ``looks_static`` (static pixels showing the clutter's usual look, not known to be the
    person's) grown by ``margin_px``: the silhouette's edges there are the clutter's cut,
    not the person's outline, so the fit takes no force from them (the distance field's
    gradient is zeroed, :meth:`~tracker_core.field.DistanceField.without_gradient`).
    """
    if margin_px > 0 and looks_static.any():
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin_px + 1,) * 2)
        return cv2.dilate(looks_static.view(np.uint8), kernel).view(bool)
    return looks_static


def clutter_zone(static: np.ndarray, keep: np.ndarray, margin_px: int) -> np.ndarray:
    """Static pixels farther than ``margin_px`` from ``keep``, (H, W) bool."""
    if margin_px > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * margin_px + 1,) * 2)
        near = cv2.dilate(keep.view(np.uint8), kernel).view(bool)
    else:
        near = keep
    return static & ~near


class ClutterLookTest:
    """The plate test against static clutter's usual look, on the box round its mask only.

    It is read only on ``clutter.mask``, so it runs on that mask's bounding box, grown by
    the median filter's radius plus one pixel: inside the mask every pixel sees the same
    neighbourhood as in the whole image, and the result there is the whole-image test's,
    bit for bit. Outside the box it is False.

    Parameters
    ----------
    clutter : StaticClutter
    config : SegmentationConfig
    """

    def __init__(self, clutter: StaticClutter, config) -> None:
        h, w = clutter.mask.shape
        self.shape = (h, w)
        ys, xs = np.nonzero(clutter.mask)
        if ys.size == 0:
            self.box, self._segmenter = None, None
            return
        pad = config.median_px // 2 + 1
        self.box = (max(int(ys.min()) - pad, 0), min(int(ys.max()) + pad + 1, h),
                    max(int(xs.min()) - pad, 0), min(int(xs.max()) + pad + 1, w))
        y0, y1, x0, x1 = self.box
        self._segmenter = PlateSegmenter(np.ascontiguousarray(clutter.appearance[y0:y1, x0:x1]),
                                         config)

    def raw(self, image: np.ndarray) -> np.ndarray:
        """Differs from the clutter's look, (H, W) bool (``PlateSegmenter.raw`` in the box)."""
        out = np.zeros(self.shape, bool)
        if self.box is not None:
            y0, y1, x0, x1 = self.box
            out[y0:y1, x0:x1] = self._segmenter.raw(np.ascontiguousarray(image[y0:y1, x0:x1]))
        return out


# ----- the observer ------------------------------------------------------------------------

Segmenter = Callable[[np.ndarray], np.ndarray]


class Observer:
    """Makes a :class:`FrameObservation` from each multi-view frame.

    Parameters
    ----------
    rig : CameraRig
        All cameras of the recording (rig order = image order).
    config : TrackerConfig
    segmenters : mapping of str to callable
        Camera name -> ``image (H, W, 3) uint8 -> silhouette (H, W) bool``; only the cameras
        named here are observed (``ObserveConfig.cameras`` already applied).
    clutter : mapping of str to StaticClutter, optional
        Learnt static clutter of plate cameras (:func:`learn_static_clutter`); their
        segmenter must be a :class:`~tracker_core.segmentation.PlateSegmenter`.
    background_kinds : mapping of str to str, optional
        How each camera's silhouette is made (``"plate"``, ``"sequence_median"``,
        ``"online"``), for the record.

    Build one for a recording with :meth:`for_recording`.
    """

    def __init__(self, rig: CameraRig, config: TrackerConfig, segmenters: Mapping[str, Segmenter],
                 *, clutter: Mapping[str, StaticClutter] | None = None,
                 background_kinds: Mapping[str, str] | None = None) -> None:
        unknown = [n for n in segmenters if n not in rig.names]
        if unknown:
            raise InputError("Observer", "segmenters", f"unknown cameras {unknown}",
                             f"names among {list(rig.names)}")
        self.rig = rig
        self.config = config
        self.segmenters = dict(segmenters)
        self.clutter = dict(clutter or {})
        for name in self.clutter:
            if not isinstance(self.segmenters.get(name), PlateSegmenter):
                raise InputError("Observer", f"clutter.{name}", "camera without a plate segmenter",
                                 "static clutter only for plate cameras")
        self._clutter_tests = {n: ClutterLookTest(c, config.segmentation)
                               for n, c in self.clutter.items()}
        self.background_kinds = dict(background_kinds or {})
        self.camera_names = tuple(n for n in rig.names if n in self.segmenters)

    @property
    def repeatable(self) -> bool:
        """Whether observing a frame again gives the same views: no segmenter learns from the
        frames it sees (every camera has a plate, given or a sequence median)."""
        return all(isinstance(s, PlateSegmenter) for s in self.segmenters.values())

    @property
    def static_masks(self) -> dict[str, np.ndarray]:
        """Camera name -> static clutter mask, for the cameras that have any."""
        return {n: c.mask for n, c in self.clutter.items()}

    @classmethod
    def for_recording(cls, recording, config: TrackerConfig) -> Observer:
        """An observer for ``recording`` (a :class:`~tracker_core.recording.Recording`).

        Reads the plates; for plate-less cameras and for the static clutter it decodes
        frames sampled evenly over the whole recording (whatever range is tracked: what
        never moves, and the background behind a moving person, are properties of the
        footage, and a short range would not tell them apart).

        Raises
        ------
        InputError
            ``ObserveConfig.cameras`` names a camera the rig lacks, or ``background="plate"``
            and a camera has no plate.
        """
        oc = config.observe
        names = oc.cameras or recording.rig.names
        missing = [n for n in names if n not in recording.rig.names]
        if missing:
            raise InputError("observe.cameras", None, f"unknown cameras {missing}",
                             f"names among {list(recording.rig.names)}")
        plates = {n: (None if oc.background == "adaptive" else recording.background(n)) for n in names}
        if oc.background == "plate":
            lacking = [n for n, p in plates.items() if p is None]
            if lacking:
                raise RecordingError(recording.root, "background",
                                     f"no plate for cameras {lacking}",
                                     "background/<cam> for every camera (or observe.background = 'auto')")
        cam_index = {n: i for i, n in enumerate(recording.rig.names)}
        plateless = any(p is None for p in plates.values())
        count = max(oc.adaptive_warmup_frames if plateless else 0,
                    config.clutter.sample_frames if config.clutter.enabled else 0)
        samples = [recording.frames.frame(int(i))
                   for i in sample_indices(0, recording.n_frames, count)] if count else []
        segmenters: dict[str, Segmenter] = {}
        kinds: dict[str, str] = {}
        for n in names:
            images = [s[cam_index[n]] for s in samples]
            if plates[n] is not None:
                segmenters[n] = PlateSegmenter(plates[n], config.segmentation)
                kinds[n] = "plate"
            elif oc.plateless == "sequence_median":
                plate = temporal_median_plate(images, max_frames=oc.adaptive_warmup_frames)
                segmenters[n] = PlateSegmenter(plate, config.segmentation)
                kinds[n] = "sequence_median"
            else:
                online = AdaptiveSegmenter(config.adaptive, config.segmentation)
                online.warm_up(images)
                segmenters[n] = online.update
                kinds[n] = "online"
        clutter: dict[str, StaticClutter] = {}
        if config.clutter.enabled and recording.n_frames >= config.clutter.min_frames:
            for n in names:
                if kinds[n] != "plate":
                    continue  # a median plate already holds whatever never moves
                images = [s[cam_index[n]] for s in samples]
                learnt = learn_static_clutter([segmenters[n](im) for im in images], images,
                                              plates[n], config.clutter)
                if learnt.mask.any():
                    clutter[n] = learnt
        return cls(recording.rig, config, segmenters, clutter=clutter, background_kinds=kinds)

    def observe(self, frame: int, images: Sequence[np.ndarray], *, decode_secs: float = 0.0,
                keep_masks: Mapping[str, np.ndarray] | None = None) -> FrameObservation:
        """Observe one multi-view frame.

        Parameters
        ----------
        frame : int
            0-based frame index.
        images : sequence of ndarray of shape (H, W, 3) and dtype uint8
            One RGB image per camera of the **rig**, rig order.
        decode_secs : float, keyword-only
            Time it took to decode ``images`` (recorded as the ``"decode"`` stage), seconds.
        keep_masks : mapping of str to ndarray (H, W) bool, optional
            Camera -> the static pixels known to be the tracked people's
            (:func:`~tracker_core.tracking.tracker.expected_masks`: the track's anchor, or
            the predicted model before it exists). Static clutter outside it is foreground
            only where it differs from its own usual look, and where it shows that look the
            view is unsure (``CameraView.unsure``). Without it (no model yet), static
            pixels near the silhouette's moving part (:func:`person_region`) are kept.

        Returns
        -------
        FrameObservation
            With a view per observed camera (rig order).
        """
        if len(images) != len(self.rig):
            raise InputError("Observer.observe", "images", f"{len(images)} images",
                             f"{len(self.rig)} (one per rig camera)")
        cfg = self.config
        secs = dict.fromkeys(STAGES, 0.0)
        secs["decode"] = float(decode_secs)
        views = []
        for name in self.camera_names:
            cam = self.rig[name]
            image = images[self.rig.names.index(name)]
            t0 = time.perf_counter()
            clutter = self.clutter.get(name)
            looks_static = unsure = None
            if clutter is None:
                raw = silhouette = self.segmenters[name](image)
            else:
                seg = self.segmenters[name]
                against_plate = seg.raw(image)
                raw = clean_mask(against_plate, cfg.segmentation)
                known = None if keep_masks is None else keep_masks.get(name)
                if known is not None and np.shape(known) != against_plate.shape:
                    raise InputError("Observer.observe", f"keep_masks.{name}",
                                     f"shape {np.shape(known)}",
                                     f"{against_plate.shape} like the camera's images")
                against_clutter = self._clutter_tests[name].raw(image)
                looks_static = clutter.mask & against_plate & ~against_clutter
                if known is None:
                    # No model yet: static pixels away from the silhouette's moving part
                    # must differ from the empty room *and* from the clutter.
                    keep = person_region(raw, clutter.still,
                                         moving_fraction=cfg.clutter.moving_fraction)
                    zone = clutter_zone(clutter.mask, keep, cfg.clutter.model_margin_px)
                    combined = np.where(zone, against_plate & against_clutter, against_plate)
                    if cfg.clutter.first_frame_unsure:
                        unsure = unsure_region(looks_static & zone, cfg.clutter.unsure_margin_px)
                else:
                    # Static pixels that show the clutter's look are the person's only where
                    # known to be; elsewhere they are background, and unsure.
                    combined = against_plate & (~clutter.mask | against_clutter | known)
                    unsure = unsure_region(looks_static & ~known, cfg.clutter.unsure_margin_px)
                if unsure is not None and not unsure.any():
                    unsure = None
                silhouette = clean_mask(combined, cfg.segmentation)
            t1 = time.perf_counter()
            secs["segmentation"] += t1 - t0
            area = int(np.count_nonzero(silhouette))
            least = cfg.observe.min_silhouette_fraction * silhouette.size
            if area == 0 or area < least:
                reason = (f"empty silhouette ({area} px, less than "
                          f"{cfg.observe.min_silhouette_fraction:.2%} of the image)")
                views.append(CameraView(cam, silhouette, raw, None, None, (), False, reason,
                                        looks_static, unsure))
                continue
            contour = contour_from_silhouette(silhouette, cfg.contour)
            t2 = time.perf_counter()
            secs["contour"] += t2 - t1
            dfield = compute_distance_field(contour.phi, cfg.field)
            if unsure is not None and dfield.has_contour:
                dfield = dfield.without_gradient(unsure)
            t3 = time.perf_counter()
            secs["field"] += t3 - t2
            if not dfield.has_contour:
                views.append(CameraView(cam, silhouette, raw, contour, None, (), False,
                                        "no contour in the image", looks_static, unsure))
                continue
            blobs: tuple[Blob, ...] = ()
            if cfg.observe.skin and cfg.fit.enable_skin:
                skin = detect_skin(image, cfg.skin, mask=silhouette)
                largest = cfg.observe.skin_max_blob_fraction * area
                blobs = tuple(b for b in skin_blobs(skin, cfg.skin.min_blob_area_px)
                              if b.area <= largest)
            secs["skin"] += time.perf_counter() - t3
            views.append(CameraView(cam, silhouette, raw, contour, dfield, blobs, True, "",
                                    looks_static, unsure))
        return FrameObservation(int(frame), tuple(views), secs)
