"""Manipulator Jacobian and platform stiffness from implicit-function sensitivities."""

import numpy as np
import pytest

from pcm.app import paper
from pcm.model import so3
from pcm.analysis import body_jacobian, compliance, stiffness

NEUTRAL = np.full(6, 0.406)

#: The paper's J^b at all legs 406 mm (Section IV).
PAPER_JB = paper.JACOBIAN_BODY


def jb_paper_units(Jb):
    out = Jb.copy()
    out[3:] = np.degrees(Jb[3:]) / 1000.0
    return out


def test_body_jacobian_equals_finite_differences_of_fk(prototype):
    """J^b from one linear solve equals central differences of whole FK solves (step
    0.01 mm), within 1e-4 in the paper's units."""
    s = prototype.forward(NEUTRAL).check()
    Jb = jb_paper_units(body_jacobian(s))
    h = 1e-5
    fd = np.zeros((6, 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        a = prototype.forward(NEUTRAL + e, guess=s).check()
        b = prototype.forward(NEUTRAL - e, guess=s).check()
        v = s.R.T @ (a.position - b.position) / (2 * h)
        w = so3.log(b.R.T @ a.R) / (2 * h)  # body frame
        fd[:, i] = np.r_[v, np.degrees(w) / 1000.0]
    assert np.abs(Jb - fd).max() < 1e-4


def test_body_jacobian_matches_the_paper(prototype):
    """The paper's printed J^b: every sign and zero, every entry within 0.025, and the
    vz, wx, wy rows within 0.005 (issue 3's criteria)."""
    Jb = jb_paper_units(body_jacobian(prototype.forward(NEUTRAL).check()))
    zero = PAPER_JB == 0
    assert np.all(np.abs(Jb[zero]) < 1e-9)
    assert np.all(np.sign(Jb[~zero]) == np.sign(PAPER_JB[~zero]))
    assert np.abs(Jb - PAPER_JB).max() < 0.025
    assert np.abs(Jb[2:5] - PAPER_JB[2:5]).max() < 0.005 + 1e-12


@pytest.mark.parametrize("lengths", [NEUTRAL, np.array([386, 386, 406, 426, 426, 406]) * 1e-3])
def test_compliance_equals_fk_under_small_loads(prototype, lengths):
    """C [dF; dM] equals the FK pose change under a small wrench within 0.5% (and the
    stiffness K3 = inv(C_pp) then matches too)."""
    s = prototype.forward(lengths).check()
    C = compliance(s)
    for k in range(6):
        w = np.zeros(6)
        w[k] = 1e-3 if k < 3 else 1e-5  # N, N m
        a = prototype.forward(lengths, force=w[:3], moment=w[3:], guess=s).check()
        b = prototype.forward(lengths, force=-w[:3], moment=-w[3:], guess=s).check()
        dp = (a.position - b.position) / 2
        dphi = so3.log(a.R @ b.R.T) / 2
        pred = C @ w
        got = np.r_[dp, dphi]
        assert np.abs(got - pred).max() <= 5e-3 * np.abs(pred).max()


def test_stiffness_is_symmetric_and_positive_at_neutral(prototype):
    """An unloaded equilibrium of a conservative structure: K3 and K6 are symmetric
    (1e-6 relative) and positive definite; the neutral K3 is diagonal with equal x, y."""
    K = stiffness(prototype.forward(NEUTRAL).check())
    for M in (K["K3"], K["K6"]):
        assert np.abs(M - M.T).max() < 1e-6 * np.abs(M).max()
        assert np.linalg.eigvalsh(0.5 * (M + M.T)).min() > 0
    K3 = K["K3"]
    assert K3[0, 0] == pytest.approx(K3[1, 1], rel=1e-9)
    assert np.abs(K3 - np.diag(np.diag(K3))).max() < 1e-9 * K3.max()


@pytest.mark.parametrize("lengths", [NEUTRAL, np.array([386, 386, 406, 426, 426, 406]) * 1e-3])
def test_energy_check_of_the_compliance(prototype, lengths):
    """Energy check: under a small force dF at the platform (lengths held) the strain
    energy of the rods rises by the work of the force. The central second difference
    U(+dF) + U(-dF) - 2 U(0) = dF^T C dF removes first-order terms; it is computed from
    the rod states (an independent route: strain energy density integrated along the
    rods) and compared with the implicit-function compliance within 0.5%."""
    from pcm.analysis.energy import strain_energy
    s = prototype.forward(lengths).check()
    C = compliance(s)[:3, :3]
    U0 = strain_energy(s)
    for dF in (np.array([0.02, 0.0, 0.0]), np.array([0.0, 0.02, 0.0]),
               np.array([0.0, 0.0, 0.2]), np.array([0.01, -0.015, 0.1])):
        up = strain_energy(prototype.forward(lengths, force=dF, guess=s).check())
        dn = strain_energy(prototype.forward(lengths, force=-dF, guess=s).check())
        assert up + dn - 2 * U0 == pytest.approx(dF @ C @ dF, rel=5e-3)
