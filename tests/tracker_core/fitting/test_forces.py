"""Forces of Eq. 3-5: signed towards the image contour, back-projected, gated per person."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import forward_kinematics
from tracker_core.errors import InputError
from tracker_core.field import DistanceField, FieldConfig, compute_distance_field
from tracker_core.fitting import ModelContour, contour_forces, project_model_contour
from tracker_core.geometry import Camera

FRONT = Camera.look_at("front", 320, 240, centre_in_world=(3.0, 0.0, 1.2),
                       target_in_world=(0.0, 0.0, 0.9), focal_px=380.0)


def model(body, camera, *poses):
    return project_model_contour(
        camera, [body.topology.pose(forward_kinematics(SK, body.dims, p)) for p in poses])


@pytest.fixture(scope="module")
def truth(synth):
    pose = synth.STAND.with_angles(SK, r_shoulder_roll=0.25, l_shoulder_roll=0.25)
    return pose, synth.field_of(synth.silhouette(FRONT, [pose]))


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_model_offset_sideways_is_pushed_back(body, truth, side):
    pose, field = truth
    offset_m = 0.03
    shifted = pose.with_root(position=pose.root_position + side * offset_m * FRONT.rotation[0])
    c = model(body, FRONT, shifted)
    f = contour_forces(FRONT, field, c)
    sides = f.kept & (np.abs(c.normal_2d[:, 0]) > 0.9)       # the left and right outlines
    assert sides.sum() > 100
    fx = f.forces_2d[sides, 0]
    expected = FRONT.fx * offset_m / c.depth[sides]             # the offset in px, ~3.8
    assert (np.sign(fx) == -side).mean() > 0.9                  # offset left -> pushed right
    assert np.median(-side * fx / expected) == pytest.approx(1.0, abs=0.2)
    # F (Eq. 5) points the same way
    assert -side * f.resultant_2d[0, 0] > 0.5 * sides.sum() * expected.mean()
    np.testing.assert_allclose(f.resultant_2d[0], f.forces_2d.sum(axis=0))


def test_model_too_close_is_pulled_inwards(body, truth):
    pose, field = truth
    toward = FRONT.centre_in_world - pose.root_position
    closer = pose.with_root(position=pose.root_position + 0.4 * toward / np.linalg.norm(toward))
    c = model(body, FRONT, closer)
    f = contour_forces(FRONT, field, c)
    # Moving along the ray through the root scales the image about the root's pixel; where
    # the outline faces away from that centre, the model lies outside the silhouette.
    # (In the gaps between the legs and at the armpits it faces the centre, and the
    # bigger model is pushed outwards there.)
    centre = FRONT.project(pose.root_position[None])[0]
    radial = c.pixels - centre
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    convex = f.kept & (np.einsum("ij,ij->i", c.normal_2d, radial) > 0.5)
    assert convex.sum() > 200
    inward = np.einsum("ij,ij->i", f.forces_2d[convex], c.normal_2d[convex]) < 0
    assert inward.mean() > 0.95


def disc_setup(radius=30.0, centre=(80.0, 60.0)):
    """A pinhole camera, the field of a disc, and a one-person contour with chosen pixels."""
    cam = Camera("disc", 160, 120, np.array([[100.0, 0, 79.5], [0, 100.0, 59.5], [0, 0, 1]]),
                 np.zeros(5), np.eye(4))
    v, u = np.mgrid[0:120, 0:160]
    phi = np.hypot(u - centre[0], v - centre[1]) - radius
    return cam, compute_distance_field(phi, FieldConfig(backend="fmm"))


def fake_contour(cam, pixels, depth=2.0, masks=None):
    pixels = np.asarray(pixels, dtype=np.float64)
    n = len(pixels)
    z = np.full(n, depth)
    masks = np.zeros((1, cam.height, cam.width), bool) if masks is None else masks
    return ModelContour(pixels=pixels, points_in_world=cam.pixels_at_depth(pixels, z), depth=z,
                        face=np.zeros(n, np.intp), link=np.zeros(n, np.intp),
                        person=np.zeros(n, np.intp), normal_2d=np.zeros((n, 2)),
                        mask=masks.any(axis=0), person_masks=masks)


def test_force_is_the_step_onto_a_disc():
    cam, field = disc_setup()
    angles = np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False)
    radial = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    for r in (20.0, 40.0):       # inside and outside the disc of radius 30
        p = np.array([80.0, 60.0]) + r * radial
        f = contour_forces(cam, field, fake_contour(cam, p))
        assert f.kept.all()
        np.testing.assert_allclose(f.forces_2d, (30.0 - r) * radial, atol=0.6)
        np.testing.assert_allclose(f.T, r - 30.0, atol=0.6)


def test_back_projection_is_at_the_points_depth():
    cam, field = disc_setup()
    p = np.array([[80.0 + 40.0, 60.0], [80.0, 60.0 - 45.0]])
    f = contour_forces(cam, field, fake_contour(cam, p, depth=2.5))
    # pinhole: a step of |f| px at depth z is |f| z / fx metres, perpendicular to the axis
    np.testing.assert_allclose(np.linalg.norm(f.forces_3d, axis=1),
                               np.linalg.norm(f.forces_2d, axis=1) * 2.5 / 100.0, rtol=1e-9)
    np.testing.assert_allclose(f.forces_3d[:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(f.direction_3d, [[1.0, 0, 0], [0, -1.0, 0]], atol=0.05)


def test_clip_and_drops():
    cam, field = disc_setup()
    p = np.array([[150.0, 60.0], [-3.0, 60.0], [80.0, 60.0]])   # far, off the image, centre
    f = contour_forces(cam, field, fake_contour(cam, p), max_distance_px=5.0)
    # kept: far (clipped); dropped: off the image, and the disc's centre, where the central
    # difference gradient of the distance cone vanishes (no direction to pull in)
    assert f.kept.tolist() == [True, False, False]
    assert np.linalg.norm(f.forces_2d[0]) == pytest.approx(5.0)
    np.testing.assert_array_equal(f.forces_2d[1:], 0.0)
    np.testing.assert_array_equal(f.forces_3d[1:], 0.0)
    empty = contour_forces(cam, DistanceField.empty((120, 160)), fake_contour(cam, p))
    assert not empty.kept.any() and not empty.forces_3d.any()


def test_field_must_match_the_camera():
    cam, field = disc_setup()
    with pytest.raises(InputError, match=r"field: shape \(120, 160\), expected \(240, 320\)"):
        contour_forces(FRONT, field, fake_contour(FRONT, [[1.0, 1.0]]))


def test_a_person_is_not_pulled_onto_the_neighbours_silhouette(body, synth):
    """Only B is in the image; A's nearest contour is B's. A must not be dragged onto B."""
    a = synth.STAND.with_root(position=(0.0, -0.3, synth.DIMS.hip_height))
    b = synth.STAND.with_root(position=(0.0, 0.3, synth.DIMS.hip_height))
    field = synth.field_of(synth.silhouette(FRONT, [b]))
    both = model(body, FRONT, a, b)
    f = contour_forces(FRONT, field, both)
    of_a, of_b = both.person == 0, both.person == 1
    b_mask = both.person_masks[1]

    # Modelled alone, every point of A is pulled towards B: its nearest contour is B's.
    alone = model(body, FRONT, a)
    fa = contour_forces(FRONT, field, alone)
    target = alone.pixels - (fa.T + 3.0 * np.sign(fa.T))[:, None] * fa.gradient
    q = np.rint(target).astype(int).clip([0, 0], [319, 239])
    assert (fa.kept & b_mask[q[:, 1], q[:, 0]]).mean() > 0.9
    assert fa.resultant_2d[0, 0] > 0                    # towards B, on the image's right
    # Modelled together, those points are dropped and B keeps its own.
    assert f.kept[of_a].mean() < 0.05
    assert f.kept[of_b].mean() > 0.9
    assert np.linalg.norm(f.resultant_2d[0]) < 0.05 * np.linalg.norm(fa.resultant_2d[0])


def test_lookup_in_dilated_masks_reads_the_crops_of_the_whole_image_dilation():
    from tracker_core.fitting.forces import _dilated, _lookup, _lookup_dilated

    rng = np.random.default_rng(7)
    for _ in range(200):
        n, h, w = int(rng.integers(1, 4)), int(rng.integers(5, 90)), int(rng.integers(5, 90))
        masks = np.zeros((n, h, w), dtype=bool)
        for m in masks:
            if rng.random() < 0.8:
                y, x = rng.integers(0, h), rng.integers(0, w)
                m[y:y + rng.integers(1, 30), x:x + rng.integers(1, 30)] = True
                m &= rng.random((h, w)) < 0.9
        points = rng.uniform(-8, max(h, w) + 8, (150, 2))
        points[:40] = np.round(points[:40]) + 0.5  # halfway: rint's ties
        for radius in (0.0, 0.5, 3.0, 4.2):
            np.testing.assert_array_equal(_lookup_dilated(masks, points, radius),
                                          _lookup(_dilated(masks, radius), points))


def test_points_where_the_field_has_no_gradient_take_no_force():
    # An unsure region (static clutter that may hide the person) is handed to the fit as a
    # field without gradient there: the points on it are dropped, the others untouched.
    cam, field = disc_setup()
    unsure = np.zeros(field.shape, bool)
    unsure[:, 100:] = True                                   # the disc's right-hand side
    cut = field.without_gradient(unsure)
    np.testing.assert_array_equal(cut.T, field.T)
    assert not cut.Tx[unsure].any() and not cut.Ty[unsure].any()
    np.testing.assert_array_equal(cut.Tx[~unsure], field.Tx[~unsure])
    p = np.array([[80.0 + 40.0, 60.0], [80.0 - 40.0, 60.0]])  # in it, and well clear of it
    f = contour_forces(cam, cut, fake_contour(cam, p))
    assert f.kept.tolist() == [False, True]
    np.testing.assert_array_equal(f.forces_2d[0], 0.0)
    np.testing.assert_allclose(f.forces_2d[1], [10.0, 0.0], atol=0.6)   # (R - r) x radial
    with pytest.raises(InputError, match="like T"):
        field.without_gradient(np.zeros((3, 3), bool))
