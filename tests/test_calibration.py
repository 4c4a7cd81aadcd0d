"""Calibration (pcm.analysis.calibration, pcm calibrate): a perturbed design is recovered
from measurements simulated on it, the data's blind spots are named, bad input is
refused. The truth is known from how the measurements were simulated."""

from __future__ import annotations

import json
import re
import tomllib

import numpy as np
import pytest

import pcm
from pcm.analysis import calibration as C
from pcm.app.cli import main
from pcm.model.design import design_from_dict, design_to_toml

FIT = ["youngs_modulus", "length_offsets", "base_points"]
OFFSETS_MM = np.array([1.5, -2.0, 0.7, 2.0, -1.2, 0.3])
#: The Done-when case's bounds on the standard errors: 1% of E, 0.1 mm, 0.3 mm (measured
#: with seed 1: 1.03 GPa, 0.049 mm, 0.21 mm; E's from 0.94 to 1.63 GPa over seeds 10-17,
#: whose 152 z-scores have a standard deviation of 1.04 and a mean of 0.06).
MAX_SE = {"youngs_modulus": 2.07, "length_offsets": 0.1, "base_points": 0.3}


def _truth():
    """The nominal prototype, and the true robot: E 5% low, base hole 3 1 mm off in x,
    with the truth's parameter vector in the order of FIT's names."""
    d = pcm.load_design()
    base = C._nominal_values(d, "base_points").copy()
    base[4] += 1.0
    true, _ = C.apply_parameters(d, {"youngs_modulus": [207.0 * 0.95], "base_points": base})
    return d, true, np.concatenate([[207.0 * 0.95], OFFSETS_MM, base])


@pytest.fixture(scope="module")
def noisy():
    """Done-when: 60 poses, 0.1 mm and 0.1 deg noise (about 6 s)."""
    d, true, values = _truth()
    m = C.simulate_measurements(true, 60, length_offsets=OFFSETS_MM * 1e-3, noise_mm=0.1,
                                noise_deg=0.1, seed=1)
    return d, m, values, C.calibrate(d, m, FIT)


def test_a_perturbed_design_is_recovered_within_three_standard_errors(noisy):
    d, m, truth, r = noisy
    assert r.success and not r.rows_failed and not r.unidentifiable
    z = (r.values - truth) / r.std_errors
    assert np.abs(z).max() < 3.0, dict(zip(r.names, z.round(2)))
    for key, bound in MAX_SE.items():
        se = [e for nm, e in zip(r.names, r.std_errors) if nm.split("[")[0] == key]
        assert max(se) < bound, (key, max(se))
    before, after = r.residuals["before"], r.residuals["after"]
    assert before["rms_mm"] > 5.0
    # the 3-D noise of 0.1 mm per coordinate has an RMS norm of 0.173 mm
    assert 0.1 < after["rms_mm"] < 0.25 and 0.1 < after["rms_deg"] < 0.25
    p = r.to_dict()["parameters"]
    assert len(p["length_offsets"]["value"]) == 6 and len(p["base_points"]["ci95"][0]) == 2


def test_noise_free_measurements_give_the_true_parameters():
    d, true, truth = _truth()
    m = C.simulate_measurements(true, 20, length_offsets=OFFSETS_MM * 1e-3, noise_mm=0.0,
                                noise_deg=0.0, seed=3)
    r = C.calibrate(d, m, FIT)
    err = np.abs(r.values - truth) / np.maximum(np.abs(truth), 1.0)
    assert err.max() < 1e-6, dict(zip(r.names, err))
    assert r.residuals["after"]["max_mm"] < 1e-6


def test_E_and_the_rod_diameter_together_are_not_separately_identifiable():
    d, true, _ = _truth()
    m = C.simulate_measurements(true, 12, noise_mm=0.1, noise_deg=0.1, seed=2)
    r = C.calibrate(d, m, ["youngs_modulus", "rod_diameter"], max_evaluations=10)
    assert len(r.unidentifiable) == 1
    text = r.unidentifiable[0]
    assert "youngs_modulus and rod_diameter" in text and "E*d^4" in text
    assert "micrometer" in text
    assert abs(r.correlation[0, 1]) > 0.99


def test_unloaded_poses_say_that_E_is_not_determined():
    d, true, _ = _truth()
    m = C.simulate_measurements(true, 8, noise_mm=0.1, noise_deg=0.1, seed=2, load=0.0)
    r = C.calibrate(d, C.Measurements(m.lengths, m.poses),
                    ["youngs_modulus", "length_offsets"])
    assert any(t.startswith("youngs_modulus is not determined") and "known applied loads"
               in t for t in r.unidentifiable), r.unidentifiable


