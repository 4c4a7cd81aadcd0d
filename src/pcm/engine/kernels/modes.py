"""Small harmonic vibrations about an equilibrium: the transfer of each leg's base
perturbations to its tip at a given eigenvalue lambda = omega^2 (rad^2/s^2).

Perturbation of one leg, global frame: z = (dp, dth, dn, dm), with dR = hat(dth) R, about
the static state (p, R, n = n(0) - f s, m) of rod.py. Harmonic motion z(s) e^{i omega t}
of the Cosserat rod with inertia (Till, Aloi and Rucker, IJRR 2019, eqs. 1-4 with the
time derivatives; no damping) linearises to::

    dv = Kse^-1 R^T (dn - dth x n),     du = Kbt^-1 R^T (dm - dth x m)
    dp' = dth x (R v) + R dv,           dth' = R du
    dn' = -lambda rhoA dp,              dm' = -dp' x n - p' x dn - lambda R rhoJ R^T dth

(dead distributed loads do not vary). Each leg has six base unknowns a, the columns of
its transfer: n(0) perturbation (3) then, by the base joint, the moment (3, clamped), the
moment across the hole's axis (2) and the spin about it (1, torsion-free), or the tilt
(3, spherical; no moment). The integration is the statics' explicit Runge-Kutta scheme
with the static state integrated beside it, so the tip values are those of the same
discrete rod.
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .layout import (
    CLAMPED, FL_BASE, FL_TIP, IN_RHOA, IN_RHOJ, LD_COM, LD_FORCE, MAXDIR, P_FORCE,
    P_KBT_INV, P_KSE_INV, P_LOFF, P_RB, P_TIP, SPHERICAL, ST,
    X_N, NZ)
from .counts import unknown_scale
from .rod import _TAB_A, _TAB_B, _TAB_C, _TAB_STAGES, _leg_init, _state_rhs

#: Flat state: the static state (ST) then six columns of NZ.
NFLAT = ST + 6 * NZ
NWORK = 18


@njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _rhs_modes(s, y, P, inertia, n0, lam, k, wk):
    """k <- d/ds of the flat state y (static state, then six perturbation columns); wk
    (NWORK,) scratch. The static state's slope is rod._state_rhs's (the one rod
    right-hand side), so it is the statics' discrete rod."""
    # the static state: the statics' right-hand side itself
    nx, ny, nz, v0, v1, v2, u0, u1, u2, dp0, dp1, dp2 = _state_rhs(s, y, P, n0, k)
    R = y[3:12].reshape((3, 3))
    m0 = y[12]
    m1 = y[13]
    m2 = y[14]
    kse = P[P_KSE_INV:P_KSE_INV + 3]
    kbt = P[P_KBT_INV:P_KBT_INV + 3]
    dp = wk[6:9]
    dp[0] = dp0
    dp[1] = dp1
    dp[2] = dp2
    rhoA = inertia[IN_RHOA]
    w = wk[9:12]
    e = wk[12:15]
    dpp = wk[15:18]
    for c in range(6):
        o = ST + NZ * c
        zp = y[o:o + 3]
        th = y[o + 3:o + 6]
        dn = y[o + 6:o + 9]
        dm = y[o + 9:o + 12]
        # dv = Kse^-1 R^T (dn - th x n), du = Kbt^-1 R^T (dm - th x m)
        t0, t1, t2 = _cross(th[0], th[1], th[2], nx, ny, nz)
        q0 = dn[0] - t0
        q1 = dn[1] - t1
        q2 = dn[2] - t2
        t0, t1, t2 = _cross(th[0], th[1], th[2], m0, m1, m2)
        r0 = dm[0] - t0
        r1 = dm[1] - t1
        r2 = dm[2] - t2
        for a in range(3):
            w[a] = kse[a] * (R[0, a] * q0 + R[1, a] * q1 + R[2, a] * q2)  # dv
            e[a] = kbt[a] * (R[0, a] * r0 + R[1, a] * r1 + R[2, a] * r2)  # du
        a0, a1, a2 = _cross(th[0], th[1], th[2], dp[0], dp[1], dp[2])
        dpp[0] = a0
        dpp[1] = a1
        dpp[2] = a2
        for i in range(3):
            dpp[i] += R[i, 0] * w[0] + R[i, 1] * w[1] + R[i, 2] * w[2]
            k[o + i] = dpp[i]
            k[o + 3 + i] = R[i, 0] * e[0] + R[i, 1] * e[1] + R[i, 2] * e[2]
            k[o + 6 + i] = -lam * rhoA * zp[i]
        # dm' = -dp' x n - p' x dn - lambda R rhoJ R^T dth
        b0, b1, b2 = _cross(dpp[0], dpp[1], dpp[2], nx, ny, nz)
        g0, g1, g2 = _cross(dp[0], dp[1], dp[2], dn[0], dn[1], dn[2])
        for a in range(3):
            w[a] = inertia[IN_RHOJ + a] * (R[0, a] * th[0] + R[1, a] * th[1]
                                           + R[2, a] * th[2])
        k[o + 9] = -b0 - g0 - lam * (R[0, 0] * w[0] + R[0, 1] * w[1] + R[0, 2] * w[2])
        k[o + 10] = -b1 - g1 - lam * (R[1, 0] * w[0] + R[1, 1] * w[1] + R[1, 2] * w[2])
        k[o + 11] = -b2 - g2 - lam * (R[2, 0] * w[0] + R[2, 1] * w[1] + R[2, 2] * w[2])


