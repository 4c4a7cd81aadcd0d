"""Build a design in code: six tube legs (nitinol-like) on a smaller pattern, spherical
platform joints and clamped bases; solve IK and render it.

    python examples/custom_design.py [OUT.png]
"""

import sys

import numpy as np

import pcm
from pcm.app import plot

out = sys.argv[1] if len(sys.argv) > 1 else "custom_design.png"
tube = pcm.Rod(diameter=2.0e-3, inner_diameter=1.6e-3, youngs_modulus=60e9,
               poisson_ratio=0.33)
legs = []
for k in range(3):  # three pairs, as in the prototype, 50 mm radius
    for s in (-1, 1):
        a = np.radians(120 * k + 10 * s)
        b = np.radians(120 * k + 50 * s)
        legs.append(pcm.Leg(base=0.05 * np.array([np.cos(a), np.sin(a), 0.0]),
                            platform=0.05 * np.array([np.cos(b), np.sin(b), 0.0]),
                            rod=tube, base_joint="clamped", platform_joint="spherical"))
robot = pcm.Design(name="tube legs", legs=tuple(legs))
print(f"EI of a leg: {tube.EI:.3e} N m^2, EA: {tube.EA:.3e} N")
ik = robot.inverse([0.0, 0.0, 0.25], np.radians([0.0, 5.0, 0.0])).check()
print(ik.message)
print("lengths (mm):", np.round(ik.lengths * 1e3, 3))
plot.save(plot.figure_robot(ik, "tube legs, 5 deg tilt", color_by="axial"), out)
print("figure:", out)
