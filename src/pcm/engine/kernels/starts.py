"""Cold starts from linear (Euler-Bernoulli) beam theory: the legs bent as beams
between their end points, and the platform pose fitted to given lengths.
"""

from __future__ import annotations

import numpy as np

from .jit import njit
from .linalg import _lu_solve
from .rotations import _rodrigues
from .layout import (
    FL_BASE, FL_TIP, P_KBT_INV, P_LOFF, P_RA, P_RB, P_TIP, SPHERICAL, X_MU, X_N, X_SPIN)


_GL_X = np.array([-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                  0.8611363115940526])
_GL_W = np.array([0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                  0.3478548451374538])


@njit(cache=True)
def beam_guess(Pm, leg_flags, pose, X, L):
    """Linear (Euler-Bernoulli) beam estimate of every leg for a platform pose.

    pose = [pc (3), rotation vector (3)]. Each leg is bent from its hole to its
    attachment point with the required tip tangent (clamped tip) or no tip moment
    (spherical tip), in the hole's frame: x(s) = (b s^2/2 - fx s^3/6)/EI,
    y(s) = -(a s^2/2 + fy s^3/6)/EI over the axial distance h. Writes the base unknowns
    (n(0) = Rb (fx, fy, 0), mu = (a, b, 0)) into X and the inextensible arc length
    h + (1/2) int(x'^2 + y'^2) ds, less the leg's length offset P_LOFF (the commanded
    length, as every L of the kernels), into L.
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
                v += Rp[i, c] * P[P_TIP + c]
                # tip tangent target: Rp Ra e3
                w += Rp[i, c] * P[P_RA + 3 * c + 2]
            q[i] = v
            t[i] = w
        d = np.zeros(3)
        tb = np.zeros(3)
        for i in range(3):
            for c in range(3):
                d[i] += P[P_RB + 3 * c + i] * q[c]  # Rb^T q
                tb[i] += P[P_RB + 3 * c + i] * t[c]
        dn = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        h = d[2] if d[2] > 0.05 * dn else dn
        EIy = 1.0 / P[P_KBT_INV + 1]  # bending in the x-z plane turns about y
        EIx = 1.0 / P[P_KBT_INV]
        if leg_flags[leg, FL_TIP] != 0:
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
        if leg_flags[leg, FL_BASE] == SPHERICAL and leg_flags[leg, FL_TIP] == 0:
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
        elif leg_flags[leg, FL_BASE] == SPHERICAL:
            # a pin-ended strut: straight along the chord, no lateral base force; the tilt
            # a takes e3 to the chord direction (hole frame)
            fx = 0.0
            fy = 0.0
            ang = np.arccos(min(1.0, max(-1.0, d[2] / dn))) if dn > 0.0 else 0.0
            sxy = np.sqrt(d[0] * d[0] + d[1] * d[1])
            a = -ang * d[1] / sxy if sxy > 0.0 else 0.0
            b = ang * d[0] / sxy if sxy > 0.0 else 0.0
            L[leg] = dn
        L[leg] -= P[P_LOFF]  # the arc length -> the commanded length
        for i in range(3):
            X[leg, X_N + i] = P[P_RB + 3 * i] * fx + P[P_RB + 1 + 3 * i] * fy
        X[leg, X_MU] = a  # the base moment, or a spherical base's tilt (X_TILT)
        X[leg, X_MU + 1] = b
        X[leg, X_SPIN] = 0.0


@njit(cache=True)
def _least_squares(J, r, nl, nf, out):
    """out <- the least-squares solution of J x = r (nl x nf, full rank) of least norm:
    (J^T J)^-1 J^T r when nl >= nf, J^T (J J^T)^-1 r when nl < nf (what
    np.linalg.lstsq gives for a full-rank J, without its SVD, whose compiled form cost
    6 s of a first call). False when the normal matrix is singular."""
    over = nl >= nf
    M = J.copy() if over else np.ascontiguousarray(J.T)  # (p, k), p >= k: G = M^T M
    p, k = M.shape
    G = np.zeros((k, k))
    b = np.zeros((k, 1))
    for a in range(k):
        for c in range(k):
            v = 0.0
            for i in range(p):
                v += M[i, a] * M[i, c]
            G[a, c] = v
        v = r[a]
        if over:
            v = 0.0
            for i in range(p):
                v += M[i, a] * r[i]
        b[a, 0] = v
    if not _lu_solve(G, b, k, 1):
        return False
    for c in range(nf):
        v = b[c, 0] if over else 0.0
        if not over:
            for a in range(k):
                v += M[c, a] * b[a, 0]
        out[c] = v
    return True


@njit(cache=True)
def beam_pose(Pm, leg_flags, L, pose, free):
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
    dq = np.zeros(nf)
    for it in range(20):
        beam_guess(Pm, leg_flags, q, X, Lb)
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
            beam_guess(Pm, leg_flags, qe, X, Lb)
            for j in range(nl):
                J[j, c] = (Lb[rows[j]] - L[rows[j]] - r[j]) / 1e-7
        if not _least_squares(J, r, nl, nf, dq):
            break  # a singular fit: keep the pose reached
        for c in range(nf):
            q[fp[c]] -= dq[c]
    for i in range(6):
        if not np.isfinite(q[i]):
            return False
    for i in range(6):
        pose[i] = q[i]
    return True
