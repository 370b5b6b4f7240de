"""Milliseconds per fit_iteration: 2 cameras x 1 person at 640 x 480 (not a test).

Run from the repository root::

    OPENBLAS_NUM_THREADS=1 python benchmarks/fit_iteration.py

Prints wall and CPU time (median of 100 iterations) per update method without the backward
term, and for the default (Levenberg-Marquardt with the backward term,
``FitConfig.backward_weight``). Wall time on a busy
machine is unreliable; multi-threaded BLAS only adds contention at these sizes, hence the
single-thread setting.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
# The fitting tests' scene helpers (ring cameras, a rendered body silhouette) and the repo root.
sys.path[:0] = [str(REPO / "tests" / "tracker_core" / "fitting"), str(REPO)]
from conftest import SK, STAND, body_model, observe, ring  # noqa: E402

from tracker_core.fitting import FitConfig, fit_iteration  # noqa: E402


def main() -> None:
    body = body_model()
    truth = STAND.with_angles(SK, r_shoulder_pitch=0.8, r_elbow_flexion=0.7, l_shoulder_roll=0.3,
                              r_knee_flexion=0.5, r_hip_pitch=0.4)
    obs = observe(ring(2, radius=3.5, focal_px=800.0, size=(640, 480)), [truth])
    start = (truth.with_angle(SK, "r_elbow_flexion", 1.0),)
    configs = {u: FitConfig(update=u, backward_weight=0.0)
               for u in ("paper", "gauss_newton", "levenberg_marquardt")}
    configs["levenberg_marquardt + backward (default)"] = FitConfig()
    for update, cfg in configs.items():
        for _ in range(5):
            rec = fit_iteration(SK, (body,), obs, start, cfg)
        wall, cpu = [], []
        for _ in range(100):
            t, c = time.perf_counter(), time.process_time()
            fit_iteration(SK, (body,), obs, start, cfg)
            wall.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        w, c = 1e3 * np.array(wall), 1e3 * np.array(cpu)
        print(f"{update:40s} wall {np.median(w):6.2f} ms (min {w.min():.2f})  "
              f"cpu {np.median(c):6.2f} ms  contour points per camera {rec.points_per_camera.tolist()}")


if __name__ == "__main__":
    main()
