"""Elastic stability of an equilibrium (Till and Rucker, IEEE T-RO 33(3), 2017).

The test itself (no conjugate point in any leg with its ends held, and a positive
definite platform stiffness by eigenvalues) runs when a Solution is made, in the solver
layer (:mod:`pcm.solver.verdicts`); this module gives its reports, the platform's stiffness
modes and the buckling mode at a critical load. Load sweeps, critical loads and
continuation build on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import so3
from ..solver import statics
from ..solver.results import Drawing, Solution, State
from ..solver.statics import forward
from ..solver.verdicts import StabilityReport, platform_modes_from_jacobian
from .sensitivity import linearise

__all__ = ["StabilityReport", "stability", "platform_modes", "platform_eigenvalues",
           "conjugate_points", "BucklingMode", "Drawing", "buckling_mode"]


def _assessed(sol: Solution):
    """(stability report, scaled Jacobian) of a converged solution: those computed when
    it was made, or computed now for one made without verdicts."""
    sol.check()
    a = statics.assessment(sol)
    return a.stability, a.jacobian


def platform_modes(sol: Solution) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and unit eigenvectors (6, k; columns, zero in held
    directions) of the symmetric part of S K S, S = diag(l I, I), l the mean leg length
    (a congruence, so their signs are those of K's quadratic form), K the platform
    stiffness in the k directions its guide leaves free (all six without a guide).
    Vectors are [dp / l; dphi (rad)], base frame; each signed so its largest entry is
    positive."""
    _, J = _assessed(sol)
    d = sol.design
    return platform_modes_from_jacobian(J, d.n_legs, d.held_mask, statics.scales(sol),
                                        sol.R)


def platform_eigenvalues(sol: Solution) -> np.ndarray:
    """The eigenvalues of :func:`platform_modes`."""
    return platform_modes(sol)[0]


def conjugate_points(sol: Solution) -> list:
    """Per leg, the arc lengths s (m) in (0, L) where the leg with its ends held is
    critical (conjugate points; see :mod:`pcm.solver.verdicts`)."""
    return [list(c) for c in _assessed(sol)[0].conjugate_points]


@dataclass(frozen=True, eq=False)
class BucklingMode:
    """A buckling mode at a solution near a critical load, as a change of the
    equilibrium unknowns, of one of two kinds (the two conditions of
    :mod:`pcm.solver.verdicts`):

    ``"platform"``: the platform moves along the lowest eigenvector of its stiffness
        (:func:`platform_modes`) and the rods follow, re-equilibrated with their ends
        attached (from the exact Jacobian);
    ``"leg"``: one leg buckles with both ends held: the null vector of its own shooting
        Jacobian (nearly singular at its conjugate point); the platform stays.

    du : the change of the forward kinematics unknowns in the solver's scaled vector
    (:func:`pcm.solver.statics.moved`), per unit amplitude, scaled so that the largest rod or
    platform displacement is 1 m; vector : the same with unit norm. The sign puts the
    largest entry positive. dp (3,) m and dpsi (3,) rad (body frame, R <- R
    exp(hat(dpsi))): the platform's part.
    """

    solution: Solution
    kind: str
    du: np.ndarray
    vector: np.ndarray

    @property
    def dp(self) -> np.ndarray:
        """(3,) platform-origin displacement per unit amplitude (m, base frame)."""
        nx = self.du.size - 6
        return self.du[nx:nx + 3] * statics.scales(self.solution)[0]

    @property
    def dpsi(self) -> np.ndarray:
        """(3,) platform rotation per unit amplitude (rad, body frame)."""
        return self.du[-3:].copy()

    def _moved(self, amplitude: float) -> State:
        """The unknowns moved along the mode (rods re-integrated): not an equilibrium."""
        return statics.moved(self.solution, amplitude * self.du)

    def rod_displacements(self) -> list:
        """Per leg, the linearised centreline displacement (k, 3) per unit amplitude
        (m/m, base frame) at the solution's grid points."""
        eps = 1e-6 * float(np.mean(self.solution.lengths))
        plus, minus = self._moved(eps).rod_states(), self._moved(-eps).rod_states()
        return [(a["p"] - b["p"]) / (2 * eps) for a, b in zip(plus, minus)]

    def displaced(self, amplitude: float) -> Drawing:
        """For drawing (not an equilibrium): the rod centrelines moved by ``amplitude``
        (m of largest displacement) times the linearised mode shape, and the platform by
        amplitude * (dp, dpsi)."""
        s = self.solution
        states = tuple(dict(st, p=st["p"] + amplitude * dp)
                       for st, dp in zip(s.rod_states(), self.rod_displacements()))
        return Drawing.of(s, states, position=s.position + amplitude * self.dp,
                          R=s.R @ so3.exp(amplitude * self.dpsi))


def buckling_mode(sol: Solution, leg: int | None = None) -> BucklingMode:
    """The platform mode of :class:`BucklingMode` at a converged solution, or with ``leg``
    (a leg number from 1) that leg's own mode with its ends held."""
    lin = linearise(sol)
    d = sol.design
    ks = statics.unknown_sizes(d)
    nx = sum(ks)
    u = np.zeros(nx + 6)
    if leg is None:
        vec = platform_modes(sol)[1][:, 0]
        u[nx:nx + 3] = vec[:3]  # dp / l: the scaled position
        u[nx + 3:] = sol.R.T @ vec[3:]
        u[:nx] = np.linalg.solve(lin.J[:nx, :nx], -lin.J[:nx, nx:] @ u[nx:])
        kind = "platform"
    else:
        # The leg's shooting Jacobian A is nearly singular in its buckling direction, but
        # its smallest singular value may be another (the axial one, of a stiff rod in
        # scaled units): take the right singular vector whose singular value fell most
        # from the same equilibrium at 90% of the load.
        off = sum(ks[:leg - 1])
        k = ks[leg - 1]
        blk = np.s_[off:off + k, off:off + k]
        _, sv, Vt = np.linalg.svd(lin.J[blk])
        ref = forward(d, sol.lengths, force=0.9 * sol.force, moment=0.9 * sol.moment,
                      guess=sol, steps=sol.steps, scheme=sol.scheme).check()
        drop = np.linalg.norm(linearise(ref).J[blk] @ Vt.T, axis=0) / np.maximum(sv, 1e-300)
        u[off:off + k] = Vt[int(np.argmax(drop))]
        kind = "leg"
    mode = BucklingMode(sol, kind, u, u / np.linalg.norm(u))
    big = max(max(np.abs(r).max() for r in mode.rod_displacements()), np.abs(mode.dp).max(),
              1e-300)
    sign = 1.0 if u[np.argmax(np.abs(u))] > 0 else -1.0
    return BucklingMode(sol, kind, sign * u / big, sign * u / np.linalg.norm(u))


def stability(sol: Solution) -> StabilityReport:
    """Stability of a converged equilibrium: conditions (a) and (b) of
    :mod:`pcm.solver.verdicts` (the report computed when the solution was made)."""
    return _assessed(sol)[0]
