"""Observation: stages per camera, left-out cameras, static clutter learnt and handled."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.geometry import Camera, CameraRig
from tracker_core.recording import load_recording
from tracker_core.segmentation import PlateSegmenter
from tracker_core.tracking import (
    STAGES,
    ClutterConfig,
    Observer,
    TrackerConfig,
    clutter_zone,
    learn_static_clutter,
    person_region,
)
from tracker_core.tracking.observe import sample_indices

H, W = 60, 80
ROOM = (60, 140, 90)      # the empty room's colour
CHAIR = (150, 90, 40)     # clutter the plate lacks
PERSON = (200, 40, 40)


def frame(person_x: int | None, *, chair: bool = True, rng=None) -> np.ndarray:
    """The room, a chair at columns 60-70 and a person (a 10 px wide bar) at ``person_x``."""
    img = np.empty((H, W, 3), np.uint8)
    img[:] = ROOM
    if chair:
        img[30:55, 60:70] = CHAIR
    if person_x is not None:
        img[10:55, person_x:person_x + 10] = PERSON
    if rng is not None:
        img = np.clip(img + rng.normal(0, 2.0, img.shape), 0, 255).astype(np.uint8)
    return img


def test_static_clutter_is_what_is_always_foreground_and_never_changes():
    rng = np.random.default_rng(0)
    plate = frame(None, chair=False)
    images = [frame(5 + 4 * k, rng=rng) for k in range(10)]   # the person walks right
    seg = PlateSegmenter(plate)
    learnt = learn_static_clutter([seg(im) for im in images], images, plate, ClutterConfig())
    chair = np.zeros((H, W), bool)
    chair[30:55, 60:70] = True
    inner = chair.copy()
    inner[:2], inner[-2:] = False, False
    assert learnt.mask[32:53, 62:68].all()                    # the chair's inside
    assert not learnt.mask[:, :50].any()                      # where the person walked
    np.testing.assert_allclose(learnt.appearance[40, 65], CHAIR, atol=4)
    np.testing.assert_array_equal(learnt.appearance[5, 5], plate[5, 5])


def test_a_chair_sat_in_front_of_for_a_while_is_still_learnt_with_its_own_look():
    rng = np.random.default_rng(2)
    plate = frame(None, chair=False)
    # The person stands in front of the chair in 4 of 10 frames, elsewhere in the others.
    xs = [5, 15, 25, 60, 60, 60, 60, 35, 45, 10]
    images = [frame(x, rng=rng) for x in xs]
    seg = PlateSegmenter(plate)
    learnt = learn_static_clutter([seg(im) for im in images], images, plate, ClutterConfig())
    assert learnt.mask[32:53, 62:68].all()                    # usual look: the chair's
    np.testing.assert_allclose(learnt.appearance[40, 65], CHAIR, atol=4)
    assert not learnt.still[32:53, 62:68].any()               # but it changed
    assert not learnt.mask[:, :50].any()
    # Covered in more than half the frames: no usual look to learn.
    images = [frame(x, rng=rng) for x in [60] * 6 + [5, 15, 25, 35]]
    learnt = learn_static_clutter([seg(im) for im in images], images, plate,
                                  ClutterConfig(min_mode_fraction=0.7))
    assert not learnt.mask[32:53, 62:68].any()


def test_person_region_of_a_moving_and_of_a_still_person():
    sil = np.zeros((H, W), bool)
    sil[10:55, 20:30] = True            # the person
    sil[30:55, 60:70] = True            # a chair, apart from the person
    static = np.zeros((H, W), bool)
    static[30:55, 60:70] = True
    moving_region = person_region(sil, static)
    assert moving_region[10:55, 20:30].all() and not moving_region[:, 55:].any()
    # A still person: most of them static too; only whole components touched by motion stay.
    static_still = static.copy()
    static_still[12:53, 22:28] = True
    still = person_region(sil, static_still)
    assert still[10:55, 20:30].all() and not still[:, 55:].any()


def test_clutter_zone_keeps_a_margin_round_the_person():
    static = np.ones((H, W), bool)
    keep = np.zeros((H, W), bool)
    keep[20:30, 20:30] = True
    zone = clutter_zone(static, keep, 3)
    assert not zone[20:30, 20:30].any()
    assert not zone[25, 32] and zone[25, 34]      # 2 px away: kept; 4 px away: clutter
    assert zone[0, 0]


def small_rig() -> CameraRig:
    cams = [Camera.look_at(f"cam0{k + 1}", W, H, centre_in_world=(3.0 * np.cos(a), 3.0 * np.sin(a), 1.5),
                           target_in_world=(0.0, 0.0, 1.0), focal_px=60.0)
            for k, a in enumerate((0.0, 1.5))]
    return CameraRig(tuple(cams))


def test_observer_leaves_out_an_empty_camera_and_times_every_stage():
    rig = small_rig()
    plate = frame(None, chair=False)
    config = TrackerConfig()
    observer = Observer(rig, config, {n: PlateSegmenter(plate) for n in rig.names})
    obs = observer.observe(7, [frame(20, chair=False), plate])
    assert obs.frame == 7 and [v.name for v in obs.views] == ["cam01", "cam02"]
    used, empty = obs.views
    assert used.used and used.field is not None and used.silhouette[30, 25]
    assert not empty.used and empty.field is None and "empty silhouette" in empty.reason
    assert obs.cameras_used == ("cam01",)
    assert [o.camera.name for o in obs.observations()] == ["cam01"]
    assert set(obs.seconds) == set(STAGES)
    with pytest.raises(InputError, match="left out"):
        empty.to_observation()
    with pytest.raises(InputError, match="one per rig camera"):
        observer.observe(0, [plate])


def clutter_observer(config: TrackerConfig, *, seed: int) -> Observer:
    """Two cameras of the room; cam01 has learnt the chair from a person walking past it."""
    rng = np.random.default_rng(seed)
    plate = frame(None, chair=False)
    images = [frame(5 + 4 * k, rng=rng) for k in range(10)]
    seg = PlateSegmenter(plate)
    learnt = learn_static_clutter([seg(im) for im in images], images, plate, ClutterConfig())
    rig = small_rig()
    return Observer(rig, config, {n: PlateSegmenter(plate) for n in rig.names},
                    clutter={"cam01": learnt})


def test_observer_turns_clutter_into_background_but_keeps_a_person_in_front_of_it():
    config = TrackerConfig()
    observer = clutter_observer(config, seed=1)
    # The person away from the chair: the chair is dropped, the person stays.
    view = observer.observe(0, [frame(10), frame(10)]).views[0]
    assert view.raw_silhouette[40, 65] and not view.silhouette[40, 65]
    assert view.silhouette[30, 15]
    # The person in front of the chair differs from both plate and chair: still foreground,
    # even where the model (keep mask) is not, beyond the margin.
    keep = np.zeros((H, W), bool)
    keep[10:55, 20:30] = True
    view = observer.observe(1, [frame(58), frame(58)], keep_masks={"cam01": keep}).views[0]
    assert view.silhouette[20, 62]
    # cam02 has no clutter model: its silhouette is the plain plate subtraction.
    view2 = observer.observe(2, [frame(10), frame(10)]).views[1]
    assert view2.silhouette[40, 65] and view2.raw_silhouette is view2.silhouette


def test_before_any_model_the_dropped_clutter_is_unsure_and_the_clutter_by_the_person_is_not():
    config = TrackerConfig()
    observer = clutter_observer(config, seed=2)
    # The person stands by the chair's left edge (columns 50-59, the chair 60-69): the chair's
    # columns within model_margin_px of the moving bar are kept, the rest is dropped.
    view = observer.observe(0, [frame(50), frame(50)]).views[0]
    margin, grow = config.clutter.model_margin_px, config.clutter.unsure_margin_px
    assert view.silhouette[45, 60 + margin - 2] and not view.silhouette[45, 60 + margin + 2]
    # What was dropped cannot be told from the person's planted feet: no force comes from
    # there (nor from its grown rim), and none is taken from the kept part.
    assert view.unsure[45, 60 + margin + 2] and view.unsure[45, 69 + grow]
    assert not view.unsure[45, 60 + margin - grow - 2] and not view.unsure[:, :55].any()
    assert not view.field.Tx[view.unsure].any() and not view.field.Ty[view.unsure].any()
    assert view.field.Tx[~view.unsure].any()
    # Switched off, the first frame has no unsure region.
    off = replace(config, clutter=replace(config.clutter, first_frame_unsure=False))
    assert clutter_observer(off, seed=2).observe(0, [frame(50), frame(50)]).views[0].unsure is None


def test_known_static_pixels_stay_and_the_rest_of_the_clutter_is_unsure():
    config = TrackerConfig()
    observer = clutter_observer(config, seed=3)
    # The track knows the chair's top rows are the person's (say, a foot planted there);
    # the model itself is far away, at the person's bar.
    known = np.zeros((H, W), bool)
    known[30:38, 60:70] = True
    view = observer.observe(0, [frame(10), frame(10)], keep_masks={"cam01": known}).views[0]
    assert view.silhouette[33, 65]                  # known: the person's
    assert not view.silhouette[45, 65]              # the chair's look elsewhere: background
    assert view.silhouette[30, 15]                  # the moving person: foreground
    # ... and the view is unsure there: the chair's rows outside the known ones, grown by
    # unsure_margin_px, where the field has no gradient.
    m = config.clutter.unsure_margin_px
    assert view.unsure[45, 65] and view.unsure[45, 70 + m - 1] and not view.unsure[45, 70 + m + 1]
    assert not view.unsure[:, :55].any()
    assert not view.field.Tx[view.unsure].any() and not view.field.Ty[view.unsure].any()
    assert view.field.Tx[~view.unsure].any()
    # The person in front of the chair differs from its look: foreground, and not unsure.
    view = observer.observe(1, [frame(58), frame(58)], keep_masks={"cam01": known}).views[0]
    assert view.silhouette[45, 62] and not view.unsure[45, 63]
    with pytest.raises(InputError, match="keep_masks.cam01"):
        observer.observe(3, [frame(10), frame(10)], keep_masks={"cam01": known[:10]})
    # A camera without clutter is never unsure.
    assert observer.observe(2, [frame(10), frame(10)], keep_masks={}).views[1].unsure is None


def test_observer_for_recording_and_unknown_cameras(tiny_recording):
    rec = load_recording(tiny_recording)
    observer = Observer.for_recording(rec, TrackerConfig())
    assert observer.camera_names == rec.rig.names
    assert observer.background_kinds == {n: "plate" for n in rec.rig.names}
    from dataclasses import replace

    config = TrackerConfig()
    only = Observer.for_recording(rec, replace(config, observe=replace(config.observe, cameras=("cam02",))))
    assert only.camera_names == ("cam02",)
    obs = only.observe(0, rec.frames.frame(0))
    assert [v.name for v in obs.views] == ["cam02"]
    with pytest.raises(InputError, match="unknown cameras"):
        Observer.for_recording(rec, replace(config, observe=replace(config.observe, cameras=("cam09",))))


def test_plateless_cameras_use_the_median_of_the_sequence(walk_2cam):
    from dataclasses import replace

    rec = load_recording(walk_2cam)
    config = TrackerConfig()
    config = replace(config, observe=replace(config.observe, background="adaptive"))
    observer = Observer.for_recording(rec, config)
    assert set(observer.background_kinds.values()) == {"sequence_median"}
    with_plate = Observer.for_recording(rec, TrackerConfig())
    side_on = [observer.observe(f, rec.frames.frame(f)).views[1].silhouette for f in (10, 15, 20)]
    truth = [with_plate.observe(f, rec.frames.frame(f)).views[1].silhouette for f in (10, 15, 20)]
    # cam02 sees the walker cross its view: every pixel shows the room in most of the
    # second's frames, so the median is the room and the silhouettes agree with the true
    # plate's. (cam01 sees them walk along its axis, the same pixels covered all second:
    # there the median keeps the person and the silhouette loses most of them.)
    for a, b in zip(side_on, truth):
        assert (a & b).sum() / (a | b).sum() > 0.8


def test_sample_indices():
    np.testing.assert_array_equal(sample_indices(0, 10, 4), [0, 3, 6, 9])
    np.testing.assert_array_equal(sample_indices(0, 3, 10), [0, 1, 2])
    with pytest.raises(InputError):
        sample_indices(5, 5, 3)


def test_the_clutter_look_test_runs_on_the_mask_box_with_the_whole_image_result():
    from tracker_core.segmentation import SegmentationConfig
    from tracker_core.tracking import StaticClutter
    from tracker_core.tracking.observe import ClutterLookTest

    rng = np.random.default_rng(5)
    look = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    image = np.where(rng.random((H, W, 1)) < 0.5, look, rng.integers(0, 256, (H, W, 3)))
    image = np.clip(image + rng.normal(0, 6, image.shape), 0, 255).astype(np.uint8)
    mask = np.zeros((H, W), bool)
    mask[20:30, 30:41] = True      # inside the image
    mask[50:, 70:] = True          # touching two image borders
    clutter = StaticClutter(mask, look, mask.copy())
    for median_px in (0, 3, 5):
        config = SegmentationConfig(median_px=median_px)
        test = ClutterLookTest(clutter, config)
        whole = PlateSegmenter(look, config).raw(image)
        got = test.raw(image)
        np.testing.assert_array_equal(got[mask], whole[mask])
        y0, y1, x0, x1 = test.box
        assert (y0, x1, y1) == (20 - median_px // 2 - 1, W, H)
        outside = np.ones((H, W), bool)
        outside[y0:y1, x0:x1] = False
        assert not got[outside].any()
    empty = ClutterLookTest(StaticClutter(np.zeros((H, W), bool), look, np.zeros((H, W), bool)),
                            SegmentationConfig())
    assert empty.box is None and not empty.raw(image).any()
