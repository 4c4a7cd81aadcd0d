"""Design studies (pcm.analysis.study, pcm study): exact scaling laws, the store, the
Pareto set, failures and bad input. Small gravity-free designs, few values, cheap
settings (critical loads on a coarse sweep along -z and a torsion only, one mode).

The physics of the expected exponents (docs/studies.md): without gravity, multiplying E
and every load by k leaves every equilibrium unchanged, so critical loads and stiffness
are proportional to E and natural frequencies to sqrt(E / rho); multiplying every
length by s at the same E and density, with the plate's mass times s^3 and its inertia
times s^5, makes forces ~ s^2 (critical loads), translational stiffness ~ s, rotational
stiffness ~ s^3 and frequencies ~ 1 / s.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import tomllib
from importlib import resources

import numpy as np
import pytest

import pcm
from pcm.analysis.study import keys, laws, plan
from pcm.app.cli import main

SMALL = {"name": "small", "rod": {"diameter_mm": 1.0, "youngs_modulus_GPa": 200.0,
                                  "poisson_ratio": 0.3, "density_kg_m3": 7800.0},
         "pattern": {"legs": 6, "base_radius_mm": 40.0, "platform_radius_mm": 30.0,
                     "major_angle_deg": 100.0, "base_joint": "torsion-free",
                     "platform_joint": "clamped"},
         "platform": {"mass_kg": 0.02, "inertia_kg_m2": [5e-6, 5e-6, 9e-6]},
         "gravity": {"vector_m_s2": [0.0, 0.0, 0.0]},
         "nominal": {"position_mm": [0.0, 0.0, 150.0]}}
SMALL_TOML = """name = "small"
[rod]
diameter_mm = 1.0
youngs_modulus_GPa = 200.0
poisson_ratio = 0.3
density_kg_m3 = 7800.0
[pattern]
legs = 6
base_radius_mm = 40.0
platform_radius_mm = 30.0
major_angle_deg = 100.0
base_joint = "torsion-free"
platform_joint = "clamped"
[platform]
mass_kg = 0.02
inertia_kg_m2 = [5e-6, 5e-6, 9e-6]
[nominal]
position_mm = [0.0, 0.0, 150.0]
"""
FAST = {"critical_loads": {"steps": 6, "directions": ["-z", "torsion about +z"]},
        "modes": {"count": 1}}
LAWS = ["critical_load_z_N", "critical_load_min_N", "stiffness_min_translational_N_per_mm",
        "stiffness_min_rotational_Nmm_per_rad", "first_frequency_hz"]
CHEAP = ["stiffness_min_translational_N_per_mm", "condition_number", "mass_kg"]


@pytest.mark.parametrize("key, values, expected", [
    ("rod.youngs_modulus_GPa", [50.0, 100.0, 200.0],
     {"critical_load_z_N": 1, "critical_load_min_N": 1,
      "stiffness_min_translational_N_per_mm": 1, "stiffness_min_rotational_Nmm_per_rad": 1,
      "first_frequency_hz": 0.5}),
    ("scale", [0.5, 1.0, 2.0],
     {"critical_load_z_N": 2, "critical_load_min_N": 2,
      "stiffness_min_translational_N_per_mm": 1, "stiffness_min_rotational_Nmm_per_rad": 3,
      "first_frequency_hz": -1}),
])
def test_the_exact_scaling_laws_of_a_gravity_free_design(key, values, expected):
    r = pcm.study(SMALL, {key: values}, LAWS, executor="serial", settings=FAST)
    assert [d["status"] for d in r.designs] == ["ok"] * 3
    for metric, exponent in expected.items():
        fit = r.scaling[metric][key]
        assert abs(fit["exponent"] - exponent) < 1e-3, (metric, fit)
        assert fit["exact"] == exponent and fit["exact_holds"]
        assert fit["ci95"][0] <= fit["exponent"] <= fit["ci95"][1]


def test_scale_is_the_same_robot_made_smaller():
    d = keys.apply(SMALL, {"scale": 0.5})
    assert d["rod"]["diameter_mm"] == 0.5 and d["pattern"]["base_radius_mm"] == 20.0
    assert d["platform"]["mass_kg"] == pytest.approx(0.02 / 8)
    assert d["platform"]["inertia_kg_m2"] == pytest.approx([5e-6 / 32, 5e-6 / 32, 9e-6 / 32])
    assert d["nominal"]["position_mm"] == [0.0, 0.0, 75.0]
    assert SMALL["rod"]["diameter_mm"] == 1.0          # the base is not changed


def test_the_prototype_is_read_as_its_pattern():
    proto = tomllib.loads(resources.files("pcm.model.designs").joinpath(
        "prototype.toml").read_text())
    p = keys.as_pattern(proto)["pattern"]
    assert (p["legs"], p["major_angle_deg"]) == (6, pytest.approx(100.0))
    a = pcm.model.design.design_from_dict(keys.apply(proto, {"legs": 6}))
    b = pcm.load_design()
    assert np.allclose(a.base_points, b.base_points, atol=1e-12)
    assert np.allclose(a.platform_points, b.platform_points, atol=1e-12)
    assert keys.apply(proto, {"legs": 4})["pattern"]["major_angle_deg"] == \
        pytest.approx(150.0)                           # the same fraction of a sector


def _rows(r):
    return [(d["id"], d["parameters"], d["metrics"], d["status"]) for d in r.designs]


def test_a_rerun_evaluates_nothing_and_an_interrupted_one_finishes(tmp_path):
    vary = {"rod.diameter_mm": [0.8, 1.0, 1.2]}
    whole = pcm.study(SMALL, vary, CHEAP, tmp_path / "a", executor="serial")
    again = pcm.study(SMALL, vary, CHEAP, tmp_path / "a", executor="serial")
    assert (whole.evaluated, whole.reused, again.evaluated, again.reused) == (3, 0, 0, 3)
    assert _rows(again) == _rows(whole)

    def stop(done, total):
        if done == 1:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        pcm.study(SMALL, vary, CHEAP, tmp_path / "b", executor="serial", progress=stop)
    rest = pcm.study(SMALL, vary, CHEAP, tmp_path / "b", executor="serial")
    assert (rest.evaluated, rest.reused) == (2, 1)
    assert _rows(rest) == _rows(whole)
    saved = json.loads((tmp_path / "b" / "study.json").read_text())
    assert [d["id"] for d in saved["designs"]] == [d["id"] for d in whole.designs]


def test_the_pareto_set_is_the_one_the_csv_gives(tmp_path):
    obj = ["max:stiffness_min_translational_N_per_mm", "min:mass_kg",
           "min:condition_number"]
    r = pcm.study(SMALL, {"rod.diameter_mm": [0.8, 1.0], "height_mm": [120, 150, 180]},
                  CHEAP, tmp_path, executor="serial", objectives=obj,
                  constraints=["condition_number<=1000"])
    with open(tmp_path / "study.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    sense = {"stiffness_min_translational_N_per_mm": -1.0, "mass_kg": 1.0,
             "condition_number": 1.0}         # minimise sense * value

    def cost(row):
        return [sense[m] * float(row[m]) for m in sense]
    ok = [row for row in rows if row["status"] != "failed"
          and float(row["condition_number"]) <= 1000]
    front = [a["id"] for a in ok if not any(
        all(x <= y for x, y in zip(cost(b), cost(a))) and cost(b) != cost(a) for b in ok)]
    saved = json.loads((tmp_path / "study.json").read_text())
    assert sorted(saved["pareto"]) == sorted(front) and front


def test_a_failing_design_is_recorded_and_the_study_exits_3(tmp_path):
    f = tmp_path / "small.toml"
    f.write_text(SMALL_TOML)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()) as err:
        code = main(["study", "--design", str(f), "--vary", "rod.diameter_mm=1,20",
                     "--metrics", "mass_kg", "--executor", "serial", "--out",
                     str(tmp_path / "s"), "--json"])
    assert code == 3, err.getvalue()
    d = json.loads(out.getvalue())
    assert d["schema"] == "pcm.study/1" and d["evaluated"] == 2
    bad = [x for x in d["designs"] if x["status"] == "failed"]
    assert len(bad) == 1 and "overlap" in bad[0]["reason"]
    assert bad[0]["metrics"] == {"mass_kg": None}
    for name in ("study.md", "study.csv", "study.sqlite", "study_rod_diameter_mm.png"):
        assert (tmp_path / "s" / name).exists()


def test_a_design_that_buckles_at_its_reference_fails_with_its_reason():
    heavy = {**SMALL, "gravity": {"vector_m_s2": [0.0, 0.0, -9.81]}}
    r = pcm.study(heavy, {"platform.mass_kg": [0.01, 10.0, 20.0]}, ["mass_kg"],
                  executor="serial")
    assert [d["status"] for d in r.designs] == ["ok", "failed", "failed"]
    assert "the reference equilibrium is unstable" in r.designs[1]["reason"]
    assert "did not converge" in r.designs[2]["reason"]


@pytest.mark.parametrize("argv, says", [
    (["--vary", "rod.diameter=1,2"], "valid keys: rod.diameter_mm"),
    (["--vary", "scale=2:1", "--samples", "4"], "LO < HI"),
    (["--vary", "scale=1,2", "--metrics", "stiffness"], "valid metrics"),
    (["--vary", "pattern.base_radius_mm=50,60", "--design",
      str(resources.files("pcm.model.designs").joinpath("prototype.toml"))], None),
])
def test_bad_keys_and_ranges_exit_2(tmp_path, argv, says):
    with contextlib.redirect_stdout(io.StringIO()), \
            contextlib.redirect_stderr(io.StringIO()) as err:
        code = main(["study", "--out", str(tmp_path / "s"), "--metrics", "mass_kg",
                     "--executor", "serial"] + argv if says != "valid metrics" else
                    ["study", "--out", str(tmp_path / "s"), "--executor", "serial"] + argv)
    if says is None:      # the prototype is a pattern: the key applies
        assert code == 0, err.getvalue()
    else:
        assert code == 2 and says in err.getvalue(), err.getvalue()


def test_the_samplers_are_reproducible_with_a_seed():
    vary = plan.parse_vary(["rod.diameter_mm=0.8:1.2", "legs=3:8"])
    a = plan.plan(SMALL, vary, 8, "sobol", seed=3)
    assert a == plan.plan(SMALL, vary, 8, "sobol", seed=3) != plan.plan(SMALL, vary, 8,
                                                                         "sobol", seed=4)
    b = plan.plan(SMALL, vary, 5, "lhs", seed=1)
    assert all(0.8 <= p["rod.diameter_mm"] <= 1.2 and p["legs"] in range(3, 9) for p in b)


def test_a_power_law_fit_recovers_its_exponents():
    rows = [{"id": str(i), "status": "ok", "parameters": {"a": a, "b": b},
             "metrics": {"m": 3.0 * a ** 2.5 * b ** -0.5}}
            for i, (a, b) in enumerate([(1, 1), (2, 1), (4, 1), (1, 3), (2, 3), (4, 3)])]
    fit = laws.fit_scaling(rows, ["a", "b"], ["m"])
    assert fit["m"]["a"]["exponent"] == pytest.approx(2.5, abs=1e-12)
    assert "b" not in fit["m"]               # two values only: a regressor, not reported


def test_the_dask_executor_gives_the_process_pools_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    from pcm.analysis.study.store import Store
    f = tmp_path / "small.toml"
    f.write_text(SMALL_TOML)
    vary = {"rod.diameter_mm": [0.8, 1.2]}
    a = pcm.study(str(f), vary, CHEAP, tmp_path / "pool", jobs=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()) as err:
            code = main(["study", "--design", str(f), "--vary", "rod.diameter_mm=0.8,1.2",
                         "--metrics", ",".join(CHEAP), "--out", str(tmp_path / "dask"),
                         "--executor", "dask", "--scheduler", cluster.scheduler_address])
        assert code == 0, err.getvalue()
    rows = Store(tmp_path / "dask").get([d["id"] for d in a.designs])
    assert [(i, r["parameters"], r["metrics"], r["status"]) for i, r in
            ((d["id"], rows[d["id"]]) for d in a.designs)] == _rows(a)


def test_the_optimiser_with_a_seed_gives_the_same_result_twice(tmp_path):
    pytest.importorskip("optuna")
    kw = dict(optimise=10, objectives=["max:stiffness_min_translational_N_per_mm",
                                       "min:mass_kg"],
              constraints=["condition_number<=100"], seed=5, executor="serial")
    vary = {"rod.diameter_mm": (0.6, 1.4), "height_mm": (110.0, 190.0)}
    a = pcm.study(SMALL, vary, CHEAP, tmp_path / "a", **kw)
    b = pcm.study(SMALL, vary, CHEAP, tmp_path / "b", **kw)
    assert [d["id"] for d in a.designs] == [d["id"] for d in b.designs]
    assert a.pareto == b.pareto and a.pareto and a.evaluated == 10
    assert all(0.6 <= d["parameters"]["rod.diameter_mm"] <= 1.4 for d in a.designs)
    again = pcm.study(SMALL, vary, CHEAP, tmp_path / "a", **kw)
    assert (again.evaluated, again.reused, again.pareto) == (0, 10, a.pareto)


def test_a_metric_the_design_does_not_allow_is_not_computed_and_the_study_goes_on():
    light = {**SMALL, "rod": {k: v for k, v in SMALL["rod"].items() if k != "density_kg_m3"}}
    r = pcm.study(light, {"rod.diameter_mm": [0.8, 1.0]}, ["first_frequency_hz", "mass_kg"],
                  executor="serial")
    assert [d["status"] for d in r.designs] == ["partial", "partial"]
    for d in r.designs:
        assert d["metrics"]["first_frequency_hz"] is None and d["metrics"]["mass_kg"] > 0
        assert "density" in d["not_computed"]["first_frequency_hz"]


def test_a_study_without_a_folder_writes_where_it_is_told(tmp_path):
    r = pcm.study(SMALL, {"rod.diameter_mm": [1.0]}, ["mass_kg"], executor="serial")
    assert r.folder is None
    with pytest.raises(TypeError, match="no folder"):
        r.write()
    r.write(tmp_path)
    assert json.loads((tmp_path / "study.json").read_text())["evaluated"] == 1
    assert (tmp_path / "study.csv").exists()
