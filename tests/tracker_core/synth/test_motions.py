"""Tests of the procedural motions and the make_motion entry point."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON, BodyDimensions, forward_kinematics, rest_landmarks
from tracker_core.errors import InputError
from tracker_core.synth.bvh import load_bvh
from tracker_core.synth.motions import SPECS, Motion, actor_dimensions, make_motion
from tracker_core.synth.retarget import dims_from_bvh

SK = DEFAULT_SKELETON
PROCEDURAL = ("walk", "sit", "wave", "two-people")
CMU = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "cmu-mocap"


@pytest.fixture(scope="module")
def motions() -> dict[str, Motion]:
    return {spec: make_motion(spec, n_frames=150, fps=30.0, seed=7) for spec in PROCEDURAL}


def _track(motion: Motion, person: int = 0):
    """Per frame: root (F, 3), angles (F, D), joints (F, J, 3), lowest sole z per foot (F, 2)."""
    dims = motion.dims[person]
    marks = rest_landmarks(dims)
    sole = {s: [marks[f"{s}_heel"] - marks[f"{s}_ankle"], marks[f"{s}_toe"] - marks[f"{s}_ankle"]]
            for s in "rl"}
    roots, angles, joints, lows = [], [], [], []
    for frame in motion.poses:
        pose = frame[person]
        kin = forward_kinematics(SK, dims, pose)
        low = []
        for s in "rl":
            foot = kin.world_from_link[SK.link_index(f"{s}_foot")]
            low.append(min((foot[:3, :3] @ p + foot[:3, 3])[2] for p in sole[s]))
        roots.append(pose.root_position), angles.append(pose.angles)
        joints.append(kin.joint_positions), lows.append(low)
    return np.array(roots), np.array(angles), np.array(joints), np.array(lows)


@pytest.mark.parametrize("spec", PROCEDURAL)
def test_shapes_finite_and_within_limits(motions, spec: str) -> None:
    m = motions[spec]
    assert m.name == spec and m.fps == 30.0
    assert m.n_frames == 150 and len(m.poses) == 150
    assert m.n_persons == (2 if spec == "two-people" else 1)
    assert all(len(frame) == m.n_persons for frame in m.poses)
    for frame in m.poses:
        for pose in frame:
            assert pose.angles.shape == (SK.n_dofs,)
            assert np.all(np.isfinite(pose.angles)) and np.all(np.isfinite(pose.root_position))
            assert np.all(pose.angles >= SK.lower) and np.all(pose.angles <= SK.upper)


@pytest.mark.parametrize("spec", PROCEDURAL)
def test_actors_are_not_the_default_adult(motions, spec: str) -> None:
    for dims in motions[spec].dims:
        assert 1.65 <= dims.height <= 1.85
        assert dims != BodyDimensions()
        assert dims.thigh_length != pytest.approx(BodyDimensions.from_height(dims.height).thigh_length)


@pytest.mark.parametrize("spec", PROCEDURAL)
def test_feet_on_the_floor_never_below_it(motions, spec: str) -> None:
    for person in range(motions[spec].n_persons):
        lows = _track(motions[spec], person)[3]
        assert lows.min() > -0.01, "a heel or toe goes more than 1 cm into the floor"
        assert lows.min(axis=1).max() < 0.01, "both feet off the floor (floating)"


def test_walk_speed_turn_and_range(motions) -> None:
    roots, angles, _, _ = _track(motions["walk"])
    step = np.diff(roots[:, :2], axis=0)
    speed = np.linalg.norm(step, axis=1) * 30.0
    assert 1.0 <= speed.mean() <= 1.5
    heading = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    assert abs(heading[-1] - heading[0]) > np.pi / 2, "the path does not turn"
    assert np.linalg.norm(roots[:, :2], axis=1).max() < 3.0
    ix = SK.dof_index
    assert angles[:, ix("r_knee_flexion")].max() > 0.8  # swing-phase knee flexion
    assert np.ptp(angles[:, ix("l_hip_pitch")]) > 0.5
    assert np.ptp(angles[:, ix("r_shoulder_pitch")]) > 0.3  # arm swing
    # Arms swing in anti-phase with the same-side leg.
    assert np.corrcoef(angles[:, ix("r_shoulder_pitch")], angles[:, ix("r_hip_pitch")])[0, 1] < -0.3


def test_walk_stance_foot_does_not_slide() -> None:
    # The foot is planted: a heel or toe touching the floor stays put, while a swinging foot
    # moves centimetres per frame.
    m = make_motion("walk", n_frames=120, fps=60.0, seed=3)
    dims = m.dims[0]
    marks = rest_landmarks(dims)
    for side in "rl":
        sole = [marks[f"{side}_heel"] - marks[f"{side}_ankle"], marks[f"{side}_toe"] - marks[f"{side}_ankle"]]
        pts = []
        for frame in m.poses:
            foot = forward_kinematics(SK, dims, frame[0]).world_from_link[SK.link_index(f"{side}_foot")]
            pts.append([foot[:3, :3] @ p + foot[:3, 3] for p in sole])
        pts = np.array(pts)  # (F, 2, 3): heel, toe
        on_floor = pts[:, :, 2] < 1e-4
        both = on_floor[1:] & on_floor[:-1]
        step = np.linalg.norm(np.diff(pts[:, :, :2], axis=0), axis=2)
        assert both.sum() >= 20
        assert step[both].max() < 5e-4  # (a landing heel may still glide a fraction of a mm)
        assert step.max() > 0.02


def test_sit_down_and_stand_up(motions) -> None:
    m = motions["sit"]
    roots, angles, _, _ = _track(m)
    knee = np.maximum(angles[:, SK.dof_index("r_knee_flexion")], angles[:, SK.dof_index("l_knee_flexion")])
    hip = angles[:, SK.dof_index("r_hip_pitch")]
    seated = int(np.argmin(roots[:, 2]))
    assert np.degrees(knee.max()) > 70 and np.degrees(hip.max()) > 70
    assert roots[0, 2] - roots[seated, 2] > 0.3
    assert abs(roots[-1, 2] - roots[0, 2]) < 0.02, "does not stand up again"
    assert 0 < seated < m.n_frames - 1
    chair = m.props["chair"]
    assert set(chair) >= {"position", "yaw", "seat_height", "seat_depth"}
    # Seated, the hip joints are a thigh radius or so above the seat and over it.
    assert 0.02 < roots[seated, 2] - chair["seat_height"] < 0.2
    assert np.linalg.norm(roots[seated, :2] - np.array(chair["position"][:2])) < chair["seat_depth"] / 2
    # The chair is behind the standing person (they face away from it).
    facing = np.array([np.cos(chair["yaw"]), np.sin(chair["yaw"])])
    assert (np.array(chair["position"][:2]) - roots[0, :2]) @ facing < -0.2
    # The trunk leans forward during the transition more than when seated.
    lean = [np.arccos(np.clip(np.cos(np.linalg.norm(p[0].root_rotvec)), -1, 1)) for p in m.poses]
    assert max(lean) > 0.3


def test_wave_raises_one_arm_and_oscillates_the_elbow(motions) -> None:
    _, angles, joints, _ = _track(motions["wave"])
    ix = SK.joint_index
    middle = slice(50, 100)
    rise = {s: joints[middle, ix(f"{s}_wrist"), 2] - joints[middle, ix(f"{s}_shoulder"), 2] for s in "rl"}
    waving = max(rise, key=lambda s: rise[s].mean())
    other = "l" if waving == "r" else "r"
    assert rise[waving].min() > 0.15, "the waving hand is not above the shoulder"
    assert rise[other].max() < -0.3, "the other arm is not hanging relaxed"
    elbow = angles[middle, SK.dof_index(f"{waving}_elbow_flexion")]
    assert np.ptp(elbow) > 0.5
    assert np.sum(np.diff(np.sign(np.diff(elbow))) != 0) >= 4, "the elbow does not oscillate"


def test_two_people_pass_without_touching(motions) -> None:
    m = motions["two-people"]
    assert m.dims[0] != m.dims[1]
    r0, _, _, _ = _track(m, 0)
    r1, _, _, _ = _track(m, 1)
    dist = np.linalg.norm(r0[:, :2] - r1[:, :2], axis=1)
    assert dist.min() > 0.5
    closest = int(np.argmin(dist))
    assert 0.7 < dist[closest] < 1.3
    assert dist[0] > dist[closest] + 1.0 and dist[-1] > dist[closest] + 1.0
    v0 = r0[closest + 1, :2] - r0[closest - 1, :2]
    v1 = r1[closest + 1, :2] - r1[closest - 1, :2]
    assert v0 @ v1 / (np.linalg.norm(v0) * np.linalg.norm(v1)) < -0.8, "not walking in opposite directions"


def test_same_seed_same_motion_other_seed_other_motion() -> None:
    a = make_motion("walk", n_frames=20, fps=25.0, seed=11)
    b = make_motion("walk", n_frames=20, fps=25.0, seed=11)
    c = make_motion("walk", n_frames=20, fps=25.0, seed=12)
    stack = lambda m: np.array([np.concatenate([f[0].root_position, f[0].angles]) for f in m.poses])  # noqa: E731
    assert np.array_equal(stack(a), stack(b)) and a.dims == b.dims
    assert not np.allclose(stack(a), stack(c))


def test_single_frame_works() -> None:
    m = make_motion("sit", n_frames=1, fps=30.0, seed=0)
    assert m.n_frames == 1 and m.n_persons == 1


def test_actor_dimensions_vary_with_the_seed() -> None:
    heights = [actor_dimensions(np.random.default_rng(s)).height for s in range(20)]
    assert 1.65 <= min(heights) and max(heights) <= 1.85 and np.std(heights) > 0.03


def test_unknown_spec_lists_the_valid_ones() -> None:
    with pytest.raises(InputError, match="unknown motion 'jog'.*walk, sit, wave, two-people, bvh:PATH"):
        make_motion("jog", n_frames=10, fps=30.0, seed=0)
    assert SPECS == ("walk", "sit", "wave", "two-people", "bvh:PATH")


@pytest.mark.parametrize(("kwargs", "field"), [({"n_frames": 0, "fps": 30.0}, "n_frames"),
                                               ({"n_frames": 10, "fps": 0.0}, "fps")])
def test_bad_frame_count_or_rate(kwargs, field: str) -> None:
    with pytest.raises(InputError, match=field):
        make_motion("walk", seed=0, **kwargs)


def test_missing_bvh_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="absent.bvh"):
        make_motion(f"bvh:{tmp_path / 'absent.bvh'}", n_frames=10, fps=30.0, seed=0)


def test_malformed_bvh_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.bvh"
    path.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n")
    with pytest.raises(InputError, match=r"broken.bvh: line 5"):
        make_motion(f"bvh:{path}", n_frames=10, fps=30.0, seed=0)


@pytest.mark.skipif(not CMU.is_dir(), reason="shared CMU mocap data (../shared/data/cmu-mocap) absent")
def test_bvh_spec_gives_a_retargeted_motion() -> None:
    m = make_motion(f"bvh:{CMU / '131_01.bvh'}", n_frames=45, fps=30.0, seed=2)
    assert m.n_frames == 45 and m.n_persons == 1 and m.props == {}
    assert 1.65 <= m.dims[0].height <= 1.85
    assert 0 < m.info["retarget_residual_mm"] < 30
    assert m.info["source_frames_used"] == 45 * 4 - 3 + 1
    # The actor's girths vary with the seed, but its joints are the retargeted skeleton's.
    fitted = dims_from_bvh(load_bvh(CMU / "131_01.bvh"), m.dims[0].height)
    assert m.dims[0].thigh_radius != fitted.thigh_radius
    for name, point in rest_landmarks(fitted).items():
        np.testing.assert_allclose(rest_landmarks(m.dims[0])[name], point, err_msg=name)
    for frame in m.poses:
        assert np.all(frame[0].angles >= SK.lower) and np.all(frame[0].angles <= SK.upper)


@pytest.mark.parametrize("spec,n_frames,seed", [("walk", 10, 1), ("walk", 10, 2), ("two-people", 3, 1)])
def test_short_clips_where_a_foot_never_lands(spec, n_frames, seed):
    # Regression: a clip so short that one foot is in swing throughout crashed in
    # gait._foot_track ("need at least one array to stack").
    motion = make_motion(spec, n_frames=n_frames, fps=30.0, seed=seed)
    assert motion.n_frames == n_frames
    for frame in motion.poses:
        for pose in frame:
            assert np.all(np.isfinite(pose.angles)) and np.all(np.isfinite(pose.root_position))
