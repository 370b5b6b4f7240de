"""How a track starts (tracking/start.py): headings, rival starts, the race's settings."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.body import BodyDimensions, Pose
from tracker_core.tracking import TrackerConfig, body_model
from tracker_core.tracking.locate import PersonLocation
from tracker_core.tracking.start import (
    alternative_states,
    scouting_config,
    start_note,
    travel_headings,
)
from tracker_core.tracking.tracker import initial_state


def _at(x: float, y: float) -> PersonLocation:
    return PersonLocation(np.array([x, y, 1.0]), 1.75, ("a", "b"), 0.0)


def test_travel_headings_are_the_direction_of_the_centroid_and_none_when_slow():
    cfg = TrackerConfig()  # motion_min_speed_m_s 0.6
    first = [_at(0.0, 0.0), _at(2.0, 1.0), _at(-1.0, -1.0)]
    # 0.5 s later: 0.6 m along -y (1.2 m/s), 0.5 m along +x +y (1.0 m/s), 0.2 m (0.4 m/s).
    then = [_at(0.0, -0.6), _at(2.0 + 0.5 / math.sqrt(2), 1.0 + 0.5 / math.sqrt(2)),
            _at(-0.8, -1.0)]
    headings = travel_headings(first, then, 0.5, cfg)
    assert headings[0] == pytest.approx(-math.pi / 2)
    assert headings[1] == pytest.approx(math.pi / 4)
    assert headings[2] is None
    # Height changes (sitting down) are no travel.
    up = [PersonLocation(np.array([0.0, 0.0, 0.4]), 1.2, ("a",), 0.0)]
    assert travel_headings([_at(0.0, 0.0)], up, 0.5, cfg) == [None]


def test_alternative_states_change_one_person_at_a_time():
    dims = BodyDimensions()
    models = [body_model(SK, dims), body_model(SK, dims)]
    chosen = (Pose.rest(SK, (0.0, 0.0, 0.9)), Pose.rest(SK, (2.0, 0.0, 0.9)))
    other = [Pose.rest(SK, (0.3, 0.0, 0.9)), Pose.rest(SK, (2.3, 0.0, 0.9)),
             Pose.rest(SK, (2.6, 0.0, 0.9))]
    spare = body_model(SK, replace(dims, thigh_radius=dims.thigh_radius * 1.2))
    init = SimpleNamespace(alternatives=(((other[0], spare),),
                                         ((other[1], models[1]), (other[2], spare))))
    state = initial_state(SK, models, chosen, fps=25.0)
    states = alternative_states(SK, state, init, 25.0)
    assert len(states) == 4 and states[0] is state
    expected = [(other[0], chosen[1]), (chosen[0], other[1]), (chosen[0], other[2])]
    bodies = [(spare, models[1]), (models[0], models[1]), (models[0], spare)]
    for s, poses, models_ in zip(states[1:], expected, bodies):
        assert s.poses == poses and s.bodies == models_


def test_the_race_runs_without_redetection_and_says_what_it_kept():
    cfg = TrackerConfig()
    assert cfg.divergence.redetect_factor > 0
    scout = scouting_config(cfg)
    assert scout.divergence.redetect_factor == 0.0
    assert replace(scout, divergence=cfg.divergence) == cfg  # nothing else changed
    assert start_note([2.5, 2.25], 1, 60) == \
        "start: alternative 1 kept over 60 frames (scores 2.50, 2.25 px)"
    assert start_note([2.0], 0, 30).startswith("start: the first frame's choice kept over 30")
