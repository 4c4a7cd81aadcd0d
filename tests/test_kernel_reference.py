"""Regression check of the kernels' refactor (issue 31 item 5): the outputs of fixed cases
equal those of the code before it.

tests/data/kernels_1380cc2.json was written by tests/kernel_reference.py run on the
package of commit 1380cc2 (PYTHONPATH at a checkout of it), the code before the refactor (one rod right-hand side for the statics and the
dynamics, one Broyden update, one name for the leg flags). It is that code's output, not
an independent truth: the independent checks of the physics are elsewhere in the suite
(test_independent, test_statics, test_dynamics); this test only says that the refactor
changed no result beyond round-off.

Tolerances: the statics' arithmetic is unchanged in order, so their floats are expected
bit for bit (measured: equal) and held to 1e-12 of each quantity's scale (room for a
compiler's reassociation, none for a changed formula); the counts (iterations,
Jacobians, the strategy) must be equal. The dynamics now sum Broyden's H y in index order
(numpy's matmul before) and the rod's moment slope as R b + (n x p' - l) (the same bits
when l = 0): round-off, which the time steps' quasi-Newton iterations carry into their
results (measured: 6e-12 of each quantity's scale). They are held to 1e-9, far below
the steps' own tolerance, with equal iteration counts.
"""

import json

import numpy as np
import pytest

from tests import kernel_reference

pytestmark = pytest.mark.xdist_group("dynamics")

REFERENCE = json.loads(kernel_reference.FIXTURE.read_text())
COUNTS = {"iterations", "jacobian_evaluations", "jacobians", "converged", "stable"}
RTOL = {"dynamics": 1e-9, "dynamics_prototype": 1e-9}


@pytest.fixture(scope="module")
def now():
    return kernel_reference.cases()


def test_fixture_is_the_reference_commits():
    assert REFERENCE["commit"] == kernel_reference.REFERENCE_COMMIT
    assert set(REFERENCE["cases"]) == {"fk", "ik", "fk_spherical", "fk_precurved", "shape",
                                       "track", "map", "follow", "modes", "dynamics",
                                       "dynamics_prototype"}


@pytest.mark.parametrize("case", sorted(REFERENCE["cases"]))
def test_outputs_equal_the_pre_refactor_code(now, case):
    ref = REFERENCE["cases"][case]
    got = now[case]
    assert set(got) == set(ref)
    rtol = RTOL.get(case, 1e-12)
    for key, want in ref.items():
        have = got[key]
        if isinstance(want, str) or key in COUNTS:
            assert have == want, (case, key)
            continue
        want = np.asarray(want, dtype=float)
        have = np.asarray(have, dtype=float)
        assert have.shape == want.shape, (case, key)
        if key.startswith("residual"):
            # a converged residual is round-off itself: it must stay round-off
            assert np.all(have <= np.maximum(10 * want, 1e-12)), (case, key, have, want)
            continue
        finite = np.isfinite(want)
        assert np.array_equal(finite, np.isfinite(have)), (case, key)
        scale = max(np.abs(want[finite]).max(initial=0.0), 1e-300)
        err = np.abs(have[finite] - want[finite]).max(initial=0.0)
        assert err <= rtol * scale, (case, key, err / scale)
