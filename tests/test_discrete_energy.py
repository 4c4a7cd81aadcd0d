"""pcm's stability verdicts against an independent check: the finite-difference Hessian
of the total potential energy of a coarse discrete model of the same robot
(tests/discrete_rod.py: numpy and scipy only, pcm read for data and a starting shape).

Eigenvalues are dimensionless (positions / L, rotations in rad, energy / (EI / L),
mass-weighted; see tests/discrete_rod.py). The numbers quoted below were measured with
8 segments per leg.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

import pcm

from .conftest import column_design, design_from_toml
from .discrete_rod import DiscreteModel, discrete_stability

L = 0.3  # m


def euler_column():
    """One 1.3 mm steel wire (E = 207 GPa, nu = 0.305), clamped at the base and clamped
    to a free platform whose origin is the tip: a clamped-free column."""
    return column_design(1, radius_mm=0.0, base_joint="clamped", platform_joint="clamped")


def sway_frame():
    """Three such wires clamped at both ends, 40 mm off the axis: a sway frame."""
    return column_design(3, radius_mm=40.0, base_joint="clamped", platform_joint="clamped")


def tilted_tripod(base_joint, platform_joint):
    """Three 1.3 mm legs from a 60 mm base circle (0, 120, 240 deg) to a 30 mm platform
    circle turned by 40 deg: at 300 mm the legs are bent and twisted."""
    legs = []
    for k in range(3):
        a, b = np.radians(120 * k), np.radians(120 * k + 40)
        legs.append(f"""
[[leg]]
base_mm = [{60 * np.cos(a):.15g}, {60 * np.sin(a):.15g}, 0.0]
platform_mm = [{30 * np.cos(b):.15g}, {30 * np.sin(b):.15g}, 0.0]
base_joint = "{base_joint}"
platform_joint = "{platform_joint}"
""")
    return design_from_toml("""
