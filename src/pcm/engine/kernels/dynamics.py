"""One implicit time step of the robot's dynamics as a boundary-value problem in arc
length (Till, Aloi and Rucker, IJRR 38(6), 2019), solved by shooting like the statics.

Each time derivative is replaced by the BDF-alpha formula
``y_t = c0 y + h`` with ``h = c1 y(i-1) + c2 y(i-2) + d1 y_t(i-1)`` (the history, known
before the step), for y any of the rods' v, u, q, w and the platform's c, V, psi,
Omega; then every rod obeys an ordinary differential equation in s (SI units, base
frame; ``x`` a 3-vector in the rod frame)::

    v = (Kse + c0 Bse)^-1 (R^T n + Kse v* - Bse h_v)     (Kelvin-Voigt: n = R (Kse (v -
    u = (Kbt + c0 Bbt)^-1 (R^T m + Kbt u* - Bbt h_u)      v*) + Bse v_t), same for m)
    p' = R v,  R' = R hat(u)
    n' = rhoA R (w x q + q_t) - f + c |q_n| R q_n      (air drag, c = rho_air C_d D / 2)
    m' = R (w x rhoJ w + rhoJ w_t) - p' x n - l
    q' = v_t - u x q + w x v,   w' = u_t - u x w

State (NY_DYN): p, R (row-major), n, m, q, w. With c0 = 0 and zero history it is the
statics' rod (q = w = 0), which gives the initial equilibrium on this same grid.

The leg unknowns are the statics' six (layout X_*): n(0), then the clamped base's
moment, the torsion-free base's moment across the hole's axis and its spin theta, or
the spherical base's tilt a and spin theta. The base of every leg is fixed in place; the
rod feeds through it at the rate L_t (so q(0) = (0, 0, L_t)), and a joint's angles move
with the unknowns (w(0) from their BDF rate). Where the statics drops a symmetric rod's
spin, here it stays an unknown (the spin is dynamic: it carries torsion waves), and the
tip frame is held in all three directions.

The platform unknowns are the position of its frame's origin (3) and psi (3), with
Rp = R_ref exp(hat(psi)); Newton-Euler about its centre of mass c = P + Rp r_com:
m V_t = F + W + sum f_i,  Rp (I Omega_t + Omega x I Omega) = M_c + sum (moments of legs),
with V = c_t and Omega = Jr(psi) psi_t (body frame).

Each leg is integrated by classical RK4 on nsteps equal steps, and the history is kept
at every stage of every step (STAGES nsteps points): the stage values are the spatial
unknowns of the semi-discrete rod, so a rod at rest stays exactly at rest and the time
scheme acts on one fixed set of quantities (interpolating a smooth history to the
stage points instead leaves rates of order c0 times the stages' own errors).
"""

from __future__ import annotations

import numpy as np

from .iteration import broyden_update, report
from .jit import njit
from .layout import (
    RK4, CLAMPED, DA_BBT, DA_BSE, DA_DRAG, FL_BASE, FL_TIP, IN_RHOA, IN_RHOJ, NY_DYN,
    NZ_DYN, P_BASE, P_FORCE, P_KBT_INV, P_KSE_INV, P_LOFF, P_RA, P_RB, P_TIP,
    P_USTAR, P_VSTAR, PL_COM, PL_FORCE, PL_INERTIA, PL_MASS, PL_MOMENT, PL_RREF,
    PL_WEIGHT, SI_OK, SO_BACKTRACK, SO_CENTRAL, SO_EPS,
    SO_LOOSE, SO_MAXIT, SO_SLOW, SO_STEP_TOL, SO_WF, SO_WM, SO_TOL, SPHERICAL, X_MU,
    X_SPIN, X_TILT)
from .counts import unknown_scale
from .rod import _TAB_B, _TAB_C, _TAB_STAGES, _rod_slope
from .rotations import _log_so3, _mul33, _right_jacobian, _rodrigues


@njit(cache=True)
def _coefficients(P, B, c0, cf):
    """cf (12) <- the constitutive law's constants of one leg at c0:
    1 / (Kse + c0 Bse), Kse v*, 1 / (Kbt + c0 Bbt), Kbt u* (diagonals), so that the
    right-hand side divides by nothing."""
    for a in range(3):
        kse = 1.0 / P[P_KSE_INV + a]
        kbt = 1.0 / P[P_KBT_INV + a]
        cf[a] = 1.0 / (kse + c0 * B[DA_BSE + a])
        cf[3 + a] = kse * P[P_VSTAR + a]
        cf[6 + a] = 1.0 / (kbt + c0 * B[DA_BBT + a])
        cf[9 + a] = kbt * P[P_USTAR + a]