def test_the_design_file_writer_round_trips():
    for path in (None, "examples/designs/tripod.toml", "examples/designs/tube.toml",
                 "examples/designs/pattern_hexapod.toml", "examples/designs/precurved.toml"):
        d = pcm.load_design(path)
        e = design_from_dict(tomllib.loads(design_to_toml(d, "a\nheader")))
        assert (e.name, e.description, e.n_legs) == (d.name, d.description, d.n_legs)
        for a, b in zip(d.legs, e.legs):
            assert a.rod == b.rod and (a.base_joint, a.platform_joint) == (b.base_joint,
                                                                           b.platform_joint)
            for f in ("base", "platform", "base_rotation", "platform_rotation"):
                assert np.allclose(getattr(a, f), getattr(b, f), rtol=1e-14, atol=1e-15)
        for f in ("platform_mass", "platform_com", "platform_inertia", "gravity",
                  "nominal_rotation"):
            assert np.allclose(getattr(d, f), getattr(e, f), rtol=1e-14, atol=1e-15)
        assert (d.nominal_lengths is None) == (e.nominal_lengths is None)
        assert d.platform_held == e.platform_held


def _run(capsys, argv):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_the_command_fits_writes_a_design_that_fk_reproduces(tmp_path, capsys):
    M, cal = str(tmp_path / "M.csv"), str(tmp_path / "cal.toml")
    true = tmp_path / "true.toml"
    t, _ = C.apply_parameters(pcm.load_design(), {"youngs_modulus": [207.0 * 0.95]})
    true.write_text(design_to_toml(t))
    code, _, _ = _run(capsys, ["calibrate", "--design", str(true), "--simulate", M, "--poses",
                               "16", "--offsets", *map(str, OFFSETS_MM), "--seed", "4"])
    assert code == 0
    code, out, err = _run(capsys, ["calibrate", "--measurements", M, "--fit", "youngs_modulus",
                                   "length_offsets", "--out", cal, "--csv",
                                   str(tmp_path / "rows.csv"), "--holdout", "0.25", "--json"])
    assert code == 0, err
    d = json.loads(out)
    assert d["schema"] == "pcm.calibrate/1" and d["calibrated_design"] == cal
    assert d["residuals"]["holdout"]["rows"] == 4 and d["residuals"]["after"]["rows"] == 12
    assert d["residuals"]["holdout"]["rms_mm"] < 0.3 and d["residuals"]["after"]["rms_mm"] < 0.25
    assert abs(d["parameters"]["youngs_modulus"]["value"] - 196.65) < \
        3 * d["parameters"]["youngs_modulus"]["std_error"]
    off = np.array(d["parameters"]["length_offsets"]["value"])
    # the calibrated file carries the fitted offsets as its legs' length_offset_mm
    assert pcm.load_design(cal).length_offsets * 1e3 == pytest.approx(off, abs=1e-9)
    assert cal_text_has_offsets(cal, off)
    rows = (tmp_path / "rows.csv").read_text().splitlines()
    assert rows[0].startswith("row,use,position_before_mm") and len(rows) == 17
    meas = C.read_measurements(M, pcm.load_design())
    for i in (0, 5, 11):  # pcm fk on the calibrated design at the commanded lengths as given
        L = meas.lengths[i] * 1e3
        F = [repr(float(x)) for x in meas.loads[i, :3]]  # the row's known load (N)
        code, out, _ = _run(capsys, ["fk", "--design", cal, "--lengths",
                                     *(repr(float(x)) for x in L), "--force", *F, "--json"])
        p = np.array(json.loads(out)["position_mm"])
        err = np.linalg.norm(p - meas.poses[i, :3] * 1e3)
        assert code == 0 and err < 0.5  # the noise level: 0.1 mm per coordinate
        assert err == pytest.approx(float(rows[i + 1].split(",")[4]), abs=1e-5)
    # never over an existing file (the nominal design) without --force
    code, _, err = _run(capsys, ["calibrate", "--design", cal, "--measurements", M, "--fit",
                                 "length_offsets", "--out", cal])
    assert code == 2 and "is the nominal design" in err and "--force" in err


def cal_text_has_offsets(path, off) -> bool:
    """The file says each fitted offset (mm) as its leg's length_offset_mm key."""
    found = [float(v) for v in re.findall(r"^length_offset_mm = (\S+)$",
                                          open(path).read(), flags=re.M)]
    return found == pytest.approx([v for v in off if v != 0.0], abs=1e-9)


def _csv(tmp_path, text):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return str(p)


