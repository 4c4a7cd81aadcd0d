"""Compiled hot code: Cosserat-rod integration with exact sensitivities, the coupled
boundary-value residual and its structured Jacobian, and the damped Newton loop.

Everything here is a numba ``@njit(cache=True)`` function on plain float64/int64 arrays.
Nothing here knows about files, units other than SI, or Python objects; ``statics.py``
packs a :class:`~pcm.design.Design` into the arrays described below.

Rod model (paper eqs. 1-4), for one leg with arc length s in [0, L]::

    p' = R v,  R' = R hat(u),  n' = -f,  m' = -p' x n - l
    v = Kse^-1 R^T n + v*,     u = Kbt^-1 R^T m + u*

with f and l constant in the base (global) frame. Then n(s) = n(0) - f s exactly, so only
p (3), R (9, row-major) and m (3) are integrated: a 15-vector per leg.

Integration is an explicit Runge-Kutta scheme (Butcher's sixth-order RK6 by default, or
classical RK4) with ``nsteps`` equal steps h = L / nsteps. The sensitivities of the tip
state to the leg's base unknowns, and to L itself, are obtained by integrating the
variational equations with the same steps. Because explicit Runge-Kutta methods commute
with linearisation, this is the exact derivative of the discrete rod map (not an
approximation of the continuous one), and Newton converges quadratically. The L
sensitivity w = dY/dL at fixed step count obeys w' = F_y w + F / L (the grid stretches
with L), with dn/dL = -f s / L.

Leg parameter vector ``P`` (length NP), SI units, base frame unless said otherwise:
    [0:3]   base point b
    [3:12]  base frame Rb (row-major): the rod leaves the base along Rb e3
    [12:15] platform attachment point r, platform frame
    [15:24] tip frame in the platform frame Ra (row-major); clamped tip: R(L) = Rp Ra
    [24:27] diag(Kse)^-1 = 1/(G A), 1/(G A), 1/(E A)
    [27:30] diag(Kbt)^-1 = 1/(E I), 1/(E I), 1/(G J)
    [30:33] v*, rod frame
    [33:36] u*, rod frame (1/m)
    [36:39] distributed force f (N/m), global
    [39:42] distributed moment l (N m / m), global
Leg flags (int64): [base joint (TORSION_FREE, CLAMPED or SPHERICAL), tip_spherical,
spin_unknown].

Leg unknowns x (6 slots, physical units): n(0) (3, N, global), then
  clamped base: mu = x[3:6] (N m, base frame, m(0) = Rb mu), R(0) = Rb;
  torsion-free base: mu = (x[3], x[4], 0), R(0) = Rb Rz(theta);
  spherical base: m(0) = 0 and the base tilt a = (x[3], x[4], 0) (rad, a rotation vector
      in the hole frame), R(0) = Rb exp(hat(a)) Rz(theta);
where theta = x[5] is an unknown only when the base can spin and the rod is not symmetric
about its tangent (section or precurvature); otherwise theta = 0 drops out (an isotropic
straight rod spun about its tangent is the same rod).

Residuals of one leg (scaled): tip position error (p(L) - pc - Rp r) / ls (3), then
  clamped tip, full (clamped base or spin unknown): vee of the skew part of E = (Rp Ra)^T R(L)
      (3; sin(angle) * axis, zero exactly when the frames coincide)
  clamped tip, tangent only (torsion-free symmetric base): (E e3)_x, (E e3)_y (2; zero exactly
      when the rod's tip tangent is the platform's attachment normal, at any tilt)
  spherical tip, full: m(L) / ms (3);  tangent-only: (d1 . m(L), d2 . m(L)) / ms (2)
Platform balance (scaled, 6): (sum n_i(L) - F - W) / fs and
  (sum (p_i(L) - pc) x n_i(L) + m_i(L) - M - (Rp c) x W) / ms.

Scales: ls (length), fs (force), ms = fs * ls (moment). Unknowns are scaled likewise:
n(0) by fs, mu by ms, theta in rad, L and pc by ls, the platform rotation psi in rad
(Rp <- Rp exp(hat(psi)), body frame).

Global variables g (n + 6): [L_1..L_n, pc (3), psi (3)]. A solve fixes exactly n of them
(FK: all L; IK with 6 legs: the pose); the 6 free ones are eliminated by a Schur
complement over the per-leg blocks.
"""

from __future__ import annotations

import numpy as np
from ._jitcache import njit  # numba.njit with a cache that survives bad cache files

NP = 42
MAXDIR = 7  # 6 base unknowns + the length
ST = 15  # integrated state: p (3), R (9), m (3)
#: Width of a leg's row of residuals (r_all): leg residual (k <= 6), its balance
#: contribution (6), then ALIGN: the cosine of the angle between the rod's tip frame (or
#: tangent) and the one the platform holds (1 for a spherical tip). The orientation
#: residual vanishes at a half turn too (sin = 0): ALIGN <= 0 marks that spurious root.
RW = 13
ALIGN = 12
#: Length of newton()'s info array: [iterations, max |scaled residual|, last step length
#: (scaled), Jacobian evaluations, Levenberg-Marquardt steps, THETA]. THETA is the
#: largest contraction |simplified correction| / |correction| of the Newton steps (0 when
#: the start met the tolerance, or each step met it at once; inf when a step had to be
#: damped or was Levenberg-Marquardt): Deuflhard's convergence monitor, an estimate of
#: half the Newton-Kantorovich quantity along the iteration.
INFO = 6
THETA = 5

# Base joint codes (leg flag 0).
TORSION_FREE = 0
CLAMPED = 1
SPHERICAL = 2

# Status codes of newton(); statics.Status gives them words.
CONVERGED = 0
MAX_ITER = 1
STALLED = 2
SINGULAR = 3
NONFINITE = 4
FLIPPED = 5  # the residual vanished at a tip frame (or the guide) turned by a half turn


@njit(cache=True)
def leg_sizes(flags):
    """(number of base unknowns, number of leg residuals) of one leg."""
    clamped = flags[0] == CLAMPED
    spin = flags[2] != 0
    k = 3 + (3 if clamped else 2) + (1 if (spin and not clamped) else 0)
    return k, k


@njit(cache=True)
def _rhs(s, Y, nd, P, n0, jL, invL, K):
    """Right-hand side of the rod state (row 0 of Y) and of nd tangent rows."""
    kse0 = P[24]
    kse1 = P[25]
    kse2 = P[26]
    kbt0 = P[27]
    kbt1 = P[28]
    kbt2 = P[29]
    f0 = P[36]
    f1 = P[37]
    f2 = P[38]
    y = Y[0]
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
    nx = n0[0] - f0 * s
    ny = n0[1] - f1 * s
    nz = n0[2] - f2 * s
    # v = Kse^-1 R^T n + v*,  u = Kbt^-1 R^T m + u*
    v0 = kse0 * (r00 * nx + r10 * ny + r20 * nz) + P[30]
    v1 = kse1 * (r01 * nx + r11 * ny + r21 * nz) + P[31]
    v2 = kse2 * (r02 * nx + r12 * ny + r22 * nz) + P[32]
    u0 = kbt0 * (r00 * m0 + r10 * m1 + r20 * m2) + P[33]
    u1 = kbt1 * (r01 * m0 + r11 * m1 + r21 * m2) + P[34]
    u2 = kbt2 * (r02 * m0 + r12 * m1 + r22 * m2) + P[35]
    # p' = R v
    dp0 = r00 * v0 + r01 * v1 + r02 * v2
    dp1 = r10 * v0 + r11 * v1 + r12 * v2
    dp2 = r20 * v0 + r21 * v1 + r22 * v2
    k = K[0]
    k[0] = dp0
    k[1] = dp1
    k[2] = dp2
    # R' = R hat(u)
    k[3] = r01 * u2 - r02 * u1
    k[4] = r02 * u0 - r00 * u2
    k[5] = r00 * u1 - r01 * u0
    k[6] = r11 * u2 - r12 * u1
    k[7] = r12 * u0 - r10 * u2
    k[8] = r10 * u1 - r11 * u0
    k[9] = r21 * u2 - r22 * u1
    k[10] = r22 * u0 - r20 * u2
    k[11] = r20 * u1 - r21 * u0
    # m' = n x p' - l
    k[12] = ny * dp2 - nz * dp1 - P[39]
    k[13] = nz * dp0 - nx * dp2 - P[40]
    k[14] = nx * dp1 - ny * dp0 - P[41]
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
def _mul33(A, B):
    """A B for 3 x 3 arrays."""
    C = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return C


@njit(cache=True)
def _leg_init(P, flags, x, nd, jL, Y):
    """Base state (row 0) and initial tangents (rows 1..nd) of one leg."""
    clamped = flags[0] == CLAMPED
    tilt = flags[0] == SPHERICAL
    spin = (flags[2] != 0) and not clamped
    for r in range(1 + nd):
        for c in range(ST):
            Y[r, c] = 0.0
    y = Y[0]
    y[0] = P[0]
    y[1] = P[1]
    y[2] = P[2]
    if spin:
        ct = np.cos(x[5])
        st = np.sin(x[5])
    else:
        ct = 1.0
        st = 0.0
    # Q = Rb (times exp(hat(a)) for a spherical base); R0 = Q Rz(theta)
    Q = np.zeros((3, 3))
    for i in range(3):
        for c in range(3):
            Q[i, c] = P[3 + 3 * i + c]
    if tilt:
        a = np.zeros(3)
        a[0] = x[3]
        a[1] = x[4]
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
        mu2 = x[5] if clamped else 0.0
        for i in range(3):
            y[12 + i] = P[3 + 3 * i] * x[3] + P[4 + 3 * i] * x[4] + P[5 + 3 * i] * mu2
        nm = 3 if clamped else 2
        for a in range(nm):
            if 3 + a < nd and 3 + a != jL:
                for i in range(3):
                    Y[4 + a, 12 + i] = P[3 + 3 * i + a]
    if spin and 5 < nd and jL != 5:
        # dR0/dtheta = R0 hat(e3): columns (R0[:,1], -R0[:,0], 0)
        t = Y[6]
        for i in range(3):
            t[3 + 3 * i] = y[4 + 3 * i]
            t[4 + 3 * i] = -y[3 + 3 * i]
            t[5 + 3 * i] = 0.0


# Explicit Runge-Kutta schemes (Butcher tableaus), padded to 7 stages.
RK4 = 0
RK6 = 1
SCHEME_NAMES = ("rk4", "rk6")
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
#: Work array shape for integrate(): 7 stage slopes and one stage state.
WORK_SHAPE = (8, MAXDIR + 1, ST)


@njit(cache=True)
def _axpy(y, h, m, out, c1, k1, c2, k2, c3, k3, c4, k4, c5, k5, c6, k6):
    """out[:m] = y + h (c1 k1 + ... + c6 k6), on flat views."""
    for q in range(m):
        out[q] = y[q] + h * (c1 * k1[q] + c2 * k2[q] + c3 * k3[q] + c4 * k4[q]
                             + c5 * k5[q] + c6 * k6[q])


@njit(cache=True)
def integrate(P, flags, L, x, nsteps, scheme, nd, jL, Y, W, rec, rec_all=np.zeros((0, 1, 1))):
    """Integrate one leg from s = 0 to L (state and nd tangent rows of Y) with nsteps
    equal steps of an explicit Runge-Kutta scheme (RK4 or RK6, tableaus above).

    W is a WORK_SHAPE work array. When rec has nsteps + 1 rows, the state after each step
    is stored there (row 0 is the base); when rec_all has nsteps + 1 rows, the state and
    the tangent rows are.
    """
    _leg_init(P, flags, x, nd, jL, Y)
    n0 = x[0:3]
    h = L / nsteps
    invL = 1.0 / L
    nr = 1 + nd
    m = nr * ST
    y = Y.reshape(Y.size)
    Yt = W[7]
    yt = Yt.reshape(Yt.size)
    k = W.reshape((W.shape[0], W.shape[1] * W.shape[2]))
    A = _TAB_A[scheme]
    b = _TAB_B[scheme]
    c = _TAB_C[scheme]
    ns = _TAB_STAGES[scheme]
    # slopes a stage does not use are multiplied by zero: clear them, so that values left
    # by an earlier (possibly diverged) integration cannot turn into NaN
    for st in range(7):
        for q in range(m):
            k[st, q] = 0.0
    record = rec.shape[0] == nsteps + 1
    record_all = rec_all.shape[0] == nsteps + 1
    if record:
        for q in range(ST):
            rec[0, q] = Y[0, q]
    if record_all:
        for r in range(nr):
            for q in range(ST):
                rec_all[0, r, q] = Y[r, q]
    for i in range(nsteps):
        s = i * h
        _rhs(s, Y, nd, P, n0, jL, invL, W[0])
        for st in range(1, ns):
            # stage state from the earlier slopes (unused coefficients are zero)
            _axpy(y, h, m, yt, A[st, 0], k[0], A[st, 1], k[1], A[st, 2], k[2],
                  A[st, 3], k[3], A[st, 4], k[4], A[st, 5], k[5])
            _rhs(s + c[st] * h, Yt, nd, P, n0, jL, invL, W[st])
        if ns == 4:
            for q in range(m):
                y[q] += h * (b[0] * k[0, q] + b[1] * k[1, q] + b[2] * k[2, q]
                             + b[3] * k[3, q])
        else:
            for q in range(m):
                y[q] += h * (b[0] * k[0, q] + b[2] * k[2, q] + b[3] * k[3, q]
                             + b[4] * k[4, q] + b[5] * k[5, q] + b[6] * k[6, q])
        if record:
            for q in range(ST):
                rec[i + 1, q] = Y[0, q]
        if record_all:
            for r in range(nr):
                for q in range(ST):
                    rec_all[i + 1, r, q] = Y[r, q]


