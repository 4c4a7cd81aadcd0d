"""Rotations (pcm.model.so3): the logarithm of a stack of rotations."""

import numpy as np

from pcm.model import so3


def test_log_of_a_stack_inverts_exp_and_equals_the_single_log():
    """Rotation vectors of every size up to a half turn, some within 1e-10 rad of the
    identity and some within 1e-8 rad of a half turn (the two special branches): the
    stacked log (N, 3, 3) -> (N, 3) returns the vectors that made the matrices (log is
    exp's inverse for |v| < pi) to 1e-9 rad, and each row equals the single log to
    1e-14 rad; a (2, N/2, 3, 3) stack keeps its leading shape."""
    rng = np.random.default_rng(0)
    V = rng.normal(size=(400, 3))
    V *= rng.uniform(0.0, np.pi, (400, 1)) / np.linalg.norm(V, axis=1, keepdims=True)
    V[:5] *= 1e-10 / np.linalg.norm(V[:5], axis=1, keepdims=True)
    V[5:10] *= (np.pi - 1e-8) / np.linalg.norm(V[5:10], axis=1, keepdims=True)
    V[10] = 0.0
    R = np.array([so3.exp(v) for v in V])
    logs = so3.log(R)
    assert logs.shape == (400, 3)
    assert np.abs(logs - V).max() < 1e-9
    assert np.abs(logs - np.array([so3.log(r) for r in R])).max() < 1e-14
    assert np.array_equal(so3.log(R.reshape(2, 200, 3, 3)), logs.reshape(2, 200, 3))
