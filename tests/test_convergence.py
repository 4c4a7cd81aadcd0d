"""Convergence study behind DEFAULT_STEPS: IK leg lengths against the step count."""

import numpy as np
import pytest

from pcm.statics import DEFAULT_STEPS

#: Poses (mm, deg): the workspace centre, a tilted and twisted pose, and the far end of
#: the trajectory benchmark (strongly bent legs about 600 mm long).
POSES = [([0, 0, 400], [0, 0, 0]), ([40, -30, 370], [11.5, -8.6, 22.9]),
         ([0, 120, 580], [0, 0, 0])]


@pytest.mark.parametrize("p, r", POSES)
def test_default_steps_error_and_order(prototype, p, r):
    """With DEFAULT_STEPS the lengths are within 1.5e-4 mm of a 640-step reference (whose
    own error is below 1e-8 mm by the h^4 trend), and halving the step cuts the error by
    2^(4 +- 0.6) (fourth order; at 20 -> 40 steps the bent legs are still slightly
    pre-asymptotic, ratio 22 on the tilted pose)."""
    p = np.array(p) * 1e-3
    r = np.radians(r)
    ref = prototype.inverse(p, r, steps=640).check()
    errs = []
    for N in (DEFAULT_STEPS // 2, DEFAULT_STEPS):
        s = prototype.inverse(p, r, steps=N, guess=ref).check()
        errs.append(np.abs(s.lengths - ref.lengths).max() * 1e3)
    assert errs[1] < 1.5e-4
    if errs[1] > 1e-7:  # the symmetric centre pose is already near round-off
        assert 2**3.4 < errs[0] / errs[1] < 2**4.6
