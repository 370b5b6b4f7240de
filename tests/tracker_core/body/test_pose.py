"""Pose values: named access, limits, dict/JSON forms and their errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tracker_core.body.pose import Pose, load_poses_json, save_poses_json
from tracker_core.body.skeleton import DEFAULT_SKELETON as SK
from tracker_core.errors import BodyModelError


def test_rest_pose():
    p = Pose.rest(SK, root_position=(1.0, 2.0, 0.9))
    assert p.angles.shape == (SK.n_dofs,) and not p.angles.any()
    np.testing.assert_array_equal(p.root_position, [1.0, 2.0, 0.9])
    np.testing.assert_array_equal(p.root_rotvec, [0.0, 0.0, 0.0])


def test_pose_is_immutable():
    p = Pose.rest(SK)
    with pytest.raises(ValueError):
        p.angles[0] = 1.0
    with pytest.raises(AttributeError):
        p.angles = np.ones(SK.n_dofs)


def test_named_angles():
    p = Pose.rest(SK).with_angles(SK, r_elbow_flexion=1.2, l_hip_pitch=-0.3)
    assert p.angle(SK, "r_elbow_flexion") == 1.2
    assert p.angles[SK.dof_index("l_hip_pitch")] == -0.3
    assert np.count_nonzero(p.angles) == 2
    q = p.with_angle(SK, "r_elbow_flexion", 0.5)
    assert q.angle(SK, "r_elbow_flexion") == 0.5 and p.angle(SK, "r_elbow_flexion") == 1.2
    with pytest.raises(BodyModelError, match="r_elbow_twist"):
        p.with_angles(SK, r_elbow_twist=1.0)
    with pytest.raises(BodyModelError, match="finite"):
        p.with_angles(SK, r_elbow_flexion=math.nan)


def test_with_root():
    p = Pose.rest(SK).with_root(position=(0, 0, 1), rotvec=(0, 0, 0.5))
    np.testing.assert_array_equal(p.root_position, [0, 0, 1])
    np.testing.assert_array_equal(p.root_rotvec, [0, 0, 0.5])


def test_clipped_to_joint_limits():
    elbow = SK.dofs[SK.dof_index("r_elbow_flexion")]
    knee = SK.dofs[SK.dof_index("l_knee_flexion")]
    p = Pose.rest(SK).with_angles(SK, r_elbow_flexion=-0.7, l_knee_flexion=9.0, r_hip_yaw=0.1)
    c = p.clipped(SK)
    assert c.angle(SK, "r_elbow_flexion") == elbow.lower == 0.0
    assert c.angle(SK, "l_knee_flexion") == knee.upper
    assert c.angle(SK, "r_hip_yaw") == 0.1


def test_constructor_checks_shapes_and_nan():
    with pytest.raises(BodyModelError, match="root_position: shape"):
        Pose(np.zeros(2), np.zeros(3), np.zeros(SK.n_dofs))
    with pytest.raises(BodyModelError, match="root_rotvec"):
        Pose(np.zeros(3), [0, math.nan, 0], np.zeros(SK.n_dofs))
    with pytest.raises(BodyModelError, match="angles: 5 values"):
        Pose(np.zeros(3), np.zeros(3), np.zeros(5)).angle(SK, "neck_flexion")


def test_dict_round_trip():
    rng = np.random.default_rng(3)
    p = Pose(rng.normal(size=3), rng.normal(size=3), rng.normal(size=SK.n_dofs))
    d = p.to_dict(SK)
    assert set(d["angles"]) == set(SK.dof_names)
    json.dumps(d)  # JSON-ready
    q = Pose.from_dict(SK, d)
    np.testing.assert_array_equal(q.angles, p.angles)
    np.testing.assert_array_equal(q.root_position, p.root_position)
    np.testing.assert_array_equal(q.root_rotvec, p.root_rotvec)


def test_from_dict_defaults_and_positional_angles():
    q = Pose.from_dict(SK, {"angles": {"r_knee_flexion": 0.4}})
    assert q.angle(SK, "r_knee_flexion") == 0.4 and np.count_nonzero(q.angles) == 1
    assert not q.root_position.any()
    r = Pose.from_dict(SK, {"angles": list(range(SK.n_dofs))})
    assert r.angle(SK, "spine_roll") == SK.dof_index("spine_roll")


@pytest.mark.parametrize("data, match", [
    ({"angles": {"r_knee_twist": 0.1}}, "angles.r_knee_twist: unknown DOF"),
    ({"angles": {"r_knee_flexion": math.nan}}, "angles.r_knee_flexion"),
    ({"angles": {"r_knee_flexion": "bent"}}, "angles.r_knee_flexion"),
    ({"angles": [0.0, 1.0]}, "angles: shape"),
    ({"root_position": [0.0, 1.0]}, "root_position: shape"),
    ({"root_rotvec": [0.0, None, 1.0]}, "root_rotvec"),
    ({"scale": 1.0}, "scale: unknown key"),
    ([1, 2, 3], "a list"),
])
def test_from_dict_errors_name_the_source(data, match):
    with pytest.raises(BodyModelError, match=match) as err:
        Pose.from_dict(SK, data, source="init.json")
    assert str(err.value).startswith("init.json")


def test_save_load_poses_for_two_persons(tmp_path):
    path = tmp_path / "poses.json"
    a = Pose.rest(SK, root_position=(0, 0, 0.93)).with_angles(SK, r_elbow_flexion=1.0)
    b = Pose.rest(SK, root_position=(1, 0, 0.93), root_rotvec=(0, 0, 3.0))
    save_poses_json(path, SK, [a, b])
    assert "persons" in json.loads(path.read_text())
    got = load_poses_json(path, SK)
    assert len(got) == 2
    np.testing.assert_array_equal(got[0].angles, a.angles)
    np.testing.assert_array_equal(got[1].root_rotvec, b.root_rotvec)
    assert [p.name for p in tmp_path.iterdir()] == ["poses.json"]


def test_load_single_object_and_errors(tmp_path):
    path = tmp_path / "init.json"
    path.write_text(json.dumps({"root_position": [0, 0, 1], "angles": {"neck_flexion": 0.2}}))
    (only,) = load_poses_json(path, SK)
    assert only.angle(SK, "neck_flexion") == 0.2
    good = Pose.rest(SK).to_dict(SK)
    path.write_text(json.dumps({"persons": [good, {"angles": {"tail": 1}}]}))
    with pytest.raises(BodyModelError, match=r"persons\[1\]\.angles\.tail") as err:
        load_poses_json(path, SK)
    assert err.value.source == str(path)
    path.write_text("{not json")
    with pytest.raises(BodyModelError, match="not valid JSON"):
        load_poses_json(path, SK)
    path.write_text(json.dumps({"persons": []}))
    with pytest.raises(BodyModelError, match="non-empty list"):
        load_poses_json(path, SK)
