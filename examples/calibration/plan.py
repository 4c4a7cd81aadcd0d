"""How many poses does a calibration need? Simulate the bench (examples/calibration/
true.toml: the prototype with E 5% low and base hole 3 1 mm off, leg length offsets up to
2 mm) with 0.1 mm and 0.1 deg noise, fit the nominal prototype, and print the largest
standard error of each fitted key against the number of poses.

    python examples/calibration/plan.py            (about 15 s)
"""

from pathlib import Path

import numpy as np

import pcm
from pcm.analysis.calibration import calibrate, simulate_measurements

HERE = Path(__file__).resolve().parent
OFFSETS_M = np.array([1.5, -2.0, 0.7, 2.0, -1.2, 0.3]) * 1e-3
FIT = ["youngs_modulus", "length_offsets", "base_points"]

nominal, true = pcm.load_design(), pcm.load_design(HERE / "true.toml")
print("poses  E (GPa)  offsets (mm)  base holes (mm)  position RMS after (mm)")
for poses in (20, 40, 60):
    m = simulate_measurements(true, poses, length_offsets=OFFSETS_M, noise_mm=0.1,
                              noise_deg=0.1, seed=1)
    r = calibrate(nominal, m, FIT)
    worst = {k: max(e for nm, e in zip(r.names, r.std_errors) if nm.split("[")[0] == k)
             for k in FIT}
    print(f"{poses:5d}  {worst['youngs_modulus']:7.2f}  {worst['length_offsets']:12.3f}  "
          f"{worst['base_points']:15.3f}  {r.residuals['after']['rms_mm']:.3f}"
          + ("" if not r.unidentifiable else "  not identifiable: " + "; ".join(r.unidentifiable)))
