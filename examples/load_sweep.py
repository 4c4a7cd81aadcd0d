"""A quasistatic load sweep (paper Fig. 7 style): push the platform of Table I
configuration 4 down through its centroid in steps, each solve warm-started from the
last, and plot the centroid's displacement. (Here a step is marked only by convergence;
``pcm load`` and ``pcm.analysis.loading.load_sweep`` also test each step's stability.)

    python examples/load_sweep.py [OUT.png]
"""

import sys

import numpy as np

import pcm
from pcm.app import plot
from pcm.app.paper import TABLE_I_LENGTHS_MM

out = sys.argv[1] if len(sys.argv) > 1 else "load_sweep.png"
robot = pcm.load_design()
L = TABLE_I_LENGTHS_MM[3] * 1e-3
loads = np.linspace(0.0, 6.0, 25)  # N, downward
prev = robot.forward(L).check()
p0 = prev.position.copy()
disp = np.full((loads.size, 3), np.nan)
ok = np.zeros(loads.size, dtype=bool)
for k, f in enumerate(loads):
    s = robot.forward(L, force=[0.0, 0.0, -f], guess=prev)
    ok[k] = s.converged
    if s.converged:
        disp[k] = (s.position - p0) * 1e3
        prev = s
    print(f"{f:5.2f} N: {'converged' if s.converged else 'NOT converged'}, "
          f"displacement (mm) {np.round(disp[k], 3)}")
plot.save(plot.figure_load_sweep(loads, disp, ok, title="Table I #4, downward load"), out)
print("figure:", out)
