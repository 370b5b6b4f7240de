"""Time the distance-field backends and compare them with the full-grid FMM.

Run from the repository root, single-threaded::

    python -m benchmarks.field_backends [--repeats 7] [--shape person|disc]

For each image size it builds a silhouette (a stick-figure person, scaled with the image,
or a disc), makes its sub-pixel ``phi`` once, and times ``compute_distance_field`` (march,
combination and gradients) per backend. It prints the median milliseconds, the speed-up
over the full grid, and the largest and mean ``|T - T_fmm|`` inside the coarse-to-fine
band (pixels within ``band_px`` of the contour) and over the whole image.
"""

from __future__ import annotations

import os

# Single-threaded numerics: these must be set before numpy is imported.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from tracker_core.contour import phi_from_mask  # noqa: E402
from tracker_core.field import (  # noqa: E402
    BACKENDS,
    FieldConfig,
    compute_distance_field,
    field_difference_in_band,
)

SIZES = ((320, 240), (640, 480), (1280, 960))


def person_mask(width: int, height: int) -> np.ndarray:
    """Head, torso, two arms and two legs, about a third of the image height wide."""
    s = height / 480
    m = np.zeros((height, width), np.uint8)
    cx = width // 2
    pt = lambda u, v: (int(cx + u * s), int(v * s))  # noqa: E731
    cv2.circle(m, pt(0, 80), int(28 * s), 1, -1)
    cv2.rectangle(m, pt(-45, 110), pt(45, 260), 1, -1)
    cv2.line(m, pt(-45, 120), pt(-150, 200), 1, max(3, int(12 * s)))
    cv2.line(m, pt(45, 120), pt(110, 40), 1, max(3, int(14 * s)))
    cv2.line(m, pt(-25, 255), pt(-70, 460), 1, max(3, int(26 * s)))
    cv2.line(m, pt(25, 255), pt(50, 460), 1, max(3, int(26 * s)))
    return m.astype(bool)


def disc_mask(width: int, height: int) -> np.ndarray:
    vv, uu = np.mgrid[:height, :width]
    return np.hypot(uu - width / 2 - 0.3, vv - height / 2 - 0.7) < 0.3 * height


def median_ms(phi: np.ndarray, config: FieldConfig, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        compute_distance_field(phi, config)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per backend (median)")
    parser.add_argument("--shape", choices=("person", "disc"), default="person")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    make_mask = person_mask if args.shape == "person" else disc_mask
    default = FieldConfig()
    print(f"silhouette: {args.shape}; band_px {default.band_px}, blend_px {default.blend_px}, "
          f"coarse_factor {default.coarse_factor}, fmm_order {default.fmm_order}; "
          f"cv2 threads {cv2.getNumThreads()}")
    header = (f"{'size':>10} {'backend':>15} {'median ms':>10} {'speed-up':>9} "
              f"{'band max':>9} {'band mean':>10} {'all max':>8} {'all mean':>9}")
    print(header)
    print("-" * len(header))
    for width, height in SIZES:
        phi = phi_from_mask(make_mask(width, height), smooth_px=1.0)
        fields = {b: compute_distance_field(phi, FieldConfig(backend=b)) for b in BACKENDS}
        band = fields["coarse_to_fine"].band_mask
        ms = {b: median_ms(phi, FieldConfig(backend=b), args.repeats) for b in BACKENDS}
        for b in ("fmm", "coarse_to_fine", "edt"):
            if b == "fmm":
                diffs = "".join(f"{'-':>{n}}" for n in (10, 11, 9, 10))
            else:
                bmax, bmean = field_difference_in_band(fields[b], fields["fmm"], band=band)
                amax, amean = field_difference_in_band(fields[b], fields["fmm"],
                                                       band=np.ones_like(band))
                diffs = f"{bmax:>10.3f} {bmean:>10.3f} {amax:>8.3f} {amean:>9.3f}"
            print(f"{width:>5}x{height:<4} {b:>15} {ms[b]:>10.2f} {ms['fmm'] / ms[b]:>8.1f}x{diffs}")


if __name__ == "__main__":
    main()