name = "tilted tripod"
[rod]
diameter_mm = 1.3
youngs_modulus_GPa = 207.0
poisson_ratio = 0.305
""" + "".join(legs))


def assert_straight(sol):
    assert sol.converged
    assert np.abs(sol.position[:2]).max() < 1e-12
    assert np.abs(sol.rotvec).max() < 1e-12


def discrete_critical_load(design, P, segments):
    """The downward load (in units of P) at which the discrete model's smallest
    eigenvalue on the straight branch crosses zero: Brent's bracketing root finder
    between 0.8 P and 1.2 P (pcm's straight equilibrium at each load is only the start)."""
    def min_eig(x):
        s = design.forward([L] * design.n_legs, force=[0.0, 0.0, -x * P])
        assert_straight(s)
        r = discrete_stability(s, segments)
        assert r["converged"]
        return r["min_eigenvalue"]
    return brentq(min_eig, 0.8, 1.2, xtol=1e-7)


# ------------------------------------------------------------------ the checker itself

def test_derivatives_of_the_discrete_energy():
    """On a bent, loaded tripod, away from equilibrium: the complex-step gradient matches
    central differences of the energy, and the coloured (several columns per gradient
    pair) FD Hessian matches the one-column-at-a-time one, to rounding."""
    s = tilted_tripod("torsion-free", "clamped").forward([L] * 3, force=[0.2, -0.1, -1.0])
    m = DiscreteModel(s, 4)
    q = np.random.default_rng(1).normal(size=m.n) * 1e-4
    I = np.eye(m.n)
    e = 1e-6
    g = m.gradient(q)
    g_fd = np.array([(m.energy(q + e * I[k]) - m.energy(q - e * I[k])) / (2 * e)
                     for k in range(m.n)])
    assert np.abs(g - g_fd).max() < 1e-6 * np.abs(g).max()
    H = m.hessian(q)
    H_cols = np.array([(m.gradient(q + e * I[k]) - m.gradient(q - e * I[k])) / (2 * e)
                       for k in range(m.n)])
    assert np.abs(H - 0.5 * (H_cols + H_cols.T)).max() < 1e-9 * np.abs(H).max()


def test_unstrained_straight_legs_store_no_energy_and_moments_are_refused():
    d = column_design(3, radius_mm=40.0, base_joint="torsion-free",
                      platform_joint="clamped")
    m = DiscreteModel(d.forward([L] * 3))
    assert abs(m.energy(np.zeros(m.n))) < 1e-20
    with pytest.raises(NotImplementedError, match="moment"):
        discrete_stability(d.forward([L] * 3, moment=[0.0, 0.0, 1e-3]))


# ------------------------------------------------------------------ 1. Euler column

@pytest.mark.parametrize("fraction", [0.8, 1.2])
def test_euler_column(fraction):
    """Clamped-free column under a dead load F at its tip, P = pi^2 EI / (4 L^2) = 0.796 N.
    At 0.8 P the straight column is stable (pcm, and discrete min eigenvalue +0.129); at
    1.2 P, still straight (pcm's cold solve stays on the straight branch), it is
    unstable (discrete: two negative eigenvalues, -0.128, the two bending planes of the
    round wire; pcm: two platform stiffness eigenvalues <= 0). Both models are exactly
    straight, with the same axial strain F / EA."""
    d = euler_column()
    P = np.pi**2 * d.legs[0].rod.EI / (4 * L**2)
    s = d.forward([L], force=[0.0, 0.0, -fraction * P])
    assert_straight(s)
    r = discrete_stability(s)
    assert r["converged"] and r["n_dof"] == 48 and r["zero_modes"] == 0
    assert r["max_shape_difference_m"] < 1e-12
    assert s.stable is (fraction < 1)
    if fraction < 1:
        assert r["min_eigenvalue"] > 0.01 and r["negative"] == 0
    else:
        assert r["min_eigenvalue"] < -0.01 and r["negative"] == 2


def test_discrete_critical_load_of_the_euler_column():
    """The discrete column's own critical load converges to Euler's as h^2: measured
    P_8 / P = 1.00321 and P_16 / P = 1.00080 (the excess is (k h)^2 / 12 with
    k = pi / 2L to 0.2 %: 0.321 % for 8 segments), ratio of the errors 4.02. Asserted:
    8 segments within +1 % (above: the discrete chain is stiffer), the error ratio
    within 4 +- 0.5, and the Richardson extrapolation (4 P_16 - P_8) / 3 within 1e-4 of
    Euler (measured 6e-6: O(h^4) and the rod's extensibility and shear)."""
    d = euler_column()
    P = np.pi**2 * d.legs[0].rod.EI / (4 * L**2)
    p8 = discrete_critical_load(d, P, 8)
    p16 = discrete_critical_load(d, P, 16)
    assert 0.0 < p8 - 1.0 < 0.01
    assert 3.5 < (p8 - 1.0) / (p16 - 1.0) < 4.5
    assert abs((4 * p16 - p8) / 3 - 1.0) < 1e-4


# ------------------------------------------------------------------ 2. a stable tripod

@pytest.mark.parametrize("base_joint, platform_joint, zero_modes", [
    ("torsion-free", "clamped", 0),
    ("clamped", "spherical", 0),
    ("spherical", "clamped", 0),
    ("torsion-free", "spherical", 3),   # each round leg may spin about its tangent
])
def test_stable_tilted_tripod(base_joint, platform_joint, zero_modes):
    """A tripod with bent, twisted legs under a small load [0.2, -0.1, -1] N: pcm says
    stable and the discrete minimum eigenvalue is positive (measured 0.160, 0.103, 0.025,
    0.103 in the order of the parameters). The discrete equilibrium is pcm's up to the
    discretisation error, O(h^2): with 8 segments (h = 37.5 mm) its nodes are 0.04 to
    0.22 mm from pcm's centreline at the same arc lengths (< 1 mm asserted; the error
    falls 4x when h is halved, see the next test, so it is the coarse model's, not a
    different equilibrium). The zero modes' residual |H z| is the finite-difference
    Hessian's noise: measured 1.9e-4 on an AMD EPYC VM, below 1e-4 on the Xeon this was
    first run on; its bound, 1e-3, stays ten times below the 0.01 that the smallest
    eigenvalue must exceed, so a mode that is not null still fails."""
    d = tilted_tripod(base_joint, platform_joint)
    s = d.forward([L] * 3, force=[0.2, -0.1, -1.0])
    assert s.converged and s.stable
    r = discrete_stability(s)
    assert r["converged"] and r["gradient_norm"] < 1e-7
    assert r["zero_modes"] == zero_modes and r["zero_mode_residual"] < 1e-3
    assert r["min_eigenvalue"] > 0.01
    assert r["max_shape_difference_m"] < 1e-3


def test_shape_difference_falls_as_h_squared():
    """Same equilibrium, not merely a nearby one: doubling the segments divides the
    largest node distance to pcm's centreline by ~4 (measured 0.0774 -> 0.0200 mm, 3.9;
    4.0 for the other joint combinations)."""
    s = tilted_tripod("torsion-free", "clamped").forward([L] * 3, force=[0.2, -0.1, -1.0])
    d8 = discrete_stability(s, 8)["max_shape_difference_m"]
    d16 = discrete_stability(s, 16)["max_shape_difference_m"]
    assert 3.5 < d8 / d16 < 4.5


def test_prototype():
    """pcm's built-in 6-leg prototype (torsion-free bases, clamped tips, 400 mm legs),
    neutral and loaded: stable for both (discrete min eigenvalue 1.82 and 1.36; largest
    node distance to pcm's centreline 0.10 and 1.23 mm, the loaded legs being strongly
    bent)."""
    d = pcm.load_design()
    for lengths, force in [(np.full(6, 0.406), [0.0, 0.0, 0.0]),
                           ([0.40, 0.42, 0.41, 0.43, 0.39, 0.41], [1.0, 0.5, -2.0])]:
        s = d.forward(lengths, force=force)
        assert s.converged and s.stable
        r = discrete_stability(s)
        assert r["converged"] and r["min_eigenvalue"] > 0.1
        assert r["max_shape_difference_m"] < 2e-3


def test_prototype_overloaded_legs_buckle_with_their_ends_held():
    """The prototype at its neutral lengths pressed down (warm-started along the load):
    at 35 N stable (discrete +1.65); at 45 N each leg carries ~7.5 N > 4 pi^2 EI / L^2
    = 7.0 N and pcm says unstable by conjugate points alone (its platform stiffness is
    still positive definite): two per leg, the two bending planes. The discrete Hessian
    agrees, with 12 = 6 x 2 negative eigenvalues (-2.19 the smallest), as the Morse
    index theorem wants."""
    d = pcm.load_design()
    sol = None
    for F in (0.0, 15.0, 30.0, 35.0, 40.0, 45.0):
        sol = d.forward(np.full(6, 0.406), force=[0.0, 0.0, -F], guess=sol)
        assert sol.converged
        if F == 35.0:
            r = discrete_stability(sol)
            assert sol.stable and r["converged"] and r["min_eigenvalue"] > 0.1
    assert not sol.stable and "conjugate point" in sol.stability.message
    assert "platform" not in sol.stability.message
    r = discrete_stability(sol)
    assert r["converged"] and r["min_eigenvalue"] < -0.1 and r["negative"] == 12


# ------------------------------------------------------------------ 3. sway frame

@pytest.mark.parametrize("fraction", [0.8, 1.2])
def test_sway_frame(fraction):
    """Three clamped-clamped columns under a rigid top free to translate: each sways at
    pi^2 EI / L^2, the frame at P = 3 pi^2 EI / L^2 = 9.55 N. Straight at 0.8 P: pcm
    stable, discrete min eigenvalue +1.20; at 1.2 P: pcm unstable, discrete -1.19 with
    two negative eigenvalues (the two sway directions, equal by symmetry)."""
    d = sway_frame()
    P = 3 * np.pi**2 * d.legs[0].rod.EI / L**2
    s = d.forward([L] * 3, force=[0.0, 0.0, -fraction * P])
    assert_straight(s)
    r = discrete_stability(s)
    assert r["converged"] and r["max_shape_difference_m"] < 1e-12
    assert s.stable is (fraction < 1)
    if fraction < 1:
        assert r["min_eigenvalue"] > 0.1 and r["negative"] == 0
    else:
        assert r["min_eigenvalue"] < -0.1 and r["negative"] == 2


def test_discrete_sway_load():
    """The discrete frame's sway load with 8 segments: measured 1.0126 P (the O(h^2)
    excess (k h)^2 / 12 with k = pi / L, 1.28 %); asserted within +2 %."""
    d = sway_frame()
    P = 3 * np.pi**2 * d.legs[0].rod.EI / L**2
    assert 0.0 < discrete_critical_load(d, P, 8) - 1.0 < 0.02