@njit(cache=True)
def _cross_into(a0, a1, a2, b0, b1, b2, out, o):
    out[o] = a1 * b2 - a2 * b1
    out[o + 1] = a2 * b0 - a0 * b2
    out[o + 2] = a0 * b1 - a1 * b0


@njit(cache=True)
def _tip_rows(P, flags, Y, row, pc, Rp, scales, out, jac):
    """Leg residual (jac False) or its linearisation along tangent row ``row`` (jac True).

    Row 0 of Y holds the tip state. With jac True, out gets d(residual) for a unit change
    of that row's variable; the caller scales the column. The pose terms are added by
    the caller.
    """
    ls = scales[0]
    ms = scales[2]
    clamped = flags[0] == CLAMPED
    spherical = flags[1] != 0
    full = clamped or (flags[2] != 0)
    y = Y[0]
    t = Y[row]
    if not jac:
        # position residual
        for i in range(3):
            q = pc[i]
            for c in range(3):
                q += Rp[i, c] * P[12 + c]
            out[i] = (y[i] - q) / ls
    else:
        for i in range(3):
            out[i] = t[i] / ls
    # orientation / tip-moment residual
    if not spherical:
        # E = Rt^T R(L), Rt = Rp Ra;  dE = Rt^T dR(L)
        Rt = np.zeros((3, 3))
        for i in range(3):
            for c in range(3):
                a = 0.0
                for d in range(3):
                    a += Rp[i, d] * P[15 + 3 * d + c]
                Rt[i, c] = a
        E = np.zeros((3, 3))
        src = y if not jac else t
        for a in range(3):
            for b in range(3):
                e = 0.0
                for c in range(3):
                    e += Rt[c, a] * src[3 + 3 * c + b]
                E[a, b] = e
        if full:
            out[3] = 0.5 * (E[2, 1] - E[1, 2])
            out[4] = 0.5 * (E[0, 2] - E[2, 0])
            out[5] = 0.5 * (E[1, 0] - E[0, 1])
        else:
            out[3] = E[0, 2]
            out[4] = E[1, 2]
        if not jac:
            out[ALIGN] = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0) if full else E[2, 2]
    else:
        if not jac:
            out[ALIGN] = 1.0
        if full:
            for i in range(3):
                out[3 + i] = t[12 + i] / ms if jac else y[12 + i] / ms
        else:
            if not jac:
                out[3] = (y[3] * y[12] + y[6] * y[13] + y[9] * y[14]) / ms
                out[4] = (y[4] * y[12] + y[7] * y[13] + y[10] * y[14]) / ms
            else:
                out[3] = (t[3] * y[12] + t[6] * y[13] + t[9] * y[14]
                          + y[3] * t[12] + y[6] * t[13] + y[9] * t[14]) / ms
                out[4] = (t[4] * y[12] + t[7] * y[13] + t[10] * y[14]
                          + y[4] * t[12] + y[7] * t[13] + y[10] * t[14]) / ms


@njit(cache=True)
def _eval_leg(P, flags, L, x, pc, Rp, scales, nsteps, scheme, want_jac, want_L, Y, W, rec,
              r, A, B, C, Dc, rec_all=np.zeros((0, 1, 1))):
    """Integrate one leg and form its residual and, when want_jac, its Jacobian blocks.

    On return r[:k] is the leg residual and r[k:k+6] this leg's additive term of the
    platform balance (n(L) / fs and ((p(L) - pc) x n(L) + m(L)) / ms), all scaled.
    Blocks (scaled): A (k x k) leg residual vs leg unknowns; B (k x 7) leg residual vs
    [L, pc (3), psi (3)]; C (6 x k) balance vs leg unknowns; Dc (6 x 7) this leg's part
    of the balance vs [L, pc, psi]. The L columns are zero unless want_L. When rec_all
    has nsteps + 1 rows, the state and tangent rows after every step are stored there
    (see integrate).
    """
    k, kres = leg_sizes(flags)
    ls = scales[0]
    fs = scales[1]
    ms = scales[2]
    nd = 0
    jL = -1
    if want_jac:
        nd = k
        if want_L:
            jL = k
            nd = k + 1
    integrate(P, flags, L, x, nsteps, scheme, nd, jL, Y, W, rec, rec_all)
    y = Y[0]
    nLx = x[0] - P[36] * L
    nLy = x[1] - P[37] * L
    nLz = x[2] - P[38] * L
    jcol = np.zeros(6)
    bb = np.zeros(6)
    _tip_rows(P, flags, Y, 0, pc, Rp, scales, r, False)
    ax = y[0] - pc[0]
    ay = y[1] - pc[1]
    az = y[2] - pc[2]
    r[k] = nLx / fs
    r[k + 1] = nLy / fs
    r[k + 2] = nLz / fs
    _cross_into(ax, ay, az, nLx, nLy, nLz, r, k + 3)
    for i in range(3):
        r[k + 3 + i] = (r[k + 3 + i] + y[12 + i]) / ms
    if not want_jac:
        return
    # columns: leg unknowns, then the length
    for j in range(nd):
        if j == jL:
            dnx = -P[36]
            dny = -P[37]
            dnz = -P[38]
            scale = ls
        elif j < 3:
            dnx = 1.0 if j == 0 else 0.0
            dny = 1.0 if j == 1 else 0.0
            dnz = 1.0 if j == 2 else 0.0
            scale = fs
        else:
            dnx = 0.0
            dny = 0.0
            dnz = 0.0
            scale = _unknown_scale(j, flags[0], scales)
        _tip_rows(P, flags, Y, 1 + j, pc, Rp, scales, jcol, True)
        t = Y[1 + j]
        # balance: dn / fs;  (dp x n + a x dn + dm) / ms
        bb[0] = dnx / fs
        bb[1] = dny / fs
        bb[2] = dnz / fs
        bb[3] = (t[1] * nLz - t[2] * nLy + ay * dnz - az * dny + t[12]) / ms
        bb[4] = (t[2] * nLx - t[0] * nLz + az * dnx - ax * dnz + t[13]) / ms
        bb[5] = (t[0] * nLy - t[1] * nLx + ax * dny - ay * dnx + t[14]) / ms
        if j == jL:
            for i in range(kres):
                B[i, 0] = jcol[i] * scale
            for i in range(6):
                Dc[i, 0] = bb[i] * scale
        else:
            for i in range(kres):
                A[i, j] = jcol[i] * scale
            for i in range(6):
                C[i, j] = bb[i] * scale
    if not want_L:
        for i in range(kres):
            B[i, 0] = 0.0
        for i in range(6):
            Dc[i, 0] = 0.0
    # pose columns of the leg residual: d/dpc = -I (times ls / ls), d/dpsi_k
    for i in range(kres):
        for c in range(6):
            B[i, 1 + c] = 0.0
    for i in range(3):
        B[i, 1 + i] = -1.0
    for kk in range(3):
        # d(Rp r)/dpsi_k = Rp (e_k x r)
        ex = np.zeros(3)
        ex[kk] = 1.0
        cr = np.zeros(3)
        _cross_into(ex[0], ex[1], ex[2], P[12], P[13], P[14], cr, 0)
        for i in range(3):
            B[i, 4 + kk] = -(Rp[i, 0] * cr[0] + Rp[i, 1] * cr[1] + Rp[i, 2] * cr[2]) / ls
    if flags[1] == 0:
        # clamped tip: dE = -hat(w) E with w = Ra^T e_k (row k of Ra)
        full = kres == 6
        E = np.zeros((3, 3))
        for a in range(3):
            for b in range(3):
                e = 0.0
                for c in range(3):
                    rt = 0.0
                    for d in range(3):
                        rt += Rp[c, d] * P[15 + 3 * d + a]
                    e += rt * y[3 + 3 * c + b]
                E[a, b] = e
        for kk in range(3):
            w0 = P[15 + 3 * kk]
            w1 = P[16 + 3 * kk]
            w2 = P[17 + 3 * kk]
            dE = np.zeros((3, 3))
            for b in range(3):
                # -(w x E[:, b])
                dE[0, b] = -(w1 * E[2, b] - w2 * E[1, b])
                dE[1, b] = -(w2 * E[0, b] - w0 * E[2, b])
                dE[2, b] = -(w0 * E[1, b] - w1 * E[0, b])
            if full:
                B[3, 4 + kk] = 0.5 * (dE[2, 1] - dE[1, 2])
                B[4, 4 + kk] = 0.5 * (dE[0, 2] - dE[2, 0])
                B[5, 4 + kk] = 0.5 * (dE[1, 0] - dE[0, 1])
            else:
                B[3, 4 + kk] = dE[0, 2]
                B[4, 4 + kk] = dE[1, 2]
    # balance vs pc: -(dpc x n) / ms = hat(n) dpc / ms, times ls
    for c in range(6):
        for i in range(6):
            Dc[i, 1 + c] = 0.0
    sc = ls / ms
    Dc[3, 1] = 0.0
    Dc[3, 2] = -nLz * sc
    Dc[3, 3] = nLy * sc
    Dc[4, 1] = nLz * sc
    Dc[4, 2] = 0.0
    Dc[4, 3] = -nLx * sc
    Dc[5, 1] = -nLy * sc
    Dc[5, 2] = nLx * sc
    Dc[5, 3] = 0.0


@njit(cache=True)
def _platform_terms(load, pc, Rp, scales, bal, Dp):
    """Subtract the platform's applied loads from the balance and add their pose terms.

    load = [F (3), M (3), Wt (3), c (3), ...]: force and moment at the platform-frame
    origin, platform weight and its point of application in the platform frame (the rest:
    see _hold). Dp (6 x 6) gets d(balance)/d[pc, psi] of the weight's moment (dead loads).
    """
    fs = scales[1]
    ms = scales[2]
    a = np.zeros(3)
    for i in range(3):
        a[i] = Rp[i, 0] * load[9] + Rp[i, 1] * load[10] + Rp[i, 2] * load[11]
    wx = load[6]
    wy = load[7]
    wz = load[8]
    bal[0] -= (load[0] + wx) / fs
    bal[1] -= (load[1] + wy) / fs
    bal[2] -= (load[2] + wz) / fs
    mw = np.zeros(3)
    _cross_into(a[0], a[1], a[2], wx, wy, wz, mw, 0)
    for i in range(3):
        bal[3 + i] -= (load[3 + i] + mw[i]) / ms
    for i in range(6):
        for c in range(6):
            Dp[i, c] = 0.0
    for kk in range(3):
        # d(Rp c)/dpsi_k = Rp (e_k x c);  d(-(a x W)) = -(da x W)
        e = np.zeros(3)
        e[kk] = 1.0
        ec = np.zeros(3)
        _cross_into(e[0], e[1], e[2], load[9], load[10], load[11], ec, 0)
        da = np.zeros(3)
        for i in range(3):
            da[i] = Rp[i, 0] * ec[0] + Rp[i, 1] * ec[1] + Rp[i, 2] * ec[2]
        dm = np.zeros(3)
        _cross_into(da[0], da[1], da[2], wx, wy, wz, dm, 0)
        for i in range(3):
            Dp[3 + i, 3 + kk] = -dm[i] / ms


