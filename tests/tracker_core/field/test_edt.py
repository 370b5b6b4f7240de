"""Exact Euclidean distance transform backend."""

from __future__ import annotations

import cv2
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


def brute_force_signed_edt(inside):
    """d_out - d_in - 1/2 + inside, float32, from exact integer squared distances."""
    pts = np.argwhere(np.ones(inside.shape, bool))
    fg, bg = np.argwhere(inside), np.argwhere(~inside)
    # Squared distance of every pixel to its nearest inside / outside pixel, exact integers.
    d2_out = ((pts[:, None, :] - fg[None, :, :]) ** 2).sum(-1).min(1).reshape(inside.shape)
    d2_in = ((pts[:, None, :] - bg[None, :, :]) ** 2).sum(-1).min(1).reshape(inside.shape)
    T = np.sqrt(d2_out.astype(np.float32)) - np.sqrt(d2_in.astype(np.float32))
    T -= np.float32(0.5)
    T += inside
    return T


def shapes():
    h, w = 23, 37
    vv, uu = np.mgrid[:h, :w]
    yield "disc", np.hypot(uu - 18.3, vv - 11.6) < 7.2
    yield "touching borders", (uu < 6) | (vv > 19) | ((uu - 30) ** 2 + (vv - 4) ** 2 < 30)
    ring = (np.hypot(uu - 12.0, vv - 12.0) < 9) & (np.hypot(uu - 12.0, vv - 12.0) > 4)
    yield "ring and a dot", ring | ((uu == 33) & (vv == 20))
    yield "almost everything", ~((uu == 20) & (vv == 11))


@pytest.mark.parametrize("name, inside", list(shapes()), ids=[n for n, _ in shapes()])
def test_exact_to_the_float32_rounding_of_the_true_distances(name, inside):
    # The inside distances are computed on the silhouette's box only; every pixel is still
    # the correctly rounded distance to the nearest pixel centre of the other side.
    ipp = cv2.ipp.useIPP()
    T = signed_edt(np.where(inside, -1.0, 1.0))
    np.testing.assert_array_equal(T, brute_force_signed_edt(inside))
    assert cv2.ipp.useIPP() == ipp        # OpenCV's IPP setting is left as it was
