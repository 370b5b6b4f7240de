"""Exact Euclidean distance transform backend."""

from __future__ import annotations

import numpy as np
import pytest

from tracker_core.errors import InputError
from tracker_core.field import signed_edt


def test_straight_edge_is_exact():
    phi = np.ones((20, 30))
    phi[:, :12] = -1.0  # pixel edge at u = 11.5
    T = signed_edt(phi)
    assert T.dtype == np.float32
    np.testing.assert_allclose(T, np.tile(np.arange(30) - 11.5, (20, 1)), atol=1e-5)


def test_disc_within_half_a_pixel_diagonal():
    vv, uu = np.mgrid[:240, :320]
    exact = np.hypot(uu - 160.37, vv - 118.71) - 60.0
    T = signed_edt(exact)
    # Distances run to the nearest boundary pixel centre of the other side minus 1/2;
    # those centres lie within half a pixel diagonal (0.71) of the circle.
    assert np.abs(T - exact).max() < 0.75
    assert (np.sign(T) == np.sign(exact)).all()


def test_single_inside_pixel():
    phi = np.ones((9, 9))
    phi[4, 4] = -1.0
    T = signed_edt(phi)
    assert T[4, 4] == pytest.approx(-0.5)
    assert T[4, 7] == pytest.approx(2.5)
    assert T[1, 1] == pytest.approx(np.hypot(3, 3) - 0.5, abs=1e-5)


@pytest.mark.parametrize("value", [1.0, -1.0])
def test_no_boundary_rejected(value):
    with pytest.raises(InputError, match="signed_edt: phi: no inside/outside boundary"):
        signed_edt(np.full((5, 5), value))