@njit(cache=True)
def _lu_factor(A, n, piv):
    """LU factorisation with partial pivoting of A[:n, :n], in place (pivots in piv).

    Returns False when a pivot is zero, not finite, or below 1e-14 of the largest entry
    (numerically singular).
    """
    amax = 0.0
    for i in range(n):
        for j in range(n):
            v = abs(A[i, j])
            if v > amax:
                amax = v
    if not (amax > 0.0) or not np.isfinite(amax):
        return False
    for c in range(n):
        p = c
        best = abs(A[c, c])
        for i in range(c + 1, n):
            v = abs(A[i, c])
            if v > best:
                best = v
                p = i
        if not (best > 1e-14 * amax):
            return False
        piv[c] = p
        if p != c:
            for j in range(n):
                tmp = A[c, j]
                A[c, j] = A[p, j]
                A[p, j] = tmp
        inv = 1.0 / A[c, c]
        for i in range(c + 1, n):
            f = A[i, c] * inv
            A[i, c] = f
            if f != 0.0:
                for j in range(c + 1, n):
                    A[i, j] -= f * A[c, j]
    return True


@njit(cache=True)
def _lu_apply(A, n, piv, Bm, nr):
    """Solve with the factors from _lu_factor: Bm[:n, :nr] <- A^-1 Bm, in place.

    The factors satisfy P A = L U with every row swap applied to the whole rows, so all
    swaps are applied to Bm first, then the forward substitution.
    """
    for c in range(n):
        p = piv[c]
        if p != c:
            for j in range(nr):
                tmp = Bm[c, j]
                Bm[c, j] = Bm[p, j]
                Bm[p, j] = tmp
    for c in range(n):
        for i in range(c + 1, n):
            f = A[i, c]
            if f != 0.0:
                for j in range(nr):
                    Bm[i, j] -= f * Bm[c, j]
    for c in range(n - 1, -1, -1):
        inv = 1.0 / A[c, c]
        for j in range(nr):
            v = Bm[c, j]
            for i in range(c + 1, n):
                v -= A[c, i] * Bm[i, j]
            Bm[c, j] = v * inv


@njit(cache=True)
def _lu_solve(A, Bm, n, nr):
    """Solve A[:n,:n] X = Bm[:n,:nr] in place (A overwritten). False if singular."""
    piv = np.zeros(n, dtype=np.int64)
    if not _lu_factor(A, n, piv):
        return False
    _lu_apply(A, n, piv, Bm, nr)
    return True


@njit(cache=True)
def evaluate(Pm, Fm, L, X, pc, Rp, load, scales, nsteps, scheme, want_jac, want_L,
             r_all, A_all, B_all, C_all, D_all, Y, W):
    """Residual of the whole robot and, when want_jac, all Jacobian blocks.

    r_all (n, RW): per leg [leg residual (k), balance contribution (6)], zero padded,
    and the tip alignment at ALIGN;
    A_all (n, 6, 6), B_all (n, 6, 7), C_all (n, 6, 6); D_all (6, n + 6): balance vs
    [L_1..L_n, pc, psi]. Returns the balance residual (6,).
    """
    n = Pm.shape[0]
    bal = np.zeros(6)
    rec = np.zeros((0, ST))
    Dc = np.zeros((6, 7))
    if want_jac:
        for i in range(6):
            for c in range(n + 6):
                D_all[i, c] = 0.0
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        _eval_leg(Pm[leg], Fm[leg], L[leg], X[leg], pc, Rp, scales, nsteps, scheme, want_jac,
                  want_L, Y, W, rec, r_all[leg], A_all[leg], B_all[leg], C_all[leg], Dc)
        for i in range(6):
            bal[i] += r_all[leg, k + i]
        if want_jac:
            for i in range(6):
                D_all[i, leg] = Dc[i, 0]
                for c in range(6):
                    D_all[i, n + c] += Dc[i, 1 + c]
    Dp = np.zeros((6, 6))
    _platform_terms(load, pc, Rp, scales, bal, Dp)
    if want_jac:
        for i in range(6):
            for c in range(6):
                D_all[i, n + c] += Dp[i, c]
    _hold(load, pc, Rp, scales, bal, C_all, D_all, want_jac, n)
    return bal


@njit(cache=True)
def _hold(load, pc, Rp, scales, bal, C_all, D_all, want_jac, n):
    """A guide holding platform coordinates: load[12:18] marks the held ones (x, y, z,
    then rx, ry, rz together), load[18:21] the position and load[21:30] the rotation
    (row-major) they are held at. Each held balance row is replaced by its constraint:
    (pc_i - target_i) / ls, or for the rotation vee(skew(Rt^T Rp)) (zero when the
    frames coincide; its derivative along psi is (tr(E) I - E^T) / 2, E = Rt^T Rp). The
    guide's reaction carries the replaced balance."""
    ls = scales[0]
    for i in range(3):
        if load[12 + i] != 0.0:
            bal[i] = (pc[i] - load[18 + i]) / ls
            if want_jac:
                for c in range(n + 6):
                    D_all[i, c] = 0.0
                D_all[i, n + i] = 1.0 / ls
                for leg in range(n):
                    for q in range(6):
                        C_all[leg, i, q] = 0.0
    if load[15] != 0.0:
        E = np.zeros((3, 3))
        for a in range(3):
            for b in range(3):
                e = 0.0
                for c in range(3):
                    e += load[21 + 3 * c + a] * Rp[c, b]
                E[a, b] = e
        bal[3] = 0.5 * (E[2, 1] - E[1, 2])
        bal[4] = 0.5 * (E[0, 2] - E[2, 0])
        bal[5] = 0.5 * (E[1, 0] - E[0, 1])
        if want_jac:
            tr = E[0, 0] + E[1, 1] + E[2, 2]
            for i in range(3):
                for c in range(n + 6):
                    D_all[3 + i, c] = 0.0
                for c in range(3):
                    D_all[3 + i, n + 3 + c] = 0.5 * ((tr if i == c else 0.0) - E[c, i])
                for leg in range(n):
                    for q in range(6):
                        C_all[leg, 3 + i, q] = 0.0


@njit(cache=True)
def _norms(Fm, r_all, bal):
    """(largest |scaled residual| (inf if any is not finite), sum of squares)."""
    n = Fm.shape[0]
    worst = 0.0
    ssq = 0.0
    for leg in range(n + 1):
        if leg < n:
            k, kres = leg_sizes(Fm[leg])
        else:
            kres = 6
        for i in range(kres):
            v = r_all[leg, i] if leg < n else bal[i]
            if not np.isfinite(v):
                return np.inf, np.inf
            worst = max(worst, abs(v))
            ssq += v * v
    return worst, ssq


@njit(cache=True)
def _flipped(Fm, r_all, load, Rp):
    """True when a clamped tip, or the guide's held rotation, sits at the spurious root
    of its orientation residual: the frames (or tangents) at 90 degrees or more apart."""
    for leg in range(Fm.shape[0]):
        if r_all[leg, ALIGN] <= 0.0:
            return True
    if load[15] != 0.0:
        tr = 0.0
        for a in range(3):
            for c in range(3):
                tr += load[21 + 3 * c + a] * Rp[c, a]
        if tr <= 1.0:
            return True
    return False


@njit(cache=True)
def _max_residual(Fm, r_all, bal):
    return _norms(Fm, r_all, bal)[0]


@njit(cache=True)
def _merit(Fm, r_all, bal):
    return _norms(Fm, r_all, bal)[1]


@njit(cache=True)
def _so3_series(w, out, a, b):
    """out = I + a hat(w) + b hat(w)^2: the form of both exp and the right Jacobian."""
    K = np.zeros((3, 3))
    K[0, 1] = -w[2]
    K[0, 2] = w[1]
    K[1, 0] = w[2]
    K[1, 2] = -w[0]
    K[2, 0] = -w[1]
    K[2, 1] = w[0]
    for i in range(3):
        for j in range(3):
            kk = 0.0
            for c in range(3):
                kk += K[i, c] * K[c, j]
            out[i, j] = (1.0 if i == j else 0.0) + a * K[i, j] + b * kk


@njit(cache=True)
def _rodrigues(w, R):
    """R = exp(hat(w)) (Rodrigues)."""
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    if t2 < 1e-16:
        _so3_series(w, R, 1.0, 0.5)
    else:
        t = np.sqrt(t2)
        _so3_series(w, R, np.sin(t) / t, (1.0 - np.cos(t)) / t2)


@njit(cache=True)
def _right_jacobian(w, Jr):
    """Right Jacobian of SO(3) (see so3.right_jacobian)."""
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    if t2 < 1e-12:
        _so3_series(w, Jr, -0.5, 1.0 / 6.0)
    else:
        t = np.sqrt(t2)
        _so3_series(w, Jr, -(1.0 - np.cos(t)) / t2, (t - np.sin(t)) / (t2 * t))


@njit(cache=True)
def _set_rotation(rot_chart, rotvec, Rbase, Rp):
    if rot_chart:
        _rodrigues(rotvec, Rp)
    else:
        for i in range(3):
            for j in range(3):
                Rp[i, j] = Rbase[i, j]


@njit(cache=True)
def _unknown_scale(i, base, scales):
    """Scale of leg unknown slot i of a leg with base joint code ``base``: force (n(0)),
    moment (mu) or angle (the spherical base's tilt, the spin theta)."""
    if i < 3:
        return scales[1]
    if base == CLAMPED or (i < 5 and base == TORSION_FREE):
        return scales[2]
    return 1.0


@njit(cache=True)
def _trial(alpha, Fm, X, L, pc, Rp, rotvec, rot_chart, dX, dy, gidx, scales,
           Xt, Lt, pct, Rpt, rvt):
    """State after a step alpha * (dX, dy) in scaled unknowns. False if a length <= 0."""
    n = Fm.shape[0]
    ls = scales[0]
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        for i in range(6):
            Xt[leg, i] = X[leg, i]
        for i in range(k):
            Xt[leg, i] = X[leg, i] + alpha * dX[leg, i] * _unknown_scale(i, Fm[leg, 0],
                                                                          scales)
        Lt[leg] = L[leg]
    dpsi = np.zeros(3)
    for i in range(3):
        pct[i] = pc[i]
        rvt[i] = rotvec[i]
    for c in range(6):
        gc = gidx[c]
        d = alpha * dy[c]
        if gc < n:
            Lt[gc] = L[gc] + d * ls
        elif gc < n + 3:
            pct[gc - n] = pc[gc - n] + d * ls
        else:
            dpsi[gc - n - 3] = d
    if rot_chart:
        for i in range(3):
            rvt[i] = rotvec[i] + dpsi[i]
        _rodrigues(rvt, Rpt)
    else:
        dR = np.zeros((3, 3))
        _rodrigues(dpsi, dR)
        for i in range(3):
            for j in range(3):
                v = 0.0
                for q in range(3):
                    v += Rp[i, q] * dR[q, j]
                Rpt[i, j] = v
    for leg in range(n):
        if not (Lt[leg] > 0.0):
            return False
    return True


@njit(cache=True)
def _global_col(leg, i, c, gidx, n, rot_chart, Jr, B_all):
    """d(leg residual i)/d(free global variable c) (scaled)."""
    gc = gidx[c]
    if gc < n:
        return B_all[leg, i, 0] if gc == leg else 0.0
    if gc < n + 3 or not rot_chart:
        return B_all[leg, i, 1 + gc - n]
    kk = gc - n - 3
    v = 0.0
    for q in range(3):
        v += B_all[leg, i, 4 + q] * Jr[q, kk]
    return v


@njit(cache=True)
def _balance_col(i, c, gidx, n, rot_chart, Jr, D_all):
    """d(balance i)/d(free global variable c) (scaled)."""
    gc = gidx[c]
    if gc >= n + 3 and rot_chart:
        kk = gc - n - 3
        v = 0.0
        for q in range(3):
            v += D_all[i, n + 3 + q] * Jr[q, kk]
        return v
    return D_all[i, gc]