@njit(cache=True)
def _base_columns(P, flags, y):
    """The six base perturbation columns (after the static base state in y[:ST])."""
    for q in range(ST, NFLAT):
        y[q] = 0.0
    base = flags[FL_BASE]
    for c in range(3):
        y[ST + NZ * c + 6 + c] = 1.0  # dn(0) = e_c
    for c in range(3):
        o = ST + NZ * (3 + c)
        if base == CLAMPED:
            y[o + 9 + c] = 1.0  # dm(0) = e_c
        elif base == SPHERICAL:
            y[o + 3 + c] = 1.0  # dth(0) = e_c, no moment
        else:
            # torsion-free: dm(0) across the hole's axis (Rb e1, Rb e2), spin about it
            for i in range(3):
                if c < 2:
                    y[o + 9 + i] = P[P_RB + 3 * i + c]
                else:
                    y[o + 3 + i] = P[P_RB + 3 * i + 2]


@njit(cache=True)
def leg_transfer(P, flags, L, x, inertia, lam, nsteps, scheme, tip,
                 rec=np.zeros((0, NZ, 6))):
    """Integrate one leg's static state and its six base perturbation columns at the
    eigenvalue lam (rad^2/s^2) from s = 0 to L (m).

    P, flags, x: the leg's parameters, flags and unknowns (kernels' layout); inertia
    (NINERTIA,): rho A (kg/m) and the diagonal of rho J (kg m, rod frame). tip (NZ, 6)
    gets the perturbation state at s = L per base unknown; when rec has nsteps + 1 rows,
    it gets the perturbation columns at every grid point (row 0 the base). Returns the
    static state at s = L (ST,). L is the leg's commanded length: the rod's arc length
    is L + P[P_LOFF]."""
    L = L + P[P_LOFF]
    Y0 = np.zeros((MAXDIR + 1, ST))
    _leg_init(P, flags, x, np.int64(0), np.int64(-1), Y0)
    y = np.zeros(NFLAT)
    for q in range(ST):
        y[q] = Y0[0, q]
    _base_columns(P, flags, y)
    n0 = x[X_N:X_N + 3]
    K = np.zeros((7, NFLAT))
    yt = np.zeros(NFLAT)
    wk = np.zeros(NWORK)
    A = _TAB_A[scheme]
    b = _TAB_B[scheme]
    c = _TAB_C[scheme]
    ns = _TAB_STAGES[scheme]
    h = L / nsteps
    record = rec.shape[0] == nsteps + 1
    for i in range(nsteps + 1):
        if record:
            for col in range(6):
                for q in range(NZ):
                    rec[i, q, col] = y[ST + NZ * col + q]
        if i == nsteps:
            break
        s = i * h
        for st in range(ns):
            for q in range(NFLAT):
                v = y[q]
                for j in range(st):
                    v += h * A[st, j] * K[j, q]
                yt[q] = v
            _rhs_modes(s + c[st] * h, yt, P, inertia, n0, lam, K[st], wk)
        for q in range(NFLAT):
            v = 0.0
            for st in range(ns):
                v += b[st] * K[st, q]
            y[q] += h * v
    for col in range(6):
        for q in range(NZ):
            tip[q, col] = y[ST + NZ * col + q]
    return y[:ST].copy()


