"""Rotations: hat/vee, exponential and logarithm of SO(3), rotation vectors.

Plain numpy on single vectors and matrices (:func:`log` also on stacks). Conventions (used everywhere in pcm):

* ``hat(a)`` is the skew matrix with ``hat(a) @ b == cross(a, b)`` (paper eq. 2).
* A rotation vector ``theta`` (radians) gives ``R = exp(hat(theta))``: a rotation by
  ``|theta|`` about the axis ``theta / |theta|``.
* ``right_jacobian(theta)`` maps a change of rotation vector to the body-frame rotation
  it causes: ``exp(hat(theta + d)) ~= exp(hat(theta)) @ exp(hat(right_jacobian(theta) @ d))``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hat", "vee", "exp", "log", "right_jacobian", "rot_z", "transform",
           "as_rotation_vector"]

#: How far from orthonormal (largest entry of R^T R - I) a rotation matrix given by a
#: caller may be (a matrix rounded to 1e-9 passes).
ORTHONORMAL_TOL = 1e-6


def hat(a) -> np.ndarray:
    """Skew-symmetric 3x3 matrix of a 3-vector (``hat(a) @ b == a x b``)."""
    a0, a1, a2 = np.asarray(a, dtype=float)
    return np.array([[0.0, -a2, a1], [a2, 0.0, -a0], [-a1, a0, 0.0]])


def vee(A) -> np.ndarray:
    """Inverse of :func:`hat`; takes the skew part of ``A`` if it is not exactly skew."""
    A = np.asarray(A, dtype=float)
    return 0.5 * np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])


def exp(theta) -> np.ndarray:
    """Rotation matrix ``exp(hat(theta))`` of a rotation vector (radians), Rodrigues' formula."""
    theta = np.asarray(theta, dtype=float)
    t2 = float(theta @ theta)
    K = hat(theta)
    if t2 < 1e-16:
        # Taylor series to well below double precision for |theta| < 1e-8.
        return np.eye(3) + K + 0.5 * (K @ K)
    t = np.sqrt(t2)
    return np.eye(3) + (np.sin(t) / t) * K + ((1.0 - np.cos(t)) / t2) * (K @ K)


def log(R) -> np.ndarray:
    """Rotation vector (radians, norm in [0, pi]) of a rotation matrix: ``exp(hat(log(R))) == R``.
    R (..., 3, 3) gives (..., 3).

    Accurate near the identity and near a half turn (where the axis is taken from the
    symmetric part of ``R``).
    """
    R = np.asarray(R, dtype=float)
    if R.ndim > 2:
        return _log_stack(R)
    c = np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)
    w = vee(R)  # sin(t) * axis
    s = np.linalg.norm(w)
    t = np.arctan2(s, c)
    if t < 1e-8:
        return w * (1.0 + t * t / 6.0)
    if np.pi - t > 1e-6:
        return w * (t / s)
    # Near a half turn: R = I + 2 axis axis^T - 2I (approx.), read the axis off the diagonal.
    B = 0.5 * (R + R.T) - c * np.eye(3)
    k = int(np.argmax(np.diag(B)))
    axis = B[:, k] / np.sqrt(max(B[k, k], 1e-300))
    axis /= np.linalg.norm(axis)
    if axis @ w < 0.0:
        axis = -axis
    return axis * t


def _log_stack(R) -> np.ndarray:
    """log of a stack R (..., 3, 3), vectorised (the rare rotations near a half turn one
    by one): the same formulas as the single case."""
    flat = R.reshape(-1, 3, 3)
    c = np.clip(0.5 * (np.trace(flat, axis1=1, axis2=2) - 1.0), -1.0, 1.0)
    w = 0.5 * np.stack([flat[:, 2, 1] - flat[:, 1, 2], flat[:, 0, 2] - flat[:, 2, 0],
                        flat[:, 1, 0] - flat[:, 0, 1]], axis=1)
    s = np.linalg.norm(w, axis=1)
    t = np.arctan2(s, c)
    small = t < 1e-8
    factor = np.where(small, 1.0 + t * t / 6.0, t / np.where(small, 1.0, s))
    out = w * factor[:, None]
    for i in np.nonzero(np.pi - t <= 1e-6)[0]:
        out[i] = log(flat[i])
    return out.reshape(R.shape[:-2] + (3,))


def right_jacobian(theta) -> np.ndarray:
    """Right Jacobian of SO(3) at rotation vector ``theta`` (see module docstring)."""
    theta = np.asarray(theta, dtype=float)
    t2 = float(theta @ theta)
    K = hat(theta)
    if t2 < 1e-12:
        return np.eye(3) - 0.5 * K + (K @ K) / 6.0
    t = np.sqrt(t2)
    return np.eye(3) - ((1.0 - np.cos(t)) / t2) * K + ((t - np.sin(t)) / (t2 * t)) * (K @ K)


def rot_z(angle: float) -> np.ndarray:
    """Rotation about z by ``angle`` radians (paper eq. 5)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transform(position, R) -> np.ndarray:
    """The (4, 4) homogeneous transform [[R, p], [0, 0, 0, 1]] of a position (3,) and a
    rotation matrix (3, 3) (a frame's pose: frame to base)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = position
    return T


def as_rotation_vector(rotation, name: str = "rotation") -> np.ndarray:
    """(3,) rotation vector (rad) of ``rotation`` given as a rotation vector (3,), a
    rotation matrix (3, 3) (orthonormal with determinant +1, to ORTHONORMAL_TOL) or a
    ``scipy.spatial.transform.Rotation`` (one rotation); ValueError naming ``name``
    otherwise."""
    if hasattr(rotation, "as_rotvec") and hasattr(rotation, "as_matrix"):
        rv = np.asarray(rotation.as_rotvec(), dtype=float)
        if rv.shape != (3,):
            raise ValueError(f"{name}: expected one rotation, got a stack of {len(rv)}")
        return rv
    a = np.asarray(rotation, dtype=float)
    if a.shape == (3,):
        return a
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected a rotation vector (3,), a rotation matrix "
                         f"(3, 3) or a scipy Rotation, got shape {a.shape}")
    if np.abs(a.T @ a - np.eye(3)).max() > ORTHONORMAL_TOL or np.linalg.det(a) < 0:
        raise ValueError(f"{name}: the 3 x 3 matrix is not a rotation (orthonormal, "
                         f"determinant +1, to {ORTHONORMAL_TOL:g})")
    return log(a)

