"""Real-time style tracking: follow a circle with the platform (warm-started IK with
pcm.Tracker) and report the solve rate.

    python examples/trajectory.py
"""

import time

import numpy as np

import pcm

robot = pcm.load_design()
t = np.linspace(0, 2 * np.pi, 361)
path = np.c_[0.02 * np.cos(t), 0.02 * np.sin(t), 0.40 + 0.0 * t]
tracker = pcm.Tracker(robot.inverse(path[0]).check())
start = time.perf_counter()
lengths = np.array([tracker.inverse(p) for p in path])
dt = time.perf_counter() - start
print(f"{len(path)} poses in {dt * 1e3:.1f} ms ({len(path) / dt:,.0f} solves/s)")
print("leg 1 length range (mm):", np.round([lengths[:, 0].min() * 1e3,
                                            lengths[:, 0].max() * 1e3], 3))
ref = robot.inverse(path[90]).check()
assert np.abs(lengths[90] - ref.lengths).max() < 1e-9
