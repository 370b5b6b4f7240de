"""The scikit-fmm seam: known values, the disc, narrow bands, obstacles, errors."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.field import has_zero_level, signed_distance

H, W = 240, 320
CENTRE = (160.37, 118.71)   # (u, v), px, deliberately off the pixel grid
RADIUS = 60.0


def disc_distance():
    vv, uu = np.mgrid[:H, :W]
    return np.hypot(uu - CENTRE[0], vv - CENTRE[1]) - RADIUS


def test_step_known_values():
    # Zero level half-way between u = 2 and u = 3: T = u - 2.5 exactly.
    phi = np.tile([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0], (4, 1))
    T, reached = signed_distance(phi)
    np.testing.assert_allclose(T, np.tile(np.arange(6) - 2.5, (4, 1)), atol=1e-12)
    assert reached.all() and type(T) is np.ndarray


@pytest.mark.parametrize("order", [1, 2])
def test_disc_from_exact_phi(order):
    exact = disc_distance()
    T, _ = signed_distance(exact, order=order)
    near = np.abs(exact) < 3
    # Second order: the zero level is interpolated from phi, so near the contour T is
    # within a fraction of a pixel; first order accumulates more error far away.
    assert np.abs(T - exact)[near].max() < (0.3 if order == 2 else 0.5)
    assert np.abs(T - exact).max() < (0.5 if order == 2 else 2.0)
    assert (np.sign(T) == np.sign(exact)).all()


def test_disc_from_binary_phi_within_staircase_error():
    exact = disc_distance()
    T, _ = signed_distance(np.where(exact < 0, -0.5, 0.5))
    # The zero level runs through the mid-points between boundary pixel centres; a
    # pixel-mask boundary strays from the circle by up to half a pixel diagonal (0.71).
    assert np.abs(T - exact).max() < 0.75
    assert np.abs(T - exact).mean() < 0.3


def test_narrow_band_returns_plain_arrays_and_same_values():
    exact = disc_distance()
    full, _ = signed_distance(exact)
    T, reached = signed_distance(exact, narrow_px=5.0)
    assert type(T) is np.ndarray and reached.dtype == np.bool_
    assert reached[np.abs(full) <= 5.0].all()
    assert not reached[np.abs(full) > 7.0].any()
    np.testing.assert_allclose(T[reached & (np.abs(T) <= 5)], full[reached & (np.abs(T) <= 5)])
    assert (T[~reached] == 0).all()


def test_obstacle_leaves_unblocked_values_unchanged():
    exact = disc_distance()
    full, _ = signed_distance(exact)
    obstacle = np.zeros((H, W), bool)
    obstacle[:, :40] = True  # far from the disc (u < 40, disc spans u > 100)
    T, reached = signed_distance(exact, obstacle=obstacle)
    assert not reached[obstacle].any() and reached[~obstacle].all()
    # Points whose straight path to the circle avoids u < 40 keep their value.
    np.testing.assert_allclose(T[:, 60:], full[:, 60:], atol=1e-9)


def test_has_zero_level():
    assert has_zero_level(np.array([[1.0, 0.0], [1.0, 1.0]]))
    assert has_zero_level(np.array([[1.0, -1.0], [1.0, 1.0]]))
    assert not has_zero_level(np.ones((3, 3)))


def test_errors():
    empty = r"signed_distance: phi: every value is positive \(empty silhouette\)"
    with pytest.raises(InputError, match=empty):
        signed_distance(np.ones((5, 5)))
    with pytest.raises(InputError, match="negative"):
        signed_distance(-np.ones((5, 5)))
    with pytest.raises(InputError, match=r"phi: shape \(5,\)"):
        signed_distance(np.ones(5))
    bad = np.ones((5, 5))
    bad[2, 2] = np.nan
    with pytest.raises(InputError, match="NaN"):
        signed_distance(bad)
    with pytest.raises(InputError, match="order: got 3"):
        signed_distance(disc_distance(), order=3)
    with pytest.raises(InputError, match="obstacle"):
        signed_distance(disc_distance(), obstacle=np.zeros((3, 3), bool))


@pytest.mark.parametrize("direct", [True, False], ids=["direct", "skfmm.distance"])
def test_both_march_routes_give_the_known_values(monkeypatch, direct):
    # The seam calls scikit-fmm's C routine directly when an import-time check passes and
    # falls back to skfmm.distance otherwise; both must march the same.
    from tracker_core.field import fmm

    monkeypatch.setattr(fmm, "_march", fmm._march_direct if direct else fmm._march_wrapped)
    phi = np.tile([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0], (4, 1))
    T, reached = signed_distance(phi)                  # zero level at u = 2.5: T = u - 2.5
    np.testing.assert_allclose(T, np.tile(np.arange(8) - 2.5, (4, 1)), atol=1e-12)
    assert reached.all()
    obstacle = np.zeros(phi.shape, bool)
    obstacle[:, 7] = True
    T, reached = signed_distance(phi, narrow_px=3.0, obstacle=obstacle)
    np.testing.assert_array_equal(reached, np.tile([1, 1, 1, 1, 1, 1, 0, 0], (4, 1)).astype(bool))
    np.testing.assert_allclose(T[:, :6], np.tile(np.arange(6) - 2.5, (4, 1)), atol=1e-12)
    assert (T[~reached] == 0).all()