HEAD6 = "L1_mm,L2_mm,L3_mm,L4_mm,L5_mm,L6_mm,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n"
ROW = "406,406,406,406,406,406,0,0,400,0,0,0\n"


@pytest.mark.parametrize("text, fit, words", [
    ("L1_mm,L2_mm,L3_mm,L4_mm,L5_mm,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n"
     "406,406,406,406,406,0,0,400,0,0,0\n", ["length_offsets"], "expected length columns"),
    (HEAD6 + ROW + "406,406,nan,406,406,406,0,0,400,0,0,0\n", ["length_offsets"],
     "line 3: column L3_mm"),
    (HEAD6 + ROW * 3, ["length_offsets"], "3 measurements for 6 parameters"),
    (HEAD6 + ROW * 8, ["youngs_modulus", "stiffness"],
     "valid ones are youngs_modulus, shear_modulus, length_offsets"),
    (HEAD6 + ROW * 30, ["base_points", "base_pattern"], "move the same holes"),
])
def test_bad_input_exits_2_with_a_clear_message(tmp_path, capsys, text, fit, words):
    code, _, err = _run(capsys, ["calibrate", "--measurements", _csv(tmp_path, text),
                                 "--fit", *fit])
    assert code == 2 and words in err, err


def test_a_row_outside_the_workspace_is_reported_and_the_rest_go_on(tmp_path, capsys):
    d, true, _ = _truth()
    m = C.simulate_measurements(true, 8, length_offsets=OFFSETS_MM * 1e-3, seed=5)
    L = m.lengths.copy()
    L[3, 5] = 0.005  # a 5 mm leg: the platform sits in the base plate
    P = m.poses.copy()
    P[6, 0] += 0.005  # a 5 mm blunder: an outlier, kept but listed
    path = str(tmp_path / "M.csv")
    C.Measurements(L, P, loads=m.loads).to_csv(path)
    code, out, err = _run(capsys, ["calibrate", "--measurements", path, "--fit",
                                   "length_offsets", "--loss", "soft_l1", "--json"])
    d = json.loads(out)
    assert code == 3 and "row 4 not used: outside the workspace" in err
    assert [r["row"] for r in d["rows_failed"]] == [4]
    assert [r["row"] for r in d["outliers"]] == [7]
    assert d["residuals"]["after"]["rows"] == 7
    off = np.array(d["parameters"]["length_offsets"]["value"])
    se = np.array(d["parameters"]["length_offsets"]["std_error"])
    assert np.all(np.abs(off - OFFSETS_MM) < 3 * se + 0.05)


def _with_gravity(d):
    import dataclasses
    return dataclasses.replace(d, gravity=np.array([0.0, 0.0, -9.81]), platform_mass=0.05)


@pytest.mark.parametrize("key, true_values, rows", [
    ("shear_modulus", [79.3 * 0.9], 10),
    ("platform_points", None, 18),
    ("platform_mass", [0.08], 10),
    ("force_offsets", [0.05, -0.1, 0.02, 0.0, 0.08, -0.03], 12),
    ("base_pattern", [87.6, 0.3], 10),
])
def test_each_other_key_is_recovered_from_noise_free_data(key, true_values, rows):
    """The keys the Done-when case leaves out, alone beside the length offsets: the
    platform's mass on a design with gravity, the load-cell zeros from measured forces,
    the platform points with one moved."""
    d = _with_gravity(pcm.load_design()) if key == "platform_mass" else pcm.load_design()
    if key == "platform_points":
        true_values = C._nominal_values(d, key).copy()
        true_values[7] -= 0.8
    values = {key: np.array(true_values)} if key != "force_offsets" else {}
    if key == "base_pattern":  # about the centroid: the prototype's is the base centre
        assert C._nominal_values(d, key) == pytest.approx([87.0, 0.0])
    true, _ = C.apply_parameters(d, values)
    m = C.simulate_measurements(true, rows, length_offsets=OFFSETS_MM * 1e-3, noise_mm=0.0,
                                noise_deg=0.0, noise_N=0.0 if key == "force_offsets" else None,
                                seed=7)
    if key == "force_offsets":
        m = C.Measurements(m.lengths, m.poses, tensions=m.tensions + np.array(true_values),
                           loads=m.loads)
    r = C.calibrate(d, m, [key, "length_offsets"])
    got = r.parameters()
    assert np.allclose(got[key]["value"], np.reshape(true_values, np.shape(got[key]["value"])),
                       rtol=1e-6, atol=1e-6), (got[key]["value"], true_values)
    assert np.allclose(got["length_offsets"]["value"], OFFSETS_MM, atol=1e-6)
    assert not r.unidentifiable
