"""The kinematic tree as data: the paper's 14 links / 13 joints / 21 DOF, plus the spine."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body.skeleton import (
    DEFAULT_SKELETON,
    PAPER_DOFS,
    PAPER_JOINTS,
    PAPER_LINKS,
    DofSpec,
    JointSpec,
    LinkSpec,
    Skeleton,
)
from tracker_core.errors import BodyModelError

SK = DEFAULT_SKELETON


def test_cardinality_matches_the_paper_plus_spine():
    assert SK.n_links == 15 and SK.n_joints == 14 and SK.n_dofs == 23
    assert len(PAPER_LINKS) == 14
    assert PAPER_LINKS["torso"] == ("pelvis", "chest")
    assert all(len(v) == 1 for k, v in PAPER_LINKS.items() if k != "torso")
    assert len(PAPER_JOINTS) == 13 and "spine" not in PAPER_JOINTS
    assert len(PAPER_DOFS) == 21
    assert {d.name for d in SK.dofs} - set(PAPER_DOFS) == {"spine_pitch", "spine_roll"}


def test_dofs_per_joint_and_kinds():
    for side in "rl":
        for joint in (f"{side}_shoulder", f"{side}_hip"):
            kinds = [SK.dofs[i].kind for i in SK.dofs_of_joint(joint)]
            assert kinds == ["roll", "pitch", "yaw"]
        for joint in (f"{side}_elbow", f"{side}_knee", f"{side}_wrist", f"{side}_ankle"):
            assert [SK.dofs[i].kind for i in SK.dofs_of_joint(joint)] == ["flexion"]
    assert len(SK.dofs_of_joint("neck")) == 1


def test_active_by_default_is_the_papers_16_dofs():
    active = {d.name for d in SK.dofs if d.active_by_default}
    expected = {f"{s}_{j}_{k}" for s in "rl" for j in ("shoulder", "hip")
                for k in ("roll", "pitch", "yaw")}
    expected |= {f"{s}_{j}_flexion" for s in "rl" for j in ("elbow", "knee")}
    assert active == expected and len(active) == 16
    assert SK.active_by_default.sum() == 16


def test_groups_and_axes_are_unit():
    assert set(d.group for d in SK.dofs) == {"shoulder", "elbow", "wrist", "hip", "knee", "ankle",
                                             "neck", "spine"}
    np.testing.assert_allclose(np.linalg.norm(SK.axes, axis=1), 1.0)
    assert SK.axes.shape == (23, 3) and not SK.axes.flags.writeable


def test_left_axes_mirror_the_right_ones():
    mirror = np.diag([-1.0, 1.0, -1.0])  # axial vectors under the y -> -y reflection
    for dof in SK.dofs:
        if dof.name.startswith("r_"):
            left = SK.dofs[SK.dof_index("l_" + dof.name[2:])]
            np.testing.assert_allclose(left.axis, mirror @ np.array(dof.axis))


def test_index_lookups_and_unknown_names():
    assert SK.links[SK.link_index("r_forearm")].name == "r_forearm"
    assert SK.dofs[SK.dof_index("l_knee_flexion")].joint == "l_knee"
    assert SK.joints[SK.joint_index("neck")].child == "head"
    with pytest.raises(BodyModelError, match="unknown name 'r_elbow_roll'"):
        SK.dof_index("r_elbow_roll")
    with pytest.raises(BodyModelError, match="link"):
        SK.link_index("tail")


def test_links_below_a_joint():
    names = lambda ix: {SK.links[i].name for i in ix}  # noqa: E731
    assert names(SK.links_below("r_shoulder")) == {"r_upper_arm", "r_forearm", "r_hand"}
    assert names(SK.links_below("l_knee")) == {"l_shank", "l_foot"}
    below_spine = names(SK.links_below("spine"))
    assert below_spine == {"chest", "head", "r_upper_arm", "r_forearm", "r_hand",
                           "l_upper_arm", "l_forearm", "l_hand"}


def test_rebuilt_from_the_same_rows_is_equal_and_hashes_equal():
    again = Skeleton(SK.links, SK.joints, SK.dofs)
    assert again == SK and hash(again) == hash(SK)


def test_joint_must_hang_from_a_placed_link():
    links = (LinkSpec("pelvis", "torso"), LinkSpec("a", "a"), LinkSpec("b", "b"))
    joints = (JointSpec("jb", "a", "b"), JointSpec("ja", "pelvis", "a"))
    with pytest.raises(BodyModelError, match="jb.parent"):
        Skeleton(links, joints, ())


def test_duplicate_and_dangling_names():
    links = (LinkSpec("pelvis", "torso"), LinkSpec("a", "a"))
    with pytest.raises(BodyModelError, match="duplicate"):
        Skeleton(links, (JointSpec("j", "pelvis", "a"), JointSpec("j", "pelvis", "a")), ())
    with pytest.raises(BodyModelError, match="hang from no joint"):
        Skeleton(links, (), ())
    dof = DofSpec("q", "nope", (1, 0, 0), "roll", "g", -1, 1)
    with pytest.raises(BodyModelError, match="q.joint"):
        Skeleton(links, (JointSpec("j", "pelvis", "a"),), (dof,))


@pytest.mark.parametrize("kwargs, match", [
    ({"axis": (1.0, 1.0, 0.0)}, "unit vector"),
    ({"axis": (1.0, 0.0)}, "3 finite numbers"),
    ({"kind": "twist"}, "kind"),
    ({"lower": 0.1, "upper": 1.0}, "lower <= 0 <= upper"),
])
def test_dofspec_rejects_bad_rows(kwargs, match):
    row = {"name": "q", "joint": "j", "axis": (0.0, 1.0, 0.0), "kind": "flexion", "group": "g",
           "lower": -1.0, "upper": 1.0, **kwargs}
    with pytest.raises(BodyModelError, match=match):
        DofSpec(**row)
