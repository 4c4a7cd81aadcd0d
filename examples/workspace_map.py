"""A workspace slice (paper Fig. 5): leg lengths and tensions over x-y at z = 400 mm.

    python examples/workspace_map.py [OUT.png]
"""

import sys

import pcm
from pcm.app import plot
from pcm.analysis.workspace import workspace_slice

out = sys.argv[1] if len(sys.argv) > 1 else "workspace_x_y.png"
robot = pcm.load_design()
ws = workspace_slice(robot, ("x", "y"), (-0.05, 0.05), (-0.05, 0.05), grid=7)
print(f"{ws.converged.sum()} of {ws.converged.size} points converged")
print(f"leg lengths {ws.lengths_mm.min():.2f}..{ws.lengths_mm.max():.2f} mm, "
      f"tensions {ws.tensions_N.min():.2f}..{ws.tensions_N.max():.2f} N")
plot.save(plot.figure_workspace(ws), out)
print("figure:", out)
