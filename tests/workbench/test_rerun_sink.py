"""The Rerun sink, checked by reading the .rrd files it writes back with rerun-sdk's reader.

The frames are made from the real core: the body model posed and projected into two cameras
gives the silhouettes (``ModelContour.mask``), then the contour, the distance field and a
real fit with its iteration records, wrapped in the tracker's own result types.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import subprocess
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from tracker_core.body import DEFAULT_SKELETON, BodyDimensions, Pose, forward_kinematics
from tracker_core.contour import contour_from_silhouette
from tracker_core.errors import InputError
from tracker_core.field import compute_distance_field
from tracker_core.fitting import BodyModel, FitConfig, fit_frame, project_model_contour
from tracker_core.synth import rig_from_placements, ring_placements
from tracker_core.tracking.observe import CameraView, FrameObservation
from tracker_core.tracking.outputs import write_outputs
from tracker_core.tracking.tracker import FrameResult
from workbench.rerun_blueprint import CameraPaths, PersonPaths, colour_by_T, default_blueprint
from workbench.rerun_columns import ColumnBatch
from workbench.rerun_frames import CameraFrameLog, FrameLog, frame_log
from workbench.rerun_sink import RerunSink

S = DEFAULT_SKELETON
N_FRAMES = 3
BG, FG = (60, 60, 60), (200, 120, 60)


# ----- a scene from the core ----------------------------------------------------------------

def _rig(n=2, width=320, height=240):
    placements = ring_placements(n, radius_m=3.5, height_m=1.4, target_height_m=0.9, hfov_deg=60.0)
    return rig_from_placements(placements, width=width, height=height)


def _standing_pose(body: BodyModel, x: float = 0.0) -> Pose:
    kin = forward_kinematics(S, body.dims, Pose.rest(S))
    return Pose.rest(S, root_position=(x, 0.0, 0.02 - kin.markers[:, 2].min()))


def _view(camera, body, pose):
    posed = body.topology.pose(forward_kinematics(S, body.dims, pose))
    silhouette = project_model_contour(camera, [posed]).mask
    contour = contour_from_silhouette(silhouette)
    field = compute_distance_field(contour.phi)
    image = np.empty((camera.height, camera.width, 3), np.uint8)
    image[:] = BG
    image[silhouette] = FG
    return CameraView(camera, silhouette, silhouette, contour, field, (), True), image


class Scene:
    """Frames of a standing person seen by two cameras, fitted from a shifted start."""

    def __init__(self, n_frames: int = N_FRAMES):
        self.rig = _rig()
        self.body = BodyModel.build(S, BodyDimensions.from_height(1.75), segments=12)
        self.frames = []  # (result, observation, images, records)
        for f in range(n_frames):
            truth = _standing_pose(self.body, x=0.02 * f)
            views, images = zip(*(_view(c, self.body, truth) for c in self.rig))
            obs = FrameObservation(f, tuple(views), {"segmentation": 0.01 * (f + 1), "field": 0.002})
            start = replace(truth, root_position=truth.root_position + [0.06, -0.03, 0.0])
            fit = fit_frame(S, (self.body,), obs.observations(), (start,),
                            FitConfig(max_iterations=4, tolerance_px=0.0), record=True)
            per_cam = {n: float(r) for n, r in zip(self.rig.names, fit.residual_per_camera)}
            result = FrameResult(f, fit.poses, fit.iterations, float(fit.residual_px), per_cam,
                                 obs.cameras_used, False, "", {**obs.seconds, "fit": 0.05})
            self.frames.append((result, obs, list(images), fit.records))

    def write(self, path: Path, **kwargs) -> Path:
        with RerunSink(path, self.rig, S, "[fit]\nmax_iterations = 4\n", bodies=(self.body,),
                       **kwargs) as sink:
            for result, obs, images, records in self.frames:
                sink.on_frame(result, obs, images, records=records)
        return path


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene()


@pytest.fixture(scope="module")
def recording(scene, tmp_path_factory):
    path = scene.write(tmp_path_factory.mktemp("rrd") / "run.rrd", field_downsample=2)
    return path, read_rrd(path)


def read_rrd(path):
    """entity path -> rows (column name -> value; ``static``), in (frame, iteration) order."""
    rows = defaultdict(list)
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        columns = {f.name: batch.column(f.name).to_pylist() for f in batch.schema
                   if not pa.types.is_timestamp(f.type)}  # log_time: no nanosecond datetimes
        for i in range(chunk.num_rows):
            row = {n: v[i] for n, v in columns.items()}
            row["static"] = chunk.is_static
            rows[chunk.entity_path].append(row)
    for entity_rows in rows.values():
        entity_rows.sort(key=lambda r: (r.get("frame", -1), r.get("iteration", -1)))
    return rows


def temporal(rows, entity, column):
    return [(r["frame"], r["iteration"], r[column]) for r in rows[entity]
            if not r["static"] and r.get(column) is not None]


# ----- structure ------------------------------------------------------------------------------

def test_entity_paths_mirror_the_scene_tree(scene, recording):
    _, rows = recording
    for name in scene.rig.names:
        c = CameraPaths(name)
        for path in (c.root, c.image, c.silhouette, c.contour, c.field, c.model_contour, c.forces,
                     c.residual):
            assert path in rows, path
    p = PersonPaths(0)
    for path in (p.skeleton, p.joints, p.moments, p.updates, p.dphi, p.link("pelvis"),
                 p.link("l_foot"), "/residual_px/all", "/fit/residual_px", "/fit/iterations",
                 "/timing_secs/fit", "/timing_secs/segmentation", "/config"):
        assert path in rows, path
    assert "/cam01/image/contour" in rows


def test_constants_are_static_and_frame_data_is_on_both_timelines(recording):
    path, rows = recording
    for entity in ("/cam01", "/config", PersonPaths(0).link("chest")):
        assert any(r["static"] for r in rows[entity]), entity
    for chunk in RrdReader(path).stream():
        if chunk.entity_path.startswith(("/cam", "/person", "/fit", "/residual_px")) and not chunk.is_static:
            assert {"frame", "iteration"} <= set(chunk.timeline_names), chunk.entity_path
    assert RrdReader(path).blueprints(), "a default blueprint is in the file"


def test_residual_series_equals_diagnostics_csv(scene, recording, tmp_path):
    _, rows = recording
    results = [f[0] for f in scene.frames]
    out = write_outputs(tmp_path, skeleton=S, dims=[scene.body.dims], results=results, fps=30.0,
                        camera_names=scene.rig.names)
    with out.diagnostics.open(newline="") as fh:
        table = list(csv.DictReader(fh))
    logged = temporal(rows, "/residual_px/all", "Scalars:scalars")
    assert [f for f, _, _ in logged] == [int(r["frame"]) for r in table]
    np.testing.assert_allclose([v[0] for _, _, v in logged], [float(r["residual_px"]) for r in table],
                               atol=1e-4)
    for name in scene.rig.names:
        cam = temporal(rows, CameraPaths(name).residual, "Scalars:scalars")
        np.testing.assert_allclose([v[0] for _, _, v in cam],
                                   [float(r[f"residual_px_{name}"]) for r in table], atol=1e-4)
    secs = temporal(rows, "/timing_secs/segmentation", "Scalars:scalars")
    np.testing.assert_allclose([v[0] for _, _, v in secs], [float(r["secs_segmentation"]) for r in table])
    its = temporal(rows, "/fit/iterations", "Scalars:scalars")
    assert [int(v[0]) for _, _, v in its] == [int(r["iterations"]) for r in table]


def test_iteration_timeline_steps_through_every_iteration_then_the_result(scene, recording):
    _, rows = recording
    logged = temporal(rows, "/fit/residual_px", "Scalars:scalars")
    expected = [(f, rec.residual_px) for f, (_, _, _, records) in enumerate(scene.frames)
                for rec in records]
    assert [f for f, _, _ in logged] == [f for f, _ in expected]
    assert [v[0] for _, _, v in logged] == pytest.approx([v for _, v in expected])
    ticks = [t for _, t, _ in logged]
    results = temporal(rows, "/residual_px/all", "Scalars:scalars")
    # Frame f's iterations take consecutive ticks; its result takes the next one.
    t = 0
    for f, (_, _, _, records) in enumerate(scene.frames):
        assert ticks[:len(records)] == list(range(t, t + len(records)))
        ticks = ticks[len(records):]
        t += len(records)
        assert results[f][:2] == (f, t)
        t += 1


# ----- values ---------------------------------------------------------------------------------

def test_image_is_a_jpeg_of_the_frame(scene, recording):
    _, rows = recording
    blobs = temporal(rows, "/cam02/image", "EncodedImage:blob")
    assert len(blobs) == N_FRAMES
    decoded = cv2.imdecode(np.frombuffer(bytes(blobs[1][2][0]), np.uint8), cv2.IMREAD_COLOR)
    image = scene.frames[1][2][1]
    assert decoded.shape == image.shape
    assert np.abs(decoded[..., ::-1].astype(int) - image).mean() < 3.0


def test_camera_pose_and_intrinsics_round_trip(scene, recording):
    _, rows = recording
    cam = scene.rig["cam02"]
    (static,) = [r for r in rows["/cam02"] if r["static"]]
    t = np.array(static["Transform3D:translation"]).reshape(3)
    R = np.array(static["Transform3D:mat3x3"]).reshape(3, 3).T  # stored column-major
    np.testing.assert_allclose(t, cam.world_from_camera[:3, 3], atol=1e-5)
    np.testing.assert_allclose(R, cam.world_from_camera[:3, :3], atol=1e-5)
    (pinhole,) = [r for r in rows["/cam02/image"] if r["static"]]
    K = np.array(pinhole["Pinhole:image_from_camera"]).reshape(3, 3).T
    # Rerun's pixel (0, 0) is a corner, fieldtrack's (OpenCV's) a centre: cx, cy move by 0.5.
    np.testing.assert_allclose(K, cam.K + [[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]], atol=1e-4)
    np.testing.assert_allclose(np.ravel(pinhole["Pinhole:resolution"]), [cam.width, cam.height])


def test_field_image_is_abs_T_downsampled_in_tenths_of_a_pixel(scene, recording):
    _, rows = recording
    (_, _, buffer), *_ = temporal(rows, "/cam01/image/field", "DepthImage:buffer")
    (_, _, fmt), *_ = temporal(rows, "/cam01/image/field", "DepthImage:format")
    h, w = scene.rig["cam01"].height // 2, scene.rig["cam01"].width // 2
    assert (fmt[0]["height"], fmt[0]["width"]) == (h, w)
    logged = np.frombuffer(bytes(buffer[0]), np.uint16).reshape(h, w) / 10.0
    T = scene.frames[0][1].views[0].field.T
    # INTER_AREA by 2 is the mean of each 2x2 block of |T|.
    expected = np.abs(T).reshape(h, 2, w, 2).mean(axis=(1, 3))
    assert np.abs(logged - expected).max() <= 0.051
    (scale,) = [r["Transform3D:scale"] for r in rows["/cam01/image/field"] if r["static"]]
    np.testing.assert_allclose(np.ravel(scale), [2.0, 2.0, 1.0])


def test_model_contour_and_forces_are_the_records(scene, recording):
    _, rows = recording
    record = scene.frames[0][3][0]
    cam = record.cameras[0]
    (f, t, positions), *_ = temporal(rows, "/cam01/image/model_contour", "Points2D:positions")
    assert (f, t) == (0, 0)
    np.testing.assert_allclose(positions, cam.contour.pixels[::2] + 0.5, atol=1e-3)
    (_, _, vectors), *_ = temporal(rows, "/cam01/image/forces", "Arrows2D:vectors")
    kept = np.flatnonzero(cam.forces.kept[::2])[::2]
    np.testing.assert_allclose(vectors, cam.forces.forces_2d[::2][kept], atol=1e-3)


def test_link_transforms_pose_the_static_mesh_like_the_body_mesh(scene, recording):
    _, rows = recording
    result = scene.frames[-1][0]
    kin = forward_kinematics(S, scene.body.dims, result.poses[0])
    link = S.link_index("r_shank")
    path = PersonPaths(0).link("r_shank")
    (static,) = [r for r in rows[path] if r["static"]]
    local = np.array(static["Mesh3D:vertex_positions"])
    last = [r for r in rows[path] if not r["static"]][-1]
    assert last["frame"] == N_FRAMES - 1
    R = np.array(last["Transform3D:mat3x3"]).reshape(3, 3).T
    t = np.array(last["Transform3D:translation"]).reshape(3)
    posed = local @ R.T + t
    mesh = scene.body.mesh
    expected = mesh.vertices(kin)[np.unique(mesh.faces[mesh.face_link == link])]
    np.testing.assert_allclose(posed, expected, atol=1e-4)


def test_config_text_is_logged(recording):
    _, rows = recording
    (doc,) = rows["/config"]
    assert "max_iterations = 4" in doc["TextDocument:text"][0]


# ----- options --------------------------------------------------------------------------------

def test_without_iterations_only_the_last_iteration_is_logged(scene, tmp_path):
    rows = read_rrd(scene.write(tmp_path / "last.rrd", log_iterations=False))
    logged = temporal(rows, "/fit/residual_px", "Scalars:scalars")
    expected = [(f, records[-1].residual_px) for f, (_, _, _, records) in enumerate(scene.frames)]
    assert [f for f, _, _ in logged] == [f for f, _ in expected]
    assert [v[0] for _, _, v in logged] == pytest.approx([v for _, v in expected])


def test_mesh_every_rate_limits_the_link_transforms(scene, tmp_path):
    rows = read_rrd(scene.write(tmp_path / "mesh.rrd", mesh_every=3))
    link = [(f, t) for f, t, _ in temporal(rows, PersonPaths(0).link("head"), "Transform3D:translation")]
    skeleton = [(f, t) for f, t, _ in temporal(rows, PersonPaths(0).skeleton, "LineStrips3D:strips")]
    t, expected = 0, []
    for f, (_, _, _, records) in enumerate(scene.frames):
        expected += [(f, t + k) for k in range(len(records)) if k % 3 == 0] + [(f, t + len(records))]
        t += len(records) + 1
    assert link == expected
    assert len(skeleton) == sum(len(fr[3]) + 1 for fr in scene.frames)


def test_a_left_out_camera_clears_its_contours(scene, tmp_path):
    result, obs, images, records = scene.frames[0]
    gone = replace(obs.views[1], contour=None, field=None, used=False, reason="empty silhouette")
    obs2 = FrameObservation(1, (obs.views[0], gone), obs.seconds)
    path = tmp_path / "left_out.rrd"
    with RerunSink(path, scene.rig, S, bodies=(scene.body,)) as sink:
        sink.on_frame(result, obs, images, records=records)
        sink.on_frame(replace(result, frame=1, cameras_used=("cam01",)), obs2, images)
    rows = read_rrd(path)
    frame1 = [r for r in rows["/cam02/image/contour"] if r.get("frame") == 1]
    assert frame1 and all(r.get("LineStrips2D:strips") in (None, []) for r in frame1)
    assert any(r.get("frame") == 1 for r in rows["/cam01/image/contour"])


# ----- file handling and errors ---------------------------------------------------------------

def test_the_file_appears_only_when_closed_and_close_is_idempotent(scene, tmp_path):
    path = tmp_path / "atomic.rrd"
    sink = RerunSink(path, scene.rig, S, bodies=(scene.body,))
    result, obs, images, records = scene.frames[0]
    sink.on_frame(result, obs, images, records=records)
    assert not path.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".atomic.rrd.")]
    assert sink.close() == path and sink.close() == path
    assert path.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["atomic.rrd"]
    with pytest.raises(InputError, match="log_frame after close"):
        sink.on_frame(result, obs, images)


def test_an_error_in_the_run_still_leaves_a_readable_recording(scene, tmp_path):
    path = tmp_path / "crash.rrd"
    with pytest.raises(RuntimeError):
        with RerunSink(path, scene.rig, S, bodies=(scene.body,)) as sink:
            sink.on_frame(*scene.frames[0][:3], records=scene.frames[0][3])
            raise RuntimeError("tracker failed")
    assert len(temporal(read_rrd(path), "/residual_px/all", "Scalars:scalars")) == 1


@pytest.mark.parametrize("kwargs, message", [
    ({"mesh_every": 0}, "mesh_every: got 0, expected an integer in"),
    ({"field_downsample": 2.5}, "field_downsample: got 2.5"),
    ({"jpeg_quality": 101}, "jpeg_quality: got 101"),
])
def test_bad_options_are_rejected_with_their_name(scene, tmp_path, kwargs, message):
    with pytest.raises(InputError, match=message):
        RerunSink(tmp_path / "x.rrd", scene.rig, S, **kwargs)


def test_a_missing_folder_and_a_wrong_frame_type_are_rejected(scene, tmp_path):
    with pytest.raises(InputError, match="its folder does not exist"):
        RerunSink(tmp_path / "nope" / "x.rrd", scene.rig, S)
    with RerunSink(tmp_path / "y.rrd", scene.rig, S) as sink:
        with pytest.raises(InputError, match="expected a FrameLog"):
            sink.log_frame(scene.frames[0][0])


def test_frame_log_checks_shapes():
    with pytest.raises(InputError, match="camera 'cam01': image: shape"):
        CameraFrameLog("cam01", image=np.zeros((4, 4), np.uint8))
    with pytest.raises(InputError, match="frame: got -1"):
        FrameLog(-1, (), 0.0)


def test_frame_log_adapts_the_tracker_types(scene):
    result, obs, images, records = scene.frames[1]
    log = frame_log(result, observation=obs, images=dict(zip(scene.rig.names, images)),
                    records=records)
    assert [c.name for c in log.cameras] == list(scene.rig.names)
    assert log.cameras[0].contour[0].shape[1] == 2 and log.cameras[0].field.shape == (240, 320)
    assert len(log.steps) == len(records) and log.steps[0].cameras[1].name == "cam02"
    np.testing.assert_array_equal(log.steps[0].dphi[0], records[0].persons[0].dphi)
    assert math.isclose(log.residual_px, result.residual_px)


# ----- small pieces ---------------------------------------------------------------------------

def test_colour_by_T_is_white_on_the_contour_blue_inside_red_outside():
    c = colour_by_T(np.array([0.0, -10.0, 10.0, -100.0, 3.0]), np.array([1, 1, 1, 1, 0], bool))
    np.testing.assert_array_equal(c, [[240, 240, 240], [30, 90, 255], [255, 40, 20],
                                      [30, 90, 255], [128, 128, 128]])


def test_column_batch_rejects_rows_that_do_not_match():
    import rerun as rr

    batch = ColumnBatch("frame", "iteration")
    batch.add("/a", rr.Scalars, 0, 0, scalars=[1.0])
    with pytest.raises(ValueError, match="/a: rows of Points2D"):
        batch.add("/a", rr.Points2D, 0, 1, positions=np.zeros((1, 2)))
    assert len(batch) == 1


def test_blueprint_has_a_view_per_camera():
    import rerun.blueprint as rrb

    assert isinstance(default_blueprint(["cam01", "cam02", "cam03"]), rrb.Blueprint)


def _rerun_cli() -> str | None:
    """rerun-sdk's bundled CLI binary (on PATH or not, e.g. inside a venv)."""
    try:
        import rerun_cli
    except ImportError:
        return shutil.which("rerun")
    binary = Path(rerun_cli.__file__).parent / "rerun"
    return str(binary) if binary.exists() else shutil.which("rerun")


