"""The 15 Pose2Sim markers and where they sit."""

from __future__ import annotations

import numpy as np

from tracker_core.body.dimensions import BodyDimensions
from tracker_core.body.kinematics import forward_kinematics
from tracker_core.body.markers import MARKER_NAMES, MARKER_SPECS, marker_offsets
from tracker_core.body.pose import Pose
from tracker_core.body.skeleton import DEFAULT_SKELETON as SK

D = BodyDimensions()


def test_names_are_pose2sims_in_order():
    assert MARKER_NAMES == ("Hip", "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "Neck",
                            "Head", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow",
                            "LWrist")
    assert tuple(m.name for m in MARKER_SPECS) == MARKER_NAMES


def test_offsets_in_link_frames():
    links, off = marker_offsets(SK, D)
    assert links.shape == (15,) and off.shape == (15, 3)
    head = MARKER_NAMES.index("Head")
    assert SK.links[links[head]].name == "head"
    np.testing.assert_allclose(off[head], [0, 0, D.neck_length + D.head_height / 2])
    for i, name in enumerate(MARKER_NAMES):
        if name != "Head":  # every other marker is its link's origin
            np.testing.assert_allclose(off[i], 0.0, err_msg=name)


def test_hip_is_midway_between_the_hips_and_head_follows_the_neck():
    a = 0.6
    pose = Pose.rest(SK, root_position=(0.3, -0.2, 1.0), root_rotvec=(0, 0, 1.0)).with_angles(
        SK, neck_flexion=a, r_hip_roll=0.4, l_hip_pitch=0.7)
    kin = forward_kinematics(SK, D, pose)
    m = dict(zip(MARKER_NAMES, kin.markers))
    np.testing.assert_allclose(m["Hip"], (m["RHip"] + m["LHip"]) / 2, atol=1e-12)
    np.testing.assert_allclose(m["Hip"], pose.root_position)
    assert np.isclose(np.linalg.norm(m["Head"] - m["Neck"]), D.neck_length + D.head_height / 2)
    # The nod tilts the neck-to-head line forward by `a` from the vertical.
    up = (m["Head"] - m["Neck"]) / np.linalg.norm(m["Head"] - m["Neck"])
    assert np.isclose(up[2], np.cos(a))
