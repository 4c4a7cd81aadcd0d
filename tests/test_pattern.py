"""[pattern] sections (issue 32): generated legs, the prototype's and the dynamics
example's coordinates reproduced, per-leg overrides and the refused values."""

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from pcm.app.designinfo import check_text, summary
from pcm.model.design import DesignError, design_from_dict, load_design, pattern_points

ROOT = Path(__file__).resolve().parents[1]
PROTOTYPE = ROOT / "src" / "pcm" / "model" / "designs" / "prototype.toml"
TILL = ROOT / "examples" / "dynamics" / "till_dynamics.toml"
EXAMPLE = ROOT / "examples" / "designs" / "pattern_hexapod.toml"
TOL_MM = 1e-9


def as_pattern(path, base_joint, platform_joint, **extra):
    """The file's data with its [[leg]] tables replaced by the 87 mm / 100 deg pattern."""
    data = tomllib.loads(Path(path).read_text())
    del data["leg"]
    data["pattern"] = dict(legs=6, base_radius_mm=87.0, platform_radius_mm=87.0,
                           major_angle_deg=100.0, base_joint=base_joint,
                           platform_joint=platform_joint, **extra)
    return data


def assert_same_legs(a, b):
    assert a.n_legs == b.n_legs
    assert np.abs(a.base_points - b.base_points).max() * 1e3 < TOL_MM
    assert np.abs(a.platform_points - b.platform_points).max() * 1e3 < TOL_MM
    for la, lb in zip(a.legs, b.legs):
        assert (la.base_joint, la.platform_joint) == (lb.base_joint, lb.platform_joint)
        assert la.rod == lb.rod
        assert np.array_equal(la.base_rotation, lb.base_rotation)
        assert np.array_equal(la.platform_rotation, lb.platform_rotation)


def test_the_prototype_is_its_pattern_with_major_angle_100():
    ref = load_design()
    pat = design_from_dict(as_pattern(PROTOTYPE, "torsion-free", "clamped"))
    assert_same_legs(pat, ref)
    # the angles the prototype's file states, legs 1..6
    deg = np.degrees(np.arctan2(pat.base_points[:, 1], pat.base_points[:, 0]))
    assert np.allclose(deg, [-10, 10, 110, 130, -130, -110], atol=1e-12)
    deg = np.degrees(np.arctan2(pat.platform_points[:, 1], pat.platform_points[:, 0]))
    assert np.allclose(deg, [-50, 50, 70, 170, -170, -70], atol=1e-12)
    assert pat.pattern["major_angle_deg"] == 100.0 and pat.pattern["overridden_legs"] == []


def test_the_prototype_pattern_gives_the_same_inverse_kinematics():
    ref = load_design()
    pat = design_from_dict(as_pattern(PROTOTYPE, "torsion-free", "clamped"))
    for p_mm, r_deg in (([0, 0, 400], [0, 0, 0]), ([20, -10, 380], [5, -3, 10])):
        p, r = np.array(p_mm) * 1e-3, np.radians(r_deg)
        a, b = ref.inverse(p, r), pat.inverse(p, r)
        assert a.converged and b.converged
        assert np.abs(a.lengths - b.lengths).max() * 1e3 < TOL_MM
        assert np.abs(a.tensions - b.tensions).max() < 1e-9


def test_the_dynamics_example_is_its_pattern():
    ref = load_design(TILL)
    pat = design_from_dict(as_pattern(TILL, "clamped", "clamped"))
    assert_same_legs(pat, ref)


def test_the_example_pattern_design_loads_with_its_override():
    d = load_design(EXAMPLE)
    ref = load_design()
    assert np.abs(d.base_points - ref.base_points).max() * 1e3 < TOL_MM
    assert np.abs(d.platform_points - ref.platform_points).max() * 1e3 < TOL_MM
    assert [leg.rod.diameter for leg in d.legs] == pytest.approx(
        [1.3e-3] * 3 + [1.5e-3] + [1.3e-3] * 2, rel=1e-15)
    assert d.pattern["overridden_legs"] == [4]


def test_pairs_for_an_even_count_and_their_defaults():
    # 4 legs: P = 180 deg; major angle 150: base holes -15, 15, 165, 195; platform -75,
    # 75, 105, 255 (the quad example's pattern).
    b, p = pattern_points(4, 60.0, 60.0, 150.0)
    quad = load_design(ROOT / "examples" / "designs" / "quad.toml")
    assert np.abs(b * 1e-3 - quad.base_points).max() * 1e3 < TOL_MM
    assert np.abs(p * 1e-3 - quad.platform_points).max() * 1e3 < TOL_MM
    # no major angle: P / 2, every point evenly spaced at 360 / n and legs vertical
    b, p = pattern_points(8, 50.0, 50.0)
    ang = np.degrees(np.arctan2(b[:, 1], b[:, 0])) % 360
    assert np.allclose(np.sort(ang), np.arange(8) * 45.0 + 22.5, atol=1e-12)
    assert np.abs(b - p).max() < 1e-12