@njit(cache=True)
def _schur_factor(Fm, A_all, B_all, C_all, D_all, gidx, rot_chart, Jr, Af_all, piv_all,
                  Z_all, S, Spiv):
    """Factor the structured Jacobian: LU of each leg block A_i, Z_i = A_i^-1 B_i, and the
    LU of the 6 x 6 Schur complement S = D - sum C_i Z_i. False if any is singular."""
    n = Fm.shape[0]
    for i in range(6):
        for c in range(6):
            S[i, c] = _balance_col(i, c, gidx, n, rot_chart, Jr, D_all)
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        Af = Af_all[leg]
        Z = Z_all[leg]
        for i in range(k):
            for c in range(k):
                Af[i, c] = A_all[leg, i, c]
            for c in range(6):
                Z[i, c] = _global_col(leg, i, c, gidx, n, rot_chart, Jr, B_all)
        if not _lu_factor(Af, k, piv_all[leg]):
            return False
        _lu_apply(Af, k, piv_all[leg], Z, 6)
        for i in range(6):
            for q in range(k):
                cq = C_all[leg, i, q]
                if cq != 0.0:
                    for c in range(6):
                        S[i, c] -= cq * Z[q, c]
    return _lu_factor(S, 6, Spiv)


@njit(cache=True)
def _schur_apply(Fm, r_all, bal, C_all, Af_all, piv_all, Z_all, S, Spiv, dX, dy):
    """Newton correction -J^-1 r from the factors of _schur_factor. Returns its 2-norm
    (scaled unknowns)."""
    n = Fm.shape[0]
    z0 = np.zeros((6, 1))
    rhs = np.zeros((6, 1))
    for i in range(6):
        rhs[i, 0] = -bal[i]
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        for i in range(k):
            z0[i, 0] = r_all[leg, i]
        _lu_apply(Af_all[leg], k, piv_all[leg], z0, 1)
        for i in range(k):
            dX[leg, i] = z0[i, 0]
        for i in range(6):
            for q in range(k):
                rhs[i, 0] += C_all[leg, i, q] * z0[q, 0]
    _lu_apply(S, 6, Spiv, rhs, 1)
    norm2 = 0.0
    for c in range(6):
        dy[c] = rhs[c, 0]
        norm2 += dy[c] * dy[c]
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        Z = Z_all[leg]
        for i in range(k):
            v = -dX[leg, i]
            for c in range(6):
                v -= Z[i, c] * dy[c]
            dX[leg, i] = v
            norm2 += v * v
    return np.sqrt(norm2)


@njit(cache=True)
def _dense_free(Fm, r_all, bal, A_all, B_all, C_all, D_all, gidx, rot_chart, Jr, J, r):
    """Square Jacobian in the free unknowns: rows leg residuals then balance, columns
    leg unknowns then the 6 free globals. Returns its size."""
    n = Fm.shape[0]
    nx = 0
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        nx += k
    m = nx + 6
    for i in range(m):
        for c in range(m):
            J[i, c] = 0.0
    off = 0
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        for i in range(kres):
            for c in range(k):
                J[off + i, off + c] = A_all[leg, i, c]
            for c in range(6):
                J[off + i, nx + c] = _global_col(leg, i, c, gidx, n, rot_chart, Jr, B_all)
        for i in range(6):
            for c in range(k):
                J[nx + i, off + c] = C_all[leg, i, c]
        off += k
    for i in range(6):
        for c in range(6):
            J[nx + i, nx + c] = _balance_col(i, c, gidx, n, rot_chart, Jr, D_all)
    _pack_residual(Fm, r_all, bal, r)
    return m


@njit(cache=True)
def _lm_step(Fm, J, r, m, lam, dX, dy):
    """Levenberg step (J^T J + lam I) d = -J^T r in the scaled unknowns. False if singular."""
    n = Fm.shape[0]
    G = np.zeros((m, m))
    g = np.zeros((m, 1))
    for i in range(m):
        for c in range(i, m):
            v = 0.0
            for q in range(m):
                v += J[q, i] * J[q, c]
            G[i, c] = v
            G[c, i] = v
        v = 0.0
        for q in range(m):
            v += J[q, i] * r[q]
        g[i, 0] = -v
        G[i, i] += lam
    if not _lu_solve(G, g, m, 1):
        return False
    _unpack_step(Fm, g[:, 0], dX, dy)
    return True


#: Smallest Newton damping factor tried before falling back to Levenberg-Marquardt.
LAMBDA_MIN = 1e-3
#: Largest change of a pose coordinate or length per Newton step (scaled: fractions of
#: the mean leg length, radians). Without it a cold start far from equilibrium can send
#: the platform through the base in one step and converge to a folded state.
GLOBAL_STEP_MAX = 0.25


@njit(cache=True)
def _free_index(gfree, gidx):
    """Indices of the free global variables into gidx (at most 6); returns their count."""
    m = 0
    for i in range(gfree.shape[0]):
        if gfree[i]:
            if m < 6:
                gidx[m] = i
            m += 1
    return m


@njit(cache=True)
def _commit(Fm, Xt, Lt, pct, Rpt, rvt, X, L, pc, Rp, rotvec):
    n = Fm.shape[0]
    for leg in range(n):
        for i in range(6):
            X[leg, i] = Xt[leg, i]
        L[leg] = Lt[leg]
    for i in range(3):
        pc[i] = pct[i]
        rotvec[i] = rvt[i]
        for j in range(3):
            Rp[i, j] = Rpt[i, j]


@njit(cache=True)
def newton(Pm, Fm, L, gfree, pc, Rp, rotvec, rot_chart, X, load, scales, nsteps, scheme, tol,
           maxit, info, r_out, bal_out, theta_stop=np.inf):
    """Solve the coupled boundary-value problem in place.

    Damped Newton on the exact structured Jacobian with error-oriented damping
    (Deuflhard's natural monotonicity test: a step lambda * dx is accepted when the
    simplified correction J^-1 r(x + lambda dx), computed with the same factorisation, is
    shorter than (1 - lambda / 4) |dx| in the scaled unknowns). This is insensitive to the
    very different stiffnesses of the legs (axial versus bending), where a residual-norm
    line search stalls. When damping below LAMBDA_MIN would be needed, or the structured
    factorisation is singular, a Levenberg-Marquardt step on the dense system is taken.

    gfree (n + 6, bool): which of [L_1..L_n, pc (3), rotation (3)] are unknowns; exactly
    six must be. rot_chart: when True the rotation unknowns are components of the rotation
    vector ``rotvec`` (Rp = exp(hat(rotvec))), so single components can be held fixed;
    when False the whole rotation is free and updated multiplicatively,
    Rp <- Rp exp(hat(psi)). X (n, 6) leg unknowns, L, pc, Rp, rotvec are updated.

    info (INFO,) receives [iterations, max |scaled residual|, last step length (scaled),
    number of Jacobian evaluations, number of Levenberg-Marquardt steps, THETA]; r_out
    (n, RW) and bal_out (6,) the final scaled residuals (as in ``evaluate``). Returns a
    status code (CONVERGED, MAX_ITER, STALLED, SINGULAR, NONFINITE, or FLIPPED when the
    residual vanished at a half-turn root of a tip condition: rejected, not converged).
    theta_stop: give up (STALLED) as soon as the contraction monitor THETA exceeds it
    (a damped step counts as inf); for continuation steps, which are then halved.
    """
    n = Pm.shape[0]
    ng = n + 6
    want_L = False
    for i in range(n):
        if gfree[i]:
            want_L = True
    r_all = np.zeros((n, RW))
    A_all = np.zeros((n, 6, 6))
    B_all = np.zeros((n, 6, 7))
    C_all = np.zeros((n, 6, 6))
    D_all = np.zeros((6, ng))
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    Af_all = np.zeros((n, 6, 6))
    piv_all = np.zeros((n, 6), dtype=np.int64)
    Z_all = np.zeros((n, 6, 6))
    S = np.zeros((6, 6))
    Spiv = np.zeros(6, dtype=np.int64)
    dX = np.zeros((n, 6))
    dy = np.zeros(6)
    dXb = np.zeros((n, 6))
    dyb = np.zeros(6)
    gidx = np.zeros(6, dtype=np.int64)
    if _free_index(gfree, gidx) != 6:
        info[0] = 0
        info[1] = np.inf
        return SINGULAR
    Xt = np.zeros((n, 6))
    Lt = np.zeros(n)
    pct = np.zeros(3)
    Rpt = np.zeros((3, 3))
    rvt = np.zeros(3)
    Jr = np.zeros((3, 3))
    rt_all = np.zeros((n, RW))
    Jd = np.zeros((1, 1))  # allocated at the first Levenberg-Marquardt step
    rd = np.zeros(1)
    if rot_chart:
        _rodrigues(rotvec, Rp)
    status = MAX_ITER
    it = 0
    njac = 0
    nlm = 0
    step = 0.0
    mu = -1.0
    lam_prev = 1.0
    balt = np.zeros(6)
    bal = evaluate(Pm, Fm, L, X, pc, Rp, load, scales, nsteps, scheme, True, want_L,
                   r_all, A_all, B_all, C_all, D_all, Y, W)
    njac += 1
    res = _max_residual(Fm, r_all, bal)
    phi = _merit(Fm, r_all, bal)
    theta = 0.0
    while True:
        if not np.isfinite(res):
            status = NONFINITE
            break
        if res <= tol:
            status = FLIPPED if _flipped(Fm, r_all, load, Rp) else CONVERGED
            break
        if it >= maxit:
            status = MAX_ITER
            break
        it += 1
        if rot_chart:
            _right_jacobian(rotvec, Jr)
        accepted = False
        ok = _schur_factor(Fm, A_all, B_all, C_all, D_all, gidx, rot_chart, Jr, Af_all,
                           piv_all, Z_all, S, Spiv)
        if ok:
            nrm = _schur_apply(Fm, r_all, bal, C_all, Af_all, piv_all, Z_all, S, Spiv, dX, dy)
            lam = 1.0 if lam_prev >= 1.0 else min(1.0, 4.0 * lam_prev)
            for c in range(6):
                if abs(dy[c]) * lam > GLOBAL_STEP_MAX:
                    lam = GLOBAL_STEP_MAX / abs(dy[c])
            while lam >= LAMBDA_MIN:
                if _trial(lam, Fm, X, L, pc, Rp, rotvec, rot_chart, dX, dy, gidx, scales,
                          Xt, Lt, pct, Rpt, rvt):
                    balt = evaluate(Pm, Fm, Lt, Xt, pct, Rpt, load, scales, nsteps, scheme, False,
                                    False, rt_all, A_all, B_all, C_all, D_all, Y, W)
                    rest = _max_residual(Fm, rt_all, balt)
                    if np.isfinite(rest):
                        if rest <= tol:
                            accepted = True
                            break
                        nrmb = _schur_apply(Fm, rt_all, balt, C_all, Af_all, piv_all, Z_all,
                                            S, Spiv, dXb, dyb)
                        if nrmb <= (1.0 - 0.25 * lam) * nrm:
                            accepted = True
                            theta = max(theta, nrmb / max(nrm, 1e-300))
                            break
                        # Kantorovich estimate of a better damping factor
                        d2 = 0.0
                        for leg in range(n):
                            for i in range(6):
                                v = dXb[leg, i] - (1.0 - lam) * dX[leg, i]
                                d2 += v * v
                        for c in range(6):
                            v = dyb[c] - (1.0 - lam) * dy[c]
                            d2 += v * v
                        lam_new = 0.5 * nrm * lam * lam / max(np.sqrt(d2), 1e-300)
                        lam = max(min(lam_new, 0.5 * lam), 0.1 * lam)
                        continue
                lam *= 0.5
            if accepted:
                lam_prev = lam
                step = lam * nrm
                if lam != 1.0:
                    theta = np.inf
                if theta > theta_stop:
                    status = STALLED
                    break
        if not accepted:
            theta = np.inf
            if theta_stop < np.inf:
                status = STALLED
                break
            # Levenberg-Marquardt: damped steps that stay short in the scaled unknowns
            lam_prev = LAMBDA_MIN
            if Jd.shape[0] == 1:
                Jd = np.zeros((6 * n + 6, 6 * n + 6))
                rd = np.zeros(6 * n + 6)
            msz = _dense_free(Fm, r_all, bal, A_all, B_all, C_all, D_all, gidx, rot_chart,
                              Jr, Jd, rd)
            if mu < 0.0:
                dmax = 0.0
                for c in range(msz):
                    v = 0.0
                    for q in range(msz):
                        v += Jd[q, c] * Jd[q, c]
                    dmax = max(dmax, v)
                mu = 1e-3 * dmax
            for _ in range(40):
                if _lm_step(Fm, Jd, rd, msz, mu, dX, dy) and _trial(
                        1.0, Fm, X, L, pc, Rp, rotvec, rot_chart, dX, dy, gidx, scales,
                        Xt, Lt, pct, Rpt, rvt):
                    balt = evaluate(Pm, Fm, Lt, Xt, pct, Rpt, load, scales, nsteps, scheme,
                                    False, False, rt_all, A_all, B_all, C_all, D_all, Y, W)
                    phit = _merit(Fm, rt_all, balt)
                    if np.isfinite(phit) and phit < phi:
                        accepted = True
                        mu = mu / 3.0
                        break
                mu = mu * 4.0
            nlm += 1
            if not accepted:
                status = STALLED if ok else SINGULAR
                break
            step = 0.0
            for leg in range(n):
                for i in range(6):
                    step = max(step, abs(dX[leg, i]))
            for c in range(6):
                step = max(step, abs(dy[c]))
        _commit(Fm, Xt, Lt, pct, Rpt, rvt, X, L, pc, Rp, rotvec)
        # the accepted trial's residual is known: stop there if it passes, without the
        # Jacobian at the solution
        rest = _max_residual(Fm, rt_all, balt)
        if rest <= tol:
            for leg in range(n):
                for i in range(RW):
                    r_all[leg, i] = rt_all[leg, i]
            bal = balt
            res = rest
            status = FLIPPED if _flipped(Fm, r_all, load, Rp) else CONVERGED
            break
        bal = evaluate(Pm, Fm, L, X, pc, Rp, load, scales, nsteps, scheme, True, want_L,
                       r_all, A_all, B_all, C_all, D_all, Y, W)
        njac += 1
        res = _max_residual(Fm, r_all, bal)
        phi = _merit(Fm, r_all, bal)
    info[0] = it
    info[1] = res
    info[2] = step
    info[3] = njac
    info[4] = nlm
    info[THETA] = theta
    for leg in range(n):
        for i in range(RW):
            r_out[leg, i] = r_all[leg, i]
    for i in range(6):
        bal_out[i] = bal[i]
    return status


