"""Integration of one rod (paper eqs. 1-4) with the variational equations of its base
unknowns and length, by an explicit Runge-Kutta scheme (Butcher's RK6 or classical RK4).

Rod model, one leg with arc length s in [0, L]::

    p' = R v,  R' = R hat(u),  n' = -f,  m' = -p' x n - l
    v = Kse^-1 R^T n + v*,     u = Kbt^-1 R^T m + u*

with f and l constant in the base (global) frame. Then n(s) = n(0) - f s exactly, so only
p (3), R (9, row-major) and m (3) are integrated: the state (ST = 15 values: p at 0, R at
3, m at 12). ``nsteps`` equal steps h = L / nsteps. The tangent rows (the sensitivities
to the leg's base unknowns and to L) are integrated with the same stages, so they are
the exact derivative of the discrete rod map and Newton converges quadratically; the L
sensitivity w = dY/dL at a fixed step count obeys w' = F_y w + F / L (the grid stretches
with L), with dn/dL = -f s / L.
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .rotations import _mul33, _right_jacobian, _rodrigues
from .layout import (
    CLAMPED, FL_BASE, FL_SPIN, MAXDIR, P_BASE, P_FORCE, P_KBT_INV, P_KSE_INV,
    P_LOFF, P_MOMENT, P_RB, P_USTAR, P_VSTAR, SPHERICAL, ST, X_MU, X_N, X_SPIN, X_TILT)
from .counts import leg_size


@njit(cache=True, inline="always")
def _kinematics(y, v0, v1, v2, u0, u1, u2, k):
    """k[0:12] <- p' = R v and R' = R hat(u) for a rod state y with R at y[3:12]
    (row-major); returns p' as three floats. Part of _rod_slope."""
    r00 = y[3]
    r01 = y[4]
    r02 = y[5]
    r10 = y[6]
    r11 = y[7]
    r12 = y[8]
    r20 = y[9]
    r21 = y[10]
    r22 = y[11]
    dp0 = r00 * v0 + r01 * v1 + r02 * v2
    dp1 = r10 * v0 + r11 * v1 + r12 * v2
    dp2 = r20 * v0 + r21 * v1 + r22 * v2
    k[0] = dp0
    k[1] = dp1
    k[2] = dp2
    k[3] = r01 * u2 - r02 * u1
    k[4] = r02 * u0 - r00 * u2
    k[5] = r00 * u1 - r01 * u0
    k[6] = r11 * u2 - r12 * u1
    k[7] = r12 * u0 - r10 * u2
    k[8] = r10 * u1 - r11 * u0
    k[9] = r21 * u2 - r22 * u1
    k[10] = r22 * u0 - r20 * u2
    k[11] = r20 * u1 - r21 * u0
    return dp0, dp1, dp2


@njit(cache=True, inline="always")
def _rod_slope(y, nx, ny, nz, v0, v1, v2, u0, u1, u2, P, k):
    """The rod's equations (1)-(4) at one point, the one right-hand side of the statics
    (_state_rhs) and of the dynamics (dynamics._rhs, which adds its inertial terms).

    From the state y (p at y[0:3], R row-major at y[3:12]; both layouts), the internal
    force n = (nx, ny, nz) (N, base frame) and the strains v, u (rod frame, u in 1/m):
    k[0:12] <- p' = R v and R' = R hat(u). Returns p' (three floats), then the slopes of
    the internal force and moment at rest, n' = -f and m' = n x p' - l (N/m, N m/m; base
    frame), for the caller to store where its layout keeps them (the statics keep n in
    closed form, n(s) = n(0) - f s, and store m' only). The distributed loads f and l
    (P_FORCE, P_MOMENT) enter the rod equations here: a new distributed load goes here
    (see docs/architecture.md)."""
    dp0, dp1, dp2 = _kinematics(y, v0, v1, v2, u0, u1, u2, k)
    dm0 = ny * dp2 - nz * dp1 - P[P_MOMENT]
    dm1 = nz * dp0 - nx * dp2 - P[P_MOMENT + 1]
    dm2 = nx * dp1 - ny * dp0 - P[P_MOMENT + 2]
    return (dp0, dp1, dp2, -P[P_FORCE], -P[P_FORCE + 1], -P[P_FORCE + 2], dm0, dm1,
            dm2)


