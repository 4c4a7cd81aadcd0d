"""Several equilibria of one actuation and load.

Rods coupled through a platform can balance the same leg lengths and load in more than
one shape (an arch pressed between its limit points: up, flat-ish and inverted). Newton
finds the one its start leads to, so :func:`equilibria` starts it from many platform
poses: the default cold starts, then the platform displaced along each coordinate the
guide leaves free, by several fractions of the mean leg length (translations) or angles
(rotations), with the legs bent as linear beams to reach each displaced pose. Distinct
converged solutions are kept (two are the same when their poses and rod shapes agree to
``same_mm`` mm), each with its verdicts (stability: :mod:`pcm.solver.verdicts`) and
total potential energy, sorted by energy.

This is a search, not a proof: equilibria that no start leads to are missed. Continuation
(:mod:`pcm.analysis.continuation`) is the complement: along a traced path every crossing
of the load is an equilibrium.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import so3
from ..model.design import Design
from ..solver.results import ConvergenceError, Solution
from ..solver.statics import beam_state, forward
from .energy import strain_energy
from ..solver.verdicts import StabilityReport

__all__ = ["Equilibrium", "equilibria", "equilibria_text", "potential_energy"]

#: Displacements of the platform tried along each free coordinate: translations as
#: fractions of the mean leg length, rotations in degrees (both signs).
SHIFTS = (0.02, 0.06, 0.15, 0.3)
TURNS_DEG = (5.0, 15.0, 40.0)


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """solution: a converged FK Solution; report: its stability; energy: its total
    potential energy (J, see :func:`potential_energy`)."""

    solution: Solution
    report: StabilityReport
    energy: float

    def to_dict(self) -> dict:
        """The solution's :meth:`~pcm.solver.results.Solution.to_dict` and potential_energy_J."""
        return dict(self.solution.to_dict(), potential_energy_J=float(self.energy))


def equilibria_text(eqs: list[Equilibrium], name: str = "") -> str:
    """A list of equilibria for people: one line each (stable, energy J, pose mm and
    degrees, flags), lowest energy first."""
    lines = [f"{name}: {len(eqs)} equilibria found (lowest potential energy first)",
             "   #  stable  energy (J)   position (mm)                    rotation (deg)"
             "                   flags"]
    for i, e in enumerate(eqs):
        r = e.to_dict()
        lines.append(f"  {i + 1:2d}  {str(r['stable']):>6}  {r['potential_energy_J']:10.5g}   "
                     f"{np.round(r['position_mm'], 3).tolist()!s:32} "
                     f"{np.round(r['rotation_deg'], 3).tolist()!s:24} "
                     f"{', '.join(r['flags']) or '-'}")
    return "\n".join(lines)


def potential_energy(sol: Solution) -> float:
    """Total potential energy (J) of a solution under dead loads: the rods' strain energy
    minus the work of the platform force and moment and of the platform weight from the
    base frame's origin (rod self weight is not included)."""
    d = sol.design
    com = sol.position + sol.R @ d.platform_com
    work = sol.force @ sol.position + d.platform_mass * d.gravity @ com
    work += sol.moment @ so3.log(sol.R)  # exact for a fixed rotation axis
    return strain_energy(sol) - float(work)


def _starts(design: Design, base: Solution):
    """Starts (States, not equilibria): the platform moved along each free coordinate,
    legs bent as linear beams to reach it."""
    free = np.flatnonzero(~design.held_mask)
    lm = float(np.mean(base.lengths))
    pose0 = np.concatenate([base.position, base.rotvec])
    for c in free:
        amounts = [lm * f for f in SHIFTS] if c < 3 else np.radians(TURNS_DEG)
        for a in amounts:
            for sign in (1.0, -1.0):
                pose = pose0.copy()
                pose[c] += sign * a
                yield beam_state(design, base.lengths, pose[:3], pose[3:], force=base.force,
                                 moment=base.moment, steps=base.steps, scheme=base.scheme)


def _distance_mm(a: Solution, b: Solution) -> float:
    """Largest difference (mm) of the rod centrelines of two solutions."""
    return max(float(np.abs(x["p"] - y["p"]).max()) for x, y in
               zip(a.rod_states(), b.rod_states())) * 1e3


def equilibria(design: Design, lengths, *, force=None, moment=None, same_mm: float = 1e-4,
               steps: int | None = None) -> list[Equilibrium]:
    """Distinct equilibria of leg lengths (m) under a platform force (N) and moment
    (N m) at the platform origin (base frame), found from many starts (module doc);
    sorted by potential energy. Each solution carries its verdicts; ``on_branch`` tells
    the one connected to the reference configuration. Raises ConvergenceError if not
    even the default start converges."""
    found: list[Solution] = []

    def keep(s: Solution):
        if s.converged and all(_distance_mm(s, o) > same_mm for o in found):
            found.append(s)

    first = forward(design, lengths, force=force, moment=moment, steps=steps)
    keep(first)
    keep(forward(design, lengths, force=force, moment=moment, start="straight", steps=steps))
    if not found:
        raise ConvergenceError(first, f"equilibria: no start converged; {first.message}")
    for g in _starts(design, found[0]):
        keep(forward(design, lengths, force=force, moment=moment, guess=g, steps=steps,
                     fallback=False))
    out = []
    for s in found:
        assert s.stability is not None  # converged, and solved with its verdicts
        out.append(Equilibrium(s, s.stability, potential_energy(s)))
    return sorted(out, key=lambda e: e.energy)
