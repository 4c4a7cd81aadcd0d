"""Agreement with an independent implementation (tests/independent/: scipy's adaptive
DOP853 at rtol 1e-12, the paper's unknowns n(0), m_x(0), m_y(0), theta_i and its log-map
orientation conditions, least squares with finite differences; no pcm code). Tolerance
1e-3 mm on lengths and positions (issue 2), 1e-3 deg on rotations, 1e-4 N on tensions."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.model import so3

REF = json.loads((Path(__file__).parent / "independent" / "reference_prototype.json")
                 .read_text())
CASES = [c for key in ("inverse_unloaded", "forward_table1", "loaded", "gravity")
         for c in REF[key]]


def _design(case):
    d = pcm.load_design()
    rho = case.get("density_kg_m3", 0.0)
    legs = tuple(dataclasses.replace(leg, rod=dataclasses.replace(leg.rod, density=rho))
                 for leg in d.legs)
    return dataclasses.replace(d, legs=legs, gravity=np.array(case["gravity_m_s2"]),
                               platform_mass=case.get("platform_mass_kg", 0.0))


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_agrees_with_independent_implementation(case):
    d = _design(case)
    F = np.array(case["force_N"])
    M = np.array(case["moment_Nmm"]) * 1e-3
    if case["kind"] == "inverse":
        s = d.inverse(np.array(case["position_mm"]) * 1e-3, np.radians(case["rotation_deg"]),
                      force=F, moment=M).check()
        assert np.abs(s.lengths * 1e3 - case["lengths_mm"]).max() < 1e-3
    else:
        s = d.forward(np.array(case["lengths_mm"]) * 1e-3, force=F, moment=M).check()
        assert np.abs(s.position * 1e3 - case["position_mm"]).max() < 1e-3
        Rref = so3.exp(np.radians(case["rotation_deg"]))
        assert np.degrees(np.abs(so3.log(s.R.T @ Rref)).max()) < 1e-3
    assert np.abs(s.tensions - case["tensions_N"]).max() < 1e-4
