"""Design files: the prototype loads; bad files are refused with the key named."""

import numpy as np
import pytest

import pcm
from pcm.model.design import DesignError

from .conftest import design_from_toml

GOOD = """
name = "tri"
[rod]
diameter_mm = 1.0
youngs_modulus_GPa = 200.0
poisson_ratio = 0.3
[[leg]]
base_mm = [50.0, 0.0, 0.0]
platform_mm = [30.0, 0.0, 0.0]
base_joint = "torsion-free"
platform_joint = "clamped"
[[leg]]
base_mm = [-25.0, 43.3, 0.0]
platform_mm = [-15.0, 26.0, 0.0]
base_joint = "torsion-free"
platform_joint = "clamped"
[[leg]]
base_mm = [-25.0, -43.3, 0.0]
platform_mm = [-15.0, -26.0, 0.0]
base_joint = "torsion-free"
platform_joint = "clamped"
"""


def test_prototype_matches_the_paper(prototype):
    """Section II: 6 legs, 1.3 mm wire, E = 207 GPa, nu = 0.305, holes on an 87 mm circle
    at -10, 10, 110, 130, 230, 250 deg, attachments at -50, 50, 70, 170, 190, 290 deg."""
    assert prototype.n_legs == 6
    ang = np.degrees(np.arctan2(prototype.base_points[:, 1], prototype.base_points[:, 0]))
    assert np.mod(ang, 360) == pytest.approx(np.mod([-10, 10, 110, 130, 230, 250], 360))
    ang = np.degrees(np.arctan2(prototype.platform_points[:, 1],
                                prototype.platform_points[:, 0]))
    assert np.mod(ang, 360) == pytest.approx(np.mod([-50, 50, 70, 170, 190, 290], 360))
    assert np.linalg.norm(prototype.base_points, axis=1) == pytest.approx([0.087] * 6)
    rod = prototype.legs[0].rod
    assert rod.diameter == pytest.approx(1.3e-3) and rod.youngs_modulus == 207e9
    assert rod.poisson_ratio == 0.305
    assert all(leg.base_joint == "torsion-free" and leg.platform_joint == "clamped"
               for leg in prototype.legs)


def test_good_file_and_leg_override():
    d = design_from_toml(GOOD.replace('platform_joint = "clamped"\n[[leg]]\nbase_mm = [-25.0, 43.3',
                                      'platform_joint = "clamped"\n[leg.rod]\ndiameter_mm = 2.0\n'
                                      '[[leg]]\nbase_mm = [-25.0, 43.3', 1))
    assert d.legs[0].rod.diameter == 2e-3 and d.legs[1].rod.diameter == 1e-3


@pytest.mark.parametrize("edit, key", [
    (("diameter_mm = 1.0", "diameter_mm = 1.0\ncolour = 3"), "rod.colour"),
    (("poisson_ratio = 0.3\n", ""), "rod.poisson_ratio"),
    (("poisson_ratio = 0.3", "poisson_ratio = 0.7"), "rod.poisson_ratio"),
    (("youngs_modulus_GPa = 200.0", "youngs_modulus_GPa = -1.0"), "rod.youngs_modulus_GPa"),
    (("youngs_modulus_GPa = 200.0", "youngs_modulus_GPa = nan"), "rod.youngs_modulus_GPa"),
    (("diameter_mm = 1.0", "diameter_mm = 1.0\ninner_diameter_mm = 1.0"),
     "rod.inner_diameter_mm"),
    (('base_joint = "torsion-free"', 'base_joint = "pinned"'), "leg[1].base_joint"),
    (('platform_joint = "clamped"', 'platform_joint = "ball"'), "leg[1].platform_joint"),
    (("base_mm = [50.0, 0.0, 0.0]", "base_mm = [50.0, 0.0]"), "leg[1].base_mm"),
    (("base_mm = [50.0, 0.0, 0.0]", "base_mm = [-25.0, 43.3, 0.0]"), "leg[2].base_mm"),
    (("platform_mm = [30.0, 0.0, 0.0]", "platform_mm = [30.0, 0.0, 0.0]\nspeed = 1"),
     "leg[1].speed"),
    (('name = "tri"', 'name = "tri"\n[gravity]\nvector_m_s2 = [0, 0, inf]'),
     "gravity.vector_m_s2"),
    (('name = "tri"', ''), "name"),
])
def test_bad_files_name_the_key(edit, key):
    with pytest.raises(DesignError, match=key.replace("[", r"\[").replace("]", r"\]")):
        design_from_toml(GOOD.replace(*edit, 1))


def test_degenerate_patterns():
    """A platform held only by spherical joints on one line, or by one leg that is not
    clamped at both ends, can turn freely: refused. Clamped tips on a line resist the turn
    by bending, so two legs, or collinear clamped tips, are accepted."""
    no_legs = GOOD[:GOOD.index("[[leg]]")]
    with pytest.raises(DesignError, match="leg: missing"):
        design_from_toml(no_legs)
    one = GOOD[:GOOD.index("[[leg]]", GOOD.index("[[leg]]") + 1)]
    with pytest.raises(DesignError, match="single leg must be clamped"):
        design_from_toml(one)
    assert design_from_toml(one.replace('"torsion-free"', '"clamped"')).n_legs == 1
    assert design_from_toml(GOOD[:GOOD.rindex("[[leg]]")]).n_legs == 2
    collinear = GOOD.replace("[-15.0, 26.0, 0.0]", "[0.0, 0.0, 0.0]").replace(
        "[-15.0, -26.0, 0.0]", "[-30.0, 0.0, 0.0]")
    assert design_from_toml(collinear).n_legs == 3
    with pytest.raises(DesignError, match="collinear"):
        design_from_toml(collinear.replace('platform_joint = "clamped"',
                                           'platform_joint = "spherical"'))


def test_load_design_errors(tmp_path):
    with pytest.raises(DesignError, match="cannot read"):
        pcm.load_design(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [")
    with pytest.raises(DesignError, match="not valid TOML"):
        pcm.load_design(bad)
    ok = tmp_path / "ok.toml"
    ok.write_text(GOOD)
    assert pcm.load_design(ok).n_legs == 3


def test_coincident_points_of_any_size_are_refused_without_a_numpy_warning():
    """Two base points that coincide at 1e306 mm: the DesignError names the legs and the
    point as given (its formatting once overflowed numpy's rounding and warned)."""
    import warnings
    huge = GOOD.replace("[50.0, 0.0, 0.0]", "[1e306, 0.0, 0.0]").replace(
        "[-25.0, 43.3, 0.0]", "[1e306, 0.0, 0.0]")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DesignError, match=r"leg\[2\]\.base_mm: coincides with "
                                              r"leg\[1\]\.base_mm \(\[1e\+306, 0\.0, 0\.0\] mm\)"):
            design_from_toml(huge)
