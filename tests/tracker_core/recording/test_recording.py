"""load_recording on real recording folders: what loads, every error path, and that nothing is written."""

from __future__ import annotations

import logging
import shutil
import subprocess

import cv2
import numpy as np
import pytest

from tracker_core.errors import CalibrationError, RecordingError
from tracker_core.recording import Recording, format_inspect, load_recording, probe_video


def _load(root, **kw) -> Recording:
    return load_recording(root, **kw)


@pytest.mark.parametrize("ext", [".mp4", ".avi"])
def test_loads_video_recording(tmp_path, footage, ext):
    root = footage.make_recording(tmp_path / "walk", cameras=("cam2", "cam10", "cam1"), ext=ext)
    with _load(root) as rec:
        assert rec.root == root.resolve() and rec.name == "walk"
        assert rec.camera_names == ("cam1", "cam2", "cam10") == rec.frames.camera_names
        assert (rec.n_frames, rec.fps, rec.persons) == (30, 25.0, 1)
        assert rec.ground_truth_trc == () and rec.ground_truth_poses is None
        assert all(cam.size == (footage.W, footage.H) for cam in rec.rig)
        for i in (29, 0, 14, 13, 28):
            assert [footage.frame_index(im) for im in rec.frames.frame(i)] == [i, i, i]


