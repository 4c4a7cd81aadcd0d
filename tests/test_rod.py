"""The rod model and its integrator against analytic solutions."""

import numpy as np
import pytest

from pcm.engine import kernels, packing
from pcm.model import so3
from pcm.model.rod import Rod

from .conftest import column_design


def test_cantilever_tip_load_matches_linear_beam_theory():
    """(a) Three clamped-base columns with spherical tips share a small lateral platform
    force F: each is a cantilever with tip load F/3, deflecting (F/3) L^3 / (3 EI) by
    linear (Euler-Bernoulli) beam theory. Tolerance 0.1% (shear adds 3EI/(GA L^2) = 5e-6
    and geometric nonlinearity (delta/L)^2 ~ 1e-5 here)."""
    d = column_design(3, base_joint="clamped", platform_joint="spherical")
    L = 0.3
    F = 0.01
    unloaded = d.forward([L] * 3).check()
    loaded = d.forward([L] * 3, force=[F, 0, 0]).check()
    delta = loaded.position[0] - unloaded.position[0]
    EI = d.legs[0].rod.EI
    expected = (F / 3) * L**3 / (3 * EI)
    assert delta == pytest.approx(expected, rel=1e-3)


def test_pure_end_moment_bends_a_circle():
    """(b) With n = 0 and a base moment M about y, the moment is constant, so the rod is a
    circle of curvature M / EI: p(s) = ((1 - cos ks) / k, 0, sin(ks) / k). Relative
    tolerance 1e-6 at the default step count (20 RK6 steps)."""
    rod = Rod(diameter=1.3e-3, youngs_modulus=207e9, poisson_ratio=0.305)
    d = column_design(3, base_joint="clamped", platform_joint="clamped")
    P, F, _ = packing.packed(d)
    M = 0.1  # N m: kappa L = 1.4 rad
    L = 0.4
    x = np.array([0, 0, 0, 0, M, 0.0])
    states = kernels.rod_states(P[0], F[0], L, x, 20, kernels.RK6)
    kappa = M / rod.EI
    s = states[:, 0]
    p = states[:, 1:4] - P[0, 0:3]
    exact = np.stack([(1 - np.cos(kappa * s)) / kappa, 0 * s, np.sin(kappa * s) / kappa], 1)
    assert kappa * L > 0.5  # a real bend, not a nearly straight rod
    assert np.abs(p - exact).max() <= 1e-6 * np.abs(exact).max()
    # the tip frame has turned by kappa L about y
    R_tip = states[-1, 4:13].reshape(3, 3)
    assert so3.log(R_tip) == pytest.approx([0, kappa * L, 0], rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("scheme, order, Ns", [(kernels.RK4, 4, (8, 16, 32, 64, 128)),
                                               (kernels.RK6, 6, (8, 16, 32, 64))])
def test_empirical_order_of_the_integrators(scheme, order, Ns):
    """(c) Tip state of a loaded, twisted, shearable rod (general n(0), m(0), self weight
    and a distributed moment) against 4096 RK6 steps: the observed order
    log2(e_N / e_2N) is 4 +- 0.3 for RK4 and 6 +- 0.3 for Butcher's RK6."""
    rod = Rod(diameter=1.3e-3, youngs_modulus=207e9, poisson_ratio=0.305, density=7800.0,
              distributed_moment=(0.001, -0.002, 0.0005))
    d = column_design(3, base_joint="clamped", platform_joint="clamped")
    P, F, _ = packing.packed(d)
    P = P[0].copy()
    P[36:39] = rod.line_force([0.0, -9.81 * 20, -9.81 * 50])  # strong "gravity" bends it
    P[39:42] = rod.distributed_moment
    x = np.array([0.3, -0.2, -1.0, 0.01, -0.02, 0.005])
    L = 0.4

    def tip(N, sch):
        return kernels.rod_states(P, F[0], L, x, N, sch)[-1, 1:]

    ref = tip(4096, kernels.RK6)
    errs = np.array([np.abs(tip(N, scheme) - ref).max() for N in Ns])
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all(np.abs(orders - order) < 0.3), orders


def test_tube_and_solid_section_properties():
    """Section formulas: A = pi (D^2 - d^2) / 4, I = pi (D^4 - d^4) / 64, J = 2I,
    G = E / (2 (1 + nu))."""
    t = Rod(diameter=2e-3, inner_diameter=1e-3, youngs_modulus=70e9, poisson_ratio=0.33)
    assert t.area == pytest.approx(np.pi / 4 * (4e-6 - 1e-6))
    assert t.EI == pytest.approx(70e9 * np.pi / 64 * (16e-12 - 1e-12))
    assert t.GJ == pytest.approx(70e9 / 2.66 * 2 * np.pi / 64 * (16e-12 - 1e-12))


def test_leg_tangents_equal_central_differences_of_the_rod_map(prototype):
    """The tangents (the variational equations integrated with the same stages: the
    exact derivative of the discrete rod map) against central differences of the
    integrated rod itself, per base unknown, along a loaded prototype leg (20 RK6
    steps): p, R and m along the whole leg within 3e-9 of the largest entry (2e-11 to
    3e-10 measured: the central differences' own error at step 1e-5)."""
    d = prototype
    sol = d.inverse([0.01, -0.01, 0.41], [0.05, 0.02, 0.1], force=[1.0, -0.5, -2.0])
    P, F, _ = packing.packed(d)
    for leg in (0, 3):
        x, L = sol._x[leg].copy(), sol.lengths[leg]
        T = kernels.leg_tangents_along(P[leg], F[leg], L, x, 20, kernels.RK6)
        k = kernels.leg_size(F[leg])
        scale = np.array([1.0, 1.0, 1.0, 0.05, 0.05, 0.05])  # N, N m: similar effects
        for j in range(k):
            h = 1e-5 * scale[j]
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            fd = (kernels.rod_states(P[leg], F[leg], L, xp, 20, kernels.RK6)
                  - kernels.rod_states(P[leg], F[leg], L, xm, 20, kernels.RK6)) / (2 * h)
            # rod_states: [s, p, R, n, m]; tangent rows: [p, R, m]
            fd = np.c_[fd[:, 1:13], fd[:, 16:19]]
            assert np.abs(T[:, 1 + j] - fd).max() <= 3e-9 * np.abs(fd).max(), (leg, j)