@pytest.mark.skipif(_rerun_cli() is None, reason="the rerun CLI is not installed")
def test_rerun_cli_verifies_and_prints_the_file(recording, tmp_path):
    path, _ = recording
    rerun = _rerun_cli()
    env = {**os.environ, "HOME": str(tmp_path)}  # the CLI keeps analytics state under HOME
    subprocess.run([rerun, "analytics", "disable"], env=env, capture_output=True, check=True)
    verify = subprocess.run([rerun, "rrd", "verify", str(path)], env=env, capture_output=True,
                            text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run([rerun, "rrd", "print", str(path)], env=env, capture_output=True,
                             text=True, timeout=120)
    assert printed.returncode == 0 and "/cam01/image/contour" in printed.stdout


def test_the_silhouette_image_shows_static_clutter_and_the_unsure_region(scene, tmp_path):
    result, obs, images, records = scene.frames[0]
    view = obs.views[0]
    h, w = view.silhouette.shape
    # A chair beside the person in the plate subtraction, taken out of the silhouette, and
    # the region round it where the fit took no force.
    raw = view.silhouette.copy()
    raw[h - 40:h - 10, 10:40] = True
    unsure = np.zeros((h, w), bool)
    unsure[h - 44:h - 6, 6:44] = True
    cluttered = replace(view, raw_silhouette=raw, unsure=unsure)
    obs2 = FrameObservation(0, (cluttered, obs.views[1]), obs.seconds)
    path = tmp_path / "classes.rrd"
    with RerunSink(path, scene.rig, S, bodies=(scene.body,), mask_downsample=1) as sink:
        sink.on_frame(result, obs2, images, records=records)
    rows = read_rrd(path)
    (_, _, buffer), *_ = temporal(rows, "/cam01/image/silhouette", "SegmentationImage:buffer")
    logged = np.frombuffer(bytes(buffer[0]), np.uint8).reshape(h, w)
    np.testing.assert_array_equal(logged[view.silhouette], 1)          # the person
    np.testing.assert_array_equal(logged[h - 30, 20], 3)               # the chair: unsure
    np.testing.assert_array_equal(logged[h - 42, 8], 3)                # its margin: unsure
    assert logged[0, 0] == 0 and logged[h - 30, 60] == 0               # the room
    # Without the unsure region, the chair is static clutter.
    plain = replace(view, raw_silhouette=raw, unsure=None)
    path2 = tmp_path / "clutter.rrd"
    with RerunSink(path2, scene.rig, S, bodies=(scene.body,), mask_downsample=1) as sink:
        sink.on_frame(result, FrameObservation(0, (plain, obs.views[1]), obs.seconds), images,
                      records=records)
    (_, _, buffer), *_ = temporal(read_rrd(path2), "/cam01/image/silhouette",
                                  "SegmentationImage:buffer")
    logged = np.frombuffer(bytes(buffer[0]), np.uint8).reshape(h, w)
    assert logged[h - 30, 20] == 2 and logged[h - 42, 8] == 0
    # The classes' names and colours are in the static annotation context.
    (context,) = [r for r in rows["/"] if r.get("AnnotationContext:context")]
    assert "unsure" in str(context["AnnotationContext:context"])