def test_loads_image_recording_with_fps_from_recording_toml(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec", cameras=("a", "b"), images=True, n_frames=12)
    (root / "recording.toml").write_text('fps = 60.0\nname = "stills"\npersons = 2\n')
    rec = _load(root)
    assert (rec.n_frames, rec.fps, rec.name, rec.persons) == (12, 60.0, "stills", 2)
    assert [footage.frame_index(im) for im in rec.frames.frame(11)] == [11, 11]


def test_image_recording_without_fps(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec", cameras=("a",), images=True, n_frames=3)
    with pytest.raises(RecordingError, match=r"recording\.toml: fps: not given, and images/ carries no frame rate"):
        _load(root)


def test_fps_from_recording_toml_within_one_percent_of_videos(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "recording.toml").write_text("fps = 25.1\n")
    assert _load(root).fps == 25.1


def test_fps_from_recording_toml_disagrees_with_videos(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "recording.toml").write_text("fps = 30\n")
    with pytest.raises(RecordingError, match=r"recording\.toml: fps: 30 but the videos run at 25 fps"):
        _load(root)


def test_bad_recording_toml(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "recording.toml").write_text("persons = 2\ncolour = 'red'\n")
    with pytest.raises(RecordingError, match=r"recording\.toml: colour: unknown key"):
        _load(root)


def test_camera_without_calibration_names_both_lists(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec", cameras=("cam1", "cam2", "cam3"),
                                  calib_cameras=[("cam1", (64, 48)), ("cam2", (64, 48))])
    with pytest.raises(
        RecordingError,
        match=r"videos: cameras: videos/ has \['cam1', 'cam2', 'cam3'\] but .*calibration has \['cam1', 'cam2'\] "
        r"\(not calibrated: \['cam3'\]\), expected the same camera names",
    ):
        _load(root)


def test_calibrated_camera_without_video(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec", cameras=("cam1",),
                                  calib_cameras=[("cam1", (64, 48)), ("cam9", (64, 48))])
    with pytest.raises(RecordingError, match=r"cameras: .*\(calibrated but without footage: \['cam9'\]\)"):
        _load(root)


def test_video_that_does_not_open(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "videos" / "cam02.mp4").write_bytes(b"\x00" * 4096)
    with pytest.raises(RecordingError, match=r"videos/cam02\.mp4: video: OpenCV cannot open it"):
        _load(root)


def test_shorter_video_is_an_error_by_default(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    footage.write_video(root / "videos" / "cam03.mp4", 26)
    with pytest.raises(RecordingError, match=r"cam03\.mp4: frame count: camera 'cam03' has 26 frames, 4 fewer than the 30"):
        _load(root)


def test_shorter_video_with_trim(tmp_path, footage, caplog):
    root = footage.make_recording(tmp_path / "rec")
    footage.write_video(root / "videos" / "cam03.mp4", 26)
    with caplog.at_level(logging.WARNING):
        rec = _load(root, trim=True)
    assert rec.n_frames == 26 and rec.frames.counts["cam01"] == 30
    assert "trimming all to the shortest, 26 frames" in caplog.text
    assert "trimmed to the shortest camera (counts 26-30)" in format_inspect(rec)


def test_empty_images_folder(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec", cameras=("a", "b"), images=True, n_frames=3)
    shutil.rmtree(root / "images" / "b")
    (root / "images" / "b").mkdir()
    with pytest.raises(RecordingError, match=r"images/b: images: no frame images"):
        _load(root)


def test_image_that_fails_to_decode(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec", cameras=("a", "b"), images=True, n_frames=3)
    (root / "recording.toml").write_text("fps = 10\n")
    (root / "images" / "b" / "frame1.png").write_bytes(b"garbage")
    rec = _load(root)  # decoded lazily: the error comes with the frame that is broken
    rec.frames.frame(0)
    with pytest.raises(RecordingError, match=r"images/b/frame1\.png: image: failed to decode"):
        rec.frames.frame(1)
    (root / "images" / "a" / "frame0.png").write_bytes(b"garbage")
    with pytest.raises(RecordingError, match=r"images/a/frame0\.png: image: failed to decode"):
        _load(root)


def test_video_size_differs_from_calibration(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec", cameras=("cam1", "cam2"),
                                  calib_cameras=[("cam1", (64, 48)), ("cam2", (80, 48))])
    with pytest.raises(
        RecordingError, match=r"videos/cam2\.mp4: size: 64x48 px, expected 80x48 px, the size of camera 'cam2' in the calibration"
    ):
        _load(root)


def test_calibration_without_size_takes_the_video_size(tmp_path, footage, caplog):
    """Per-camera OpenCV files (as uu-sitting's) store no size: the videos supply it."""
    root = footage.make_recording(tmp_path / "rec", cameras=("cam1", "cam2"))
    (root / "calibration" / "Calib.toml").unlink()
    for k, name in enumerate(("cam1", "cam2")):
        fs = cv2.FileStorage(str(root / "calibration" / f"{name}.xml"), cv2.FILE_STORAGE_WRITE)
        fs.write("CameraMatrix", np.array([[50.0, 0, 30.0], [0, 50.0, 20.0], [0, 0, 1]]))  # centre not mid-image
        fs.write("DistortionCoeffs", np.zeros((5, 1)))
        fs.write("RotationValues", np.array([[np.pi / 2], [0.0], [0.0]]))
        fs.write("TranslationValues", np.array([[-float(k)], [1.5], [3.0]]))
        fs.release()
    with caplog.at_level(logging.WARNING):
        rec = _load(root)
    assert [c.size for c in rec.rig] == [(64, 48), (64, 48)]
    assert "estimated" not in caplog.text  # sizes came from the videos, not guessed from cx, cy


def test_broken_calibration_propagates_calibration_error(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "calibration" / "Calib.toml").write_text("[cam_01]\nname = 'cam01'\nmatrix = [1, 2]\n")
    with pytest.raises(CalibrationError, match=r"Calib\.toml"):
        _load(root)


@pytest.mark.parametrize(
    "up_axis, centre",
    [("z", (1.0, -3.0, 1.5)), ("auto", (1.0, -3.0, 1.5)), ("-z", (1.0, 3.0, -1.5)), ("y", (1.0, -1.5, -3.0))],
)
def test_up_axis(tmp_path, footage, up_axis, centre):
    """Camera 'b' stands at (1, -3, 1.5) in the file's world; each up axis maps it analytically."""
    root = footage.make_recording(tmp_path / "rec", cameras=("a", "b"))
    (root / "recording.toml").write_text(f'up_axis = "{up_axis}"\n')
    rec = _load(root)
    np.testing.assert_allclose(rec.rig["b"].centre_in_world, centre, atol=1e-12)
    assert np.allclose(rec.rig["b"].rotation @ rec.rig["b"].rotation.T, np.eye(3))


def test_backgrounds(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "background").mkdir()
    cv2.imwrite(str(root / "background" / "cam01.png"), np.full((48, 64, 3), 90, np.uint8))
    writer = cv2.VideoWriter(str(root / "background" / "cam02.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    for _ in range(9):
        writer.write(np.full((48, 64, 3), 140, np.uint8))
    writer.release()
    rec = _load(root)
    assert np.all(rec.background("cam01") == 90)
    assert np.abs(rec.background("cam02").astype(int) - 140).max() <= 2
    assert rec.background("cam03") is None
    assert list(rec.backgrounds) == ["cam01", "cam02", "cam03"]
    assert rec.background("cam02") is rec.background("cam02")  # computed once
    with pytest.raises(KeyError, match="camera 'cam99' not in recording"):
        rec.background("cam99")


def test_background_size_differs(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "background").mkdir()
    footage.write_video(root / "background" / "cam02.mp4", 5, size=(32, 24))
    with pytest.raises(RecordingError, match=r"background/cam02\.mp4: size: 32x24 px, expected 64x48 px \(the image size of camera 'cam02'\)"):
        _load(root)


def test_background_for_unknown_camera(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "background").mkdir()
    cv2.imwrite(str(root / "background" / "cam07.png"), np.zeros((48, 64, 3), np.uint8))
    with pytest.raises(RecordingError, match=r"background: cameras: plates for \['cam07'\], which are not in"):
        _load(root)


def test_ground_truth(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec")
    (root / "ground_truth").mkdir()
    for k in (1, 2):
        (root / "ground_truth" / f"joints_P{k}.trc").write_text("PathFileType\t4\n")
    (root / "ground_truth" / "poses.json").write_text("{}")
    with pytest.raises(RecordingError, match=r"ground_truth: joints\*\.trc: 2 file\(s\) .* for 1 person\(s\)"):
        _load(root)
    (root / "recording.toml").write_text("persons = 2\n")
    rec = _load(root)
    assert [p.name for p in rec.ground_truth_trc] == ["joints_P1.trc", "joints_P2.trc"]
    assert rec.ground_truth_poses.name == "poses.json"


def _read_everything(root):
    rec = load_recording(root)
    for _ in rec.frames.iter_frames():
        pass
    rec.frames.frame(3)
    rec.backgrounds  # noqa: B018 - computes every plate
    text = format_inspect(rec)
    rec.close()
    return text


def _recording_with_everything(tmp_path, footage):
    root = footage.make_recording(tmp_path / "rec", ext=".avi")
    (root / "background").mkdir()
    footage.write_video(root / "background" / "cam01.avi", 12)
    cv2.imwrite(str(root / "background" / "cam02.jpg"), np.zeros((48, 64, 3), np.uint8))
    (root / "recording.toml").write_text("fps = 25\n")
    (root / "ground_truth").mkdir()
    (root / "ground_truth" / "joints.trc").write_text("PathFileType\t4\n")
    return root


def test_loading_never_writes_into_the_folder(tmp_path, footage):
    root = _recording_with_everything(tmp_path, footage)
    before = footage.snapshot(root)
    _read_everything(root)
    assert footage.snapshot(root) == before


def test_loads_a_read_only_copy(tmp_path, footage):
    root = _recording_with_everything(tmp_path, footage)
    ro = tmp_path / "read-only"
    shutil.copytree(root, ro)
    subprocess.run(["chmod", "-R", "a-w", str(ro)], check=True)
    try:
        before = footage.snapshot(ro)
        assert "ground truth  ground_truth/joints.trc" in _read_everything(ro)
        assert footage.snapshot(ro) == before
    finally:
        subprocess.run(["chmod", "-R", "u+w", str(ro)], check=True)


# ----- the real uu-sitting recording ------------------------------------------------------------
@pytest.mark.slow
def test_uu_sitting_loads(uu_sitting):
    rec = load_recording(uu_sitting)
    assert rec.camera_names == ("cam1", "cam2", "cam3", "cam4")
    assert all(cam.size == (644, 486) for cam in rec.rig)
    assert (rec.n_frames, rec.fps, rec.persons) == (426, 50.0, 1)  # the headers say 428
    assert rec.frames.counts == {f"cam{k}": 426 for k in range(1, 5)}
    assert set(rec.background_paths) == set(rec.camera_names)
    for name in rec.camera_names:
        assert probe_video(rec.background_paths[name])[0] in (132, 133)
        plate = rec.background(name)
        assert plate.shape == (486, 644, 3) and plate.dtype == np.uint8
    rec.close()


@pytest.mark.slow
def test_uu_sitting_random_access_equals_sequential(uu_sitting):
    sequential = load_recording(uu_sitting, cache_frames=0)
    for i, images in sequential.frames.iter_frames(0, 301):
        if i == 300:
            frame_300 = images
    random_access = load_recording(uu_sitting, cache_frames=0)
    for a, b in zip(random_access.frames.frame(300), frame_300):
        np.testing.assert_array_equal(a, b)
    # and the sequential reader, after its run, jumping back and forth
    for a, b in zip(sequential.frames.frame(12), random_access.frames.frame(12)):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(sequential.frames.frame(300), frame_300):
        np.testing.assert_array_equal(a, b)
    sequential.close()
    random_access.close()