@njit(cache=True, inline="always")
def _rhs(y, hz, P, B, inertia, c0, cf, k, z):
    """k <- d/ds y and z <- (v, u, q, w) at one rod point with history hz (NZ_DYN); cf
    from _coefficients. The rod equations are the statics' (rod._rod_slope: p', R', and
    n' = -f, m' = n x p' - l with the distributed loads); this adds only what moves: the
    Kelvin-Voigt constitutive law (v, u from n, m and the strain rates), the inertial
    terms of n' and m', the air drag, and the compatibility equations of q and w."""
    r00 = y[3]
    r01 = y[4]
    r02 = y[5]
    r10 = y[6]
    r11 = y[7]
    r12 = y[8]
    r20 = y[9]
    r21 = y[10]
    r22 = y[11]
    n0 = y[12]
    n1 = y[13]
    n2 = y[14]
    m0 = y[15]
    m1 = y[16]
    m2 = y[17]
    q0 = y[18]
    q1 = y[19]
    q2 = y[20]
    w0 = y[21]
    w1 = y[22]
    w2 = y[23]
    # constitutive law with Kelvin-Voigt damping, the rates from the BDF formula
    for a in range(3):
        rn = y[3 + a] * n0 + y[6 + a] * n1 + y[9 + a] * n2
        rm = y[3 + a] * m0 + y[6 + a] * m1 + y[9 + a] * m2
        z[a] = (rn + cf[3 + a] - B[DA_BSE + a] * hz[a]) * cf[a]
        z[3 + a] = (rm + cf[9 + a] - B[DA_BBT + a] * hz[3 + a]) * cf[6 + a]
    z[6] = q0
    z[7] = q1
    z[8] = q2
    z[9] = w0
    z[10] = w1
    z[11] = w2
    v0 = z[0]
    v1 = z[1]
    v2 = z[2]
    u0 = z[3]
    u1 = z[4]
    u2 = z[5]
    vt0 = c0 * v0 + hz[0]
    vt1 = c0 * v1 + hz[1]
    vt2 = c0 * v2 + hz[2]
    ut0 = c0 * u0 + hz[3]
    ut1 = c0 * u1 + hz[4]
    ut2 = c0 * u2 + hz[5]
    qt0 = c0 * q0 + hz[6]
    qt1 = c0 * q1 + hz[7]
    qt2 = c0 * q2 + hz[8]
    wt0 = c0 * w0 + hz[9]
    wt1 = c0 * w1 + hz[10]
    wt2 = c0 * w2 + hz[11]
    # the statics' rod: p' = R v, R' = R hat(u), and at rest n' = -f, m' = n x p' - l
    dp0, dp1, dp2, dn0, dn1, dn2, dm0, dm1, dm2 = _rod_slope(y, n0, n1, n2, v0, v1, v2,
                                                             u0, u1, u2, P, k)
    # n' += rhoA R (w x q + q_t) - f_drag, f_drag = -c |q_n| R q_n (air drag on the
    # velocity across the rod, q_n = (q0, q1, 0) in the rod frame)
    rhoA = inertia[IN_RHOA]
    dq = B[DA_DRAG] * np.sqrt(q0 * q0 + q1 * q1)
    a0 = rhoA * (w1 * q2 - w2 * q1 + qt0) + dq * q0
    a1 = rhoA * (w2 * q0 - w0 * q2 + qt1) + dq * q1
    a2 = rhoA * (w0 * q1 - w1 * q0 + qt2)
    k[12] = r00 * a0 + r01 * a1 + r02 * a2 + dn0
    k[13] = r10 * a0 + r11 * a1 + r12 * a2 + dn1
    k[14] = r20 * a0 + r21 * a1 + r22 * a2 + dn2
    # m' += R (w x rhoJ w + rhoJ w_t)
    j0 = inertia[IN_RHOJ] * w0
    j1 = inertia[IN_RHOJ + 1] * w1
    j2 = inertia[IN_RHOJ + 2] * w2
    b0 = w1 * j2 - w2 * j1 + inertia[IN_RHOJ] * wt0
    b1 = w2 * j0 - w0 * j2 + inertia[IN_RHOJ + 1] * wt1
    b2 = w0 * j1 - w1 * j0 + inertia[IN_RHOJ + 2] * wt2
    k[15] = r00 * b0 + r01 * b1 + r02 * b2 + dm0
    k[16] = r10 * b0 + r11 * b1 + r12 * b2 + dm1
    k[17] = r20 * b0 + r21 * b1 + r22 * b2 + dm2
    # q' = v_t - u x q + w x v,  w' = u_t - u x w
    k[18] = vt0 - (u1 * q2 - u2 * q1) + (w1 * v2 - w2 * v1)
    k[19] = vt1 - (u2 * q0 - u0 * q2) + (w2 * v0 - w0 * v2)
    k[20] = vt2 - (u0 * q1 - u1 * q0) + (w0 * v1 - w1 * v0)
    k[21] = ut0 - (u1 * w2 - u2 * w1)
    k[22] = ut1 - (u2 * w0 - u0 * w2)
    k[23] = ut2 - (u0 * w1 - u1 * w0)


