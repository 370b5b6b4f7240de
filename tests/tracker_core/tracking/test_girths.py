"""Girth calibration: slots between the model's own parts, and the torso breadth of a
rendered actor whose sleeves touch the shirt."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import forward_kinematics
from tracker_core.fitting.model_contour import ModelContour
from tracker_core.geometry.rotation import matrix_from_rotvec
from tracker_core.recording import load_recording
from tracker_core.synth import SynthConfig, synthesize
from tracker_core.synth.actor import build_actor
from tracker_core.synth.raster import link_of_label
from tracker_core.synth.writer import load_ground_truth_poses
from tracker_core.body.dimensions import load_dimensions
from tracker_core.tracking import Observer, TrackerConfig, state_from_poses
from tracker_core.tracking.girths import _faces_own_model


def _contour(pixels, normals, masks, depth=2.0):
    n = len(pixels)
    return ModelContour(
        pixels=np.asarray(pixels, float), points_in_world=np.zeros((n, 3)), depth=np.full(n, depth),
        face=np.zeros(n, np.intp), link=np.zeros(n, np.intp), person=np.zeros(n, np.intp),
        normal_2d=np.asarray(normals, float), mask=masks.any(axis=0), person_masks=masks)


def test_a_point_facing_its_own_arm_across_a_slot_is_found():
    # Torso: columns 20-39; arm: columns 46-51 (a 6 px slot between them), rows 10-89.
    masks = np.zeros((1, 100, 100), bool)
    masks[0, 10:90, 20:40] = True
    masks[0, 10:90, 46:52] = True
    fx, depth = 100.0, 2.0  # 0.25 m at 2 m -> 12.5 px of reach
    contour = _contour(
        [(39.5, 50), (19.5, 50), (51.5, 50), (30, 9.5)],     # torso right edge, torso left edge,
        [(1, 0), (-1, 0), (1, 0), (0, -1)], masks, depth)   # arm's outer edge, torso top
    faces = _faces_own_model(contour, np.ones(4, bool), fx)
    np.testing.assert_array_equal(faces, [True, False, False, False])
    # Only the kept points are returned, in order.
    np.testing.assert_array_equal(_faces_own_model(contour, np.array([True, False, True, False]), fx),
                                  [True, False])
    # Beyond the reach the arm no longer counts: a slot of 14 px > 12.5 px.
    masks[0, 10:90, 46:52] = False
    masks[0, 10:90, 54:60] = True
    assert not _faces_own_model(contour, np.ones(4, bool), fx)[0]


def test_a_point_facing_another_person_is_not_in_a_slot():
    masks = np.zeros((2, 60, 60), bool)
    masks[0, 10:50, 10:20] = True
    masks[1, 10:50, 24:34] = True  # the other person, 4 px away
    contour = _contour([(19.5, 30)], [(1, 0)], masks)
    assert not _faces_own_model(contour, np.ones(1, bool), 100.0)[0]


@pytest.fixture(scope="module")
def ring_walk(tmp_path_factory):
    out = tmp_path_factory.mktemp("girths") / "rec"
    synthesize(out, SynthConfig(motion="walk", n_cameras=4, width=640, height=480, n_frames=1,
                                fps=30.0, seed=2, name="girth-walk"))
    return out


def _breadth(vertices, root, axes, low, high):
    """Extent along the body's y (left-right) of the vertices between body heights low and
    high, metres."""
    local = (vertices - root) @ axes
    band = (local[:, 2] >= low) & (local[:, 2] <= high)
    return float(np.ptp(local[band, 1]))


@pytest.mark.slow
def test_calibrated_torso_is_as_broad_as_the_actors_shirt(ring_walk):
    """With the arms hanging beside the torso, the silhouette's edge there is the sleeve's;
    the calibrated model torso must still be about as broad as the rendered shirt (measured
    on the actor's own mesh), not as broad as torso and arms together (1.3 times the shirt
    here before slots were left out). 640x480: at 320x240 a pixel is 13 mm at the actor."""
    rec = load_recording(ring_walk)
    truth = load_ground_truth_poses(rec.ground_truth_poses)[0][0]
    config = TrackerConfig()
    obs = Observer.for_recording(rec, config).observe(0, rec.frames.frame(0))
    state = state_from_poses(SK, obs, [truth], config, frame=0, fps=rec.fps)
    model = state.bodies[0]
    root, axes = truth.root_position, matrix_from_rotvec(truth.root_rotvec)
    low, high = model.dims.lumbar_height, 0.75 * model.dims.torso_length  # waist to chest

    actor_dims = load_dimensions(ring_walk / "ground_truth" / "dimensions.toml")
    actor = build_actor(SK, actor_dims)
    actor_kin = forward_kinematics(SK, actor_dims, truth)
    shirt = np.isin(actor.vertex_link, [SK.link_index("chest")])
    actor_breadth = _breadth(actor.vertices(actor_kin.world_from_link)[shirt], root, axes, low, high)

    kin = forward_kinematics(SK, model.dims, state.poses[0])
    chest_faces = model.mesh.faces[model.mesh.face_link == SK.link_index("chest")]
    model_vertices = model.mesh.vertices(kin)[np.unique(chest_faces)]
    model_breadth = _breadth(model_vertices, root, axes, low, high)
    assert 0.8 * actor_breadth < model_breadth < 1.2 * actor_breadth, (model_breadth, actor_breadth)
