"""synthesize: the recording layout, ground truth inside the silhouettes, plates, determinism, overwrite."""

from __future__ import annotations

import tomllib
from dataclasses import replace

import cv2
import numpy as np
import pytest

from tracker_core.body import load_dimensions
from tracker_core.calibration import load_calibration
from tracker_core.errors import InputError
from tracker_core.io import read_trc
from tracker_core.synth.config import CameraPlacement, SynthConfig
from tracker_core.synth.motions import make_motion
from tracker_core.synth.raster import EMPTY, person_of_label
from tracker_core.synth.rig_layout import rig_for_config
from tracker_core.synth.scene import shadow_map
from tracker_core.synth.writer import SynthScene, load_ground_truth_poses, synthesize

SMALL = SynthConfig(motion="walk", n_cameras=2, width=160, height=120, n_frames=10, distortion=True, seed=0)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    return synthesize(tmp_path_factory.mktemp("synth") / "rec", SMALL)


def _video_frames(path):
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    cap.release()
    return frames


def _png(path):
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


def test_writes_every_file_of_the_layout(small):
    root = small.out_folder
    expected = ["videos/cam01.mp4", "videos/cam02.mp4", "background/cam01.png", "background/cam02.png",
                "calibration/Calib.toml", "recording.toml", "ground_truth/joints.trc", "ground_truth/poses.json",
                "ground_truth/dimensions.toml"]
    for rel in expected:
        assert (root / rel).is_file(), rel
    assert not [p for p in root.parent.iterdir() if p.name.startswith(".")]  # no temp folders left
    assert (small.n_frames, small.n_cameras, small.n_persons) == (10, 2, 1)
    assert small.seconds_total > 0 and small.render_seconds_per_frame > 0
    for video, plate in zip(small.videos, small.backgrounds):
        cap = cv2.VideoCapture(str(video))
        assert cap.get(cv2.CAP_PROP_FRAME_COUNT) == 10
        assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (160, 120)
        cap.release()
        assert len(_video_frames(video)) == 10
        assert _png(plate).shape == (120, 160, 3)


def test_metadata_calibration_and_ground_truth_files_say_what_was_made(small):
    meta = tomllib.loads(small.recording_toml.read_text())
    assert (meta["fps"], meta["up_axis"], meta["persons"], meta["name"]) == (30.0, "z", 1, "synth-walk")
    assert SynthConfig.from_dict(meta["synth"]) == SMALL
    rig, expected = load_calibration(small.calibration.parent), rig_for_config(SMALL)
    assert rig.names == ("cam01", "cam02")
    for cam, exp in zip(rig, expected):
        np.testing.assert_allclose(cam.K, exp.K)
        np.testing.assert_allclose(cam.dist, exp.dist)
        assert np.abs(cam.dist).max() > 0.05  # distortion is on and written
        np.testing.assert_allclose(cam.camera_from_world, exp.camera_from_world, atol=1e-12)
    motion = make_motion("walk", n_frames=10, fps=30.0, seed=0)
    assert load_dimensions(small.dimensions[0]) == motion.dims[0]
    poses = load_ground_truth_poses(small.poses)
    assert len(poses) == 10 and all(len(p) == 1 for p in poses)
    for got, want in zip(poses, motion.poses):
        np.testing.assert_allclose(got[0].angles, want[0].angles)
        np.testing.assert_allclose(got[0].root_position, want[0].root_position)
        np.testing.assert_allclose(got[0].root_rotvec, want[0].root_rotvec)


def test_ground_truth_joints_reproject_inside_the_actor_in_every_view(small):
    trc = read_trc(small.trc[0])
    assert trc.positions_in_world.shape == (10, 15, 3) and np.isfinite(trc.positions_in_world).all()
    rig = load_calibration(small.calibration.parent)
    scene = SynthScene.from_config(SMALL)
    labelled = [scene.render(i) for i in range(10)]
    checked = 0
    for k, cam in enumerate(rig):
        plate = _png(small.backgrounds[k]).astype(int)
        for i, frame in enumerate(_video_frames(small.videos[k])):
            labels = labelled[i][k].labels
            for u, v in np.round(cam.project(trc.positions_in_world[i])).astype(int):
                if not (1 <= u < cam.width - 1 and 1 <= v < cam.height - 1):
                    continue
                checked += 1
                window = (slice(v - 1, v + 2), slice(u - 1, u + 2))
                # the decoded frame differs strongly from the plate there (sensor noise is 2 levels)
                assert np.abs(frame[window].astype(int) - plate[window]).max() > 30
                # and the label image shows the person within a pixel (limbs are ~2 px wide here)
                assert (person_of_label(labels[window]) == 0).any()
    assert checked > 0.9 * 10 * 15 * len(rig)


