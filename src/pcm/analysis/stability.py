"""Elastic stability of an equilibrium (Till and Rucker, IEEE T-RO 33(3), 2017).

The test itself (no conjugate point in any leg with its ends held, and a positive
definite platform stiffness by eigenvalues) runs when a Solution is made, in the solver
layer (:mod:`pcm.verdicts`); this module gives its reports, the platform's stiffness
modes and the buckling mode at a critical load. Load sweeps, critical loads and
continuation build on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import kernels, so3, statics
from ..statics import Solution, State, forward
from ..verdicts import StabilityReport, assess, platform_modes_from_jacobian
from .sensitivity import linearise

__all__ = ["StabilityReport", "stability", "platform_modes", "platform_eigenvalues",
           "conjugate_points", "BucklingMode", "Drawing", "buckling_mode"]


def _assessed(sol: Solution):
    """(stability report, scaled Jacobian) of a converged solution: those computed when
    it was made, or computed now for one made without verdicts."""
    sol.check()
    if sol.stability is not None and sol._jacobian is not None:
        return sol.stability, sol._jacobian
    a = assess(sol.design, sol.lengths, sol.unknowns, sol.position, sol.rotation,
               sol.design.load_vector(sol.force, sol.moment),
               statics._scales(sol.design, sol.lengths), sol.steps,
               kernels.SCHEME_NAMES.index(sol.scheme))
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
    return platform_modes_from_jacobian(J, d.n_legs, d.held_mask,
                                        statics._scales(d, sol.lengths), sol.rotation)


def platform_eigenvalues(sol: Solution) -> np.ndarray:
    """The eigenvalues of :func:`platform_modes`."""
    return platform_modes(sol)[0]


def conjugate_points(sol: Solution) -> list:
    """Per leg, the arc lengths s (m) in (0, L) where the leg with its ends held is
    critical (conjugate points; see :mod:`pcm.verdicts`)."""
    return [list(c) for c in _assessed(sol)[0].conjugate_points]


@dataclass(frozen=True, eq=False, kw_only=True)
class Drawing(State):
    """A shape to draw, not an equilibrium: a State whose rod centrelines are given
    (``shapes``, per leg a dict as :meth:`State.rod_states` returns) instead of
    integrated."""

    shapes: tuple = ()

    def rod_states(self, steps: int | None = None) -> list[dict]:
        """The given shapes (``steps`` is ignored)."""
        return list(self.shapes)


@dataclass(frozen=True, eq=False)
class BucklingMode:
    """A buckling mode at a solution near a critical load, as a change of the
    equilibrium unknowns, of one of two kinds (the two conditions of the module doc):

    ``"platform"``: the platform moves along the lowest eigenvector of its stiffness
        (:func:`platform_modes`) and the rods follow, re-equilibrated with their ends
        attached (dX = -A^-1 B dpose, from the exact Jacobian);
    ``"leg"``: one leg buckles with both ends held: the null vector of its own shooting
        Jacobian A_i (nearly singular at its conjugate point); the platform stays.

    unknowns : (n, 6) change of each leg's base unknowns (physical units, see kernels);
    dp : (3,) m, platform-origin displacement; dpsi : (3,) rad, body-frame rotation
    (R <- R exp(hat(dpsi))). Scaled so that the largest rod or platform displacement is
    1 m per unit amplitude; the sign puts the largest entry positive.
    """

    solution: Solution
    kind: str
    unknowns: np.ndarray
    dp: np.ndarray
    dpsi: np.ndarray
    vector: np.ndarray | None = None  # the same, in the kernels' scaled unknowns, unit norm

    def _moved(self, amplitude: float) -> State:
        """The base unknowns and the pose moved along the mode (rods re-integrated): a
        State, not an equilibrium."""
        s = self.solution
        return State(design=s.design, lengths=s.lengths, force=s.force, moment=s.moment,
                     unknowns=s.unknowns + amplitude * self.unknowns,
                     position=s.position + amplitude * self.dp,
                     rotation=s.rotation @ so3.exp(amplitude * self.dpsi), steps=s.steps,
                     scheme=s.scheme)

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
        return Drawing(design=s.design, lengths=s.lengths, force=s.force, moment=s.moment,
                       unknowns=s.unknowns, position=s.position + amplitude * self.dp,
                       rotation=s.rotation @ so3.exp(amplitude * self.dpsi), steps=s.steps,
                       scheme=s.scheme, shapes=states)


def buckling_mode(sol: Solution, leg: int | None = None) -> BucklingMode:
    """The platform mode of :class:`BucklingMode` at a converged solution, or with ``leg``
    (a leg number from 1) that leg's own mode with its ends held."""
    lin = linearise(sol)
    d = sol.design
    _, F, _ = d.packed()
    scales = np.asarray(lin.scales, dtype=float)
    ks = [kernels.leg_sizes(F[i])[0] for i in range(d.n_legs)]
    nx = sum(ks)
    u = np.zeros(nx + 6)
    if leg is None:
        vec = platform_modes(sol)[1][:, 0]
        dp = vec[:3] * float(np.mean(sol.lengths))
        u[nx:nx + 3] = dp / scales[0]
        u[nx + 3:] = sol.rotation.T @ vec[3:]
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
    dX = np.zeros((d.n_legs, 6))
    off = 0
    for i, k in enumerate(ks):
        for j in range(k):
            dX[i, j] = u[off + j] * kernels._unknown_scale(j, F[i, 0], scales)
        off += k
    mode = BucklingMode(sol, kind, dX, u[nx:nx + 3] * scales[0], u[nx + 3:])
    big = max(max(np.abs(r).max() for r in mode.rod_displacements()), np.abs(mode.dp).max(),
              1e-300)
    sign = 1.0 if u[np.argmax(np.abs(u))] > 0 else -1.0
    return BucklingMode(sol, kind, sign * dX / big, sign * mode.dp / big,
                        sign * mode.dpsi / big, sign * u / np.linalg.norm(u))


def stability(sol: Solution) -> StabilityReport:
    """Stability of a converged equilibrium: conditions (a) and (b) of
    :mod:`pcm.verdicts` (the report computed when the solution was made)."""
    return _assessed(sol)[0]