@njit(cache=True)
def _hat_into(w, Z, r0, c0, sign):
    """Z[r0:r0+3, c0:c0+3] += sign * hat(w)."""
    Z[r0, c0 + 1] -= sign * w[2]
    Z[r0, c0 + 2] += sign * w[1]
    Z[r0 + 1, c0] += sign * w[2]
    Z[r0 + 1, c0 + 2] -= sign * w[0]
    Z[r0 + 2, c0] -= sign * w[1]
    Z[r0 + 2, c0 + 1] += sign * w[0]


@njit(cache=True)
def modal_matrix(Pm, leg_flags, L, X, pc, Rp, load, inertia, mass, Ic, scales, lam, nsteps,
                 scheme):
    """The (6n + 6) square matrix Z(lam) of the robot's harmonic perturbation problem:
    Z a = 0 for a nonzero a = [each leg's six base unknowns, dpc (3), dpsi (3)] exactly
    when lam = omega^2 is an eigenvalue. dpsi is the platform's rotation perturbation
    (global frame). Rows: per leg the tip conditions (position 3; for a clamped tip the
    rotation dth(L) = dpsi, for a spherical one dm(L) = 0), then the platform's
    Newton-Euler rows about its centre of mass (force, moment). Scaled by scales
    [ls, fs, ms]: position rows by 1/ls, force rows by 1/fs, moment rows by 1/ms; force
    unknowns by fs, moment unknowns by ms, dpc by ls.

    inertia (n, NINERTIA) per leg; mass (kg) and Ic (3, 3) the platform's inertia tensor
    about its centre of mass (kg m^2, platform frame); the centre of mass is load's
    LD_COM (platform frame). The applied platform force
    (load's LD_FORCE) acts at the platform-frame origin, a dead load."""
    ls = scales[0]
    fs = scales[1]
    ms = scales[2]
    n = Pm.shape[0]
    N = 6 * n + 6
    Z = np.zeros((N, N))
    ip = 6 * n  # dpc columns, then dpsi
    M = mass
    wc = np.zeros(3)
    for i in range(3):
        for j in range(3):
            wc[i] += Rp[i, j] * load[LD_COM + j]
    Ig = np.zeros((3, 3))  # Rp I Rp^T
    for i in range(3):
        for j in range(3):
            v = 0.0
            for a in range(3):
                for b in range(3):
                    v += Rp[i, a] * Ic[a, b] * Rp[j, b]
            Ig[i, j] = v
    tip = np.zeros((NZ, 6))
    colscale = np.zeros(6)
    Hw = np.zeros((3, 3))  # hat(wc): dp_c = dpc - hat(wc) dpsi
    _hat_into(wc, Hw, 0, 0, 1.0)
    rf = 6 * n  # platform force rows, then moment rows
    for leg in range(n):
        P = Pm[leg]
        y = leg_transfer(P, leg_flags[leg], L[leg], X[leg], inertia[leg], lam, nsteps, scheme,
                         tip)
        for c in range(6):
            # the base columns are force, moment or angle, as the statics' unknowns are
            colscale[c] = unknown_scale(c, leg_flags[leg, FL_BASE], scales)
        r0 = 6 * leg
        c0 = 6 * leg
        nL = np.zeros(3)
        for i in range(3):
            nL[i] = X[leg, X_N + i] - P[P_FORCE + i] * (L[leg] + P[P_LOFF])
        arm = np.zeros(3)  # p(L) - p_c
        for i in range(3):
            arm[i] = y[i] - pc[i] - wc[i]
        rr = np.zeros(3)  # Rp r
        for i in range(3):
            for j in range(3):
                rr[i] += Rp[i, j] * P[P_TIP + j]
        for c in range(6):
            sc = colscale[c]
            for i in range(3):
                Z[r0 + i, c0 + c] = tip[i, c] * sc / ls
                if leg_flags[leg, FL_TIP] == 0:
                    Z[r0 + 3 + i, c0 + c] = tip[3 + i, c] * sc
                else:
                    Z[r0 + 3 + i, c0 + c] = tip[9 + i, c] * sc / ms
            # platform force: + dn(L); moment about p_c: dp(L) x n + arm x dn + dm
            dpL = tip[0:3, c]
            dnL = tip[6:9, c]
            dmL = tip[9:12, c]
            t0, t1, t2 = _cross(dpL[0], dpL[1], dpL[2], nL[0], nL[1], nL[2])
            g0, g1, g2 = _cross(arm[0], arm[1], arm[2], dnL[0], dnL[1], dnL[2])
            for i in range(3):
                Z[rf + i, c0 + c] += dnL[i] * sc / fs
            Z[rf + 3, c0 + c] += (t0 + g0 + dmL[0]) * sc / ms
            Z[rf + 4, c0 + c] += (t1 + g1 + dmL[1]) * sc / ms
            Z[rf + 5, c0 + c] += (t2 + g2 + dmL[2]) * sc / ms
        # platform columns of this leg's tip rows: -dpc + hat(Rp r) dpsi; -dpsi
        for i in range(3):
            Z[r0 + i, ip + i] = -1.0
        _hat_into(rr / ls, Z, r0, ip + 3, 1.0)
        if leg_flags[leg, FL_TIP] == 0:
            for i in range(3):
                Z[r0 + 3 + i, ip + 3 + i] = -1.0
        # moment about p_c of n(L) as p_c moves: -dp_c x n = hat(n) dp_c,
        # dp_c = dpc - hat(wc) dpsi
        Hn = np.zeros((3, 3))
        _hat_into(nL, Hn, 0, 0, 1.0)
        for i in range(3):
            for j in range(3):
                Z[rf + 3 + i, ip + j] += Hn[i, j] * ls / ms
                v = 0.0
                for a in range(3):
                    v += Hn[i, a] * Hw[a, j]
                Z[rf + 3 + i, ip + 3 + j] -= v / ms
    # inertia: force rows - lam M dp_c, moment rows - lam Ig dpsi; and the variation of
    # the applied force's moment about p_c: -(pc - p_c) x F varies by hat(F) hat(wc) dpsi
    F = load[LD_FORCE:LD_FORCE + 3]
    HF = np.zeros((3, 3))
    _hat_into(F, HF, 0, 0, 1.0)
    for i in range(3):
        Z[rf + i, ip + i] -= lam * M * ls / fs
        for j in range(3):
            Z[rf + i, ip + 3 + j] += lam * M * Hw[i, j] / fs
            Z[rf + 3 + i, ip + 3 + j] -= lam * Ig[i, j] / ms
            v = 0.0
            for a in range(3):
                v += HF[i, a] * Hw[a, j]
            Z[rf + 3 + i, ip + 3 + j] += v / ms
    return Z
