"""Inverse then forward kinematics of the paper's prototype (SI units in the API).

    python examples/fk_ik.py
"""

import numpy as np

import pcm

robot = pcm.load_design()  # the built-in prototype
pose_p = np.array([0.010, -0.005, 0.410])  # m
pose_r = np.radians([5.0, -3.0, 10.0])  # rotation vector, rad
ik = robot.inverse(pose_p, pose_r).check()
print("IK:", ik.message)
for i, (L, T) in enumerate(zip(ik.lengths, ik.tensions), start=1):
    print(f"  leg {i}: length {L * 1e3:9.4f} mm, tension {T:+8.4f} N")

fk = robot.forward(ik.lengths).check()
print("FK:", fk.message)
print("  position (mm):", np.round(fk.position * 1e3, 6))
print("  rotation (deg):", np.round(np.degrees(fk.rotvec), 6))
assert np.abs(fk.position - pose_p).max() < 1e-9

# with a load on the platform: 2 N down, and a warm start from the unloaded solution
loaded = robot.forward(ik.lengths, force=[0, 0, -2.0], guess=fk).check()
print("2 N down moves the platform by (mm):",
      np.round((loaded.position - fk.position) * 1e3, 3))
