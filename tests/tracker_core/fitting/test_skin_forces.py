"""Skin-colour pulls (Eq. 12-17): which limb, which blob, what force, and that they fit a
hand hidden in front of the torso."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import forward_kinematics
from tracker_core.fitting import (
    N_ROOT,
    CameraObservation,
    FitConfig,
    as_force_points,
    as_residual_rows,
    contour_forces,
    fit_frame,
    limb_chain,
    project_model_contour,
    skin_pulls,
)
from tracker_core.geometry import Camera

FRONT = Camera.look_at("front", 320, 240, centre_in_world=(3.0, -0.3, 1.2),
                       target_in_world=(0.0, 0.0, 0.9), focal_px=380.0)
FRONT2 = Camera.look_at("front2", 320, 240, centre_in_world=(2.6, 1.5, 1.2),
                        target_in_world=(0.0, 0.0, 0.9), focal_px=380.0)


def names(indices, table):
    return {table[i] for i in indices}


def test_limb_chains():
    cols, links = limb_chain(SK, SK.link_index("r_hand"))
    assert names(np.flatnonzero(cols[N_ROOT:]), SK.dof_names) == {
        "r_shoulder_roll", "r_shoulder_pitch", "r_shoulder_yaw", "r_elbow_flexion", "r_wrist_flexion"}
    assert not cols[:N_ROOT].any()                     # never the root, never the spine
    assert names(np.flatnonzero(links), SK.link_names) == {"r_upper_arm", "r_forearm", "r_hand"}
    cols, _ = limb_chain(SK, SK.link_index("l_foot"))
    assert names(np.flatnonzero(cols[N_ROOT:]), SK.dof_names) == {
        "l_hip_roll", "l_hip_pitch", "l_hip_yaw", "l_knee_flexion", "l_ankle_flexion"}


@pytest.fixture(scope="module")
def across(synth):
    """Right forearm across the belly (the hand in front of the torso from the front)."""
    return synth.STAND.with_angles(SK, r_shoulder_pitch=0.3, r_elbow_flexion=1.5,
                                   r_shoulder_yaw=0.7, l_shoulder_roll=0.3)


def pulls_for(body, synth, pose, blobs, config=FitConfig()):
    kin = forward_kinematics(SK, body.dims, pose)
    contour = project_model_contour(FRONT, [body.topology.pose(kin)])
    forces = contour_forces(FRONT, synth.field_of(synth.silhouette(FRONT, [pose])), contour)
    return skin_pulls(SK, FRONT, 3, [kin], [body.link_centres], contour, forces,
                      np.asarray(blobs, float).reshape(-1, 2), config), contour, forces


def test_pull_is_blob_minus_projected_hand(body, synth, across):
    hand = synth.link_centre(body, across, "r_hand")
    pixel = FRONT.project(hand[None])[0]
    pulls, contour, forces = pulls_for(body, synth, across, [pixel + [10.0, 0.0]])
    assert len(pulls) == 1
    s = pulls[0]
    assert (s.person, s.link, s.camera) == (0, SK.link_index("r_hand"), 3)
    np.testing.assert_allclose(s.pixel, pixel, atol=1e-9)
    np.testing.assert_allclose(s.force_2d, [10.0, 0.0], atol=1e-9)
    depth = FRONT.world_to_camera(hand[None])[0, 2]
    # 10 px at depth z is 10 z / f metres along the camera's x axis
    np.testing.assert_allclose(s.force_3d, 10.0 * depth / FRONT.fx * FRONT.rotation[0], atol=1e-9)
    chain = limb_chain(SK, s.link)[1]
    n_chain = int((forces.kept & chain[contour.link]).sum())
    factor = 0.3 if s.on_outline else 1.0
    assert s.weight == pytest.approx(0.5 * max(1, n_chain) * factor)
    rows = as_force_points(pulls)
    assert len(rows) == 2
    np.testing.assert_allclose(rows.forces_3d.sum(axis=0), s.force_3d, atol=1e-12)
    np.testing.assert_array_equal(rows.columns[0], limb_chain(SK, s.link)[0])
    res = as_residual_rows(pulls)
    np.testing.assert_allclose(res.residual, [-10.0, 0.0], atol=1e-9)


def test_blob_choice(body, synth, across):
    r = FRONT.project(synth.link_centre(body, across, "r_hand")[None])[0]
    l = FRONT.project(synth.link_centre(body, across, "l_hand")[None])[0]
    far, _, _ = pulls_for(body, synth, across, [r + [45.0, 0.0]])       # beyond 40 px
    assert far == ()
    own, _, _ = pulls_for(body, synth, across, [r + [3.0, 0.0], l + [-2.0, 1.0]])
    assert {(s.link, tuple(np.round(s.force_2d, 6))) for s in own} == {
        (SK.link_index("r_hand"), (3.0, 0.0)), (SK.link_index("l_hand"), (-2.0, 1.0))}
    # a single blob nearer the left hand is the left hand's only
    shared, _, _ = pulls_for(body, synth, across, [0.3 * r + 0.7 * l])
    assert [s.link for s in shared] == [SK.link_index("l_hand")]
    off, _, _ = pulls_for(body, synth, across, [r], FitConfig(enable_skin=False))
    assert off == ()


def test_skin_pull_places_a_hand_hidden_in_front_of_the_torso(body, synth, across):
    """The contour cannot see the forearm over the belly; the blob can."""
    start = across.with_angles(SK, r_elbow_flexion=1.2, r_shoulder_yaw=0.5)
    cams = (FRONT, FRONT2)

    def hand_px(pose, cam):
        return cam.project(synth.link_centre(body, pose, "r_hand")[None])[0]

    blobs = [(hand_px(across, c),) for c in cams]
    obs = synth.observe(cams, [across], blobs)
    errors = {}
    for skin in (True, False):
        res = fit_frame(SK, (body,), obs, (start,), FitConfig(enable_skin=skin, max_iterations=40))
        errors[skin] = max(np.linalg.norm(hand_px(res.poses[0], c) - hand_px(across, c)) for c in cams)
    before = max(np.linalg.norm(hand_px(start, c) - hand_px(across, c)) for c in cams)
    assert before > 15.0
    assert errors[False] > 5.0          # contour alone leaves the hand on the torso's edge
    assert errors[True] < 1.5           # the blob brings it home
    assert isinstance(obs[0], CameraObservation)