@njit(cache=True)
def _base(P, flags, x, Lt, gh, c0, y, g):
    """Base state y (NY_DYN) of a leg from its unknowns x (physical units), the feed
    rate Lt (m/s) and the joint angles' history gh (3); g <- the joint angles (3)."""
    base = flags[FL_BASE]
    for c in range(NY_DYN):
        y[c] = 0.0
    for c in range(3):
        y[c] = P[P_BASE + c]
        y[12 + c] = x[c]
        g[c] = 0.0
    Q = np.zeros((3, 3))
    for i in range(3):
        for c in range(3):
            Q[i, c] = P[P_RB + 3 * i + c]
    wb = np.zeros(3)
    if base == CLAMPED:
        for i in range(3):
            y[15 + i] = (Q[i, 0] * x[X_MU] + Q[i, 1] * x[X_MU + 1]
                         + Q[i, 2] * x[X_MU + 2])
        R0 = Q
    else:
        th = x[X_SPIN]
        g[2] = th
        if base == SPHERICAL:
            a = np.zeros(3)
            a[0] = x[X_TILT]
            a[1] = x[X_TILT + 1]
            g[0] = a[0]
            g[1] = a[1]
            Ea = np.zeros((3, 3))
            _rodrigues(a, Ea)
            Q = _mul33(Q, Ea)
            # body angular velocity of Rb exp(hat(a)) Rz(theta): Rz^T Jr(a) a_t + theta_t e3
            at = np.zeros(3)
            at[0] = c0 * a[0] + gh[0]
            at[1] = c0 * a[1] + gh[1]
            Jr = np.zeros((3, 3))
            _right_jacobian(a, Jr)
            for i in range(3):
                wb[i] = Jr[i, 0] * at[0] + Jr[i, 1] * at[1]
        else:
            for i in range(3):
                y[15 + i] = Q[i, 0] * x[X_MU] + Q[i, 1] * x[X_MU + 1]
        ct = np.cos(th)
        st = np.sin(th)
        R0 = np.zeros((3, 3))
        for i in range(3):
            R0[i, 0] = Q[i, 0] * ct + Q[i, 1] * st
            R0[i, 1] = -Q[i, 0] * st + Q[i, 1] * ct
            R0[i, 2] = Q[i, 2]
        # Rz(theta)^T wb, plus the spin rate
        w0 = ct * wb[0] + st * wb[1]
        w1 = -st * wb[0] + ct * wb[1]
        wb[0] = w0
        wb[1] = w1
        wb[2] += c0 * th + gh[2]
    for i in range(3):
        for c in range(3):
            y[3 + 3 * i + c] = R0[i, c]
    y[20] = Lt
    for c in range(3):
        y[21 + c] = wb[c]


#: The rods' Runge-Kutta scheme: classical RK4 (rod.py's tableau), written out below
#: (a generic stage loop ran 25% slower; Butcher's RK6 on 12 steps was no faster than
#: RK4 on 32 at the same accuracy, 0.03 mm on the reference scenario): its stages per
#: step, where each sits in its step (c) and their weights (b).
STAGES = int(_TAB_STAGES[RK4])
COARSE_J = True
STAGE_AT = _TAB_C[RK4, :STAGES].copy()
STAGE_B = _TAB_B[RK4, :STAGES].copy()


@njit(cache=True)
def integrate_leg(P, flags, B, inertia, L, Lt, x, gh, H, nsteps, c0, tip, rec_y, rec_z):
    """Integrate one leg from its base (unknowns x) to s = L with nsteps RK4 steps;
    tip <- the state there. H (STAGES nsteps, NZ_DYN) is the history at every stage of
    every step (row STAGES j + k: stage k of step j). When rec_y has nsteps + 1 rows, the
    state at every node is stored there, and rec_z (like H) gets (v, u, q, w) at every
    stage. L is the leg's commanded length: the rod's arc length is L + P[P_LOFF]."""
    y = np.zeros(NY_DYN)
    g = np.zeros(3)
    _base(P, flags, x, Lt, gh, c0, y, g)
    h = (L + P[P_LOFF]) / nsteps
    K = np.zeros((STAGES, NY_DYN))
    Zs = np.zeros((STAGES, NZ_DYN))
    yt = np.zeros(NY_DYN)
    cf = np.zeros(12)
    _coefficients(P, B, c0, cf)
    record = rec_y.shape[0] == nsteps + 1
    for j in range(nsteps):
        o = STAGES * j
        _rhs(y, H[o], P, B, inertia, c0, cf, K[0], Zs[0])
        for c in range(NY_DYN):
            yt[c] = y[c] + 0.5 * h * K[0, c]
        _rhs(yt, H[o + 1], P, B, inertia, c0, cf, K[1], Zs[1])
        for c in range(NY_DYN):
            yt[c] = y[c] + 0.5 * h * K[1, c]
        _rhs(yt, H[o + 2], P, B, inertia, c0, cf, K[2], Zs[2])
        for c in range(NY_DYN):
            yt[c] = y[c] + h * K[2, c]
        _rhs(yt, H[o + 3], P, B, inertia, c0, cf, K[3], Zs[3])
        if record:
            for c in range(NY_DYN):
                rec_y[j, c] = y[c]
            for st in range(STAGES):
                for c in range(NZ_DYN):
                    rec_z[o + st, c] = Zs[st, c]
        for c in range(NY_DYN):
            y[c] += h / 6.0 * (K[0, c] + 2.0 * K[1, c] + 2.0 * K[2, c] + K[3, c])
    if record:
        for c in range(NY_DYN):
            rec_y[nsteps, c] = y[c]
    for c in range(NY_DYN):
        tip[c] = y[c]


