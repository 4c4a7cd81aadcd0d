"""SO(3) helpers for the kernels: exp (Rodrigues), the right Jacobian, log, 3x3 products.
"""

from __future__ import annotations

import numpy as np

from .jit import njit


@njit(cache=True)
def _mul33(A, B):
    """A B for 3 x 3 arrays."""
    C = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return C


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
def _relative_rotvec(A, B, w):
    """w <- vee(log(A^T B)): the rotation vector (body frame of A) that takes A to B."""
    E = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            for c in range(3):
                E[a, b] += A[c, a] * B[c, b]
    _log_so3(E, w)


@njit(cache=True)
def _times_exp(R, w, out):
    """out <- R exp(hat(w)) (a body-frame increment; out must not be R)."""
    dR = np.zeros((3, 3))
    _rodrigues(w, dR)
    for i in range(3):
        for j in range(3):
            v = 0.0
            for q in range(3):
                v += R[i, q] * dR[q, j]
            out[i, j] = v
