"""Outputs of the kernels on a few fixed cases, for the regression check of a refactor
of the kernels (issue 31 item 5: one rod right-hand side, one Broyden update, one name
for the leg flags) that must not change the numbers.

``python tests/kernel_reference.py`` (with ``PYTHONPATH`` at a tree's ``src``) writes
tests/data/kernels_1380cc2.json. That file was written by this script with PYTHONPATH at
a checkout of commit 1380cc2 (its compiled module current), before the refactor: the
kernels' outputs then, not a truth of physics. Do not regenerate it from later code. tests/test_kernel_reference.py reruns :func:`cases` on the current code and
compares. Each case goes through the public API only:

    fk          cold forward kinematics of the prototype under a platform load (newton)
    ik          cold inverse kinematics of the prototype at a tilted pose (newton)
    fk_spherical  forward kinematics of examples/designs/spherical.toml (clamped bases,
                spherical tips: another unknown layout)
    fk_precurved  forward kinematics of examples/designs/precurved.toml (u* != 0)
    modes       the prototype's four lowest natural frequencies (modes.py's rod)
    shape       the rod states along one leg of the fk solution (rod.integrate)
    track       five tracked FK solves along a length path (track_step: predictor and
                Broyden iterations)
    map         a serial sweep of six IK poses with verdicts (solve_chain: tangent
                steps, Broyden iterations, follow, polish)
    follow      a forward solve warm-started across a large load change (follow)
    dynamics    a few time steps of a clamped cantilever with a tip mass, Kelvin-Voigt
                damping and a load pulse (step_solve: finite-difference Jacobian and
                Broyden updates; the dynamics rod's right-hand side, with drag)
    dynamics_prototype  four time steps of the prototype with a 0.1 kg platform under a
                ramped load (torsion-free bases: the spin unknowns)

All values SI (m, rad, N, N m), base frame.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import sys
from pathlib import Path

import numpy as np

FIXTURE = Path(__file__).resolve().parent / "data" / "kernels_1380cc2.json"
REFERENCE_COMMIT = "1380cc2"


class _Serial(cf.Executor):
    """Runs each task at once in this process."""

    def submit(self, fn, *args, **kwargs):
        f = cf.Future()
        f.set_result(fn(*args, **kwargs))
        return f


def _solution(s) -> dict:
    return {"lengths": s.lengths, "position": s.position, "rotvec": s.rotvec,
            "x": s._x, "iterations": s.iterations, "residual": s.residual,
            "jacobian_evaluations": s.jacobian_evaluations}


def _one_leg():
    from pcm.model.design import Design, Leg
    from pcm.model.rod import Rod
    rod = Rod(diameter=1e-3, youngs_modulus=200e9, poisson_ratio=0.3, density=8000.0,
              viscosity=0.05, drag_coefficient=1.2)
    leg = Leg(base=np.zeros(3), platform=np.zeros(3), rod=rod, base_joint="clamped",
              platform_joint="clamped")
    return Design(name="one leg", legs=(leg,), platform_mass=0.02,
                  platform_inertia=np.diag([2e-6, 2e-6, 4e-6]))


def cases() -> dict:
    """Every case's outputs: {case: {name: value}} (arrays as nested lists)."""
    import pcm
    from pcm.solver import dynamics
    from pcm.solver.tracking import Tracker

    d = pcm.load_design()
    examples = Path(__file__).resolve().parents[1] / "examples" / "designs"
    out = {}
    L0 = np.array([0.406, 0.41, 0.40, 0.402, 0.415, 0.408])
    fk = d.forward(L0, force=[0.3, -0.2, -1.0], moment=[0.01, 0.0, 0.02])
    out["fk"] = _solution(fk)
    out["fk"]["platform_eigenvalues"] = fk.stability.platform_eigenvalues
    out["ik"] = _solution(d.inverse([0.01, -0.02, 0.41], [0.05, -0.03, 0.1]))
    sph = pcm.load_design(examples / "spherical.toml")
    out["fk_spherical"] = _solution(sph.forward(
        np.asarray(sph.nominal_lengths) * [1.0, 1.01, 0.99, 1.0, 1.02, 0.98],
        force=[0.1, 0.2, -0.5]))
    pre = pcm.load_design(examples / "precurved.toml")
    out["fk_precurved"] = _solution(pre.forward(pre.nominal_lengths, force=[0.0, 0.1, -0.3]))
    from pcm.solver.modes import modes
    md = modes(d.forward(np.full(6, 0.406)).check(), count=4)
    out["modes"] = {k: np.asarray(getattr(md, k)) for k in ("frequencies_Hz", "residuals")}
    rs = fk.rod_states()[1]
    out["shape"] = {k: np.asarray(v) for k, v in rs.items()
                    if np.asarray(v).dtype.kind == "f"}
    tr = Tracker(d.forward(np.full(6, 0.406)).check())
    track = []
    for i in range(1, 6):
        p, R = tr.forward(np.full(6, 0.406) + 0.0014 * i * np.array([1, -1, 0.5, 0, 1, -0.5]))
        track.append(np.r_[p, R.ravel()])
    out["track"] = {"poses": np.array(track), "jacobians": tr.jacobian_evaluations}
    poses = np.array([[0.0, 0.0, 0.40, 0, 0, 0], [0.002, 0.0, 0.40, 0, 0, 0.01],
                      [0.004, 0.001, 0.401, 0.01, 0, 0.02], [0.006, 0.002, 0.402, 0.02, 0, 0.03],
                      [0.03, -0.02, 0.43, 0.05, -0.05, 0.2], [0.031, -0.02, 0.43, 0.05, -0.05, 0.21]])
    sw = pcm.sweep(d, poses=poses, executor=_Serial(), chunk_size=6)
    out["map"] = {"lengths": sw.lengths, "tensions": sw.tensions, "residual": sw.residual,
                  "iterations": sw.iterations, "converged": sw.converged.astype(float),
                  "stable": sw.stable.astype(float), "clearance": sw.clearance}
    base = d.forward(np.full(6, 0.406)).check()
    fo = d.forward(np.full(6, 0.406), force=[1.5, 0.0, -4.0], guess=base)
    out["follow"] = _solution(fo)
    out["follow"]["strategy"] = fo.strategy
    leg = _one_leg()
    load = lambda t: np.array([0.05, 0.02, 0, 0, 0, 0.001]) * np.sin(np.pi * t / 0.02) ** 2 \
        if t < 0.02 else np.zeros(6)
    sim = dynamics.simulate(leg, [0.25], 1 / 400, 0.03, load=load, alpha=-0.2, steps=16)
    out["dynamics"] = {"position": sim.position, "rotvec": sim.rotvec,
                       "velocity": sim.velocity, "tensions": sim.tensions,
                       "energy": sim.energy, "iterations": sim.iterations,
                       "jacobians": sim.jacobian_evaluations}
    import dataclasses
    heavy = dataclasses.replace(d, platform_mass=0.1,
                                platform_inertia=np.diag([1e-4, 1e-4, 2e-4]))
    sim = dynamics.simulate(heavy, np.full(6, 0.406), 1 / 200, 0.02,
                            load=lambda t: np.array([0.2, 0.0, -0.3, 0.0, 0.0, 0.01]) * min(t / 0.01, 1.0),
                            alpha=-0.2, steps=12)
    out["dynamics_prototype"] = {"position": sim.position, "rotvec": sim.rotvec,
                                 "tensions": sim.tensions, "energy": sim.energy,
                                 "iterations": sim.iterations,
                                 "jacobians": sim.jacobian_evaluations}
    return {c: {k: _plain(v) for k, v in vals.items()} for c, vals in out.items()}


def _plain(v):
    if isinstance(v, str):
        return v
    a = np.asarray(v, dtype=float)
    return a.tolist() if a.ndim else float(a)


if __name__ == "__main__":
    data = {"commit": sys.argv[1] if len(sys.argv) > 1 else REFERENCE_COMMIT,
            "cases": cases()}
    FIXTURE.parent.mkdir(exist_ok=True)
    FIXTURE.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {FIXTURE}")
