"""An independent check of a solution's admissibility, for the tests: its own distance
computation on densely sampled centrelines (numpy only; nothing from pcm.solver.verdicts or the
kernels' distance code).

A rod must stay on the platform side of the plane through its hole normal to the hole
axis, and on the base side of the plane through its attachment point normal to the
attachment axis (each beyond a tolerance of PLATE_TOL rod radii), and two rods must be
farther apart than the sum of their radii. Distances come from points sampled every h
along each centreline: any point of a curve is within h / 2 of a sample, so the true
distance of two rods is at least the sampled one minus (h_i + h_j) / 2.
"""

from __future__ import annotations

import numpy as np

from pcm.model import so3

PLATE_TOL = 0.1  # rod radii, as the library states its tolerance
SAMPLES = 400  # per rod


def admissible_by_sampling(sol) -> tuple[bool, dict]:
    """(admissible, details) of a converged solution: details has ``lower_gap_m`` (a
    lower bound of the smallest rod-rod surface gap), ``sampled_gap_m`` (the sampled
    one, an upper bound), ``base_depth_m`` and ``platform_depth_m`` (largest excursions
    beyond a plate, m)."""
    d = sol.design
    shapes = sol.rod_states(steps=SAMPLES)
    radii = np.array([leg.rod.diameter / 2 for leg in d.legs])
    base_depth = plat_depth = 0.0
    ok = True
    for leg, st, r in zip(d.legs, shapes, radii):
        p = st["p"]
        axis = so3.exp(leg.base_rotation)[:, 2]
        depth = max(0.0, -float(((p - leg.base) @ axis).min()))
        tip = sol.position + sol.R @ leg.platform
        t = sol.R @ so3.exp(leg.platform_rotation)[:, 2]
        above = max(0.0, float(((p - tip) @ t).max()))
        base_depth, plat_depth = max(base_depth, depth), max(plat_depth, above)
        ok &= depth <= PLATE_TOL * r and above <= PLATE_TOL * r
    lower = sampled = np.inf
    for i in range(d.n_legs):
        for j in range(i + 1, d.n_legs):
            a, b = shapes[i]["p"], shapes[j]["p"]
            dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min()
            h = (sol.lengths[i] + sol.lengths[j]) / SAMPLES / 2
            gap = dist - radii[i] - radii[j]
            sampled = min(sampled, gap)
            lower = min(lower, gap - h)
    ok &= lower >= 0.0
    return bool(ok), {"lower_gap_m": lower, "sampled_gap_m": sampled,
                      "base_depth_m": base_depth, "platform_depth_m": plat_depth}