@njit(cache=True, inline="always")
def _state_rhs(s, y, P, n0, k):
    """k[0:15] <- the slope of the rod state y (p, R row-major, m) at arc length s: the
    constitutive law of the statics, n in closed form (n(s) = n(0) - f s, the integral
    of _rod_slope's n' = -f), and _rod_slope. Returns (n, v, u, p') as twelve floats, for
    the tangent rows."""
    f0 = P[P_FORCE]
    f1 = P[P_FORCE + 1]
    f2 = P[P_FORCE + 2]
    r00 = y[3]
    r01 = y[4]
    r02 = y[5]
    r10 = y[6]
    r11 = y[7]
    r12 = y[8]
    r20 = y[9]
    r21 = y[10]
    r22 = y[11]
    m0 = y[12]
    m1 = y[13]
    m2 = y[14]
    # n' = -f (_rod_slope), integrated in closed form
    nx = n0[0] - f0 * s
    ny = n0[1] - f1 * s
    nz = n0[2] - f2 * s
    # v = Kse^-1 R^T n + v*,  u = Kbt^-1 R^T m + u*
    v0 = P[P_KSE_INV] * (r00 * nx + r10 * ny + r20 * nz) + P[P_VSTAR]
    v1 = P[P_KSE_INV + 1] * (r01 * nx + r11 * ny + r21 * nz) + P[P_VSTAR + 1]
    v2 = P[P_KSE_INV + 2] * (r02 * nx + r12 * ny + r22 * nz) + P[P_VSTAR + 2]
    u0 = P[P_KBT_INV] * (r00 * m0 + r10 * m1 + r20 * m2) + P[P_USTAR]
    u1 = P[P_KBT_INV + 1] * (r01 * m0 + r11 * m1 + r21 * m2) + P[P_USTAR + 1]
    u2 = P[P_KBT_INV + 2] * (r02 * m0 + r12 * m1 + r22 * m2) + P[P_USTAR + 2]
    dp0, dp1, dp2, _, _, _, dm0, dm1, dm2 = _rod_slope(y, nx, ny, nz, v0, v1, v2, u0,
                                                       u1, u2, P, k)
    k[12] = dm0
    k[13] = dm1
    k[14] = dm2
    return nx, ny, nz, v0, v1, v2, u0, u1, u2, dp0, dp1, dp2


@njit(cache=True)
def _rhs(s, Y, nd, P, n0, jL, invL, K):
    """Right-hand side of the rod state (row 0 of Y) and of nd tangent rows."""
    kse0 = P[P_KSE_INV]
    kse1 = P[P_KSE_INV + 1]
    kse2 = P[P_KSE_INV + 2]
    kbt0 = P[P_KBT_INV]
    kbt1 = P[P_KBT_INV + 1]
    kbt2 = P[P_KBT_INV + 2]
    f0 = P[P_FORCE]
    f1 = P[P_FORCE + 1]
    f2 = P[P_FORCE + 2]
    y = Y[0]
    k = K[0]
    nx, ny, nz, v0, v1, v2, u0, u1, u2, dp0, dp1, dp2 = _state_rhs(s, y, P, n0, k)
    r00 = y[3]
    r01 = y[4]
    r02 = y[5]
    r10 = y[6]
    r11 = y[7]
    r12 = y[8]
    r20 = y[9]
    r21 = y[10]
    r22 = y[11]
    m0 = y[12]
    m1 = y[13]
    m2 = y[14]
    for j in range(nd):
        t = Y[1 + j]
        # force variation: e_j for the n(0) directions, -f s / L for the length, else 0
        if j == jL:
            dnx = -f0 * s * invL
            dny = -f1 * s * invL
            dnz = -f2 * s * invL
        elif j < 3:
            dnx = 1.0 if j == 0 else 0.0
            dny = 1.0 if j == 1 else 0.0
            dnz = 1.0 if j == 2 else 0.0
        else:
            dnx = 0.0
            dny = 0.0
            dnz = 0.0
        d00 = t[3]
        d01 = t[4]
        d02 = t[5]
        d10 = t[6]
        d11 = t[7]
        d12 = t[8]
        d20 = t[9]
        d21 = t[10]
        d22 = t[11]
        dm0 = t[12]
        dm1 = t[13]
        dm2 = t[14]
        # dv = Kse^-1 (dR^T n + R^T dn), du = Kbt^-1 (dR^T m + R^T dm)
        dv0 = kse0 * (d00 * nx + d10 * ny + d20 * nz + r00 * dnx + r10 * dny + r20 * dnz)
        dv1 = kse1 * (d01 * nx + d11 * ny + d21 * nz + r01 * dnx + r11 * dny + r21 * dnz)
        dv2 = kse2 * (d02 * nx + d12 * ny + d22 * nz + r02 * dnx + r12 * dny + r22 * dnz)
        du0 = kbt0 * (d00 * m0 + d10 * m1 + d20 * m2 + r00 * dm0 + r10 * dm1 + r20 * dm2)
        du1 = kbt1 * (d01 * m0 + d11 * m1 + d21 * m2 + r01 * dm0 + r11 * dm1 + r21 * dm2)
        du2 = kbt2 * (d02 * m0 + d12 * m1 + d22 * m2 + r02 * dm0 + r12 * dm1 + r22 * dm2)
        # d(p') = dR v + R dv
        e0 = d00 * v0 + d01 * v1 + d02 * v2 + r00 * dv0 + r01 * dv1 + r02 * dv2
        e1 = d10 * v0 + d11 * v1 + d12 * v2 + r10 * dv0 + r11 * dv1 + r12 * dv2
        e2 = d20 * v0 + d21 * v1 + d22 * v2 + r20 * dv0 + r21 * dv1 + r22 * dv2
        q = K[1 + j]
        q[0] = e0
        q[1] = e1
        q[2] = e2
        # d(R') = dR hat(u) + R hat(du)
        q[3] = d01 * u2 - d02 * u1 + r01 * du2 - r02 * du1
        q[4] = d02 * u0 - d00 * u2 + r02 * du0 - r00 * du2
        q[5] = d00 * u1 - d01 * u0 + r00 * du1 - r01 * du0
        q[6] = d11 * u2 - d12 * u1 + r11 * du2 - r12 * du1
        q[7] = d12 * u0 - d10 * u2 + r12 * du0 - r10 * du2
        q[8] = d10 * u1 - d11 * u0 + r10 * du1 - r11 * du0
        q[9] = d21 * u2 - d22 * u1 + r21 * du2 - r22 * du1
        q[10] = d22 * u0 - d20 * u2 + r22 * du0 - r20 * du2
        q[11] = d20 * u1 - d21 * u0 + r20 * du1 - r21 * du0
        # d(m') = dn x p' + n x d(p')
        q[12] = dny * dp2 - dnz * dp1 + ny * e2 - nz * e1
        q[13] = dnz * dp0 - dnx * dp2 + nz * e0 - nx * e2
        q[14] = dnx * dp1 - dny * dp0 + nx * e1 - ny * e0
        if j == jL:
            for c in range(ST):
                q[c] += k[c] * invL


