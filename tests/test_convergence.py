"""Convergence study behind DEFAULT_STEPS: IK leg lengths against the step count."""

import numpy as np
import pytest

from pcm.solver.results import DEFAULT_STEPS

#: Poses (mm, deg): the workspace centre, a tilted and twisted pose, and the far end of
#: the trajectory benchmark (strongly bent legs about 600 mm long).
POSES = [([0, 0, 400], [0, 0, 0]), ([40, -30, 370], [11.5, -8.6, 22.9]),
         ([0, 120, 580], [0, 0, 0])]


@pytest.mark.parametrize("p, r", POSES)
def test_default_steps_error_and_order(prototype, p, r):
    """With DEFAULT_STEPS (RK6) the lengths are within 5e-5 mm of a 320-step reference
    (its own error is below 1e-11 mm by the h^6 trend), and halving the step cuts the
    error by at least 2^5.2 (sixth order; the strict order test on one rod is in
    test_rod.py, here 10 -> 20 steps on bent legs is still pre-asymptotic, up to 2^7.5)."""
    p = np.array(p) * 1e-3
    r = np.radians(r)
    ref = prototype.inverse(p, r, steps=320).check()
    errs = []
    for N in (DEFAULT_STEPS // 2, DEFAULT_STEPS):
        s = prototype.inverse(p, r, steps=N, guess=ref).check()
        errs.append(np.abs(s.lengths - ref.lengths).max() * 1e3)
    assert errs[1] < 5e-5
    if errs[1] > 1e-7:  # the symmetric centre pose is already near round-off
        assert 2**5.2 < errs[0] / errs[1] < 2**8


def test_rk6_beats_rk4_at_equal_cost(prototype):
    """The default scheme's justification: at about equal cost (20 RK6 steps = 140
    right-hand sides; 40 RK4 steps = 160) RK6 is at least 3x more accurate on the most
    bent legs of the trajectory benchmark (y = 120 mm, z = 580 mm)."""
    p = np.array([0.0, 0.12, 0.58])
    ref = prototype.inverse(p, steps=320).check()
    e6 = np.abs(prototype.inverse(p, steps=20, scheme="rk6", guess=ref).lengths - ref.lengths)
    e4 = np.abs(prototype.inverse(p, steps=40, scheme="rk4", guess=ref).lengths - ref.lengths)
    assert 3 * e6.max() < e4.max()
