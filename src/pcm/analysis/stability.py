"""Elastic stability of an equilibrium (Till and Rucker, IEEE T-RO 33(3), 2017).

The equilibrium of rods coupled through a rigid platform is stable when the second
variation of the total potential energy is positive definite on all admissible
variations. Split into (a) variations of each rod with both of its ends held and (b) the
platform's motion with the rods re-equilibrated, it is positive definite exactly when

(a) no rod has a conjugate point on (0, L]: the matrix M(s) mapping the rod's base-unknown
    variations to the variations of its position and of its tip condition at s (the
    frame, the tangent, or the moment, as its platform joint holds it) stays
    non-singular; a sign change of det M(s) along the rod marks one; and
(b) the platform's 6 x 6 tangent stiffness (the Schur complement: the response to a
    platform wrench, loads taken as dead loads) is positive definite. This is tested by
    its eigenvalues in the congruent scaling [dp / l; dphi], never by a determinant: with
    a symmetric design two eigenvalues can cross zero together and the determinant keeps
    its sign.

Early version (issue 4): load sweeps, critical loads and continuation build on it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .. import kernels, so3
from ..statics import Solution, forward
from .sensitivity import compliance, linearise

__all__ = ["StabilityReport", "stability", "platform_modes", "platform_eigenvalues",
           "conjugate_points", "BucklingMode", "buckling_mode"]


@dataclass(frozen=True)
class StabilityReport:
    """stable: both conditions hold. platform_eigenvalues: ascending, of the symmetric
    part of the scaled platform stiffness (N m per unit of [dp / l; dphi]).
    conjugate_points: per leg, the arc lengths (m) where det M(s) changed sign."""

    stable: bool
    platform_eigenvalues: np.ndarray
    conjugate_points: list

    @property
    def message(self) -> str:
        """"stable", or "unstable: " and which condition fails (which legs, how many
        platform stiffness eigenvalues <= 0)."""
        if self.stable:
            return "stable"
        why = []
        bad = [i + 1 for i, c in enumerate(self.conjugate_points) if c]
        if bad:
            why.append(f"leg(s) {', '.join(map(str, bad))} buckle with their ends held "
                       f"(conjugate point)")
        neg = int((self.platform_eigenvalues <= 0).sum())
        if neg:
            why.append(f"{neg} platform stiffness eigenvalue(s) <= 0")
        return "unstable: " + "; ".join(why)


def platform_modes(sol: Solution) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and unit eigenvectors (6, k; columns, zero in held
    directions) of the symmetric part of S K S, S = diag(l I, I), l the mean leg length
    (a congruence, so their signs are those of K's quadratic form), K the platform
    stiffness in the k directions its guide leaves free (all six without a guide).
    Vectors are [dp / l; dphi (rad)], base frame; each signed so its largest entry is
    positive."""
    free = ~sol.design.held_mask
    C = compliance(sol)[np.ix_(free, free)]
    ls = float(np.mean(sol.lengths))
    S = np.diag(np.array([ls, ls, ls, 1.0, 1.0, 1.0])[free])
    Ks = S @ np.linalg.inv(C) @ S
    w, V = np.linalg.eigh(0.5 * (Ks + Ks.T))
    V = V * np.sign(V[np.argmax(np.abs(V), axis=0), np.arange(V.shape[1])])
    full = np.zeros((6, V.shape[1]))
    full[free] = V
    return w, full


def platform_eigenvalues(sol: Solution) -> np.ndarray:
    """The eigenvalues of :func:`platform_modes`."""
    return platform_modes(sol)[0]


def _tip_condition_rows(flags, y, t, k):
    """Variation of the held tip condition at s for tangent row t (state row y)."""
    R = y[3:12].reshape(3, 3)
    dR = t[3:12].reshape(3, 3)
    spherical = flags[1] != 0
    full = k == 6
    if spherical:
        dm = t[12:15]
        return dm if full else np.array([R[:, 0] @ dm, R[:, 1] @ dm])
    eta = R.T @ dR  # body-frame rotation variation (skew to first order)
    w = 0.5 * np.array([eta[2, 1] - eta[1, 2], eta[0, 2] - eta[2, 0], eta[1, 0] - eta[0, 1]])
    return w if full else np.array([R[:, 0] @ dR[:, 2], R[:, 1] @ dR[:, 2]])


def _held_matrix(P, F, i, x, s_len, steps, scheme, scales):
    """M(s) at the grid points of a rod of length s_len (scaled, k x k each): position
    and held-tip-condition variations per base-unknown variation."""
    ls, _, ms = scales
    k, _ = kernels.leg_sizes(F[i])
    a = kernels.leg_tangents_along(P[i], F[i], float(s_len), x.copy(), steps, scheme)
    sc = np.asarray(scales, dtype=float)
    colscale = np.array([kernels._unknown_scale(j, F[i, 0], sc) for j in range(k)])
    Ms = []
    for st in a[1:]:
        M = np.empty((k, k))
        for j in range(k):
            t = st[1 + j]
            M[:3, j] = t[:3] / ls
            M[3:, j] = _tip_condition_rows(F[i], st[0], t, k)
        if F[i, 1]:
            M[3:] /= ms
        Ms.append(M * colscale)
    return Ms