@njit(cache=True)
def _leg_init(P, flags, x, nd, jL, Y):
    """Base state (row 0) and initial tangents (rows 1..nd) of one leg."""
    clamped = flags[FL_BASE] == CLAMPED
    tilt = flags[FL_BASE] == SPHERICAL
    spin = (flags[FL_SPIN] != 0) and not clamped
    for r in range(1 + nd):
        for c in range(ST):
            Y[r, c] = 0.0
    y = Y[0]
    y[0] = P[P_BASE]
    y[1] = P[P_BASE + 1]
    y[2] = P[P_BASE + 2]
    if spin:
        ct = np.cos(x[X_SPIN])
        st = np.sin(x[X_SPIN])
    else:
        ct = 1.0
        st = 0.0
    # Q = Rb (times exp(hat(a)) for a spherical base); R0 = Q Rz(theta)
    Q = np.zeros((3, 3))
    for i in range(3):
        for c in range(3):
            Q[i, c] = P[P_RB + 3 * i + c]
    if tilt:
        a = np.zeros(3)
        a[0] = x[X_TILT]
        a[1] = x[X_TILT + 1]
        Ea = np.zeros((3, 3))
        _rodrigues(a, Ea)
        Q = _mul33(Q, Ea)
    for i in range(3):
        y[3 + 3 * i] = Q[i, 0] * ct + Q[i, 1] * st
        y[4 + 3 * i] = -Q[i, 0] * st + Q[i, 1] * ct
        y[5 + 3 * i] = Q[i, 2]
    if tilt:
        # m(0) = 0; dR0/da_k = Q hat(Jr(a) e_k) Rz(theta)
        Jr = np.zeros((3, 3))
        _right_jacobian(a, Jr)
        for kk in range(2):
            if 3 + kk < nd and 3 + kk != jL:
                w = np.zeros((3, 3))
                w[0, 1] = -Jr[2, kk]
                w[0, 2] = Jr[1, kk]
                w[1, 0] = Jr[2, kk]
                w[1, 2] = -Jr[0, kk]
                w[2, 0] = -Jr[1, kk]
                w[2, 1] = Jr[0, kk]
                G = _mul33(Q, w)
                t = Y[4 + kk]
                for i in range(3):
                    t[3 + 3 * i] = G[i, 0] * ct + G[i, 1] * st
                    t[4 + 3 * i] = -G[i, 0] * st + G[i, 1] * ct
                    t[5 + 3 * i] = G[i, 2]
    else:
        mu2 = x[X_MU + 2] if clamped else 0.0
        for i in range(3):
            y[12 + i] = (P[P_RB + 3 * i] * x[X_MU] + P[P_RB + 1 + 3 * i] * x[X_MU + 1]
                         + P[P_RB + 2 + 3 * i] * mu2)
        nm = 3 if clamped else 2
        for a in range(nm):
            if 3 + a < nd and 3 + a != jL:
                for i in range(3):
                    Y[4 + a, 12 + i] = P[P_RB + 3 * i + a]
    if spin and 5 < nd and jL != 5:
        # dR0/dtheta = R0 hat(e3): columns (R0[:,1], -R0[:,0], 0)
        t = Y[6]
        for i in range(3):
            t[3 + 3 * i] = y[4 + 3 * i]
            t[4 + 3 * i] = -y[3 + 3 * i]
            t[5 + 3 * i] = 0.0