def test_odd_count_is_evenly_spaced_with_the_platform_rotated():
    # the tripod example: base radius 60 at 0, 120, 240 deg; platform radius 40 at +40 deg
    b, p = pattern_points(3, 60.0, 40.0, None, 40.0)
    tripod = load_design(ROOT / "examples" / "designs" / "tripod.toml")
    assert np.abs(b * 1e-3 - tripod.base_points).max() * 1e3 < TOL_MM
    assert np.abs(p * 1e-3 - tripod.platform_points).max() * 1e3 < TOL_MM
    b, _ = pattern_points(5, 10.0, 10.0)
    for k in range(5):
        assert b[k, 0] == pytest.approx(10 * math.cos(math.radians(72 * k)), abs=1e-12)
        assert b[k, 1] == pytest.approx(10 * math.sin(math.radians(72 * k)), abs=1e-12)


def test_design_check_prints_the_generated_coordinates():
    d = load_design(EXAMPLE)
    info = summary(d)
    assert info["pattern"]["legs"] == 6
    assert info["legs"][0]["base_mm"] == pytest.approx(
        [87 * math.cos(math.radians(-10)), 87 * math.sin(math.radians(-10)), 0.0], abs=1e-9)
    info.update(ik=None, fk=None, ik_lengths_minus_nominal_mm=None,
                fk_position_minus_nominal_mm=None, fk_rotation_minus_nominal_deg=None)
    text = check_text(info)
    assert "major angle 100 deg" in text and "overridden: leg 4" in text
    assert "[85.678275, -15.107391, 0.000000]           [55.922522, -66.645867, 0.000000]" in text
    assert summary(load_design())["pattern"] is None


BAD = [
    ({"legs": 0}, "pattern.legs"),
    ({"legs": 2.5}, "pattern.legs"),
    ({"legs": True}, "pattern.legs"),
    ({"base_radius_mm": 0.0}, "pattern.base_radius_mm"),
    ({"platform_radius_mm": -1.0}, "pattern.platform_radius_mm"),
    ({"major_angle_deg": 0.0}, "pattern.major_angle_deg"),
    ({"major_angle_deg": 120.0}, "pattern.major_angle_deg"),
    ({"major_angle_deg": -5.0}, "pattern.major_angle_deg"),
    ({"legs": 5}, "pattern.major_angle_deg"),         # odd count: evenly spaced only
    ({"base_joint": "welded"}, "pattern.base_joint"),
    ({"platform_joint": "torsion-free"}, "pattern.platform_joint"),
    ({"hole_count": 6}, "pattern.hole_count"),
]


@pytest.mark.parametrize("change, key", BAD)
def test_bad_pattern_values_name_the_key(change, key):
    data = as_pattern(PROTOTYPE, "torsion-free", "clamped")
    data["pattern"].update(change)
    with pytest.raises(DesignError, match=key.replace(".", r"\.")):
        design_from_dict(data)


BAD_OVERRIDES = [
    ([{"leg": 7, "base_joint": "clamped"}], r"leg\[1\]\.leg"),      # no leg 7
    ([{"leg": 0}], r"leg\[1\]\.leg"),
    ([{"base_joint": "clamped"}], r"leg\[1\]\.leg: missing"),       # which leg?
    ([{"leg": 2}, {"leg": 2, "base_joint": "clamped"}], r"leg\[2\]\.leg: leg 2 is already"),
    ([{"leg": 3, "colour": "red"}], r"leg\[1\]\.colour"),
    ([{"leg": 3, "base_joint": "welded"}], r"leg\[3\]\.base_joint"),
    ([{"leg": 3, "base_mm": [87.0, 0.0]}], r"leg\[3\]\.base_mm"),
]


@pytest.mark.parametrize("overrides, key", BAD_OVERRIDES)
def test_bad_overrides_name_the_key(overrides, key):
    data = as_pattern(PROTOTYPE, "torsion-free", "clamped")
    data["leg"] = copy.deepcopy(overrides)
    with pytest.raises(DesignError, match=key):
        design_from_dict(data)


def test_an_override_replaces_only_its_keys():
    data = as_pattern(PROTOTYPE, "torsion-free", "clamped")
    data["leg"] = [{"leg": 2, "base_mm": [80.0, 20.0, 1.0], "platform_joint": "spherical"}]
    d = design_from_dict(data)
    ref = load_design()
    assert np.allclose(d.legs[1].base * 1e3, [80.0, 20.0, 1.0], atol=1e-12)
    assert d.legs[1].platform_joint == "spherical" and d.legs[1].base_joint == "torsion-free"
    assert np.abs(d.legs[1].platform - ref.legs[1].platform).max() * 1e3 < TOL_MM
    others = [0, 2, 3, 4, 5]
    assert np.abs(d.base_points[others] - ref.base_points[others]).max() * 1e3 < TOL_MM


def test_a_leg_number_without_a_pattern_is_refused():
    data = tomllib.loads(PROTOTYPE.read_text())
    data["leg"][0]["leg"] = 1
    with pytest.raises(DesignError, match=r"leg\[1\]\.leg: only beside a \[pattern\]"):
        design_from_dict(data)
