"""Natural vibrations (pcm.solver.modes) against analytic frequencies."""

import numpy as np
import pytest

import pcm
from pcm.model.design import Design, DesignError, Leg
from pcm.solver.modes import modes
from pcm.model.rod import Rod

STEEL = dict(youngs_modulus=207e9, poisson_ratio=0.3)


def test_cantilever_bending_matches_euler_bernoulli():
    """A clamped-free rod (one clamped leg, massless platform: a free tip): the first
    three bending frequencies, each twice (two bending planes), against Euler-Bernoulli
    f_k = (beta_k L)^2 / (2 pi L^2) sqrt(EI / rho A), beta_k L = 1.8751, 4.6941, 7.8548.
    The Cosserat rod adds shear and rotary inertia, which lower them by O((k r / L)^2):
    2e-4 for the third mode of this rod (L / r = 400); tolerance 1e-3."""
    rod = Rod(diameter=2e-3, density=8000.0, **STEEL)
    L = 0.4
    d = Design(name="cantilever", legs=(Leg(base=(0, 0, 0), platform=(0, 0, 0), rod=rod,
                                            base_joint="clamped"),))
    m = modes(d.forward([L]).check(), count=6)
    bl = np.array([1.87510407, 4.69409113, 7.85475744])
    expected = np.repeat(bl**2 / (2 * np.pi * L**2) * np.sqrt(rod.EI / (rod.density * rod.area)), 2)
    assert m.frequencies_Hz.shape == (6,)
    assert np.all(np.diff(m.frequencies_Hz) >= 0)
    assert np.abs(m.frequencies_Hz / expected - 1).max() < 1e-3
    assert np.all(m.residuals < 1e-12)  # Z singular there


def _three_columns(mass=1.0, inertia=(1e-3, 1e-3, 2e-3), density=1000.0):
    rod = Rod(diameter=2e-3, density=density, **STEEL)
    r = 0.05
    legs = [Leg(base=(r * np.cos(a), r * np.sin(a), 0), platform=(r * np.cos(a), r * np.sin(a), 0),
                rod=rod, base_joint="clamped") for a in np.radians([90, 210, 330])]
    return Design(name="three columns", legs=legs, platform_mass=mass, platform_inertia=inertia), rod, r


def test_rigid_top_on_three_columns_matches_lumped_sway_and_twist():
    """A 1 kg rigid top on three clamped-clamped steel columns (L = 0.3 m): sway
    f = sqrt(3 k / m_eff) / 2 pi with k = 12 EI / L^3 (fixed-guided column) and
    m_eff = M + 3 (13/35) m_column (Rayleigh's share of each column), twice; twist about
    z: sqrt(3 (k r^2 + GJ / L) / I_zz) / 2 pi. Lumped models, tolerance 1%."""
    d, rod, r = _three_columns()
    L = 0.3
    m = modes(d.forward([L] * 3).check(), count=3)
    k = 12 * rod.EI / L**3
    mc = rod.density * rod.area * L
    sway = np.sqrt(3 * k / (1.0 + 3 * 13 / 35 * mc)) / (2 * np.pi)
    twist = np.sqrt(3 * (k * r**2 + rod.GJ / L) / 2e-3) / (2 * np.pi)
    assert m.frequencies_Hz[:2] == pytest.approx([sway, sway], rel=0.01)
    assert m.frequencies_Hz[2] == pytest.approx(twist, rel=0.01)
    # the sway modes move the platform sideways (a slight tilt, through the columns'
    # axial stretch: its motion at the columns under 1e-3 of the sway), the twist turns
    # it about z
    side = np.abs(m.platform[:2, :2]).max()
    assert np.abs(m.platform[:2, [2, 5]]).max() < 1e-6 * side
    assert np.abs(m.platform[:2, 3:5]).max() * r < 1e-3 * side
    assert np.abs(m.platform[2, 5]) * r > 1e3 * np.abs(m.platform[2, :5]).max()


def test_modes_need_a_density():
    d, _, _ = _three_columns(density=0.0)
    with pytest.raises(ValueError, match="density"):
        modes(d.forward([0.3] * 3).check())


def test_platform_inertia_key(tmp_path):
    """[platform] inertia_kg_m2: a diagonal or a 3 x 3 matrix; anything else is refused."""
    from pathlib import Path
    base = (Path(pcm.__file__).parent / "model" / "designs" / "prototype.toml").read_text()
    assert "mass_kg = 0.0" in base
    for value, ok in (("[1e-4, 1e-4, 2e-4]", True), ("[[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 2e-4]]", True),
                      ("[1e-4, 1e-4]", False), ("[[1e-4, 1, 0], [0, 1e-4, 0], [0, 0, 2e-4]]", False)):
        f = tmp_path / "d.toml"
        f.write_text(base.replace("mass_kg = 0.0", f"mass_kg = 0.0\ninertia_kg_m2 = {value}"))
        if ok:
            assert np.allclose(np.diag(pcm.load_design(f).platform_inertia), [1e-4, 1e-4, 2e-4])
        else:
            with pytest.raises(DesignError, match="inertia_kg_m2"):
                pcm.load_design(f)