# Explicit Runge-Kutta schemes (Butcher tableaus, rows by the codes layout.RK4 and
# layout.RK6), padded to 7 stages.
_TAB_STAGES = np.array([4, 7])
_TAB_A = np.zeros((2, 7, 7))
_TAB_B = np.zeros((2, 7))
_TAB_C = np.zeros((2, 7))
# classical RK4
_TAB_A[0, 1, 0] = 0.5
_TAB_A[0, 2, 1] = 0.5
_TAB_A[0, 3, 2] = 1.0
_TAB_B[0, :4] = (1 / 6, 1 / 3, 1 / 3, 1 / 6)
_TAB_C[0, :4] = (0.0, 0.5, 0.5, 1.0)
# Butcher's 7-stage, sixth-order method (Butcher 1964)
_TAB_A[1, 1, :1] = (1 / 3,)
_TAB_A[1, 2, :2] = (0.0, 2 / 3)
_TAB_A[1, 3, :3] = (1 / 12, 1 / 3, -1 / 12)
_TAB_A[1, 4, :4] = (-1 / 16, 9 / 8, -3 / 16, -3 / 8)
_TAB_A[1, 5, :5] = (0.0, 9 / 8, -3 / 8, -3 / 4, 1 / 2)
_TAB_A[1, 6, :6] = (9 / 44, -9 / 11, 63 / 44, 18 / 11, 0.0, -16 / 11)
_TAB_B[1, :7] = (11 / 120, 0.0, 27 / 40, 27 / 40, -4 / 15, -4 / 15, 11 / 120)
_TAB_C[1, :7] = (0.0, 1 / 3, 2 / 3, 1 / 3, 1 / 2, 1 / 2, 1.0)
@njit(cache=True)
def coarse_steps(nsteps):
    """Steps per leg of the coarse grid on which paths are followed (branch checks,
    sweep chains) and the tracker's Jacobian is taken: 2/5 of a solve's (8 for the
    default 20 RK6 steps, whose errors are then ~1e-2 mm on the prototype, and whose
    Jacobian differs from the fine one by ~1e-4), at least 4; a grid of 10 steps or fewer
    is used as it is."""
    return nsteps if nsteps <= 10 else max(4, nsteps * 2 // 5)


#: Work array shape for integrate(): 7 stage slopes and one stage state.
WORK_SHAPE = (8, MAXDIR + 1, ST)


@njit(cache=True, inline="always")
def _stage(y, h, A, st, k, m, yt):
    """yt[:m] = y + h sum_{j < st} A[st, j] k[j]: the state of stage st (flat views;
    zero coefficients skipped)."""
    for q in range(m):
        yt[q] = y[q]
    for j in range(st):
        a = h * A[st, j]
        if a != 0.0:
            for q in range(m):
                yt[q] += a * k[j, q]


@njit(cache=True, inline="always")
def _advance(y, h, b, ns, k, m):
    """y[:m] += h sum_j b[j] k[j]: the step's result from its ns stage slopes."""
    for j in range(ns):
        a = h * b[j]
        if a != 0.0:
            for q in range(m):
                y[q] += a * k[j, q]


@njit(cache=True)
def _integrate_state(P, n0, h, nsteps, scheme, y, k, yt, rec, record):
    """The rod state alone (no tangent rows; the residual evaluations' path, twice as
    fast as the general one): y (ST,) from the base state to the tip's by nsteps steps of
    length h; k (>= 7, ST) holds the stage slopes, yt (ST,) the stage state; rec as in
    integrate when record."""
    A = _TAB_A[scheme]
    b = _TAB_B[scheme]
    c = _TAB_C[scheme]
    ns = _TAB_STAGES[scheme]
    for i in range(nsteps):
        s = i * h
        _state_rhs(s, y, P, n0, k[0])
        for st in range(1, ns):
            _stage(y, h, A, st, k, ST, yt)
            _state_rhs(s + c[st] * h, yt, P, n0, k[st])
        _advance(y, h, b, ns, k, ST)
        if record:
            for q in range(ST):
                rec[i + 1, q] = y[q]


@njit(cache=True)
def integrate(P, flags, L, x, nsteps, scheme, nd, jL, Y, W, rec, rec_all=np.zeros((0, 1, 1))):
    """Integrate one leg from s = 0 to L (state and nd tangent rows of Y) with nsteps
    equal steps of an explicit Runge-Kutta scheme (RK4 or RK6, tableaus above).

    W is a WORK_SHAPE work array. When rec has nsteps + 1 rows, the state after each step
    is stored there (row 0 is the base); when rec_all has nsteps + 1 rows, the state and
    the tangent rows are.
    """
    _leg_init(P, flags, x, nd, jL, Y)
    n0 = x[X_N:X_N + 3]
    h = L / nsteps
    invL = 1.0 / L
    nr = 1 + nd
    m = nr * ST
    y = Y.reshape(Y.size)
    Yt = W[7]
    yt = Yt.reshape(Yt.size)
    k = W.reshape((W.shape[0], W.shape[1] * W.shape[2]))
    record = rec.shape[0] == nsteps + 1
    record_all = rec_all.shape[0] == nsteps + 1
    if record:
        for q in range(ST):
            rec[0, q] = Y[0, q]
    if nd == 0 and not record_all:
        _integrate_state(P, n0, h, nsteps, scheme, Y[0], W[:, 0, :], W[7, 0], rec, record)
        return
    A = _TAB_A[scheme]
    b = _TAB_B[scheme]
    c = _TAB_C[scheme]
    ns = _TAB_STAGES[scheme]
    if record_all:
        for r in range(nr):
            for q in range(ST):
                rec_all[0, r, q] = Y[r, q]
    for i in range(nsteps):
        s = i * h
        _rhs(s, Y, nd, P, n0, jL, invL, W[0])
        for st in range(1, ns):
            _stage(y, h, A, st, k, m, yt)
            _rhs(s + c[st] * h, Yt, nd, P, n0, jL, invL, W[st])
        _advance(y, h, b, ns, k, m)
        if record:
            for q in range(ST):
                rec[i + 1, q] = Y[0, q]
        if record_all:
            for r in range(nr):
                for q in range(ST):
                    rec_all[i + 1, r, q] = Y[r, q]


@njit(cache=True)
def rod_states(P, flags, L, x, nsteps, scheme):
    """States along one leg at the nsteps + 1 grid points: (nsteps + 1, 19) array of
    [s, p (3), R (9, row-major), n (3), m (3)], SI units, global frame; L the leg's
    commanded length (the arc length is L + P[P_LOFF])."""
    L = L + P[P_LOFF]
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    rec = np.zeros((nsteps + 1, ST))
    integrate(P, flags, L, x, nsteps, scheme, np.int64(0), np.int64(-1), Y, W, rec,
              np.zeros((0, 1, 1)))
    out = np.zeros((nsteps + 1, 19))
    h = L / nsteps
    for i in range(nsteps + 1):
        s = i * h
        out[i, 0] = s
        for c in range(12):
            out[i, 1 + c] = rec[i, c]
        for c in range(3):
            out[i, 13 + c] = x[X_N + c] - P[P_FORCE + c] * s
            out[i, 16 + c] = rec[i, 12 + c]
    return out


@njit(cache=True)
def leg_tangents_along(P, flags, L, x, nsteps, scheme):
    """State and the tangents to the leg's k base unknowns after every step:
    (nsteps + 1, 1 + k, ST), row 0 the state, rows 1.. d/d(unknown j) (unscaled); L the
    leg's commanded length (the arc length is L + P[P_LOFF])."""
    L = L + P[P_LOFF]
    k = leg_size(flags)
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    out = np.zeros((nsteps + 1, 1 + k, ST))
    integrate(P, flags, L, x, nsteps, scheme, k, np.int64(-1), Y, W, np.zeros((0, ST)), out)
    return out
