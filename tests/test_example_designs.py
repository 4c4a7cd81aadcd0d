"""The example designs in examples/designs/ and the `pcm design` command."""

import json
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.image
import numpy as np
import pytest

import pcm
from pcm.model import so3
from pcm.app.cli import main
from pcm.app.designinfo import ik_free

EXAMPLES = Path(__file__).parents[1] / "examples" / "designs"
NAMES = ["prototype", "tripod", "spherical", "precurved", "tube", "miniature", "quad", "octo",
         "pattern_hexapod", "niti_pattern"]


def check_json(capsys, path):
    code = main(["design", "check", str(path), "--json"])
    return code, json.loads(capsys.readouterr().out)


def test_every_example_is_listed():
    assert sorted(p.stem for p in EXAMPLES.glob("*.toml")) == sorted(NAMES)


def test_prototype_example_is_the_builtin():
    builtin = Path(pcm.__file__).parent / "model" / "designs" / "prototype.toml"
    assert (EXAMPLES / "prototype.toml").read_text() == builtin.read_text()


@pytest.mark.parametrize("name", NAMES)
def test_example_check_reports_it(capsys, name):
    design = pcm.load_design(EXAMPLES / f"{name}.toml")
    code, d = check_json(capsys, EXAMPLES / f"{name}.toml")
    assert code == 0 and d["converged"]
    assert d["design"] == design.name and d["n_legs"] == design.n_legs
    assert len(d["legs"]) == design.n_legs
    rod = design.legs[0].rod
    leg = d["legs"][0]
    assert leg["EA_N"] == pytest.approx(rod.EA)
    assert leg["EI_Nmm2"] == pytest.approx(rod.EI * 1e6)
    assert leg["slenderness"] == pytest.approx(
        design.nominal_lengths[0] / np.sqrt(rod.second_moment / rod.area))
    assert d["ik"]["converged"] and d["fk"]["converged"]
    # the nominal section is consistent with the model (the prototype keeps the paper's
    # round 406 mm against 405.28 mm from IK at z = 400 mm)
    tol = 1.0 if name == "prototype" else 2e-3
    assert d["ik_lengths_minus_nominal_mm"] < tol
    assert d["fk_position_minus_nominal_mm"] < tol


@pytest.mark.parametrize("name", NAMES)
def test_example_fk_returns_the_ik_pose(name):
    design = pcm.load_design(EXAMPLES / f"{name}.toml")
    fixed = {leg: design.nominal_lengths[leg - 1] for leg in range(7, design.n_legs + 1)}
    ik = design.inverse(design.nominal_position, design.nominal_rotation,
                        free=ik_free(design), lengths=fixed or None).check()
    fk = design.forward(ik.lengths).check()
    assert np.abs(fk.position - ik.position).max() * 1e3 < 1e-6
    assert np.degrees(np.abs(so3.log(fk.R @ ik.R.T))).max() < 1e-6
    assert np.abs(fk.tensions - ik.tensions).max() < 1e-6


def test_tripod_leaves_x_y_rz_free(capsys):
    code, d = check_json(capsys, EXAMPLES / "tripod.toml")
    assert code == 0 and d["ik_free"] == ["x", "y", "rz"]
    assert d["ik"]["position_mm"][2] == pytest.approx(250.0, abs=1e-9)
    assert d["ik"]["rotation_deg"] == pytest.approx([0, 0, -40], abs=1e-6)


def test_miniature_numbers(capsys):
    code, d = check_json(capsys, EXAMPLES / "miniature.toml")
    assert code == 0
    leg = d["legs"][0]
    # 0.3 mm wire, E = 50 GPa: EA = E pi d^2 / 4, EI = E pi d^4 / 64, r = d / 4
    assert leg["EA_N"] == pytest.approx(50e3 * np.pi * 0.3**2 / 4)          # N/mm^2 * mm^2
    assert leg["EI_Nmm2"] == pytest.approx(50e3 * np.pi * 0.3**4 / 64)
    assert leg["radius_of_gyration_mm"] == pytest.approx(0.075)
    assert d["platform_weight_N"] == pytest.approx(0.001 * 9.81)
    assert sum(d["ik"]["tensions_N"]) < 0          # the legs carry the platform's weight


def test_subprocess_check_tripod():
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "design", "check",
                        str(EXAMPLES / "tripod.toml"), "--json"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["n_legs"] == 3


def test_check_text_output(capsys):
    assert main(["design", "check", str(EXAMPLES / "tube.toml")]) == 0
    out = capsys.readouterr().out
    assert "EI (N*mm^2)" in out and "L/r_g" in out and "converged" in out


def test_show_writes_a_picture(tmp_path, capsys):
    out = tmp_path / "tripod.png"
    assert main(["design", "show", str(EXAMPLES / "tripod.toml"), "--out", str(out)]) == 0
    assert "figure:" in capsys.readouterr().out
    img = matplotlib.image.imread(out)[..., :3]
    assert min(img.shape[:2]) > 100 and img.std() > 0.05


def test_show_at_given_lengths(tmp_path, capsys):
    out = tmp_path / "mini.png"
    code = main(["design", "show", str(EXAMPLES / "miniature.toml"), "--out", str(out),
                 "--lengths", "25", "25", "25.5", "25.5", "25", "25", "--json"])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert d["converged"] and d["lengths_mm"] == pytest.approx([25, 25, 25.5, 25.5, 25, 25])
    assert out.stat().st_size > 0


@pytest.mark.parametrize("text, key", [
    ('name = "bad"\n[rod]\ndiameter_mm = 1.0\npoisson_ratio = 0.3\n', "youngs_modulus_GPa"),
    ((EXAMPLES / "tripod.toml").read_text().replace("diameter_mm = 1.0", "diameter_mm = -1.0"),
     "rod.diameter_mm"),
    ((EXAMPLES / "tripod.toml").read_text().replace("[250.958, 250.958, 250.958]",
                                                    "[250.958, 250.958]"),
     "nominal.lengths_mm"),
])
def test_bad_file_exits_2_without_traceback(tmp_path, capsys, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    for action in (["check"], ["show", "--out", str(tmp_path / "x.png")]):
        assert main(["design", *action[:1], str(path), *action[1:]]) == 2
        err = capsys.readouterr().err
        assert key in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
