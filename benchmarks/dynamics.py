"""Dynamics benchmark: the reference scenario of Till, Aloi and Rucker (IJRR 2019) and
of the C++ example 02_Dynamics/02_CSG_Dynamics, simulated faster than real time.

examples/dynamics/till_dynamics.toml: the prototype's pattern with 2 mm steel legs
clamped at both ends, a 92.1 g platform, gravity, no material damping. dt = 1/120 s;
the inverse-kinematics target moves from (0, 0, 500) mm to (-200, 0, 500) mm over 300
steps (2.5 s), then the lengths are held for 300 more (pcm.analysis.motion.lengths_for_poses,
not timed). Reports the real-time factor (simulated seconds per wall second, one core,
median over --runs runs after a warm-up) and checks its own spatial accuracy: the
platform's path against the same simulation on a grid 4x finer, largest difference
over all frames, must be below 0.1 mm (a convergence study in space: the differences at
1x and 2x the grid are printed too).

    python benchmarks/dynamics.py [--json] [--runs 5] [--quick] [--steps N] [--alpha A]
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import pcm
from pcm.solver import dynamics
from pcm.analysis.motion import lengths_for_poses

from _common import parse, parser, report, spread, spread_text

DESIGN = Path(__file__).resolve().parents[1] / "examples" / "dynamics" / "till_dynamics.toml"


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=None,
                   help="RK4 steps per rod (default: dynamics.grid_steps)")
    p.add_argument("--alpha", type=float, default=dynamics.DEFAULT_ALPHA)
    args = parse(p)
    d = pcm.load_design(DESIGN)
    dt = 1.0 / 120.0
    move = dynamics.Table([0.0, 2.5, 5.0], [[0, 0, 0.5, 0, 0, 0], [-0.2, 0, 0.5, 0, 0, 0],
                                            [-0.2, 0, 0.5, 0, 0, 0]])
    duration = 0.5 if args.quick else 5.0
    lengths = lengths_for_poses(d, move, dt, duration)
    steps = args.steps or dynamics.grid_steps(d, lengths(0.0), dt, args.alpha)
    run = lambda n, T=duration: dynamics.simulate(d, lengths, dt, T, alpha=args.alpha,
                                                 steps=n)
    run(steps, 5 * dt)  # warm-up: load the compiled kernels
    rates = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        sim = run(steps)
        rates.append(sim.realtime / (time.perf_counter() - t0))
    fine = run(4 * steps)
    half = run(2 * steps)
    ok = sim.completed and fine.completed and half.completed
    err = float(np.abs(sim.position - fine.position).max() * 1e3) if ok else float("nan")
    err2 = float(np.abs(half.position - fine.position).max() * 1e3) if ok else float("nan")
    rtf = spread(rates)["median"]
    frames = len(sim.times) - 1
    lines = [f"dynamics reference scenario, {frames} steps of 1/120 s, {steps} RK4 steps "
             f"per rod, alpha {args.alpha:g}",
             f"real-time factor: {spread_text(rates, ',.1f')}",
             f"Newton iterations per step {sim.iterations[1:].mean():.2f}, Jacobians per "
             f"step {sim.jacobian_evaluations / frames:.3f}",
             f"platform at t = {sim.times[-1]:.2f} s: {np.round(sim.position[-1] * 1e3, 3)} "
             f"mm",
             f"spatial convergence (largest platform difference against {4 * steps} steps): "
             f"{steps} steps {err:.2e} mm, {2 * steps} steps {err2:.2e} mm (limit 0.1)"]
    report(args, {"realtime_factor": rtf, "realtime_factor_spread": spread(rates),
                  "realtime_factor_runs": rates, "platform_error_mm": err,
                  "platform_error_2x_mm": err2, "steps": steps, "dt_s": dt,
                  "alpha": args.alpha, "frames": frames,
                  "newton_iterations_per_step": float(sim.iterations[1:].mean()),
                  "jacobians_per_step": sim.jacobian_evaluations / frames,
                  "final_position_mm": (sim.position[-1] * 1e3).tolist()},
           lines, bool(ok and err < 0.1))


if __name__ == "__main__":
    main()
