"""An independent stability check: a coarse discrete elastic model of the same robot and
the finite-difference Hessian of its total potential energy.

Only numpy and scipy are used. From pcm we read a Solution's data (design geometry, rod
properties, loads, pose, and ``sol.rod_states()`` as the initial shape); no pcm solver,
analysis, verdict or kernel is called.

Discretisation
--------------
Each leg (length L, N = ``segments`` equal segments of length h = L / N) has nodes
j = 0..N with positions x_j and material frames R_j (columns d1, d2, d3). Segment j
(between nodes j and j+1) is a piece of constant strains (u_j, v_j):

* curvature/twist   u_j = vee(log(R_j^T R_{j+1})) / h,
* shear/stretch     v_j from the chord: x_{j+1} - x_j = h R_j Phi(h u_j) v_j, with
  Phi(w) = sum_k hat(w)^k / (k+1)! (the exact chord of a constant-strain piece, which
  to first order is R_j exp(hat(h u_j / 2)) v_j h: the mid-segment frame),

with strain energy h [1/2 (v_j - e3)^T Kse (v_j - e3) + 1/2 (u_j - u*)^T Kbt (u_j - u*)],
Kse = diag(GA, GA, EA), Kbt = diag(EI, EI, GJ), u* the precurvature: pcm's constitutive
law (paper eq. 4), one strain value per segment. Its equilibria and critical loads
converge to the Cosserat rod's as O(h^2) (measured in tests/test_discrete_energy.py).

Total potential V = sum of the segments' strain energies - F . pc (dead force F at the
platform origin pc). A nonzero applied moment, gravity (platform weight or self weight),
distributed loads and platform guides are refused with NotImplementedError.

Coordinates (all zero at the current reference configuration)
------------------------------------------------------------
* platform: dp (3) with pc = pc0 + Lref dp, and dphi (3, rad, base frame) with
  Rp = exp(hat(dphi)) Rp0;
* interior nodes j = 1..N-1 of every leg: dx (3) with x_j = x_j0 + Lref dx, and a
  body-frame rotation increment w (3, rad) with R_j = R_j0 exp(hat(w));
* base node: clamped: none (x_0 = base, R_0 = Rb = exp(hat(base_rotation))); torsion-free:
  one spin angle theta with R_0 = R_00 exp(theta hat(e3)), so that its tangent stays the
  hole's axis Rb e3; spherical: a free increment w (3);
* tip node: x_N = pc + Rp r (r the attachment point, platform frame); clamped: R_N =
  Rp Ra = exp(hat(dphi)) R_N0 (no coordinates of its own); spherical: a free w (3).

Lref is the mean leg length and energies are divided by EIref / Lref (EIref the mean EI),
so V and its Hessian are dimensionless, positions counted in Lref and rotations in rad.
The reported eigenvalues are those of the Hessian in mass-weighted coordinates
q_k sqrt(w_k), i.e. of H x = lambda W x, with W = diag(w): w = 1 for the six platform
coordinates and, for a node's coordinates, its share of its leg, h / Lref (h / 2Lref
at the ends). Then the soft eigenvalues (bending, sway: the ones that decide stability)
converge as the mesh is refined instead of scaling with 1/N, and are O(1) for a robot
well inside its stable range (the stiffest, stretching, are ~(EA Lref^2 / EI)(Lref/h)^2,
~2e8 for 1.3 mm wire, 300 mm and 8 segments). A positive diagonal W does not change
the number of negative eigenvalues.

Derivatives: the gradient is exact to rounding, by the complex step (every function in
the energy is analytic: exp, log and Phi use power series in |theta|^2), and the Hessian
is its central finite difference (step 1e-6 in the scaled coordinates; the soft
eigenvalues move by < 1e-5 between steps 1e-5 and 1e-6, rounding grows below). Both use
the energy's sparsity
(a segment couples only its two nodes, and the tip segments the platform): coordinates
that share no segment are perturbed together (Curtis-Powell-Reid colouring), which gives
the same Hessian as one-column-at-a-time differences (to 1e-9 relative, tested) from ~25
instead of ~150 pairs of gradients, and complex-step gradients from ~18 instead of ~150
energy evaluations.

Equilibrium: Newton's method on the gradient (root of grad V, FD Hessian at every step)
from pcm's shape sampled at the nodes. It converges to the nearby stationary point
whether that is a minimum or a saddle, so an unstable pcm equilibrium is checked at its
own discrete counterpart, not at the minimum a minimiser would walk to. pcm's shape is
not a discrete equilibrium, though: its strains differ from the segments' by O(h^2)
(~1e-3 in shear on a bent leg), which the stiff shear and stretching springs turn into
spurious forces of ~100 N (1e4 N on an overloaded robot), and their geometric stiffness
can swamp the bending stiffness (a Hessian with dozens of negative eigenvalues at the
start). So Newton follows a homotopy V_lam, lam = 0 -> 1: V_0's stress-free strains are
shifted segment by segment so that pcm's shape carries pcm's own internal forces (it is
then nearly an equilibrium of V_0, with a physical Hessian), V_1 = V; each step in lam
starts with the previous equilibrium's Hessian (a tangent predictor) and is corrected by
Newton (one step in lam suffices in every case tested; 4 and then 16 are tried if it
fails). After each Newton step the reference configuration is moved to the new iterate
and the coordinates are reset to zero, so the final Hessian is taken at the discrete
equilibrium in coordinates centred on it (at a stationary point the Hessian's inertia
does not depend on the coordinates).

pcm leaves the spin of a round rod about its tangent undetermined when the base lets it
spin (it drops that angle and matches only the tip tangent of a clamped tip); the
initial frames of such a leg are spun about their tangents by the constant angle that
makes them meet the clamp (a symmetry of the round rod: no strain changes).

Trivial zero modes: (a) a round rod without bending precurvature, on a base that lets it
spin (torsion-free or spherical) and with a spherical tip, can spin all its frames about
their tangents by the same angle; (b) a leg with spherical joints at both ends can turn
rigidly about its chord. V is exactly invariant under both, so they are exact null
directions of the Hessian; they are projected out of the Newton steps and of the
reported eigenvalues (``zero_modes`` says how many; ``zero_mode_residual`` is |H z| for
them, ~FD noise; ``n_dof`` counts all coordinates).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["discrete_stability", "DiscreteModel"]

E3 = np.array([0.0, 0.0, 1.0])
#: Complex-step size (any tiny number: the complex step has no subtractive cancellation).
CS_STEP = 1e-30
#: Central-difference step of the Hessian (scaled coordinates).
FD_STEP = 1e-6
_TERMS = 22
# sin(t)/t = sum A_k (-t^2)^k... as series in t2 = |theta|^2 (Horner, highest first).
_SINC = np.array([(-1.0) ** k / math.factorial(2 * k + 1) for k in range(_TERMS)])[::-1]
_COSC = np.array([(-1.0) ** k / math.factorial(2 * k + 2) for k in range(_TERMS)])[::-1]
_SINC3 = np.array([(-1.0) ** k / math.factorial(2 * k + 3) for k in range(_TERMS)])[::-1]
# arcsin(s)/s as a series in s^2 (used for s^2 < 0.09, i.e. angles below 17 deg).
_ASINC = np.array([math.factorial(2 * k) / (4.0**k * math.factorial(k) ** 2 * (2 * k + 1))
                   for k in range(_TERMS)])[::-1]
_ASIN_SWITCH = 0.09


def _horner(coef, x):
    out = np.full_like(x, coef[0])
    for c in coef[1:]:
        out = out * x + c
    return out


def _mm(A, B):
    """Stacked 3x3 products by einsum (numpy's matmul hands complex stacks to BLAS one
    3x3 at a time, which is slow, and very slow with threads on a busy machine)."""
    return np.einsum("...ij,...jk->...ik", A, B)


def _hat(w):
    """(..., 3) -> (..., 3, 3) skew matrices, hat(a) b = a x b."""
    z = np.zeros_like(w[..., 0])
    return np.stack([np.stack([z, -w[..., 2], w[..., 1]], -1),
                     np.stack([w[..., 2], z, -w[..., 0]], -1),
                     np.stack([-w[..., 1], w[..., 0], z], -1)], -2)


def _vee(A):
    return 0.5 * np.stack([A[..., 2, 1] - A[..., 1, 2], A[..., 0, 2] - A[..., 2, 0],
                           A[..., 1, 0] - A[..., 0, 1]], -1)


def _exp(w):
    """exp(hat(w)) for (..., 3) rotation vectors, real or complex (analytic: the Rodrigues
    coefficients are power series in w . w, accurate for |w| up to ~pi)."""
    t2 = np.sum(w * w, -1)
    K = _hat(w)
    a = _horner(_SINC, t2)[..., None, None]
    b = _horner(_COSC, t2)[..., None, None]
    return np.eye(3) + a * K + b * _mm(K, K)


def _chord(w):
    """Phi(w) = sum_k hat(w)^k / (k+1)!: a segment of constant strains (u, v) whose
    frame turns by w = h u has the chord R_j Phi(w) v h (the left Jacobian of SO(3))."""
    t2 = np.sum(w * w, -1)
    K = _hat(w)
    b = _horner(_COSC, t2)[..., None, None]
    c = _horner(_SINC3, t2)[..., None, None]
    return np.eye(3) + b * K + c * _mm(K, K)


def _log(Q):
    """Rotation vector of rotations (..., 3, 3) by less than a quarter turn, real or
    complex (analytic in the entries)."""
    w = _vee(Q)
    c = 0.5 * (np.trace(Q, axis1=-2, axis2=-1) - 1.0)
    if np.any(np.real(c) <= 0.0):
        raise ValueError("discrete_rod: a segment turns by more than 90 degrees; use more "
                         "segments")
    s2 = np.sum(w * w, -1)
    f = np.empty_like(s2)
    small = np.real(s2) < _ASIN_SWITCH
    f[small] = _horner(_ASINC, s2[small])
    if np.any(~small):
        s = np.sqrt(s2[~small])
        f[~small] = np.arctan(s / c[~small]) / s
    return w * f[..., None]


def _T(A):
    return np.swapaxes(A, -1, -2)


def _colour(conflict: np.ndarray, order=None) -> np.ndarray:
    """Greedy colouring of a symmetric boolean conflict matrix; returns a colour per
    vertex (0..)."""
    n = conflict.shape[0]
    colour = np.full(n, -1)
    for k in (range(n) if order is None else order):
        used = set(colour[conflict[k] & (colour >= 0)].tolist())
        c = 0
        while c in used:
            c += 1
        colour[k] = c
    return colour


class DiscreteModel:
    """The discrete model of ``sol``'s robot, with its reference configuration set to
    pcm's equilibrium sampled at the nodes (see the module docstring)."""

    def __init__(self, sol, segments: int = 8):
        d = sol.design
        N = int(segments)
        if N < 1:
            raise ValueError("segments must be >= 1")
        if np.any(np.asarray(sol.moment) != 0.0):
            raise NotImplementedError("discrete_rod: applied platform moments are not "
                                      "modelled (their second-order term is not)")
        if d.platform_held:
            raise NotImplementedError("discrete_rod: platform guides are not modelled")
        g = np.asarray(d.gravity, float)
        if np.any(d.platform_mass * g != 0.0):
            raise NotImplementedError("discrete_rod: platform weight is not modelled")
        for leg in d.legs:
            rod = leg.rod
            f = rod.density * rod.area * g + np.asarray(rod.distributed_force)
            if np.any(f != 0.0) or np.any(np.asarray(rod.distributed_moment) != 0.0):
                raise NotImplementedError("discrete_rod: distributed loads (self weight "
                                          "included) are not modelled")
        self.sol, self.N = sol, N
        legs = d.legs
        nl = self.nl = len(legs)
        self.L = np.array(sol.lengths, float)
        self.h = self.L / N
        self.Lref = float(self.L.mean())
        self.EIref = float(np.mean([leg.rod.kbt[0] for leg in legs]))
        self.Escale = self.EIref / self.Lref
        self.kse = np.array([leg.rod.kse for leg in legs])
        self.kbt = np.array([leg.rod.kbt for leg in legs])
        self.ustar = np.array([leg.rod.precurvature for leg in legs], float)
        self.F = np.array(sol.force, float)
        self.r_plat = np.array([leg.platform for leg in legs])
        self.clamped_tip = np.array([leg.platform_joint == "clamped" for leg in legs])
        self.symmetric = np.array([r.kse[0] == r.kse[1] and r.kbt[0] == r.kbt[1]
                                   and r.precurvature[0] == 0.0 and r.precurvature[1] == 0.0
                                   for r in (leg.rod for leg in legs)])
        self.base_joint = [leg.base_joint for leg in legs]

        # pcm's shape at the nodes (an integer number of its steps per segment)
        self.sub = 2 * math.ceil(12 / N)    # even: the segments' midpoints are samples
        states = [dict(st) for st in sol.rod_states(steps=N * self.sub)]
        for i, leg in enumerate(legs):
            if leg.platform_joint == "clamped" and leg.base_joint != "clamped":
                # pcm leaves the spin of a symmetric rod's frames about their tangents
                # undetermined (a round rod spun about its tangent is the same rod) and
                # matches only the tip tangent; spin the frames to meet the clamp.
                Ra = _exp(np.asarray(leg.platform_rotation, float))
                E = states[i]["R"][-1].T @ np.asarray(sol.R) @ Ra
                delta = math.atan2(E[1, 0] - E[0, 1], E[0, 0] + E[1, 1])
                states[i]["R"] = states[i]["R"] @ _exp(delta * E3)
        self.pcm_nodes = np.array([st["p"][::self.sub] for st in states])  # (nl, N+1, 3)
        self.pcm_s = np.array([st["s"][::self.sub] for st in states])
        X0 = self.pcm_nodes.copy()
        R0 = np.array([st["R"][::self.sub] for st in states])
        self.pc0 = np.array(sol.position, float)
        self.Rp0 = np.array(sol.R, float)
        for i, leg in enumerate(legs):
            Rb = _exp(np.asarray(leg.base_rotation, float))
            X0[i, 0] = leg.base
            if leg.base_joint == "clamped":
                R0[i, 0] = Rb
            elif leg.base_joint == "torsion-free":  # exactly Rb Rz(theta0)
                Z = Rb.T @ R0[i, 0]
                th = math.atan2(Z[1, 0] - Z[0, 1], Z[0, 0] + Z[1, 1])
                R0[i, 0] = Rb @ _exp(th * E3)
            if leg.platform_joint == "clamped":
                R0[i, N] = self.Rp0 @ _exp(np.asarray(leg.platform_rotation, float))
        X0[:, N] = self.pc0 + self.r_plat @ self.Rp0.T
        self.X0, self.R0 = X0, R0

        # coordinate layout: index maps into q extended by one zero slot
        pos_idx = np.full((nl, N + 1, 3), -1)
        rot_idx = np.full((nl, N + 1, 3), -1)
        k = 6
        for i, leg in enumerate(legs):
            if leg.base_joint == "torsion-free":
                rot_idx[i, 0, 2] = k
                k += 1
            elif leg.base_joint == "spherical":
                rot_idx[i, 0] = range(k, k + 3)
                k += 3
            for j in range(1, N):
                pos_idx[i, j] = range(k, k + 3)
                rot_idx[i, j] = range(k + 3, k + 6)
                k += 6
            if leg.platform_joint == "spherical":
                rot_idx[i, N] = range(k, k + 3)
                k += 3
        self.n = k
        # metric: a node's coordinates weigh its share of the leg, (h or h/2) / Lref
        weight = np.ones(k + 1)
        for i in range(nl):
            share = np.full(N + 1, self.h[i] / self.Lref)
            share[[0, N]] *= 0.5
            for j in range(N + 1):
                weight[pos_idx[i, j]] = share[j]
                weight[rot_idx[i, j]] = share[j]
        self.weight = weight[:k]
        pos_idx[pos_idx < 0] = k
        rot_idx[rot_idx < 0] = k
        self.pos_idx, self.rot_idx = pos_idx, rot_idx

        # incidence of coordinates in energy terms (segments, then the load term)
        nt = self.nterms = nl * N + 1
        A = np.zeros((nt, k + 1), bool)
        for i in range(nl):
            for j in range(N):
                t = i * N + j
                for node in (j, j + 1):
                    A[t, pos_idx[i, node]] = True
                    A[t, rot_idx[i, node]] = True
                if j == N - 1:
                    A[t, 0:6] = True
        A[nt - 1, 0:3] = True
        A = A[:, :k]
        self.A = A
        S = (A.T.astype(int) @ A.astype(int)) > 0          # Hessian sparsity
        self.grad_colour = _colour(S)
        # Hessian columns: platform columns alone; others grouped when no non-platform row
        # couples to two of them (platform rows are filled in by symmetry).
        Snp = S[6:].astype(int)
        conflict = (Snp.T @ Snp) > 0
        conflict[:6, :] = True
        conflict[:, :6] = True
        self.hess_colour = _colour(conflict)
        self.S = S

        # homotopy start: pcm's strains at the segments' midpoints, and the offsets of the
        # discrete strains of pcm's shape from them
        mid = slice(self.sub // 2, None, self.sub)
        Rm = np.array([st["R"][mid] for st in states])
        nm = np.array([st["n"][mid] for st in states])
        mm = np.array([st["m"][mid] for st in states])
        pcm_v = E3 + np.einsum("lnji,lnj->lni", Rm, nm) / self.kse[:, None, :]
        pcm_u = self.ustar[:, None, :] + np.einsum("lnji,lnj->lni", Rm, mm) \
            / self.kbt[:, None, :]
        self.set_homotopy(1.0)
        v0, u0, _ = self.strains(np.zeros((1, k)))
        self.dv, self.du = v0[0] - pcm_v, u0[0] - pcm_u

    # ------------------------------------------------------------------ configuration
    def configuration(self, Q):
        """Nodes X (B, nl, N+1, 3), frames R (B, nl, N+1, 3, 3), platform origin (B, 3)
        and platform rotation increment exp(hat(dphi)) (B, 3, 3) of coordinates Q (B, n)."""
        B = Q.shape[0]
        Qe = np.concatenate([Q, np.zeros((B, 1), Q.dtype)], 1)
        Ephi = _exp(Q[:, 3:6])
        pc = self.pc0 + self.Lref * Q[:, 0:3]
        X = self.X0 + self.Lref * Qe[:, self.pos_idx]
        X[:, :, -1] = pc[:, None, :] + np.einsum("bij,lj->bli", Ephi,
                                                 self.r_plat @ self.Rp0.T)
        R = _mm(self.R0, _exp(Qe[:, self.rot_idx]))
        ct = self.clamped_tip
        if ct.any():
            R[:, ct, -1] = _mm(Ephi[:, None], R[:, ct, -1])
        return X, R, pc, Ephi

    def set_homotopy(self, lam):
        """Stress-free strains of the homotopy V_lam: v* = e3 + (1 - lam) dv, u* = u* +
        (1 - lam) du per segment; lam = 1 is the model, lam = 0 a model in which pcm's
        shape carries pcm's internal forces (see solve)."""
        self.lam = float(lam)
        off = 1.0 - self.lam
        self.vstar = E3 + off * getattr(self, "dv", 0.0) + np.zeros((self.nl, self.N, 3))
        self.ustar_seg = (self.ustar[:, None, :] + off * getattr(self, "du", 0.0)
                          + np.zeros((self.nl, self.N, 3)))

    def strains(self, Q):
        """Segment strains v, u (B, nl, N, 3) (body frame) and platform origin (B, 3)."""
        X, R, pc, _ = self.configuration(Q)
        Ra, Rb = R[:, :, :-1], R[:, :, 1:]
        th = _log(_mm(_T(Ra), Rb))                                 # (B, nl, N, 3)
        h = self.h[None, :, None, None]
        local = np.einsum("blnji,blnj->blni", Ra, X[:, :, 1:] - X[:, :, :-1]) / h
        v = np.linalg.solve(_chord(th), local[..., None])[..., 0]
        return v, th / h, pc

    def terms(self, Q):
        """Scaled energy terms (B, nterms): each segment's strain energy, then -F . pc;
        all divided by EIref / Lref."""
        v, u, pc = self.strains(Q)
        ev = v - self.vstar
        eu = u - self.ustar_seg
        dens = 0.5 * (np.sum(self.kse[None, :, None] * ev * ev, -1)
                      + np.sum(self.kbt[None, :, None] * eu * eu, -1))
        E = (self.h[None, :, None] * dens).reshape(Q.shape[0], -1)
        load = -(pc @ self.F)
        return np.concatenate([E, load[:, None]], 1) / self.Escale

    def energy(self, q):
        """Scaled total potential V / (EIref / Lref) at coordinates q (n,)."""
        return float(self.terms(np.asarray(q, float)[None])[0].sum())

    # ------------------------------------------------------------------ derivatives
    def gradients(self, qs):
        """Exact (complex-step) gradients of the scaled V at the rows of qs (M, n)."""
        qs = np.atleast_2d(qs)
        M, n = qs.shape
        nc = int(self.grad_colour.max()) + 1
        Q = np.repeat(qs[:, None, :], nc, 1).astype(complex)
        Q[:, self.grad_colour, np.arange(n)] += 1j * CS_STEP
        T = self.terms(Q.reshape(M * nc, n)).imag.reshape(M, nc, -1) / CS_STEP
        # gradient component k: sum of the terms containing k in k's colour's evaluation
        return np.einsum("tk,mkt->mk", self.A, T[:, self.grad_colour, :])

    def gradient(self, q=None):
        q = np.zeros(self.n) if q is None else np.asarray(q, float)
        return self.gradients(q[None])[0]

    def hessian(self, q=None):
        """Central finite difference (step FD_STEP) of the complex-step gradient,
        symmetrised; scaled coordinates and energy."""
        q = np.zeros(self.n) if q is None else np.asarray(q, float)
        n = self.n
        col = self.hess_colour
        nc = int(col.max()) + 1
        P = np.zeros((nc, n))
        P[col, np.arange(n)] = FD_STEP
        G = self.gradients(np.concatenate([q + P, q - P]))
        D = (G[:nc] - G[nc:]) / (2 * FD_STEP)                   # (nc, n): sum of columns
        H = np.where(self.S, D[col].T, 0.0)                     # H[a, b] = D[col[b], a]
        H[:6, :] = H[:, :6].T                                   # platform rows by symmetry
        return 0.5 * (H + H.T)

    # ------------------------------------------------------------------ equilibrium
    def rebase(self, dq):
        """Move the reference configuration to coordinates dq (and reset them to zero)."""
        X, R, pc, Ephi = self.configuration(np.asarray(dq, float)[None])
        self.X0, self.R0 = X[0].copy(), R[0].copy()
        self.pc0 = pc[0].copy()
        self.Rp0 = Ephi[0] @ self.Rp0

    def newton(self, gtol=1e-7, max_iter=40, max_step=0.1, hessian=None):
        """Newton's method on grad V (the current homotopy) from the current reference,
        steps capped at ``max_step`` (scaled); ``hessian``, if given, is used for the
        first step. A step t dq is taken when it reduces |grad V| or passes Deuflhard's
        natural monotonicity test (the next correction with the same Hessian,
        |H^-1 grad V(q + t dq)|, is shorter than |dq|); t is halved otherwise. (Close to
        the equilibrium a good step can raise |grad V|: second-order terms of a
        rotation, multiplied by the stretching stiffness.) Returns (converged, |grad V|,
        iterations); the reference ends at the last iterate."""
        g = self.gradient()
        gn = float(np.linalg.norm(g))
        for it in range(max_iter):
            if gn < gtol:
                return True, gn, it
            C, _ = self.complement()     # the gradient has no zero-mode component
            H = self.hessian() if (hessian is None or it > 0) else hessian
            Hc = C.T @ H @ C
            dq = -C @ np.linalg.solve(Hc, C.T @ g)
            size = float(np.abs(dq).max())
            if size > max_step:
                dq *= max_step / size
            norm_dq = float(np.linalg.norm(dq))
            saved = (self.X0, self.R0, self.pc0, self.Rp0)
            t = 1.0
            for _ in range(30):
                self.rebase(t * dq)
                g_new = self.gradient()
                gn_new = float(np.linalg.norm(g_new))
                simplified = float(np.linalg.norm(np.linalg.solve(Hc, C.T @ g_new)))
                if gn_new < gn or simplified < norm_dq or gn_new < gtol:
                    break
                self.X0, self.R0, self.pc0, self.Rp0 = saved
                t *= 0.5
            else:
                return False, gn, it + 1          # no acceptable step: stalled
            g, gn = g_new, gn_new
        return gn < gtol, gn, max_iter

    def solve(self, gtol=1e-7, max_iter=40, stages=(1, 4, 16)):
        """The discrete equilibrium nearest pcm's: Newton along the homotopy V_lam,
        lam = 0 -> 1 in M equal steps (M = 1, else 4, else 16 if a pass fails).

        pcm's shape is not a discrete equilibrium: its strains differ from the segments'
        by O(h^2) (~1e-3 in shear on a bent leg), which the stiff shear and stretching
        springs turn into spurious forces (~100 N, or 1e4 N on an overloaded robot)
        whose geometric stiffness can swamp the bending stiffness. V_0's stress-free
        strains are shifted so that pcm's shape carries pcm's own internal forces (it
        is nearly an equilibrium of V_0, with a physical Hessian); each step of lam is
        taken with the previous equilibrium's Hessian (a tangent predictor), then
        corrected by Newton. Returns (converged, |grad V|, Newton iterations); the
        reference ends at the equilibrium of V = V_1."""
        start = (self.X0, self.R0, self.pc0, self.Rp0)
        total = 0
        for M in stages:
            self.X0, self.R0, self.pc0, self.Rp0 = start
            self.set_homotopy(0.0)
            H = self.hessian()
            for k in range(1, M + 1):
                self.set_homotopy(k / M)
                ok, gn, it = self.newton(gtol, max_iter, hessian=H)
                total += it
                if not ok:
                    break
                if k < M:
                    H = self.hessian()
            if ok:
                return True, gn, total
        return False, gn, total

    def zero_modes(self):
        """(n, m) orthonormal basis of the trivial null directions at the reference (see
        the module docstring): (a) a round rod without bending precurvature whose base
        lets it spin and whose tip is spherical: every frame spun about its own tangent
        by the same angle (pcm's "a round rod spun about its tangent is the same rod");
        (b) a spherical base with a spherical tip: the leg turned rigidly about its
        chord. The energy is exactly invariant under both motions."""
        modes = []
        N, n = self.N, self.n
        for i in range(self.nl):
            if self.clamped_tip[i] or self.base_joint[i] == "clamped":
                continue
            if self.symmetric[i]:                                   # (a) material spin
                v = np.zeros(n + 1)
                v[self.rot_idx[i, :, 2]] = 1.0
                modes.append(v[:n])
            if self.base_joint[i] == "spherical":                   # (b) about the chord
                chord = self.X0[i, N] - self.X0[i, 0]
                a = chord / np.linalg.norm(chord)
                v = np.zeros(n + 1)
                for j in range(N + 1):
                    v[self.pos_idx[i, j]] = np.cross(a, self.X0[i, j] - self.X0[i, 0]) \
                        / self.Lref
                    v[self.rot_idx[i, j]] = self.R0[i, j].T @ a
                modes.append(v[:n])
        if not modes:
            return np.zeros((n, 0))
        U, sv, _ = np.linalg.svd(np.array(modes).T, full_matrices=False)
        return U[:, sv > 1e-9 * sv[0]]        # (a) and (b) coincide for a straight leg

    def complement(self):
        """(n, n - m) orthonormal basis of the complement of the zero modes."""
        Z = self.zero_modes()
        if Z.shape[1] == 0:
            return np.eye(self.n), 0
        return np.linalg.qr(Z, mode="complete")[0][:, Z.shape[1]:], Z.shape[1]

    def shape_difference(self):
        """Largest distance (m) between the nodes and pcm's centreline at the same s."""
        return float(np.linalg.norm(self.X0 - self.pcm_nodes, axis=-1).max())


def discrete_stability(sol, segments: int = 8, gtol: float = 1e-7) -> dict:
    """Stability of the discrete counterpart of pcm's equilibrium ``sol``.

    Returns a dict: ``min_eigenvalue`` and ``eigenvalues`` (ascending) of the FD Hessian
    of the total potential at the discrete equilibrium, dimensionless (positions / Lref,
    rotations in rad, energy / (EIref / Lref), mass-weighted; see the module docstring),
    trivial zero modes removed; ``converged`` (Newton reached |grad V| < gtol, scaled),
    ``gradient_norm`` (scaled, at the end), ``initial_gradient_norm`` (at pcm's shape),
    ``max_shape_difference_m`` (largest distance between the discrete equilibrium's
    nodes and pcm's centreline at the same arc lengths), ``platform_difference_m``
    (distance between the two platform origins), ``n_dof`` (coordinates),
    ``zero_modes`` (null directions removed) and ``zero_mode_residual`` (largest
    |H z| / |z| over them, same units as the eigenvalues), ``negative`` (number of
    negative eigenvalues), ``iterations`` (Newton steps), ``scales`` (Lref in m, the
    energy unit EIref / Lref in J).
    """
    model = DiscreteModel(sol, segments)
    g0 = float(np.linalg.norm(model.gradient()))
    converged, gn, iters = model.solve(gtol=gtol)
    # mass-weighted coordinates q_k sqrt(w_k): the eigenvalues of H x = lambda W x, on
    # the (W-orthogonal) complement of the trivial zero modes
    sw = np.sqrt(model.weight)
    Hs = model.hessian() / np.outer(sw, sw)
    Z = sw[:, None] * model.zero_modes()
    nz = Z.shape[1]
    zres = 0.0
    if nz:
        zres = float(np.max(np.linalg.norm(Hs @ Z, axis=0) / np.linalg.norm(Z, axis=0)))
        C = np.linalg.qr(Z, mode="complete")[0][:, nz:]
        Hs = C.T @ Hs @ C
    ev = np.linalg.eigvalsh(Hs)
    return {
        "min_eigenvalue": float(ev[0]),
        "eigenvalues": ev,
        "converged": bool(converged),
        "gradient_norm": gn,
        "initial_gradient_norm": g0,
        "max_shape_difference_m": model.shape_difference(),
        "platform_difference_m": float(np.linalg.norm(model.pc0 - sol.position)),
        "n_dof": model.n,
        "zero_modes": int(nz),
        "zero_mode_residual": zres,
        "negative": int(np.sum(ev < 0)),
        "iterations": iters,
        "scales": {"length_m": model.Lref, "energy_J": model.Escale},
    }
