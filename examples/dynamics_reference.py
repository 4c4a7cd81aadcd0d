"""The reference dynamics scenario (Till, Aloi and Rucker, IJRR 2019; the C++ example
ContinuumRobotExamples/02_Dynamics/02_CSG_Dynamics), simulated with pcm.

The prototype's pattern with 2 mm steel legs clamped at both ends, a 92.1 g platform,
gravity, no material damping (examples/dynamics/till_dynamics.toml). dt = 1/120 s: the
inverse-kinematics target moves from (0, 0, 500) mm to (-200, 0, 500) mm over 300 steps
(2.5 s), then the lengths are held for 300 more. Plots the platform's x and z against
time.

    python examples/dynamics_reference.py [out.png]
"""

import sys
import time
from pathlib import Path

from matplotlib.figure import Figure

from pcm.solver import dynamics
from pcm import load_design
from pcm.analysis.motion import lengths_for_poses

robot = load_design(Path(__file__).resolve().parent / "dynamics" / "till_dynamics.toml")
dt = 1 / 120
target = dynamics.Table([0.0, 2.5, 5.0], [[0, 0, 0.5, 0, 0, 0], [-0.2, 0, 0.5, 0, 0, 0],
                                          [-0.2, 0, 0.5, 0, 0, 0]])   # m, rad
lengths = lengths_for_poses(robot, target, dt)      # static IK of the target, every step
t0 = time.perf_counter()
sim = dynamics.simulate(robot, lengths, dt)
wall = time.perf_counter() - t0
print(sim.text())
print(f"{sim.realtime:g} s simulated in {wall:.2f} s of wall time "
      f"(real-time factor {sim.realtime / wall:.1f}, including the start)")

fig = Figure(figsize=(7, 5))
ax1, ax2 = fig.subplots(2, 1, sharex=True)
ax1.plot(sim.times, sim.position[:, 0] * 1e3)
ax1.set_ylabel("platform x (mm)")
ax2.plot(sim.times, sim.position[:, 2] * 1e3)
ax2.set_ylabel("platform z (mm)")
ax2.set_xlabel("time (s)")
for ax in (ax1, ax2):
    ax.axvline(2.5, color="grey", ls=":")
    ax.grid(alpha=0.3)
ax1.set_title("Till et al.'s scenario: target moved 200 mm in 2.5 s, then held")
out = sys.argv[1] if len(sys.argv) > 1 else "dynamics_reference.png"
fig.savefig(out, dpi=120, bbox_inches="tight")
print(f"figure: {out}")
