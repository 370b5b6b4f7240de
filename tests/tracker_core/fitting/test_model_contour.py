"""The projected outer model contour against independent renderings of the same mesh."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import forward_kinematics
from tracker_core.errors import InputError
from tracker_core.fitting import ModelContour, project_model_contour
from tracker_core.fitting.model_contour import project_model_mask
from tracker_core.geometry import Camera

FRONT = Camera.look_at("front", 320, 240, centre_in_world=(3.0, 0.0, 1.2),
                       target_in_world=(0.0, 0.0, 0.9), focal_px=380.0)
SIDE = Camera.look_at("side", 320, 240, centre_in_world=(0.0, -3.0, 1.2),
                      target_in_world=(0.0, 0.0, 0.9), focal_px=380.0)


def posed(body, pose):
    return body.topology.pose(forward_kinematics(SK, body.dims, pose))


def contour(body, camera, *poses, **kw) -> ModelContour:
    return project_model_contour(camera, [posed(body, p) for p in poses], **kw)


@pytest.fixture(scope="module")
def arms_out(synth):
    return synth.STAND.with_angles(SK, r_shoulder_roll=0.3, l_shoulder_roll=0.3, r_elbow_flexion=0.4)


@pytest.fixture(scope="module")
def arm_across(synth):
    """The right forearm across the belly: in front of the torso seen from the front."""
    return synth.STAND.with_angles(SK, r_shoulder_pitch=0.3, r_elbow_flexion=1.5,
                                   r_shoulder_yaw=0.7, l_shoulder_roll=0.3)


def test_points_lie_on_the_rendered_outline(body, synth, arms_out):
    cam = synth.ring(1, phase=0.2)[0]
    c = contour(body, cam, arms_out)
    t = synth.field_of(synth.silhouette(cam, [arms_out])).sample(c.pixels).T
    assert len(c) > 400
    # the renderer's binary silhouette is exact to half a pixel, so |T| ~ 0.25 px on average
    assert np.abs(t).mean() < 0.35
    assert np.abs(t).max() < 2.5


def test_normals_point_out_of_the_silhouette(body, synth, arms_out):
    cam = synth.ring(1, phase=0.2)[0]
    c = contour(body, cam, arms_out)
    field = synth.field_of(synth.silhouette(cam, [arms_out]))
    np.testing.assert_allclose(np.linalg.norm(c.normal_2d, axis=1), 1.0, atol=1e-12)
    assert (field.sample(c.pixels + 3.0 * c.normal_2d).T > 0).mean() > 0.97
    assert (field.sample(c.pixels - 1.5 * c.normal_2d).T < 0).mean() > 0.97


def test_arrays_are_consistent(body, arms_out):
    c = contour(body, SIDE, arms_out)
    np.testing.assert_allclose(SIDE.project(c.points_in_world), c.pixels, atol=1e-9)
    np.testing.assert_allclose(SIDE.world_to_camera(c.points_in_world)[:, 2], c.depth, atol=1e-12)
    np.testing.assert_array_equal(body.mesh.face_link[c.face], c.link)
    assert np.all(c.person == 0) and c.person_masks.shape == (1, 240, 320)
    np.testing.assert_array_equal(c.mask, c.person_masks[0])
    # every sample sits on an edge of its face: its 3D point is on the face's plane
    tri = posed(body, arms_out).vertices_in_world[body.mesh.faces[c.face]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", n, c.points_in_world - tri[:, 0])).max() < 1e-9


def test_arm_in_front_of_torso_has_no_hidden_contour(body, synth, arm_across):
    forearm = [SK.link_index("r_forearm"), SK.link_index("r_hand")]
    field = synth.field_of(synth.silhouette(FRONT, [arm_across]))
    # Independent of the module: the forearm's occluding edges (front/back face pairs),
    # most of which project deep inside the silhouette, over the torso.
    p = posed(body, arm_across)
    v, f = p.vertices_in_world, body.mesh.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    front = np.einsum("ij,ij->i", n, v[f[:, 0]] - FRONT.centre_in_world) < 0
    ef = body.mesh.edge_faces
    raw = (front[ef[:, 0]] != front[ef[:, 1]]) & np.isin(body.mesh.face_link[ef[:, 0]], forearm)
    mid = FRONT.project(v[body.mesh.edges[raw]].mean(axis=1))
    assert (field.sample(mid).T < -3.0).sum() > 20
    # The module keeps none of them: every kept point is on the outline.
    c = contour(body, FRONT, arm_across)
    t = field.sample(c.pixels).T
    assert t.min() > -2.5
    on_forearm = np.isin(c.link, forearm)
    assert on_forearm.sum() < 25
    # Seen from the side the forearm sticks out, and its outline is kept.
    assert np.isin(contour(body, SIDE, arm_across).link, forearm).sum() > 50


def test_person_behind_another_is_hidden_where_covered(body, synth):
    front_person = synth.STAND
    back_person = synth.STAND.with_root(position=(-0.8, 0.15, synth.DIMS.hip_height))
    c = contour(body, FRONT, front_person, back_person)
    assert set(np.unique(c.person)) == {0, 1}
    assert np.array_equal(c.mask, c.person_masks.any(axis=0))
    assert np.array_equal(np.bincount(c.person, minlength=2), c.count_per_person())
    # No point of the back person lies inside the front person's projection (2 px margin).
    inner = cv2.erode(c.person_masks[0].astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    back = np.rint(c.pixels[c.person == 1]).astype(int)
    assert not inner[back[:, 1], back[:, 0]].any()
    # ... while alone it has contour there.
    alone = contour(body, FRONT, back_person)
    px = np.rint(alone.pixels).astype(int)
    assert inner[px[:, 1], px[:, 0]].sum() > 50


def test_distorted_camera_projects_with_its_distortion(body, arms_out):
    cam = Camera.look_at("dist", 320, 240, centre_in_world=(3.0, 0.5, 1.2),
                         target_in_world=(0.0, 0.0, 0.9), focal_px=380.0,
                         dist=(-0.2, 0.05, 0.001, -0.001, 0.0))
    c = contour(body, cam, arms_out)
    assert len(c) > 300
    np.testing.assert_allclose(cam.project(c.points_in_world), c.pixels, atol=1e-9)
    pinhole = Camera(cam.name, 320, 240, cam.K, np.zeros(5), cam.camera_from_world)
    assert np.abs(pinhole.project(c.points_in_world) - c.pixels).max() > 1.0


def test_spacing_sets_the_sample_density(body, arms_out):
    n2 = len(contour(body, SIDE, arms_out, sample_spacing_px=2.0))
    n1 = len(contour(body, SIDE, arms_out, sample_spacing_px=1.0))
    assert 1.6 < n1 / n2 < 2.2


def test_nothing_in_view(body, synth):
    behind = synth.STAND.with_root(position=(6.0, 0.0, 1.0))   # behind the front camera
    c = contour(body, FRONT, behind)
    assert len(c) == 0 and not c.mask.any()
    empty = project_model_contour(FRONT, [])
    assert empty.pixels.shape == (0, 2) and empty.person_masks.shape == (0, 240, 320)
    with pytest.raises(InputError, match="sample_spacing_px"):
        project_model_contour(FRONT, [], sample_spacing_px=0.0)


@pytest.mark.parametrize("n_persons", [0, 1, 2])
def test_mask_alone_is_the_contour_mask(body, synth, arms_out, n_persons):
    poses = [arms_out, synth.STAND.with_root(position=(-0.8, 0.15, synth.DIMS.hip_height))][:n_persons]
    bodies = [posed(body, p) for p in poses]
    for camera in (FRONT, SIDE):
        c = project_model_contour(camera, bodies)
        m = project_model_mask(camera, bodies)
        assert m.dtype == np.bool_ and m.flags.writeable
        np.testing.assert_array_equal(m, c.mask)
        np.testing.assert_array_equal(c.mask, c.person_masks.any(axis=0))