#: Largest contraction THETA accepted by follow(): a step whose Newton iteration takes
#: full steps, each contracting by at least 4x, starts inside the Newton-Kantorovich ball
#: of the last equilibrium, where the root is unique and moves continuously with the
#: parameters along the step; otherwise the step is halved.
THETA_MAX = 0.5
#: Scaled residual to which follow() solves the points on the way (the end: tol).
FOLLOW_TOL = 1e-7
#: Smallest step of follow(), as a fraction of the whole path from g0 to g1.
FOLLOW_MIN_STEP = 1.0 / 4096.0
#: follow(): the path could not be followed to its end (a fold, or no convergence even
#: with the smallest step). Not a status of a solve: the caller decides.
PATH_ENDED = 6


@njit(cache=True)
def _set_given(gfree, g0, g1, t, L, pc, rotvec, Rp, rot_chart, n):
    """Given values at t in [0, 1] of the straight path g0 -> g1 ([L, pc, rotation
    vector]) into L, pc and the rotation (Rp from the rotation vector when it is given
    entirely; the given components of rotvec in a chart)."""
    for i in range(n + 6):
        if not gfree[i]:
            v = g0[i] + t * (g1[i] - g0[i])
            if i < n:
                L[i] = v
            elif i < n + 3:
                pc[i - n] = v
            else:
                rotvec[i - n - 3] = v
    if not gfree[n + 3] and not rot_chart:
        _rodrigues(rotvec, Rp)