@njit(cache=True)
def _leg_x(flags, xs, scales, x):
    """Physical leg unknowns x (6) from their scaled values xs."""
    for j in range(6):
        x[j] = xs[j] * unknown_scale(j, flags[FL_BASE], scales)


@njit(cache=True)
def _assemble(P, leg_flags, tips, zp, plat, ph, c0, scales, r):
    """Residual rows r (6 n + 6) from the legs' tip states tips (n, NY_DYN) and the
    scaled platform unknowns zp (6: origin / ls, psi)."""
    n = P.shape[0]
    ls = scales[0]
    fs = scales[1]
    ms = scales[2]
    pos = np.zeros(3)
    psi = np.zeros(3)
    for c in range(3):
        pos[c] = zp[c] * ls
        psi[c] = zp[3 + c]
    E = np.zeros((3, 3))
    _rodrigues(psi, E)
    Rref = plat[PL_RREF:PL_RREF + 9].copy().reshape((3, 3))
    Rp = _mul33(Rref, E)
    Jr = np.zeros((3, 3))
    _right_jacobian(psi, Jr)
    Ib = plat[PL_INERTIA:PL_INERTIA + 9].copy().reshape((3, 3))
    mass = plat[PL_MASS]
    cm = np.zeros(3)
    F = np.zeros(3)
    M = np.zeros(3)
    pt = np.zeros(3)
    Om = np.zeros(3)
    for i in range(3):
        cm[i] = pos[i]
        for c in range(3):
            cm[i] += Rp[i, c] * plat[PL_COM + c]
        pt[i] = c0 * psi[i] + ph[6 + i]
    for i in range(3):
        V = c0 * cm[i] + ph[i]
        A = c0 * V + ph[3 + i]
        F[i] = plat[PL_FORCE + i] + plat[PL_WEIGHT + i] - mass * A
        Om[i] = Jr[i, 0] * pt[0] + Jr[i, 1] * pt[1] + Jr[i, 2] * pt[2]
    # body-frame rate of the angular momentum: I Omega_t + Omega x I Omega
    IO = np.zeros(3)
    hb = np.zeros(3)
    for i in range(3):
        IO[i] = Ib[i, 0] * Om[0] + Ib[i, 1] * Om[1] + Ib[i, 2] * Om[2]
    for i in range(3):
        hb[i] = (Ib[i, 0] * (c0 * Om[0] + ph[9]) + Ib[i, 1] * (c0 * Om[1] + ph[10])
                 + Ib[i, 2] * (c0 * Om[2] + ph[11]))
    hb[0] += Om[1] * IO[2] - Om[2] * IO[1]
    hb[1] += Om[2] * IO[0] - Om[0] * IO[2]
    hb[2] += Om[0] * IO[1] - Om[1] * IO[0]
    # applied moment about c: M + (P - c) x F_applied, minus the inertial moment
    d0 = pos[0] - cm[0]
    d1 = pos[1] - cm[1]
    d2 = pos[2] - cm[2]
    f0 = plat[PL_FORCE]
    f1 = plat[PL_FORCE + 1]
    f2 = plat[PL_FORCE + 2]
    M[0] = plat[PL_MOMENT] + d1 * f2 - d2 * f1
    M[1] = plat[PL_MOMENT + 1] + d2 * f0 - d0 * f2
    M[2] = plat[PL_MOMENT + 2] + d0 * f1 - d1 * f0
    for i in range(3):
        M[i] -= Rp[i, 0] * hb[0] + Rp[i, 1] * hb[1] + Rp[i, 2] * hb[2]
    for leg in range(n):
        y = tips[leg]
        o = 6 * leg
        for i in range(3):
            t = pos[i]
            for c in range(3):
                t += Rp[i, c] * P[leg, P_TIP + c]
            r[o + i] = (y[i] - t) / ls
        if leg_flags[leg, FL_TIP] == 1:
            for i in range(3):
                r[o + 3 + i] = y[15 + i] / ms
        else:
            Ra = P[leg, P_RA:P_RA + 9].copy().reshape((3, 3))
            Rt = _mul33(Rp, Ra)
            # Et = Rt^T R(L); residual 0.5 vee(Et - Et^T)
            Et = np.zeros((3, 3))
            for i in range(3):
                for c in range(3):
                    Et[i, c] = (Rt[0, i] * y[3 + c] + Rt[1, i] * y[6 + c]
                                + Rt[2, i] * y[9 + c])
            r[o + 3] = 0.5 * (Et[2, 1] - Et[1, 2])
            r[o + 4] = 0.5 * (Et[0, 2] - Et[2, 0])
            r[o + 5] = 0.5 * (Et[1, 0] - Et[0, 1])
        # the leg pulls the platform with -n(L) at p(L) and turns it with -m(L)
        e0 = y[0] - cm[0]
        e1 = y[1] - cm[1]
        e2 = y[2] - cm[2]
        F[0] -= y[12]
        F[1] -= y[13]
        F[2] -= y[14]
        M[0] -= e1 * y[14] - e2 * y[13] + y[15]
        M[1] -= e2 * y[12] - e0 * y[14] + y[16]
        M[2] -= e0 * y[13] - e1 * y[12] + y[17]
    o = 6 * n
    for i in range(3):
        r[o + i] = F[i] / fs
        r[o + 3 + i] = M[i] / ms


