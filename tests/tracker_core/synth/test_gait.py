"""Tests of the walking path, the pelvis height filter and the footstep-driven walk."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON, BodyDimensions
from tracker_core.synth.gait import GaitParams, StadiumPath, smooth_below, walk_angles

SK = DEFAULT_SKELETON


@pytest.mark.parametrize("ccw", [True, False])
def test_stadium_is_an_arc_length_parametrised_closed_loop(ccw: bool) -> None:
    path = StadiumPath(straight=2.0, radius=1.2, yaw=0.4, ccw=ccw)
    assert path.length == pytest.approx(4.0 + 2 * math.pi * 1.2)
    ds = 1e-3
    s = np.arange(0.0, path.length, ds)
    xy, head = path.at(s)
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    np.testing.assert_allclose(step, ds, rtol=1e-6)  # unit speed, no jumps between pieces
    tangent = np.diff(xy, axis=0) / step[:, None]
    mid_head = head[:-1] + 0.5 * np.angle(np.exp(1j * np.diff(head)))
    np.testing.assert_allclose(tangent, np.column_stack([np.cos(mid_head), np.sin(mid_head)]), atol=1e-3)
    end, _ = path.at(np.array([0.0, path.length]))
    np.testing.assert_allclose(end[0], end[1], atol=1e-12)
    assert np.linalg.norm(xy, axis=1).max() == pytest.approx(1.0 + 1.2, abs=1e-3)
    # Turning direction: heading increases (anticlockwise) or decreases along the loop.
    turn = np.sum(np.angle(np.exp(1j * np.diff(head))))
    assert turn == pytest.approx(2 * math.pi if ccw else -2 * math.pi, abs=1e-3)


def test_smooth_below_stays_below_and_smooths() -> None:
    rng = np.random.default_rng(0)
    z = 0.9 + 0.02 * np.abs(np.sin(np.arange(200) / 5.0)) + 0.002 * rng.normal(size=200)
    out = smooth_below(z, fps=30.0)
    assert np.all(out <= z)
    assert np.abs(np.diff(out, 2)).max() < np.abs(np.diff(z, 2)).max()
    np.testing.assert_allclose(smooth_below(np.full(50, 0.8), fps=30.0), 0.8)


def test_walk_follows_the_path_at_the_gait_speed() -> None:
    dims = BodyDimensions.from_height(1.8)
    path = StadiumPath(straight=6.0, radius=1.3)
    gait = GaitParams(speed=1.25, stride=1.25, sway=0.0, phase=0.3)  # one gait cycle per second
    times = np.arange(120) / 40.0
    root, rot, angles = walk_angles(SK, dims, path, s0=0.5, times=times, gait=gait, fps=40.0)
    on_path, heading = path.at(0.5 + gait.speed * times)
    np.testing.assert_allclose(root[:, :2], on_path, atol=1e-9)  # no sway asked for
    forward = rot[:, :2, 0] / np.linalg.norm(rot[:, :2, 0], axis=1, keepdims=True)
    cos = np.sum(forward * np.column_stack([np.cos(heading), np.sin(heading)]), axis=1)
    assert cos.min() > math.cos(gait.pelvis_yaw + 1e-6)  # facing along the path, up to pelvic rotation
    # The pelvis never rises above standing height (knees never straighter than allowed).
    assert root[:, 2].max() <= dims.ankle_height + dims.thigh_length + dims.shank_length
    assert 0.02 < np.ptp(root[:, 2]) < 0.08  # vertical excursion of a walking pelvis
    # On the straight the gait is periodic: one cycle (40 frames) later the legs repeat.
    legs = [SK.dof_index(f"{s}_{n}") for s in "rl" for n in ("hip_pitch", "knee_flexion", "ankle_flexion")]
    np.testing.assert_allclose(angles[10:40, legs], angles[50:80, legs], atol=1e-4)
