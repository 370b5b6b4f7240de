"""Parameters of the distance-field stage (method step 3)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from tracker_core.errors import InputError

__all__ = ["FieldConfig", "BACKENDS"]

BACKENDS = ("fmm", "coarse_to_fine", "edt")


@dataclass(frozen=True)
class FieldConfig:
    """How the distance field ``T`` is computed from the contour.

    Attributes
    ----------
    backend : str
        ``"coarse_to_fine"`` (the paper's: fine FMM near the contour, coarse far away),
        ``"fmm"`` (FMM over the whole grid) or ``"edt"`` (exact Euclidean distance
        transform of the binary silhouette, no sub-pixel contour).
    band_px : float
        Half-width of the band around the contour where ``"coarse_to_fine"`` keeps the
        full-resolution FMM values unchanged, px.
    blend_px : float
        Width of the ring beyond the band over which the fine values fade linearly into
        the coarse ones (so ``T`` and its gradient stay continuous), px. The fine march
        stops at ``band_px + blend_px``.
    coarse_factor : int
        Down-sampling factor of the coarse grid (1 coarse cell = ``coarse_factor`` px).
    fmm_order : int
        Order (1 or 2) of the FMM stencil, for the fine and the full grids.
    """

    backend: str = "coarse_to_fine"
    band_px: float = 5.0
    blend_px: float = 2.0
    coarse_factor: int = 4
    fmm_order: int = 2

    def __post_init__(self) -> None:
        def bad(field: str, value: object, expected: str) -> InputError:
            return InputError("FieldConfig", field, f"got {value!r}", expected)

        if self.backend not in BACKENDS:
            raise bad("backend", self.backend, " or ".join(repr(b) for b in BACKENDS))
        if not self.band_px >= 1.0:
            raise bad("band_px", self.band_px, ">= 1 px")
        if not self.blend_px >= 1.0:
            raise bad("blend_px", self.blend_px, ">= 1 px")
        if not (isinstance(self.coarse_factor, int) and 2 <= self.coarse_factor <= 16):
            raise bad("coarse_factor", self.coarse_factor, "an integer in [2, 16]")
        if self.fmm_order not in (1, 2):
            raise bad("fmm_order", self.fmm_order, "1 or 2")
        # The coarse march starts from the fine level |T| = reach - (f - 1) sqrt 2, which
        # must lie beyond the contour (see coarse_to_fine.py).
        least = (self.coarse_factor - 1) * math.sqrt(2.0) + 0.5
        if self.fine_reach_px <= least:
            raise bad("band_px + blend_px", self.fine_reach_px,
                      f"> {least:.2f} px for coarse_factor {self.coarse_factor}")

    @property
    def fine_reach_px(self) -> float:
        """Distance from the contour up to which fine values are computed, px."""
        return self.band_px + self.blend_px