def test_plate_equals_the_frame_wherever_the_actor_and_its_shadow_are_not():
    for sigma in (0.0, 2.0):
        scene = SynthScene.from_config(replace(SMALL, noise_sigma=sigma, n_frames=3, motion="wave"))
        mesh = scene.foreground(2)
        shadow = shadow_map(mesh.vertices, mesh.faces, scene.room.light_direction, softness_m=SMALL.shadow_softness_m)
        for k, view in enumerate(scene.render(2)):
            # away from the actor (one pixel of margin: edges blend with distortion) and its shadow
            actor = cv2.dilate((view.labels != EMPTY).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
            free = ~actor & (shadow.sample(scene.plates[k].floor_xy) == 0.0)
            assert free.mean() > 0.8
            diff = view.image.astype(int) - scene.plate_image(k)
            if sigma == 0.0:
                assert np.abs(diff[free]).max() <= 1  # float rounding only
                assert np.abs(diff[~free]).max() > 50  # the actor is really there
            else:
                assert abs(diff[free].mean()) < 0.1
                assert diff[free].std() == pytest.approx(np.sqrt(2) * sigma, rel=0.1)  # two independent draws


def test_two_people_get_a_trc_and_dimensions_each_and_their_own_labels(tmp_path):
    config = replace(SMALL, motion="two-people", distortion=False)
    summary = synthesize(tmp_path / "two", config)
    assert [p.name for p in summary.trc] == ["joints_P1.trc", "joints_P2.trc"]
    assert [p.name for p in summary.dimensions] == ["dimensions_P1.toml", "dimensions_P2.toml"]
    assert tomllib.loads(summary.recording_toml.read_text())["persons"] == 2
    scene = SynthScene.from_config(config)
    views = scene.render(0)
    for p, trc_path in enumerate(summary.trc):
        joints = read_trc(trc_path).positions_in_world[0]
        seen = 0
        for cam, view in zip(scene.rig, views):
            for u, v in np.round(cam.project(joints)).astype(int):
                if 0 <= u < cam.width and 0 <= v < cam.height:
                    seen += person_of_label(view.labels[v, u]) == p
        assert seen > 15  # most joints show their own person (the other may pass in front)


def test_same_config_gives_the_same_bytes(small, tmp_path):
    again = synthesize(tmp_path / "again", SMALL)
    for rel in ("background/cam01.png", "background/cam02.png", "ground_truth/joints.trc", "recording.toml",
                "calibration/Calib.toml", "ground_truth/poses.json", "ground_truth/dimensions.toml"):
        assert (again.out_folder / rel).read_bytes() == (small.out_folder / rel).read_bytes(), rel
    for a, b in zip(small.videos, again.videos):
        for fa, fb in zip(_video_frames(a), _video_frames(b)):
            assert np.abs(fa.astype(int) - fb).max() <= 2
    other = synthesize(tmp_path / "other", replace(SMALL, seed=1, motion="wave"))
    assert other.trc[0].read_bytes() != small.trc[0].read_bytes()


def test_refuses_to_overwrite_unless_asked(tmp_path):
    config = replace(SMALL, n_frames=2, distortion=False, motion="wave")
    out = tmp_path / "rec"
    out.mkdir()
    synthesize(out, config)  # an empty folder may be filled
    (out / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not empty"):
        synthesize(out, config)
    assert (out / "keep.txt").read_text() == "mine"
    synthesize(out, config, overwrite=True)
    assert not (out / "keep.txt").exists() and (out / "videos" / "cam01.mp4").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(FileExistsError, match="not a folder"):
        synthesize(tmp_path / "file", config, overwrite=True)


def test_ring_layout_geometry():
    config = SynthConfig(n_cameras=5, ring_radius_m=4.0, ring_height_m=2.0, ring_height_step_m=0.3, hfov_deg=60.0)
    rig = rig_for_config(config)
    assert rig.names == ("cam01", "cam02", "cam03", "cam04", "cam05")
    for i, cam in enumerate(rig):
        c = cam.centre_in_world
        assert np.hypot(c[0], c[1]) == pytest.approx(4.0)
        assert c[2] == pytest.approx(2.3 if i % 2 else 2.0)
        assert np.degrees(np.arctan2(c[1], c[0])) % 360 == pytest.approx(72.0 * i, abs=1e-9)
        np.testing.assert_allclose(cam.project(np.array([[0.0, 0.0, 1.0]]))[0], [cam.cx, cam.cy], atol=1e-9)
        assert 2 * np.degrees(np.arctan(cam.width / 2 / cam.fx)) == pytest.approx(60.0)


def test_explicit_layout_and_config_round_trip():
    placements = (CameraPlacement((3.0, 0.0, 1.5), (0.0, 0.0, 1.0), 50.0), CameraPlacement((0.0, -3.0, 2.5)))
    config = SynthConfig(layout="explicit", cameras=placements, motion="sit")
    rig = rig_for_config(config)
    np.testing.assert_allclose(rig[0].centre_in_world, [3.0, 0.0, 1.5])
    np.testing.assert_allclose(rig[1].centre_in_world, [0.0, -3.0, 2.5])
    assert config.camera_count == 2
    assert SynthConfig.from_dict(config.to_dict()) == config


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"motion": "jog"}, "SynthConfig: motion: 'jog', expected one of walk"),
        ({"n_cameras": 0}, "n_cameras: 0, expected a positive integer"),
        ({"layout": "explicit"}, "cameras: empty with layout 'explicit'"),
        ({"light_direction": (0.0, 0.0, 1.0)}, "light_direction"),
        ({"ring_radius_m": 9.0}, "ring_radius_m: 9.0 m, expected less than room_half_size_m"),
    ],
)
def test_bad_config_names_the_field(kwargs, message):
    with pytest.raises(InputError, match=message):
        SynthConfig(**kwargs)
