"""FitConfig: the paper's parameter set by default, vectors per entry of q, specific errors."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.body import DEFAULT_SKELETON as SK
from tracker_core.errors import InputError
from tracker_core.fitting import N_ROOT, FitConfig, GroupGains, parameter_groups


def test_default_estimates_root_and_the_papers_16_joint_dofs():
    active = FitConfig().active_parameters(SK)
    assert active.shape == (N_ROOT + SK.n_dofs,)
    assert active[:N_ROOT].all()
    names = {SK.dof_names[i] for i in np.flatnonzero(active[N_ROOT:])}
    expected = {f"{s}_{j}" for s in "rl" for j in
                ("shoulder_roll", "shoulder_pitch", "shoulder_yaw", "elbow_flexion",
                 "hip_roll", "hip_pitch", "hip_yaw", "knee_flexion")}
    assert names == expected  # 16 DOF; spine, neck, wrists and ankles stay fixed


def test_estimate_spine_adds_the_spine_dofs():
    active = FitConfig(estimate_spine=True).active_parameters(SK)
    for name in ("spine_pitch", "spine_roll"):
        assert active[N_ROOT + SK.dof_index(name)]
    assert not FitConfig().active_parameters(SK)[N_ROOT + SK.dof_index("spine_pitch")]


def test_gain_vector_follows_groups():
    gains = FitConfig(gains=GroupGains(elbow=0.25, root_translation=0.5)).parameter_gains(SK)
    groups = parameter_groups(SK)
    assert len(groups) == len(gains) == N_ROOT + SK.n_dofs
    assert np.all(gains[:3] == 0.5)
    assert gains[N_ROOT + SK.dof_index("r_elbow_flexion")] == 0.25
    assert gains[N_ROOT + SK.dof_index("r_knee_flexion")] == 1.0


@pytest.mark.parametrize("kwargs, match", [
    ({"update": "newton"}, "update: got 'newton', expected 'paper' or 'gauss_newton'"),
    ({"max_iterations": 0}, "max_iterations: got 0, expected an integer >= 1"),
    ({"sample_spacing_px": 0.0}, "sample_spacing_px: got 0.0, expected a number > 0"),
    ({"tolerance_px": -1.0}, "tolerance_px: got -1.0, expected a number >= 0"),
    ({"active_groups": ("elbow", "tail")}, "active_groups"),
    ({"max_step_rad": float("nan")}, "max_step_rad: got nan, expected a finite number"),
])
def test_bad_values_name_the_field(kwargs, match):
    with pytest.raises(InputError, match=match):
        FitConfig(**kwargs)


def test_bad_gain_and_unknown_group():
    with pytest.raises(InputError, match="GroupGains: knee: got -1.0"):
        GroupGains(knee=-1.0)
    with pytest.raises(InputError, match="unknown gain group"):
        GroupGains().of("tail")
