"""find_layout: which file is which part of a recording folder, and the folder-level errors."""

from __future__ import annotations

import pytest

from tracker_core.errors import RecordingError
from tracker_core.recording import find_layout, natural_key


def _touch(path, data=b"x"):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path


def _folder(tmp_path):
    (tmp_path / "calibration").mkdir()
    return tmp_path


def test_natural_order():
    names = ["frame10.png", "frame2.png", "Frame1.png", "frame100.png", "frame02b.png"]
    assert sorted(names, key=natural_key) == ["Frame1.png", "frame2.png", "frame02b.png", "frame10.png", "frame100.png"]


def test_finds_every_part(tmp_path):
    root = _folder(tmp_path)
    for cam in ("cam10", "cam2", "cam1"):
        _touch(root / "videos" / f"{cam}.mp4")
    _touch(root / "videos" / ".hidden.mp4")
    _touch(root / "videos" / "notes.txt")
    _touch(root / "background" / "cam1.png")
    _touch(root / "background" / "cam2.avi")
    _touch(root / "recording.toml", b"")
    _touch(root / "ground_truth" / "joints.trc")
    _touch(root / "ground_truth" / "poses.json")
    layout = find_layout(root)
    assert layout.kind == "videos"
    assert layout.camera_names == ("cam1", "cam2", "cam10")
    assert layout.videos["cam2"] == root.resolve() / "videos" / "cam2.mp4"
    assert set(layout.backgrounds) == {"cam1", "cam2"}
    assert layout.meta_file == root.resolve() / "recording.toml"
    assert [p.name for p in layout.ground_truth_trc] == ["joints.trc"]
    assert layout.ground_truth_poses.name == "poses.json"


def test_image_folders_and_per_person_trc(tmp_path):
    root = _folder(tmp_path)
    for cam in ("camB", "camA"):
        _touch(root / "images" / cam / "0.png")
    for k in (10, 2, 1):
        _touch(root / "ground_truth" / f"joints_P{k}.trc")
    layout = find_layout(root)
    assert layout.kind == "images"
    assert layout.camera_names == ("camA", "camB")
    assert layout.frame_path("camA").name == "camA"
    assert [p.name for p in layout.ground_truth_trc] == ["joints_P1.trc", "joints_P2.trc", "joints_P10.trc"]
    assert layout.meta_file is None and layout.ground_truth_poses is None and layout.backgrounds == {}


def test_folder_missing(tmp_path):
    with pytest.raises(RecordingError, match=r"nowhere: folder not found, expected a recording folder"):
        find_layout(tmp_path / "nowhere")


def test_calibration_missing(tmp_path):
    _touch(tmp_path / "videos" / "cam1.mp4")
    with pytest.raises(RecordingError, match=r"calibration: folder missing, expected calibration/"):
        find_layout(tmp_path)


def test_no_videos_or_images(tmp_path):
    root = _folder(tmp_path)
    (root / "videos").mkdir()
    _touch(root / "videos" / "readme.txt")
    with pytest.raises(RecordingError, match=r": videos: no videos/ with .* and no images/<camera>/ folders"):
        find_layout(root)


def test_both_videos_and_images(tmp_path):
    root = _folder(tmp_path)
    _touch(root / "videos" / "cam1.mp4")
    _touch(root / "images" / "cam1" / "0.png")
    with pytest.raises(RecordingError, match=r"videos: both videos/ and images/ hold cameras"):
        find_layout(root)


def test_two_videos_for_one_camera(tmp_path):
    root = _folder(tmp_path)
    _touch(root / "videos" / "cam1.mp4")
    _touch(root / "videos" / "cam1.avi")
    with pytest.raises(RecordingError, match=r"videos: cam1: two video files for one camera \(cam1.avi, cam1.mp4\)"):
        find_layout(root)


def test_two_backgrounds_for_one_camera(tmp_path):
    root = _folder(tmp_path)
    _touch(root / "videos" / "cam1.mp4")
    _touch(root / "background" / "cam1.png")
    _touch(root / "background" / "cam1.avi")
    with pytest.raises(RecordingError, match=r"background: cam1: two background files"):
        find_layout(root)


def test_joints_trc_with_per_person_files(tmp_path):
    root = _folder(tmp_path)
    _touch(root / "videos" / "cam1.mp4")
    _touch(root / "ground_truth" / "joints.trc")
    _touch(root / "ground_truth" / "joints_P1.trc")
    with pytest.raises(RecordingError, match=r"ground_truth: joints.trc: present together with per-person"):
        find_layout(root)