@njit(cache=True)
def step_residual(P, leg_flags, B, inertia, L, Lt, G, H, plat, ph, c0, scales, nsteps, z, r,
                  tips, Y=np.zeros((0, 1, NY_DYN)), Z=np.zeros((0, 1, NZ_DYN)),
                  g=np.zeros((0, 3))):
    """Residual r (6 n + 6) of one time step at the scaled unknowns z (6 n + 6: the
    legs' six each, then the platform origin / ls and psi); tips (n, NY_DYN) <- the legs'
    tip states. G (n, 3) the joint angles' history, H (n, STAGES nsteps, NZ_DYN) the
    rods'. When Y has n rows, the rods are recorded: Y (n, nsteps + 1, NY_DYN) the
    states at the nodes, Z (n, STAGES nsteps, NZ_DYN) (v, u, q, w) at every stage, g
    (n, 3) the joint angles."""
    n = P.shape[0]
    x = np.zeros(6)
    empty_y = np.zeros((0, NY_DYN))
    empty_z = np.zeros((0, NZ_DYN))
    record = Y.shape[0] == n
    y0 = np.zeros(NY_DYN)
    for leg in range(n):
        _leg_x(leg_flags[leg], z[6 * leg:6 * leg + 6], scales, x)
        if record:
            integrate_leg(P[leg], leg_flags[leg], B[leg], inertia[leg], L[leg], Lt[leg], x,
                          G[leg], H[leg], nsteps, c0, tips[leg], Y[leg], Z[leg])
            _base(P[leg], leg_flags[leg], x, Lt[leg], G[leg], c0, y0, g[leg])
        else:
            integrate_leg(P[leg], leg_flags[leg], B[leg], inertia[leg], L[leg], Lt[leg], x,
                          G[leg], H[leg], nsteps, c0, tips[leg], empty_y, empty_z)
    _assemble(P, leg_flags, tips, z[6 * n:], plat, ph, c0, scales, r)


@njit(cache=True)
def coarse_history(H, nsteps):
    """The history of the grid with half the steps from the full one (n, STAGES nsteps,
    NZ_DYN): a coarse step's first stage is the first fine step's, its two middle
    stages the node between its fine steps, its last the second fine step's last."""
    n = H.shape[0]
    m = nsteps // 2
    Hc = np.zeros((n, STAGES * m, NZ_DYN))
    for leg in range(n):
        for j in range(m):
            a = STAGES * 2 * j
            b = STAGES * (2 * j + 1)
            for c in range(NZ_DYN):
                Hc[leg, STAGES * j, c] = H[leg, a, c]
                Hc[leg, STAGES * j + 1, c] = H[leg, b, c]
                Hc[leg, STAGES * j + 2, c] = H[leg, b, c]
                Hc[leg, STAGES * j + 3, c] = H[leg, b + 3, c]
    return Hc


@njit(cache=True)
def step_jacobian(P, leg_flags, B, inertia, L, Lt, G, H, plat, ph, c0, scales, nsteps, z, J,
                  eps, central):
    """J <- d(residual)/d(z) by differences of step eps (scaled units), central or
    forward: twelve or six integrations per leg, each leg's tip depending on its own
    unknowns only (the leg unknowns' columns), and the platform's columns from the same
    tips."""
    n = P.shape[0]
    m = 6 * n + 6
    tips = np.zeros((n, NY_DYN))
    r0 = np.zeros(m)
    r1 = np.zeros(m)
    r2 = np.zeros(m)
    step_residual(P, leg_flags, B, inertia, L, Lt, G, H, plat, ph, c0, scales, nsteps, z, r0,
                  tips, np.zeros((0, 1, NY_DYN)), np.zeros((0, 1, NZ_DYN)),
                  np.zeros((0, 3)))
    x = np.zeros(6)
    zz = z.copy()
    saved = np.zeros(NY_DYN)
    empty_y = np.zeros((0, NY_DYN))
    empty_z = np.zeros((0, NZ_DYN))
    for leg in range(n):
        for c in range(NY_DYN):
            saved[c] = tips[leg, c]
        for j in range(6):
            col = 6 * leg + j
            for side in range(2 if central else 1):
                zz[col] = z[col] + (eps if side == 0 else -eps)
                _leg_x(leg_flags[leg], zz[6 * leg:6 * leg + 6], scales, x)
                integrate_leg(P[leg], leg_flags[leg], B[leg], inertia[leg], L[leg], Lt[leg], x,
                              G[leg], H[leg], nsteps, c0, tips[leg], empty_y, empty_z)
                _assemble(P, leg_flags, tips, zz[6 * n:], plat, ph, c0, scales,
                          r1 if side == 0 else r2)
            if central:
                for i in range(m):
                    J[i, col] = (r1[i] - r2[i]) / (2.0 * eps)
            else:
                for i in range(m):
                    J[i, col] = (r1[i] - r0[i]) / eps
            zz[col] = z[col]
        for c in range(NY_DYN):
            tips[leg, c] = saved[c]
    for j in range(6):
        col = 6 * n + j
        zz[col] = z[col] + eps
        _assemble(P, leg_flags, tips, zz[6 * n:], plat, ph, c0, scales, r1)
        zz[col] = z[col] - eps
        _assemble(P, leg_flags, tips, zz[6 * n:], plat, ph, c0, scales, r2)
        for i in range(m):
            J[i, col] = (r1[i] - r2[i]) / (2.0 * eps)  # no integration: always central
        zz[col] = z[col]


