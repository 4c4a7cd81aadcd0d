"""Stability of equilibria against classical critical loads (Euler), built from design
files through the same code path a user takes (early part of issue 4)."""

from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.analysis.stability import buckling_mode, platform_eigenvalues, stability

from .conftest import column_design

L = 0.3  # m


def critical_load(design, lo, hi, tol=1e-4):
    """Bisection on the downward platform load (N) between a stable and an unstable
    equilibrium of the straight branch (FK warm-started along the load)."""
    assert stability(design.forward([L] * design.n_legs, force=[0, 0, -lo])).stable
    assert not stability(design.forward([L] * design.n_legs, force=[0, 0, -hi])).stable
    while hi - lo > tol * hi:
        mid = 0.5 * (lo + hi)
        if stability(design.forward([L] * design.n_legs, force=[0, 0, -mid])).stable:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("n", [3, 4])
def test_sway_frame_of_clamped_columns(n):
    """n equal parallel columns clamped at both ends under a rigid top that can sway:
    P_cr = n pi^2 EI / L^2 (each column a clamped-guided Euler column). 1e-3 relative
    (the Cosserat columns are extensible and shearable; for this slenderness the
    difference is ~1e-5)."""
    d = column_design(n, radius_mm=40.0, base_joint="clamped", platform_joint="clamped")
    EI = d.legs[0].rod.EI
    expected = n * np.pi**2 * EI / L**2
    assert critical_load(d, 0.8 * expected, 1.2 * expected) == pytest.approx(expected,
                                                                             rel=1e-3)


def test_clamped_free_columns_under_a_pinned_top():
    """Columns clamped at the base and pinned (spherical joints) to a top that can sway:
    each is a clamped-free Euler column, P_cr = n pi^2 EI / (4 L^2). 1e-3 relative."""
    n = 3
    d = column_design(n, radius_mm=40.0, base_joint="clamped", platform_joint="spherical")
    EI = d.legs[0].rod.EI
    expected = n * np.pi**2 * EI / (4 * L**2)
    assert critical_load(d, 0.8 * expected, 1.2 * expected) == pytest.approx(expected,
                                                                             rel=1e-3)


BUCKLING = Path(__file__).parents[1] / "examples" / "buckling"
GUIDE = """
[platform]
held = ["x", "y", "rx", "ry", "rz"]
[nominal]
position_mm = [0.0, 0.0, 300.0]
"""


@pytest.mark.parametrize("name, factor, shape", [
    ("euler_clamped_free", 0.25, lambda s: 1 - np.cos(np.pi * s / (2 * L))),
    ("euler_pinned_pinned", 1.0, lambda s: np.sin(np.pi * s / L)),
    ("euler_clamped_clamped", 4.0, lambda s: 1 - np.cos(2 * np.pi * s / L)),
])
def test_single_euler_column(name, factor, shape):
    """One column under a dead axial load at its top, from the design files in
    examples/buckling/: P_cr = factor pi^2 EI / L^2 (Euler's cases: 1/4 clamped-free,
    1 pinned-pinned, 4 clamped-clamped), within 1e-3 relative. The free top is the
    platform (one clamped leg carries it); the guided tops use a platform guide
    (platform.held) that leaves only z free, so that the column itself must buckle:
    there the instability is a conjugate point of the rod (a double one: the two
    bending planes of a round rod), with the free top the platform's stiffness.
    The buckling mode at 0.999 P_cr has Euler's shape: its lateral displacement
    correlates with 1 - cos(pi s / 2L), sin(pi s / L), 1 - cos(2 pi s / L) to 1e-5."""
    d = pcm.load_design(BUCKLING / f"{name}.toml")
    guided = bool(d.platform_held)
    expected = factor * np.pi**2 * d.legs[0].rod.EI / L**2
    assert critical_load(d, 0.9 * expected, 1.1 * expected) == pytest.approx(expected,
                                                                             rel=1e-3)
    past = stability(d.forward([L], force=[0, 0, -1.02 * expected]))
    assert bool(past.conjugate_points[0]) == guided
    assert (past.platform_eigenvalues.min() < 0) == (not guided)
    near = d.forward([L], force=[0, 0, -0.999 * expected]).check()
    mode = buckling_mode(near, 1 if guided else None)
    lateral = mode.rod_displacements()[0][:, :2]
    w = lateral @ np.linalg.svd(lateral, full_matrices=False)[2][0]
    ref = shape(near.rod_states()[0]["s"])
    assert abs(w @ ref) / (np.linalg.norm(w) * np.linalg.norm(ref)) > 1 - 1e-5
    assert mode.kind == ("leg" if guided else "platform")


def test_guide_reaction_and_refusals():
    """The guided column's pose stays where the guide holds it (x = y = 0, level, to
    1e-12), a sideways load on it is the guide's and leaves the column straight, and
    inverse kinematics is refused with a message naming the guide."""
    d = column_design(1, radius_mm=0.0, base_joint="spherical", platform_joint="spherical",
                      extra=GUIDE)
    s = d.forward([L], force=[3.0, -2.0, -5.0]).check()
    assert np.abs(s.position[:2]).max() < 1e-12
    assert np.abs(s.rotvec).max() < 1e-12
    assert np.abs(s.base_force[0] - [0.0, 0.0, -5.0]).max() < 1e-9
    assert s.position[2] < L  # shortened by the axial load
    with pytest.raises(ValueError, match="platform.held"):
        d.inverse([0.0, 0.0, L])


def test_eigenvalues_catch_a_double_crossing_that_the_determinant_misses():
    """With three-fold symmetry the two sway modes lose stability together: just past
    P_cr two eigenvalues are negative, so the determinant of the platform stiffness keeps
    its sign; the eigenvalue test still reports the loss of stability."""
    d = column_design(3, radius_mm=40.0, base_joint="clamped", platform_joint="clamped")
    Pcr = 3 * np.pi**2 * d.legs[0].rod.EI / L**2
    below = platform_eigenvalues(d.forward([L] * 3, force=[0, 0, -0.99 * Pcr]))
    above = platform_eigenvalues(d.forward([L] * 3, force=[0, 0, -1.01 * Pcr]))
    assert (below > 0).all()
    assert (above < 0).sum() == 2
    assert np.sign(np.prod(below)) == np.sign(np.prod(above))


def test_prototype_neutral_is_stable(prototype):
    r = stability(prototype.forward(np.full(6, 0.406)))
    assert r.stable and r.message == "stable"


def test_conjugate_point_of_an_overloaded_column():
    """Far past the sway load (still on the straight branch), each clamped-clamped column
    carries N = P / 3 > 4 pi^2 EI / L^2, so with its ends held it buckles at the length
    s* = 2 pi sqrt(EI / N) < L: a conjugate point (a double one: both bending planes),
    located within 1e-4 relative."""
    d = column_design(3, radius_mm=40.0, base_joint="clamped", platform_joint="clamped")
    EI = d.legs[0].rod.EI
    N = 1.5 * 4 * np.pi**2 * EI / L**2
    s = d.forward([L] * 3, force=[0, 0, -3 * N]).check()
    r = stability(s)
    expected = 2 * np.pi * np.sqrt(EI / N)
    assert not r.stable and "conjugate point" in r.message
    for cps in r.conjugate_points:
        assert len(cps) >= 1 and cps[0] == pytest.approx(expected, rel=1e-4)
    # below 4 pi^2 EI / L^2 per column there is none
    s = d.forward([L] * 3, force=[0, 0, -3 * 0.9 * 4 * np.pi**2 * EI / L**2]).check()
    assert not any(stability(s).conjugate_points)