#: A local minimum of |det M(s)| is a (double) root when it is below this fraction of
#: |det M| one grid step either side of it.
DOUBLE_ROOT = 1e-8


def conjugate_points(sol: Solution) -> list:
    """Per leg, the arc lengths s (m) in (0, L) where M(s) is singular (conjugate points).

    Candidates are grid intervals where det M(s) changes sign (a simple root) and interior
    local minima of |det M(s)| (a double root, as the two bending planes of a straight
    round rod give, touches zero without a change of sign). Each is refined on rods cut at
    intermediate lengths (the state at s does not depend on L): bisection on the sign,
    or golden-section search on |det|, kept if |det| falls below DOUBLE_ROOT times its
    value a grid step away (a comparison at one scaling, so units do not matter).
    """
    d = sol.design
    P, F, _ = d.packed()
    ls = float(np.mean(sol.lengths))
    fs = d.bending_stiffness / ls**2
    scales = (ls, fs, fs * ls)
    scheme = kernels.SCHEME_NAMES.index(sol.scheme)
    N = sol.steps
    out = []
    for i in range(d.n_legs):
        L = float(sol.lengths[i])
        x = sol.unknowns[i]
        h = L / N

        def det_at(s_len):
            # the rod cut at s_len, integrated with steps of about h
            steps = max(1, int(round(s_len / h)))
            return np.linalg.det(_held_matrix(P, F, i, x, s_len, steps, scheme, scales)[-1])

        Ms = _held_matrix(P, F, i, x, L, N, scheme, scales)
        s_grid = np.linspace(0.0, L, N + 1)[1:]
        det = np.array([np.linalg.det(M) for M in Ms])
        found = []
        for j in range(1, N):
            if np.sign(det[j]) != np.sign(det[j - 1]):
                a, b = s_grid[j - 1], s_grid[j]
                sa = np.sign(det[j - 1])
                for _ in range(40):
                    mid = 0.5 * (a + b)
                    if np.sign(det_at(mid)) == sa:
                        a = mid
                    else:
                        b = mid
                found.append(0.5 * (a + b))
            elif abs(det[j]) < abs(det[j - 1]) and (j == N - 1 or abs(det[j]) <= abs(det[j + 1])):
                # an interior minimum of |det|, or |det| still falling at the tip (a double
                # root in the last interval, kept only if it lies inside the rod)
                lo, hi = s_grid[j - 1], s_grid[min(j + 1, N - 1)]
                ref = max(abs(det[j - 1]), abs(det[min(j + 1, N - 1)]))
                g = (np.sqrt(5) - 1) / 2
                c1, c2 = hi - g * (hi - lo), lo + g * (hi - lo)
                f1, f2 = abs(det_at(c1)), abs(det_at(c2))
                for _ in range(40):
                    if f1 < f2:
                        hi, c2, f2 = c2, c1, f1
                        c1 = hi - g * (hi - lo)
                        f1 = abs(det_at(c1))
                    else:
                        lo, c1, f1 = c1, c2, f2
                        c2 = lo + g * (hi - lo)
                        f2 = abs(det_at(c2))
                s_min = 0.5 * (lo + hi)
                if min(f1, f2) < DOUBLE_ROOT * ref and s_min < L * (1.0 - 1e-7):
                    found.append(s_min)
        out.append(sorted(found))
    return out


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

    def _moved(self, amplitude: float) -> Solution:
        """The base unknowns and the pose moved along the mode (rods re-integrated)."""
        s = self.solution
        return dataclasses.replace(s, unknowns=s.unknowns + amplitude * self.unknowns,
                                   position=s.position + amplitude * self.dp,
                                   rotation=s.rotation @ so3.exp(amplitude * self.dpsi),
                                   _states={})

    def rod_displacements(self) -> list:
        """Per leg, the linearised centreline displacement (k, 3) per unit amplitude
        (m/m, base frame) at the solution's grid points."""
        eps = 1e-6 * float(np.mean(self.solution.lengths))
        plus, minus = self._moved(eps).rod_states(), self._moved(-eps).rod_states()
        return [(a["p"] - b["p"]) / (2 * eps) for a, b in zip(plus, minus)]

    def displaced(self, amplitude: float) -> Solution:
        """For drawing (not an equilibrium): the solution whose rod centrelines are moved
        by ``amplitude`` (m of largest displacement) times the linearised mode shape, and
        its platform by amplitude * (dp, dpsi)."""
        s = self.solution
        states = [dict(st, p=st["p"] + amplitude * dp)
                  for st, dp in zip(s.rod_states(), self.rod_displacements())]
        return dataclasses.replace(s, position=s.position + amplitude * self.dp,
                                   rotation=s.rotation @ so3.exp(amplitude * self.dpsi),
                                   _states={s.steps: states})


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
    """Stability of a converged equilibrium: conditions (a) and (b) of the module doc."""
    sol.check()
    eig = platform_eigenvalues(sol)
    cp = conjugate_points(sol)
    return StabilityReport(bool(eig.min() > 0 and not any(cp)), eig, cp)