@njit(cache=True)
def _maxabs(r, wf, wm):
    """The largest |r_i| with the platform's force rows (the last six but three) divided
    by wf and its moment rows (the last three) by wm; NaN propagates."""
    v = 0.0
    m = r.size
    for i in range(m):
        a = abs(r[i])
        if i >= m - 3:
            a /= wm
        elif i >= m - 6:
            a /= wf
        if not a <= v:
            v = a
    return v


@njit(cache=True)
def step_solve(P, leg_flags, B, inertia, L, Lt, G, H, plat, ph, c0, scales, nsteps, z, Jinv,
               fresh_J, opt, info, Y, Z, g):
    """Quasi-Newton on one time step from z (updated in place): the inverse Jacobian
    Jinv (in place; recomputed by differences when fresh_J[0] is 0, which it sets to 1)
    with Broyden updates, refreshed when a step contracts by less than opt[SO_SLOW]; a
    step that raises the residual is retried on a fresh Jacobian, then halved up to
    opt[SO_BACKTRACK] times (each judged by the largest scaled residual). Converged: the
    convergence measure, the largest scaled residual with the platform's force and
    moment rows divided by opt[SO_WF] and opt[SO_WM] (_maxabs), <= opt[SO_TOL], or a
    correction <= opt[SO_STEP_TOL] with a measure <= opt[SO_LOOSE] (round-off).
    info <- [convergence measure, iterations, Jacobians, converged (1/0)]. Every
    evaluation records the rods into Y, Z, g (see step_residual), so that when the step converges they
    hold the accepted state: its last evaluation is at the accepted unknowns."""
    n = P.shape[0]
    m = 6 * n + 6
    tips = np.zeros((n, NY_DYN))
    r = np.zeros(m)
    r_new = np.zeros(m)
    J = np.zeros((m, m))
    wf = opt[SO_WF]
    wm = opt[SO_WM]
    step_residual(P, leg_flags, B, inertia, L, Lt, G, H, plat, ph, c0, scales, nsteps, z, r, tips,
                  Y, Z, g)
    res = _maxabs(r, 1.0, 1.0)  # the merit: the largest scaled residual
    conv = _maxabs(r, wf, wm)  # the convergence measure
    it = 0
    jac = 0
    fresh = False
    zt = np.zeros(m)
    s = np.zeros(m)
    Hy = np.zeros(m)
    sH = np.zeros(m)
    settled = False
    tol = opt[SO_TOL]
    maxit = int(opt[SO_MAXIT])
    while conv > tol and it < maxit:
        if fresh_J[0] == 0:
            if COARSE_J and nsteps % 2 == 0:
                step_jacobian(P, leg_flags, B, inertia, L, Lt, G, coarse_history(H, nsteps),
                              plat, ph, c0, scales, nsteps // 2, z, J, opt[SO_EPS],
                              opt[SO_CENTRAL] != 0.0)
            else:
                step_jacobian(P, leg_flags, B, inertia, L, Lt, G, H, plat, ph, c0, scales,
                              nsteps, z, J, opt[SO_EPS], opt[SO_CENTRAL] != 0.0)
            Jinv[:, :] = np.linalg.inv(J)
            fresh_J[0] = 1
            jac += 1
            fresh = True
        dz = Jinv @ r
        if not np.all(np.isfinite(dz)):
            break
        it += 1
        for i in range(m):
            zt[i] = z[i] - dz[i]
        step_residual(P, leg_flags, B, inertia, L, Lt, G, H, plat, ph, c0, scales, nsteps, zt,
                      r_new, tips, Y, Z, g)
        new = _maxabs(r_new, 1.0, 1.0)
        if not new <= max(res, opt[SO_LOOSE]):
            if not fresh:
                fresh_J[0] = 0
                continue
            ok = False
            for _ in range(int(opt[SO_BACKTRACK])):
                for i in range(m):
                    dz[i] *= 0.5
                    zt[i] = z[i] - dz[i]
                step_residual(P, leg_flags, B, inertia, L, Lt, G, H, plat, ph, c0, scales,
                              nsteps, zt, r_new, tips, Y, Z, g)
                new = _maxabs(r_new, 1.0, 1.0)
                if new <= res:
                    ok = True
                    break
            if not ok:
                break
        conv = _maxabs(r_new, wf, wm)
        for i in range(m):
            z[i] = zt[i]
        if _maxabs(dz, 1.0, 1.0) <= opt[SO_STEP_TOL] and conv <= opt[SO_LOOSE]:
            settled = True  # the correction is round-off: converged
            break
        if new > opt[SO_SLOW] * res and not fresh:
            fresh_J[0] = 0
        else:
            # the step s = -dz changed the residual by r_new - r
            for i in range(m):
                s[i] = -dz[i]
                r[i] = r_new[i] - r[i]
            broyden_update(Jinv, s, r, Hy, sH)
        fresh = False
        for i in range(m):
            r[i] = r_new[i]
        res = new
    report(info, it, conv, jac)
    info[SI_OK] = 1.0 if settled or conv <= tol else 0.0