@njit(cache=True)
def _log_so3(R, w):
    """w = vee(log(R)) for a rotation matrix R (angle < pi)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    a = np.arccos(c)
    f = 0.5 if a < 1e-8 else 0.5 * a / np.sin(a)
    w[0] = f * (R[2, 1] - R[1, 2])
    w[1] = f * (R[0, 2] - R[2, 0])
    w[2] = f * (R[1, 0] - R[0, 1])


@njit(cache=True)
def _state_gap(Fm, gfree, rot_chart, scales, X1, L1, pc1, Rp1, rv1, X2, L2, pc2, Rp2, rv2):
    """Distance between two states in the scaled unknowns (leg unknowns by their scales,
    free lengths and position by ls, free rotation in rad)."""
    n = Fm.shape[0]
    ls = scales[0]
    d2 = 0.0
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        for i in range(k):
            v = (X1[leg, i] - X2[leg, i]) / _unknown_scale(i, Fm[leg, 0], scales)
            d2 += v * v
        if gfree[leg]:
            v = (L1[leg] - L2[leg]) / ls
            d2 += v * v
    for i in range(3):
        if gfree[n + i]:
            v = (pc1[i] - pc2[i]) / ls
            d2 += v * v
    if rot_chart:
        for i in range(3):
            if gfree[n + 3 + i]:
                v = rv1[i] - rv2[i]
                d2 += v * v
    elif gfree[n + 3]:
        E = np.zeros((3, 3))
        for a in range(3):
            for b in range(3):
                for c in range(3):
                    E[a, b] += Rp1[c, a] * Rp2[c, b]
        w = np.zeros(3)
        _log_so3(E, w)
        d2 += w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    return np.sqrt(d2)


@njit(cache=True)
def follow(Pm, Fm, gfree, rot_chart, g0, g1, load0, load1, X, L, pc, Rp, rotvec, scales,
           nsteps, scheme, tol, maxit, info, r_out, bal_out):
    """Natural-parameter continuation along the straight path from (g0, load0) to
    (g1, load1), in place, from the converged state (X, L, pc, Rp, rotvec) at its start.

    g0, g1 (n + 6): values of [L_1..L_n, pc, rotation vector] (only the given entries,
    not gfree, are used); load0, load1: load arrays (see Design.load_vector), linearly
    interpolated. Each step predicts the unknowns by extrapolating the last two accepted
    equilibria (the first from the start alone) and corrects them by Newton. A step is
    accepted only if Newton converged with full steps, each contracting by THETA_MAX or
    better (the Newton-Kantorovich regime: the root is the unique one near the
    prediction), and the correction is shorter than the prediction's own move (a jump to
    another branch would need a long one); otherwise it is halved, down to
    FOLLOW_MIN_STEP of the path, and accepted steps double the next. info (INFO,):
    [Newton iterations, final residual, t reached, Jacobian evaluations, accepted steps,
    largest accepted THETA]. Returns CONVERGED at t = 1 (the state is the end's
    equilibrium), else PATH_ENDED (the state is the last equilibrium reached, at t =
    info[2]).
    """
    n = Pm.shape[0]
    sub = np.zeros(INFO)
    load = load0.copy()
    # the last accepted equilibrium (s) and the one before it (q), at t and t_q
    Xs = X.copy()
    Ls = L.copy()
    pcs = pc.copy()
    Rps = Rp.copy()
    rvs = rotvec.copy()
    Xq = X.copy()
    Lq = L.copy()
    pcq = pc.copy()
    Rpq = Rp.copy()
    rvq = rotvec.copy()
    Xp = X.copy()
    Lp = L.copy()
    pcp = pc.copy()
    Rpp = Rp.copy()
    rvp = rotvec.copy()
    dR = np.zeros((3, 3))
    w = np.zeros(3)
    t = 0.0
    tq = -1.0
    dt = 1.0
    its = 0
    njac = 0
    acc = 0
    worst = 0.0
    res = np.inf
    status = CONVERGED
    while t < 1.0:
        tt = min(1.0, t + dt)
        for i in range(load.shape[0]):
            load[i] = load0[i] + tt * (load1[i] - load0[i])
        # predictor: secant through the last two equilibria (rotations on SO(3))
        a = (tt - t) / (t - tq) if tq >= 0.0 else 0.0
        for leg in range(n):
            for i in range(6):
                X[leg, i] = Xs[leg, i] + a * (Xs[leg, i] - Xq[leg, i])
            L[leg] = Ls[leg] + a * (Ls[leg] - Lq[leg]) if gfree[leg] else Ls[leg]
        for i in range(3):
            pc[i] = pcs[i] + a * (pcs[i] - pcq[i]) if gfree[n + i] else pcs[i]
            rotvec[i] = rvs[i] + a * (rvs[i] - rvq[i]) if gfree[n + 3 + i] else rvs[i]
        if gfree[n + 3] and not rot_chart and a != 0.0:
            for r_ in range(3):
                for c in range(3):
                    v = 0.0
                    for q in range(3):
                        v += Rpq[q, r_] * Rps[q, c]
                    dR[r_, c] = v
            _log_so3(dR, w)
            for i in range(3):
                w[i] *= a
            _rodrigues(w, dR)
            for r_ in range(3):
                for c in range(3):
                    v = 0.0
                    for q in range(3):
                        v += Rps[r_, q] * dR[q, c]
                    Rp[r_, c] = v
        else:
            for r_ in range(3):
                for c in range(3):
                    Rp[r_, c] = Rps[r_, c]
        _set_given(gfree, g0, g1, tt, L, pc, rotvec, Rp, rot_chart, n)
        _copy_state(X, L, pc, Rp, Xp, Lp, pcp, Rpp)
        for i in range(3):
            rvp[i] = rotvec[i]
        # points on the way need not be polished: FOLLOW_TOL, and tol only at the end
        code = newton(Pm, Fm, L, gfree, pc, Rp, rotvec, rot_chart, X, load, scales, nsteps,
                      scheme, tol if tt >= 1.0 else max(tol, FOLLOW_TOL), maxit, sub, r_out,
                      bal_out, THETA_MAX)
        its += int(sub[0])
        njac += int(sub[3])
        ok = code == CONVERGED and sub[THETA] <= THETA_MAX
        if ok and a != 0.0:
            moved = _state_gap(Fm, gfree, rot_chart, scales, Xp, Lp, pcp, Rpp, rvp, Xs, Ls,
                               pcs, Rps, rvs)
            fixed = _state_gap(Fm, gfree, rot_chart, scales, X, L, pc, Rp, rotvec, Xp, Lp,
                               pcp, Rpp, rvp)
            ok = fixed <= moved
        if ok:
            _copy_state(Xs, Ls, pcs, Rps, Xq, Lq, pcq, Rpq)
            for i in range(3):
                rvq[i] = rvs[i]
            tq = t
            t = tt
            acc += 1
            worst = max(worst, sub[THETA])
            res = sub[1]
            _copy_state(X, L, pc, Rp, Xs, Ls, pcs, Rps)
            for i in range(3):
                rvs[i] = rotvec[i]
            dt = 2.0 * dt
        else:
            _copy_state(Xs, Ls, pcs, Rps, X, L, pc, Rp)
            for i in range(3):
                rotvec[i] = rvs[i]
            dt = 0.5 * dt
            if dt < FOLLOW_MIN_STEP:
                status = PATH_ENDED
                break
    if status == PATH_ENDED and acc > 0:
        # leave the residuals of the last equilibrium reached in r_out, bal_out
        for i in range(load.shape[0]):
            load[i] = load0[i] + t * (load1[i] - load0[i])
        newton(Pm, Fm, L, gfree, pc, Rp, rotvec, rot_chart, X, load, scales, nsteps,
               scheme, tol, maxit, sub, r_out, bal_out)
        res = sub[1]
    info[0] = its
    info[1] = res
    info[2] = t
    info[3] = njac
    info[4] = acc
    info[THETA] = worst
    return status


@njit(cache=True)
def jacobian_dense(Pm, Fm, L, X, pc, Rp, load, scales, nsteps, scheme):
    """Residual and full Jacobian of the coupled problem (scaled), for analysis.

    Rows: each leg's residual (k_i), then the balance (6). Columns: each leg's unknowns
    (k_i), then [L_1..L_n], then pc (3), psi (3) (body-frame rotation increment).
    """
    n = Pm.shape[0]
    nx = 0
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        nx += k
    r_all = np.zeros((n, RW))
    A_all = np.zeros((n, 6, 6))
    B_all = np.zeros((n, 6, 7))
    C_all = np.zeros((n, 6, 6))
    D_all = np.zeros((6, n + 6))
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    bal = evaluate(Pm, Fm, L, X, pc, Rp, load, scales, nsteps, scheme, True, True,
                   r_all, A_all, B_all, C_all, D_all, Y, W)
    rows = nx + 6
    cols = nx + n + 6
    J = np.zeros((rows, cols))
    r = np.zeros(rows)
    off = 0
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        for i in range(kres):
            r[off + i] = r_all[leg, i]
            for c in range(k):
                J[off + i, off + c] = A_all[leg, i, c]
            J[off + i, nx + leg] = B_all[leg, i, 0]
            for c in range(6):
                J[off + i, nx + n + c] = B_all[leg, i, 1 + c]
        for i in range(6):
            for c in range(k):
                J[nx + i, off + c] = C_all[leg, i, c]
        off += k
    for i in range(6):
        r[nx + i] = bal[i]
        for c in range(n + 6):
            J[nx + i, nx + c] = D_all[i, c]
    return r, J


@njit(cache=True)
def rod_states(P, flags, L, x, nsteps, scheme):
    """States along one leg at the nsteps + 1 grid points: (nsteps + 1, 19) array of
    [s, p (3), R (9, row-major), n (3), m (3)], SI units, global frame."""
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    rec = np.zeros((nsteps + 1, ST))
    integrate(P, flags, L, x, nsteps, scheme, 0, -1, Y, W, rec)
    out = np.zeros((nsteps + 1, 19))
    h = L / nsteps
    for i in range(nsteps + 1):
        s = i * h
        out[i, 0] = s
        for c in range(12):
            out[i, 1 + c] = rec[i, c]
        for c in range(3):
            out[i, 13 + c] = x[c] - P[36 + c] * s
            out[i, 16 + c] = rec[i, 12 + c]
    return out


# ------------------------------------------------------------------ beam-theory start

_GL_X = np.array([-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                  0.8611363115940526])
_GL_W = np.array([0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                  0.3478548451374538])


@njit(cache=True)
def beam_guess(Pm, Fm, pose, X, L):
    """Linear (Euler-Bernoulli) beam estimate of every leg for a platform pose.

    pose = [pc (3), rotation vector (3)]. Each leg is bent from its hole to its
    attachment point with the required tip tangent (clamped tip) or no tip moment
    (spherical tip), in the hole's frame: x(s) = (b s^2/2 - fx s^3/6)/EI,
    y(s) = -(a s^2/2 + fy s^3/6)/EI over the axial distance h. Writes the base unknowns
    (n(0) = Rb (fx, fy, 0), mu = (a, b, 0)) into X and the inextensible arc length
    h + (1/2) int(x'^2 + y'^2) ds into L.
    """
    n = Pm.shape[0]
    Rp = np.zeros((3, 3))
    _rodrigues(pose[3:6], Rp)
    for leg in range(n):
        P = Pm[leg]
        q = np.zeros(3)
        t = np.zeros(3)
        for i in range(3):
            v = pose[i] - P[i]
            w = 0.0
            for c in range(3):
                v += Rp[i, c] * P[12 + c]
                # tip tangent target: Rp Ra e3
                w += Rp[i, c] * P[15 + 3 * c + 2]
            q[i] = v
            t[i] = w
        d = np.zeros(3)
        tb = np.zeros(3)
        for i in range(3):
            for c in range(3):
                d[i] += P[3 + 3 * c + i] * q[c]  # Rb^T q
                tb[i] += P[3 + 3 * c + i] * t[c]
        dn = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        h = d[2] if d[2] > 0.05 * dn else dn
        EIy = 1.0 / P[28]  # bending in the x-z plane turns about y
        EIx = 1.0 / P[27]
        if Fm[leg, 1] != 0:
            fx = 3.0 * EIy * d[0] / h**3
            fy = 3.0 * EIx * d[1] / h**3
            a = -h * fy
            b = h * fx
        else:
            tz = tb[2] if abs(tb[2]) > 1e-3 else 1e-3
            tx = tb[0] / tz
            ty = tb[1] / tz
            b = EIy * (6.0 * d[0] / h**2 - 2.0 * tx / h)
            fx = EIy * (12.0 * d[0] / h**3 - 6.0 * tx / h**2)
            a = EIx * (-6.0 * d[1] / h**2 + 2.0 * ty / h)
            fy = EIx * (12.0 * d[1] / h**3 - 6.0 * ty / h**2)
        acc = 0.0
        for g in range(4):
            s = 0.5 * h * (_GL_X[g] + 1.0)
            sx = (b * s - fx * s * s / 2.0) / EIy
            sy = -(a * s + fy * s * s / 2.0) / EIx
            acc += _GL_W[g] * (sx * sx + sy * sy)
        L[leg] = h + 0.25 * h * acc
        if Fm[leg, 0] == SPHERICAL and Fm[leg, 1] == 0:
            # pinned base, clamped tip: y = a1 s + a3 s^3 per plane (no base moment),
            # y(h) = d, y'(h) = t; lateral force -6 EI a3, base tilt the slope a1
            tz = tb[2] if abs(tb[2]) > 1e-3 else 1e-3
            a3x = (tb[0] / tz - d[0] / h) / (2.0 * h * h)
            a3y = (tb[1] / tz - d[1] / h) / (2.0 * h * h)
            a1x = d[0] / h - a3x * h * h
            a1y = d[1] / h - a3y * h * h
            fx = -6.0 * EIy * a3x
            fy = -6.0 * EIx * a3y
            a = -a1y  # tilt about x turns e3 towards -y
            b = a1x
            acc = 0.0
            for g in range(4):
                s = 0.5 * h * (_GL_X[g] + 1.0)
                sx = a1x + 3.0 * a3x * s * s
                sy = a1y + 3.0 * a3y * s * s
                acc += _GL_W[g] * (sx * sx + sy * sy)
            L[leg] = h + 0.25 * h * acc
        elif Fm[leg, 0] == SPHERICAL:
            # a pin-ended strut: straight along the chord, no lateral base force; the tilt
            # a takes e3 to the chord direction (hole frame)
            fx = 0.0
            fy = 0.0
            ang = np.arccos(min(1.0, max(-1.0, d[2] / dn))) if dn > 0.0 else 0.0
            sxy = np.sqrt(d[0] * d[0] + d[1] * d[1])
            a = -ang * d[1] / sxy if sxy > 0.0 else 0.0
            b = ang * d[0] / sxy if sxy > 0.0 else 0.0
            L[leg] = dn
        for i in range(3):
            X[leg, i] = P[3 + 3 * i] * fx + P[4 + 3 * i] * fy
        X[leg, 3] = a
        X[leg, 4] = b
        X[leg, 5] = 0.0


@njit(cache=True)
def beam_pose(Pm, Fm, L, pose, free):
    """Fit the free pose coordinates (free: n + 6 mask as in newton) so that the beam
    lengths of the legs with given lengths match them: Gauss-Newton with a
    finite-difference Jacobian, least squares when the counts differ. In place; returns
    False (pose unchanged) if it produced non-finite values."""
    n = Pm.shape[0]
    nf = 0
    fp = np.zeros(6, dtype=np.int64)
    for c in range(6):
        if free[n + c]:
            fp[nf] = c
            nf += 1
    nl = 0
    rows = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if not free[i]:
            rows[nl] = i
            nl += 1
    if nf == 0 or nl == 0:
        return True
    X = np.zeros((n, 6))
    Lb = np.zeros(n)
    q = pose.copy()
    r = np.zeros(nl)
    J = np.zeros((nl, nf))
    qe = np.zeros(6)
    for it in range(20):
        beam_guess(Pm, Fm, q, X, Lb)
        worst = 0.0
        for j in range(nl):
            r[j] = Lb[rows[j]] - L[rows[j]]
            worst = max(worst, abs(r[j]))
        if not np.isfinite(worst):
            return False
        if worst < 1e-11:
            break
        for c in range(nf):
            for i in range(6):
                qe[i] = q[i]
            qe[fp[c]] += 1e-7
            beam_guess(Pm, Fm, qe, X, Lb)
            for j in range(nl):
                J[j, c] = (Lb[rows[j]] - L[rows[j]] - r[j]) / 1e-7
        dq = np.linalg.lstsq(J, r)[0]
        for c in range(nf):
            q[fp[c]] -= dq[c]
    for i in range(6):
        if not np.isfinite(q[i]):
            return False
    for i in range(6):
        pose[i] = q[i]
    return True


# ------------------------------------------------------------------ trajectory tracking

#: Quasi-Newton iterations tried per tracked solve, and the residual reduction each must
#: reach, before the tracker falls back to Newton with a fresh Jacobian.
CHORD_MAX = 8
CHORD_CONTRACTION = 0.5


@njit(cache=True)
def _pack_residual(Fm, r_all, bal, r):
    """Dense residual vector in the layout of _dense_free: leg residuals, then balance."""
    off = 0
    for leg in range(Fm.shape[0]):
        k, kres = leg_sizes(Fm[leg])
        for i in range(kres):
            r[off + i] = r_all[leg, i]
        off += kres
    for i in range(6):
        r[off + i] = bal[i]
    return off + 6


@njit(cache=True)
def _unpack_step(Fm, u, dX, dy):
    off = 0
    for leg in range(Fm.shape[0]):
        k, kres = leg_sizes(Fm[leg])
        for i in range(k):
            dX[leg, i] = u[off + i]
        off += k
    for c in range(6):
        dy[c] = u[off + c]


@njit(cache=True)
def _refresh_inverse(Pm, Fm, L, gfree, gidx, X, pc, Rp, load, scales, nsteps, scheme, H,
                     H_state, r_all, A_all, B_all, C_all, D_all, Y, W):
    """H <- exact inverse Jacobian (scaled, dense) at the current state."""
    n = Pm.shape[0]
    want_L = False
    for i in range(n):
        if gfree[i]:
            want_L = True
    bal = evaluate(Pm, Fm, L, X, pc, Rp, load, scales, nsteps, scheme, True, want_L,
                   r_all, A_all, B_all, C_all, D_all, Y, W)
    m = H.shape[0]
    Jr = np.zeros((3, 3))
    J = np.zeros((m, m))
    r = np.zeros(m)
    _dense_free(Fm, r_all, bal, A_all, B_all, C_all, D_all, gidx, False, Jr, J, r)
    for i in range(m):
        for j in range(m):
            H[i, j] = 1.0 if i == j else 0.0
    H_state[0] = 1 if _lu_solve(J, H, m, m) else 0


@njit(cache=True)
def _broyden(Pm, Fm, L, gfree, gidx, X, pc, Rp, rotvec, load, scales, nsteps, scheme, tol,
             H, r, res, r_all, A_all, B_all, C_all, D_all, Y, W):
    """Quasi-Newton iterations x <- x - H r with good-Broyden updates of H, from the
    residual r (dense layout, max norm res) at the current state. Stops at the tolerance,
    after CHORD_MAX iterations, at a step that does not reduce the residual (rejected),
    or after one that reduces it by less than CHORD_CONTRACTION. Returns (iterations,
    residual, status)."""
    n = Pm.shape[0]
    m = H.shape[0]
    step = np.zeros(m)
    r_new = np.zeros(m)
    Hy = np.zeros(m)
    sH = np.zeros(m)
    dX = np.zeros((n, 6))
    dy = np.zeros(6)
    Xt = np.zeros((n, 6))
    Lt = np.zeros(n)
    pct = np.zeros(3)
    Rpt = np.zeros((3, 3))
    rvt = np.zeros(3)
    k = 0
    for _ in range(CHORD_MAX):
        for i in range(m):
            v = 0.0
            for j in range(m):
                v += H[i, j] * r[j]
            step[i] = -v
        _unpack_step(Fm, step, dX, dy)
        if not _trial(1.0, Fm, X, L, pc, Rp, rotvec, False, dX, dy, gidx, scales,
                      Xt, Lt, pct, Rpt, rvt):
            break
        balt = evaluate(Pm, Fm, Lt, Xt, pct, Rpt, load, scales, nsteps, scheme, False,
                        False, r_all, A_all, B_all, C_all, D_all, Y, W)
        new = _max_residual(Fm, r_all, balt)
        k += 1
        if not np.isfinite(new) or new >= res:
            break
        _commit(Fm, Xt, Lt, pct, Rpt, rvt, X, L, pc, Rp, rotvec)
        _pack_residual(Fm, r_all, balt, r_new)
        # good Broyden: H <- H + (s - H y) s^T H / (s^T H y), y = r_new - r
        for i in range(m):
            v = 0.0
            for j in range(m):
                v += H[i, j] * (r_new[j] - r[j])
            Hy[i] = v
        den = 0.0
        for i in range(m):
            den += step[i] * Hy[i]
        if den != 0.0:
            for j in range(m):
                v = 0.0
                for i in range(m):
                    v += step[i] * H[i, j]
                sH[j] = v
            for i in range(m):
                f = (step[i] - Hy[i]) / den
                for j in range(m):
                    H[i, j] += f * sH[j]
        ok = new < CHORD_CONTRACTION * res
        res = new
        for i in range(m):
            r[i] = r_new[i]
        if res <= tol:
            return k, res, CONVERGED
        if not ok:
            break
    return k, res, MAX_ITER


@njit(cache=True)
def track_step(
Pm, Fm, L, gfree, pc, Rp, rotvec, X, load, scales, nsteps, scheme, tol,
               maxit, hist_X, hist_L, hist_pc, hist_R, nhist, H, H_state, info):
    """One solve of a trajectory, warm-started from the previous ones, in place.

    The given variables (lengths for FK, pose for IK: see gfree in newton) are already set
    in L / pc, Rp to the new target; the unknowns hold the previous solution. Steps:
    (1) predict the unknowns by extrapolating the last solutions along the change of the
    given variables; (2) quasi-Newton iterations with H, an approximate inverse Jacobian
    (scaled, dense) kept between calls and improved by Broyden's update after every
    step (residual evaluations only, no sensitivities); if they contract poorly, H is
    refreshed from the exact Jacobian at the current iterate and they continue. If that
    fails, the state is restored to the last solution and the status returned: the
    caller continues from there (statics' follow), so that no solve jumps branches.
    The rotation must be entirely free or entirely given (no chart); when given, it is
    passed as the rotation vector ``rotvec`` and Rp is set from it.

    hist_* (3, ...) hold the last three solutions (slot 0 the latest) and nhist[0] how
    many are valid; H (m, m) and H_state[0] = 1 when valid. info (5,): [quasi-Newton
    iterations, final max |scaled residual|, -, Jacobian evaluations, quasi-Newton
    iterations]. Returns a status code.
    """
    n = Pm.shape[0]
    ng = n + 6
    gidx = np.zeros(6, dtype=np.int64)
    if _free_index(gfree, gidx) != 6:
        return SINGULAR
    rot_free = gfree[n + 3]
    if not rot_free:
        _rodrigues(rotvec, Rp)  # the given rotation arrives as a rotation vector
    # (1) predictor: the change of the given variables as a multiple a of the last
    # step, then extrapolation of the unknowns through the last two or three solutions
    # (linear or quadratic in a, assuming steps of about equal length)
    if nhist[0] >= 2:
        num = 0.0
        den = 0.0
        for i in range(n):
            if not gfree[i]:
                dn = L[i] - hist_L[0, i]
                dp = hist_L[0, i] - hist_L[1, i]
                num += dn * dp
                den += dp * dp
        for i in range(3):
            if not gfree[n + i]:
                dn = pc[i] - hist_pc[0, i]
                dp = hist_pc[0, i] - hist_pc[1, i]
                num += dn * dp
                den += dp * dp
        if not rot_free:
            for i in range(3):
                for j in range(3):
                    dn = Rp[i, j] - hist_R[0, i, j]
                    dp = hist_R[0, i, j] - hist_R[1, i, j]
                    num += dn * dp
                    den += dp * dp
        a = num / den if den > 0.0 else 0.0
        if nhist[0] >= 3:
            w0 = (a + 1.0) * (a + 2.0) / 2.0
            w1 = -a * (a + 2.0)
            w2 = a * (a + 1.0) / 2.0
        else:
            w0 = 1.0 + a
            w1 = -a
            w2 = 0.0
        for leg in range(n):
            for i in range(6):
                X[leg, i] = (w0 * hist_X[0, leg, i] + w1 * hist_X[1, leg, i]
                             + w2 * hist_X[2, leg, i])
            if gfree[leg]:
                L[leg] = w0 * hist_L[0, leg] + w1 * hist_L[1, leg] + w2 * hist_L[2, leg]
        for i in range(3):
            if gfree[n + i]:
                pc[i] = w0 * hist_pc[0, i] + w1 * hist_pc[1, i] + w2 * hist_pc[2, i]
    r_all = np.zeros((n, RW))
    A_all = np.zeros((n, 6, 6))
    B_all = np.zeros((n, 6, 7))
    C_all = np.zeros((n, 6, 6))
    D_all = np.zeros((6, ng))
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    m = H.shape[0]
    r = np.zeros(m)
    bal = evaluate(Pm, Fm, L, X, pc, Rp, load, scales, nsteps, scheme, False, False,
                   r_all, A_all, B_all, C_all, D_all, Y, W)
    res = _max_residual(Fm, r_all, bal)
    _pack_residual(Fm, r_all, bal, r)
    qn = 0
    njac = 0
    status = MAX_ITER
    if res <= tol:
        status = CONVERGED
    for attempt in range(2):
        if status == CONVERGED:
            break
        if H_state[0] == 0 or attempt == 1:
            # H from the exact Jacobian at the current iterate
            _refresh_inverse(Pm, Fm, L, gfree, gidx, X, pc, Rp, load, scales, nsteps,
                             scheme, H, H_state, r_all, A_all, B_all, C_all, D_all, Y, W)
            njac += 1
            if H_state[0] == 0:
                break
        # (2) quasi-Newton (Broyden) iterations
        k, res, status = _broyden(Pm, Fm, L, gfree, gidx, X, pc, Rp, rotvec, load, scales,
                                  nsteps, scheme, tol, H, r, res, r_all, A_all, B_all,
                                  C_all, D_all, Y, W)
        qn += k
    if status == CONVERGED and _flipped(Fm, r_all, load, Rp):
        status = FLIPPED
    if status != CONVERGED:
        # the caller falls back to continuation from the last solution (hist slot 0),
        # restored here; H is refreshed at the next solve
        for leg in range(n):
            for i in range(6):
                X[leg, i] = hist_X[0, leg, i]
            L[leg] = hist_L[0, leg]
        for i in range(3):
            pc[i] = hist_pc[0, i]
            for j in range(3):
                Rp[i, j] = hist_R[0, i, j]
        H_state[0] = 0
    if status == CONVERGED:
        for h in range(hist_X.shape[0] - 1, 0, -1):
            for leg in range(n):
                for i in range(6):
                    hist_X[h, leg, i] = hist_X[h - 1, leg, i]
                hist_L[h, leg] = hist_L[h - 1, leg]
            for i in range(3):
                hist_pc[h, i] = hist_pc[h - 1, i]
                for j in range(3):
                    hist_R[h, i, j] = hist_R[h - 1, i, j]
        for leg in range(n):
            for i in range(6):
                hist_X[0, leg, i] = X[leg, i]
            hist_L[0, leg] = L[leg]
        for i in range(3):
            hist_pc[0, i] = pc[i]
            for j in range(3):
                hist_R[0, i, j] = Rp[i, j]
        nhist[0] = min(nhist[0] + 1, hist_X.shape[0])
    info[0] = qn
    info[1] = res
    info[3] = njac
    info[4] = qn
    return status


# ------------------------------------------------------------------ chains of solves

@njit(cache=True)
def _copy_state(X, L, pc, Rp, Xd, Ld, pcd, Rpd):
    """Copy leg unknowns, lengths, platform position and rotation into the *d arrays."""
    for leg in range(X.shape[0]):
        Ld[leg] = L[leg]
        for i in range(6):
            Xd[leg, i] = X[leg, i]
    for i in range(3):
        pcd[i] = pc[i]
        for j in range(3):
            Rpd[i, j] = Rp[i, j]


@njit(cache=True)
def solve_chain(Pm, Fm, gfree, given, load, scales, nsteps, coarse, scheme, tol, maxit,
                X, L, pc, Rp, out_X, out_L, out_pose, out_R, status, residual, iters):
    """Solve a sequence of problems in order, each continued from the last converged one.

    given (N, n + 6): per point the values of [L_1..L_n, x, y, z, rx, ry, rz] (m, rad);
    only the entries marked given (not gfree) are used; the rotation is either entirely
    given (a rotation vector) or entirely free. X, L, pc, Rp hold the start (a converged
    solution at ``given0``, the values of the point before the first; see below) and are
    updated. Each point is reached by follow() from the last converged one (so it is on
    its branch), with ``coarse`` steps per leg, then polished by Newton with ``nsteps``
    (with coarse <= 0: follow() at nsteps alone). A point that fails keeps its status
    and the next starts from the last converged one. given[0] must be the start's own
    values: it is not solved (its outputs are the start). Outputs per point: unknowns,
    lengths, platform position, rotation matrix, status code, residual, iterations.
    """
    n = Pm.shape[0]
    N = given.shape[0]
    info = np.zeros(INFO)
    rout = np.zeros((n, RW))
    bout = np.zeros(6)
    rv = np.zeros(3)
    X0 = np.zeros((n, 6))
    L0 = np.zeros(n)
    pc0 = np.zeros(3)
    R0 = np.zeros((3, 3))
    last = 0
    for k in range(N):
        if k > 0:
            _copy_state(X, L, pc, Rp, X0, L0, pc0, R0)
            for i in range(3):
                rv[i] = given[last, n + 3 + i]
            fine = nsteps if coarse <= 0 else coarse
            code = follow(Pm, Fm, gfree, False, given[last], given[k], load, load, X, L, pc,
                          Rp, rv, scales, fine, scheme, tol if coarse <= 0 else tol * 1e3,
                          maxit, info, rout, bout)
            its = int(info[0])
            if code == CONVERGED and coarse > 0:
                code = newton(Pm, Fm, L, gfree, pc, Rp, rv, False, X, load, scales, nsteps,
                              scheme, tol, maxit, info, rout, bout, THETA_MAX)
                its += int(info[0])
            if code != CONVERGED:
                status[k] = code
                residual[k] = info[1]
                iters[k] = its
                # the next point starts from the last converged state
                _copy_state(X0, L0, pc0, R0, X, L, pc, Rp)
                continue
            status[k] = CONVERGED
            residual[k] = info[1]
            iters[k] = its
            last = k
        else:
            status[k] = CONVERGED
            residual[k] = 0.0
            iters[k] = 0
        for leg in range(n):
            out_L[k, leg] = L[leg]
            for i in range(6):
                out_X[k, leg, i] = X[leg, i]
        for i in range(3):
            out_pose[k, i] = pc[i]
            for j in range(3):
                out_R[k, i, j] = Rp[i, j]


@njit(cache=True)
def leg_tangents_along(P, flags, L, x, nsteps, scheme):
    """State and the tangents to the leg's k base unknowns after every step:
    (nsteps + 1, 1 + k, ST), row 0 the state, rows 1.. d/d(unknown j) (unscaled)."""
    k, kres = leg_sizes(flags)
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    out = np.zeros((nsteps + 1, 1 + k, ST))
    integrate(P, flags, L, x, nsteps, scheme, k, -1, Y, W, np.zeros((0, ST)), out)
    return out


# ------------------------------------------------------------------ stability scan

#: Conjugate points stored per leg by verdict_scan (more are counted, not stored).
MAXCP = 8
#: A local minimum of |det M(s)| is a (double) root when it is below this fraction of
#: |det M| one grid step either side of it.
DOUBLE_ROOT = 1e-8


@njit(cache=True)
def _held_column(flags, k, y, t, ls, ms, scale, M, j):
    """Column j of M(s): the variation of position (scaled by ls) and of the held tip
    condition at s along tangent row t (state y), times the unknown's scale."""
    for i in range(3):
        M[i, j] = t[i] / ls * scale
    spherical = flags[1] != 0
    full = k == 6
    if spherical:
        if full:
            for i in range(3):
                M[3 + i, j] = t[12 + i] / ms * scale
        else:
            # (R[:, 0] . dm, R[:, 1] . dm)
            M[3, j] = (y[3] * t[12] + y[6] * t[13] + y[9] * t[14]) / ms * scale
            M[4, j] = (y[4] * t[12] + y[7] * t[13] + y[10] * t[14]) / ms * scale
    elif full:
        # vee of the skew part of R^T dR (body-frame rotation variation)
        e = np.zeros((3, 3))
        for a in range(3):
            for b in range(3):
                v = 0.0
                for c in range(3):
                    v += y[3 + 3 * c + a] * t[3 + 3 * c + b]
                e[a, b] = v
        M[3, j] = 0.5 * (e[2, 1] - e[1, 2]) * scale
        M[4, j] = 0.5 * (e[0, 2] - e[2, 0]) * scale
        M[5, j] = 0.5 * (e[1, 0] - e[0, 1]) * scale
    else:
        # (R[:, 0] . dR[:, 2], R[:, 1] . dR[:, 2])
        M[3, j] = (y[3] * t[5] + y[6] * t[8] + y[9] * t[11]) * scale
        M[4, j] = (y[4] * t[5] + y[7] * t[8] + y[10] * t[11]) * scale


@njit(cache=True)
def _det(M, k):
    """Determinant of M[:k, :k] by LU with partial pivoting (M is overwritten)."""
    d = 1.0
    for c in range(k):
        p = c
        best = abs(M[c, c])
        for i in range(c + 1, k):
            if abs(M[i, c]) > best:
                best = abs(M[i, c])
                p = i
        if best == 0.0:
            return 0.0
        if p != c:
            d = -d
            for j in range(k):
                tmp = M[c, j]
                M[c, j] = M[p, j]
                M[p, j] = tmp
        d *= M[c, c]
        for i in range(c + 1, k):
            f = M[i, c] / M[c, c]
            for j in range(c + 1, k):
                M[i, j] -= f * M[c, j]
    return d


@njit(cache=True)
def _held_det(flags, k, y, T, ls, ms, scales, M):
    """det M(s) from the state y and the k tangent rows T[0..k-1] at s."""
    for j in range(k):
        _held_column(flags, k, y, T[j], ls, ms, _unknown_scale(j, flags[0], scales), M, j)
    return _det(M, k)


@njit(cache=True)
def _held_det_at(P, flags, x, s_len, steps, scheme, scales, k, Y, W, M):
    """det M(s_len) of the rod cut at s_len (the state at s does not depend on L)."""
    integrate(P, flags, s_len, x, steps, scheme, k, -1, Y, W, np.zeros((0, ST)))
    return _held_det(flags, k, Y[0], Y[1:], scales[0], scales[2], scales, M)


@njit(cache=True)
def _sgn(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(cache=True)
def _leg_conjugate_points(P, flags, L, x, nsteps, scheme, scales, rec_all, out):
    """Conjugate points of one leg with its ends held: arc lengths s in (0, L) where
    M(s) (position and held-tip-condition variations per base-unknown variation) is
    singular, from the tangents recorded after every step (rec_all, nsteps + 1 rows).

    Candidates are grid intervals where det M(s) changes sign (a simple root) and
    interior local minima of |det M(s)| (a double root, as the two bending planes of a
    straight round rod give, touches zero without a change of sign). Each is refined on
    the rod cut at intermediate lengths: bisection on the sign (40 halvings), or
    golden-section search on |det| (40 steps), kept if |det| falls below DOUBLE_ROOT
    times its value a grid step away. Stores up to MAXCP of them in out, ascending;
    returns how many there are.
    """
    k, kres = leg_sizes(flags)
    ls = scales[0]
    ms = scales[2]
    N = nsteps
    h = L / N
    M = np.zeros((6, 6))
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    det = np.zeros(N)
    for j in range(N):
        det[j] = _held_det(flags, k, rec_all[j + 1, 0], rec_all[j + 1, 1:], ls, ms, scales,
                           M)
    count = 0
    g = (np.sqrt(5.0) - 1.0) / 2.0
    for j in range(1, N):
        a = h * j
        b = h * (j + 1)
        root = -1.0
        if _sgn(det[j]) != _sgn(det[j - 1]):
            sa = _sgn(det[j - 1])
            for _ in range(40):
                mid = 0.5 * (a + b)
                steps = max(1, int(np.round(mid / h)))
                if _sgn(_held_det_at(P, flags, x, mid, steps, scheme, scales, k, Y, W,
                                     M)) == sa:
                    a = mid
                else:
                    b = mid
            root = 0.5 * (a + b)
        elif abs(det[j]) < abs(det[j - 1]) and (j == N - 1 or abs(det[j]) <= abs(det[j + 1])):
            jn = min(j + 1, N - 1)
            lo = h * j
            hi = h * (jn + 1)
            ref = max(abs(det[j - 1]), abs(det[jn]))
            c1 = hi - g * (hi - lo)
            c2 = lo + g * (hi - lo)
            f1 = abs(_held_det_at(P, flags, x, c1, max(1, int(np.round(c1 / h))), scheme,
                                  scales, k, Y, W, M))
            f2 = abs(_held_det_at(P, flags, x, c2, max(1, int(np.round(c2 / h))), scheme,
                                  scales, k, Y, W, M))
            for _ in range(40):
                if f1 < f2:
                    hi = c2
                    c2 = c1
                    f2 = f1
                    c1 = hi - g * (hi - lo)
                    f1 = abs(_held_det_at(P, flags, x, c1, max(1, int(np.round(c1 / h))),
                                          scheme, scales, k, Y, W, M))
                else:
                    lo = c1
                    c1 = c2
                    f1 = f2
                    c2 = lo + g * (hi - lo)
                    f2 = abs(_held_det_at(P, flags, x, c2, max(1, int(np.round(c2 / h))),
                                          scheme, scales, k, Y, W, M))
            s_min = 0.5 * (lo + hi)
            if min(f1, f2) < DOUBLE_ROOT * ref and s_min < L * (1.0 - 1e-7):
                root = s_min
        if root >= 0.0:
            # the same root can be found from both sides of a grid point (a sign change
            # in one interval, a minimum of |det| in the next): keep it once
            for q in range(min(count, out.shape[0])):
                if abs(out[q] - root) <= 1e-6 * L:
                    root = -1.0
        if root >= 0.0:
            if count < out.shape[0]:
                # insertion keeps them ascending (a refined double root can precede a
                # sign change found in the same interval)
                q = count
                while q > 0 and out[q - 1] > root:
                    out[q] = out[q - 1]
                    q -= 1
                out[q] = root
            count += 1
    return count


@njit(cache=True)
def verdict_scan(Pm, Fm, L, X, pc, Rp, load, scales, nsteps, scheme, J, r, cps, ncp,
                 centres, curvature):
    """Everything the verdicts on an equilibrium need, from one integration per leg.

    J, r: the residual and full Jacobian as jacobian_dense (rows: leg residuals, then the
    balance; columns: leg unknowns, then [L_1..L_n], pc, psi); cps (n, MAXCP), ncp (n,):
    each leg's conjugate points with its ends held (_leg_conjugate_points); centres (n,
    nsteps + 1, 3): the centrelines at the grid points (m, base frame); curvature (n,):
    the largest bending curvature |u_x, u_y| of each leg on the grid (1/m).
    """
    n = Pm.shape[0]
    nx = 0
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        nx += k
    r_all = np.zeros((n, RW))
    A_all = np.zeros((n, 6, 6))
    B_all = np.zeros((n, 6, 7))
    C_all = np.zeros((n, 6, 6))
    D_all = np.zeros((6, n + 6))
    Y = np.zeros((MAXDIR + 1, ST))
    W = np.zeros(WORK_SHAPE)
    Dc = np.zeros((6, 7))
    rec = np.zeros((0, ST))
    bal = np.zeros(6)
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        rec_all = np.zeros((nsteps + 1, k + 2, ST))
        P = Pm[leg]
        _eval_leg(P, Fm[leg], L[leg], X[leg], pc, Rp, scales, nsteps, scheme, True, True,
                  Y, W, rec, r_all[leg], A_all[leg], B_all[leg], C_all[leg], Dc, rec_all)
        for i in range(6):
            bal[i] += r_all[leg, k + i]
            D_all[i, leg] = Dc[i, 0]
            for c in range(6):
                D_all[i, n + c] += Dc[i, 1 + c]
        ncp[leg] = _leg_conjugate_points(P, Fm[leg], L[leg], X[leg], nsteps, scheme,
                                         scales, rec_all, cps[leg])
        kmax = 0.0
        for q in range(nsteps + 1):
            y = rec_all[q, 0]
            for i in range(3):
                centres[leg, q, i] = y[i]
            m0 = y[12]
            m1 = y[13]
            m2 = y[14]
            u0 = P[27] * (y[3] * m0 + y[6] * m1 + y[9] * m2) + P[33]
            u1 = P[28] * (y[4] * m0 + y[7] * m1 + y[10] * m2) + P[34]
            kmax = max(kmax, np.sqrt(u0 * u0 + u1 * u1))
        curvature[leg] = kmax
    Dp = np.zeros((6, 6))
    _platform_terms(load, pc, Rp, scales, bal, Dp)
    for i in range(6):
        for c in range(6):
            D_all[i, n + c] += Dp[i, c]
    _hold(load, pc, Rp, scales, bal, C_all, D_all, True, n)
    off = 0
    for leg in range(n):
        k, kres = leg_sizes(Fm[leg])
        for i in range(kres):
            r[off + i] = r_all[leg, i]
            for c in range(k):
                J[off + i, off + c] = A_all[leg, i, c]
            J[off + i, nx + leg] = B_all[leg, i, 0]
            for c in range(6):
                J[off + i, nx + n + c] = B_all[leg, i, 1 + c]
        for i in range(6):
            for c in range(k):
                J[nx + i, off + c] = C_all[leg, i, c]
        off += k
    for i in range(6):
        r[nx + i] = bal[i]
        for c in range(n + 6):
            J[nx + i, nx + c] = D_all[i, c]


# ------------------------------------------------------------------ geometry of the rods

@njit(cache=True)
def _segment_distance(P, a, Q, b):
    """Shortest distance between the segments P[a]-P[a+1] and Q[b]-Q[b+1] (3-D; P, Q are
    (k, 3) polylines), in scalars (no temporaries)."""
    d1x = P[a + 1, 0] - P[a, 0]
    d1y = P[a + 1, 1] - P[a, 1]
    d1z = P[a + 1, 2] - P[a, 2]
    d2x = Q[b + 1, 0] - Q[b, 0]
    d2y = Q[b + 1, 1] - Q[b, 1]
    d2z = Q[b + 1, 2] - Q[b, 2]
    rx = P[a, 0] - Q[b, 0]
    ry = P[a, 1] - Q[b, 1]
    rz = P[a, 2] - Q[b, 2]
    aa = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    if aa <= 1e-300 and e <= 1e-300:
        return np.sqrt(rx * rx + ry * ry + rz * rz)
    if aa <= 1e-300:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= 1e-300:
            t = 0.0
            s = min(max(-c / aa, 0.0), 1.0)
        else:
            bb = d1x * d2x + d1y * d2y + d1z * d2z
            den = aa * e - bb * bb
            s = min(max((bb * f - c * e) / den, 0.0), 1.0) if den > 1e-300 * aa * e else 0.0
            t = (bb * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / aa, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((bb - c) / aa, 0.0), 1.0)
    wx = rx + s * d1x - t * d2x
    wy = ry + s * d1y - t * d2y
    wz = rz + s * d1z - t * d2z
    return np.sqrt(wx * wx + wy * wy + wz * wz)


@njit(cache=True)
def rod_gaps(centres, radii, gaps, where):
    """Surface gaps between every pair of rods: gaps (n, n), gaps[i, j] = the shortest
    distance between the centreline polylines of rods i and j (centres (n, k, 3), m,
    base frame) minus radii[i] + radii[j] (negative: the rods interpenetrate); the
    diagonal is inf. where (n, n, 2): the arc-length indices of the closest segments."""
    n = centres.shape[0]
    k = centres.shape[1]
    # bounding spheres of the segments: a pair is skipped when their spheres are
    # farther apart than the closest pair found so far
    mid = np.zeros((n, k - 1, 3))
    rad = np.zeros((n, k - 1))
    for i in range(n):
        for a in range(k - 1):
            d2 = 0.0
            for c in range(3):
                mid[i, a, c] = 0.5 * (centres[i, a, c] + centres[i, a + 1, c])
                d = centres[i, a + 1, c] - centres[i, a, c]
                d2 += d * d
            rad[i, a] = 0.5 * np.sqrt(d2)
    for i in range(n):
        gaps[i, i] = np.inf
        for j in range(i + 1, n):
            best = np.inf
            bi = 0
            bj = 0
            for a in range(k - 1):
                for b in range(k - 1):
                    wx = mid[i, a, 0] - mid[j, b, 0]
                    wy = mid[i, a, 1] - mid[j, b, 1]
                    wz = mid[i, a, 2] - mid[j, b, 2]
                    if np.sqrt(wx * wx + wy * wy + wz * wz) - rad[i, a] - rad[j, b] >= best:
                        continue
                    d = _segment_distance(centres[i], a, centres[j], b)
                    if d < best:
                        best = d
                        bi = a
                        bj = b
            g = best - radii[i] - radii[j]
            gaps[i, j] = g
            gaps[j, i] = g
            where[i, j, 0] = bi
            where[i, j, 1] = bj
            where[j, i, 0] = bj
            where[j, i, 1] = bi