@njit(cache=True)
def carry_history(Zc, Ac, Lold, Lnew, Zp, Hn):
    """Carry one leg's stored quantities to the material points of the next grid.

    Zc, Ac (STAGES nsteps, NZ_DYN): (v, u, q, w) at every stage of the last step and
    its history term for the next (c1 y + c2 y_prev + d1 y_t), on the old grid of length
    Lold. The rod feeds through its base, so material keeps its distance from the tip:
    the point at s on the new grid (length Lnew) was at s - (Lnew - Lold) on the old one
    (clamped to the base: material still in the base had the base's values). Zp, Hn <-
    both there, each stage's values interpolated among the same stage of the other
    steps (cubic Lagrange; a copy when the length does not change)."""
    nsteps = Zc.shape[0] // STAGES
    ho = Lold / nsteps
    hn = Lnew / nsteps
    shift = Lnew - Lold
    for st in range(STAGES):
        off = STAGE_AT[st]
        for j in range(nsteps):
            k = STAGES * j + st
            t = ((j + off) * hn - shift) / ho - off
            if t <= 0.0:
                t = 0.0
            if t >= nsteps - 1:
                t = nsteps - 1.0
            i = int(np.floor(t))
            f = t - i
            if f < 1e-13 or nsteps < 4:
                i = min(int(np.rint(t)), nsteps - 1)
                for c in range(NZ_DYN):
                    Zp[k, c] = Zc[STAGES * i + st, c]
                    Hn[k, c] = Ac[STAGES * i + st, c]
                continue
            i0 = min(max(i - 1, 0), nsteps - 4)
            u = t - i0
            w0 = -(u - 1.0) * (u - 2.0) * (u - 3.0) / 6.0
            w1 = u * (u - 2.0) * (u - 3.0) / 2.0
            w2 = -u * (u - 1.0) * (u - 3.0) / 2.0
            w3 = u * (u - 1.0) * (u - 2.0) / 6.0
            a0 = STAGES * i0 + st
            a1 = a0 + STAGES
            a2 = a1 + STAGES
            a3 = a2 + STAGES
            for c in range(NZ_DYN):
                Zp[k, c] = w0 * Zc[a0, c] + w1 * Zc[a1, c] + w2 * Zc[a2, c] + w3 * Zc[a3, c]
                Hn[k, c] = w0 * Ac[a0, c] + w1 * Ac[a1, c] + w2 * Ac[a2, c] + w3 * Ac[a3, c]


@njit(cache=True)
def _history_into(y, h, y_prev, coef, out):
    """out <- the BDF-alpha history for the next step, c1 y + c2 y_prev + d1 (c0 y + h),
    of a quantity y solved with history h and worth y_prev a step before (arrays of one
    shape; out may be h itself); coef = (c0, c1, c2, d1). Then y_prev <- y."""
    c0, c1, c2, d1 = coef[0], coef[1], coef[2], coef[3]
    a = y.ravel()
    b = h.ravel()
    p = y_prev.ravel()
    o = out.ravel()
    for i in range(a.size):
        o[i] = c1 * a[i] + c2 * p[i] + d1 * (c0 * a[i] + b[i])
        p[i] = a[i]


@njit(cache=True)
def next_histories(coef, Z, H, Zp, A, g, G, gprev, zq, ph, zqprev, L, Lh, Lprev):
    """After a converged step, every time-differentiated quantity's history for the next
    one (_history_into, in place): the rods' stage values Z with the history H they were
    solved with and their values Zp a step before, carried to this grid, give A (H, Zp
    untouched except Zp <- Z); the joint angles g (G, gprev), the platform's c, V, psi,
    Omega zq (ph, zqprev) and the lengths L (Lh, Lprev) update their history in place
    and their previous values become the current ones."""
    _history_into(Z, H, Zp, coef, A)
    _history_into(g, G, gprev, coef, G)
    _history_into(zq, ph, zqprev, coef, ph)
    _history_into(L, Lh, Lprev, coef, Lh)


@njit(cache=True)
def carry_histories(P, Zc, Ac, Lold, Lnew, Zp, Hn):
    """carry_history for every leg: arrays (n, STAGES nsteps, NZ_DYN), the legs' old and
    new (commanded) lengths (n,); the grid stretches with the rods' arc lengths, the
    lengths plus P[leg, P_LOFF]."""
    for leg in range(Zc.shape[0]):
        off = P[leg, P_LOFF]
        carry_history(Zc[leg], Ac[leg], Lold[leg] + off, Lnew[leg] + off, Zp[leg], Hn[leg])


@njit(cache=True)
def platform_poses(zp, plat, scales, pos, R, rotvec):
    """For each of k steps' scaled platform unknowns zp (k, 6): the platform's origin
    pos (k, 3) m, rotation R (k, 3, 3) = R_ref exp(hat(psi)) and its rotation vector
    (k, 3) rad."""
    psi = np.zeros(3)
    E = np.zeros((3, 3))
    Rref = plat[PL_RREF:PL_RREF + 9].copy().reshape((3, 3))
    for f in range(zp.shape[0]):
        for c in range(3):
            pos[f, c] = zp[f, c] * scales[0]
            psi[c] = zp[f, 3 + c]
        _rodrigues(psi, E)
        Rp = _mul33(Rref, E)
        for i in range(3):
            for c in range(3):
                R[f, i, c] = Rp[i, c]
        _log_so3(Rp, rotvec[f])


@njit(cache=True)
def platform_state(zp, plat, ph, c0, scales, out):
    """out (NPZ) <- the platform's c, V, psi, Omega at the scaled unknowns zp (6)."""
    psi = np.zeros(3)
    for c in range(3):
        psi[c] = zp[3 + c]
    E = np.zeros((3, 3))
    _rodrigues(psi, E)
    Rp = _mul33(plat[PL_RREF:PL_RREF + 9].copy().reshape((3, 3)), E)
    Jr = np.zeros((3, 3))
    _right_jacobian(psi, Jr)
    pt = np.zeros(3)
    for i in range(3):
        cm = zp[i] * scales[0]
        for c in range(3):
            cm += Rp[i, c] * plat[PL_COM + c]
        out[i] = cm
        out[3 + i] = c0 * cm + ph[i]
        out[6 + i] = psi[i]
        pt[i] = c0 * psi[i] + ph[6 + i]
    for i in range(3):
        out[9 + i] = Jr[i, 0] * pt[0] + Jr[i, 1] * pt[1] + Jr[i, 2] * pt[2]


@njit(cache=True)
def energy(P, inertia, L, Y, Z, zq, plat):
    """Mechanical energy (J) of a recorded step: the rods' strain and kinetic energy
    (the RK4 weights on the stages: the integrator's own quadrature) and the potential of their dead distributed
    force (-f . p, Simpson on the nodes; needs an even number of steps), plus the
    platform's kinetic energy and the potential of its weight and of the applied force
    (-F . c, the force taken at the centre of mass: exact for a constant force and a
    platform whose com is its frame's origin). zq (NPZ): c, V, psi, Omega."""
    n = P.shape[0]
    total = 0.0
    for leg in range(n):
        N = Y.shape[1] - 1
        h = (L[leg] + P[leg, P_LOFF]) / N  # the arc length, over the steps
        e = 0.0
        for k in range(Z.shape[1]):
            zk = Z[leg, k]
            d = 0.0
            for a in range(3):
                dv = zk[a] - P[leg, P_VSTAR + a]
                du = zk[3 + a] - P[leg, P_USTAR + a]
                d += dv * dv / P[leg, P_KSE_INV + a] + du * du / P[leg, P_KBT_INV + a]
                d += inertia[leg, IN_RHOA] * zk[6 + a] * zk[6 + a]
                d += inertia[leg, IN_RHOJ + a] * zk[9 + a] * zk[9 + a]
            # the scheme's weights of the stages: the quadrature of the integrator itself
            e += STAGE_B[k % STAGES] * 0.5 * d
        total += e * h
        e = 0.0
        for k in range(N + 1):
            d = 0.0
            for a in range(3):
                d -= P[leg, P_FORCE + a] * Y[leg, k, a]
            wgt = 1.0 if (k == 0 or k == N) else (4.0 if k % 2 == 1 else 2.0)
            e += wgt * d
        total += e * h / 3.0
    Ib = plat[PL_INERTIA:PL_INERTIA + 9].copy().reshape((3, 3))
    for i in range(3):
        total += 0.5 * plat[PL_MASS] * zq[3 + i] * zq[3 + i]
        total -= (plat[PL_WEIGHT + i] + plat[PL_FORCE + i]) * zq[i]
        for c in range(3):
            total += 0.5 * zq[9 + i] * Ib[i, c] * zq[9 + c]
    return total


__all__ = ["integrate_leg", "step_residual", "step_jacobian", "step_solve",
           "carry_history", "carry_histories", "next_histories", "platform_poses",
           "platform_state", "energy"]
