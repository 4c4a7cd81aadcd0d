"""Load sweeps and critical loads (pcm load, pcm buckle)."""

import json

import numpy as np
import pytest

from pcm.analysis.loading import critical_load, load_sweep
from pcm.app.cli import main
from pcm.app.paper import TABLE_I_LENGTHS_MM

from .conftest import column_design

L = 0.3


def test_critical_load_of_a_sway_frame_is_a_bifurcation():
    """3 clamped columns under a rigid top: n pi^2 EI / L^2 within 1e-3, a bifurcation
    (the straight branch goes on, unstable), with a sway mode (platform translation)."""
    d = column_design(3, radius_mm=40.0, base_joint="clamped", platform_joint="clamped")
    Pcr = 3 * np.pi**2 * d.legs[0].rod.EI / L**2
    c = critical_load(d, [L] * 3, [0, 0, -1], 2 * Pcr, steps=20)
    assert c.critical_load == pytest.approx(Pcr, rel=1e-3)
    assert c.kind == "bifurcation"
    assert np.linalg.norm(c.mode[:2]) > 0.99  # lateral sway of the platform


def test_sweep_and_buckle_agree_on_table_I_config_4(prototype):
    """The sweep's first unstable step and pcm buckle bracket the same critical load."""
    Lc = TABLE_I_LENGTHS_MM[3] * 1e-3
    sw = load_sweep(prototype, Lc, [0, 0, -1], 20.0, steps=20)
    c = critical_load(prototype, Lc, [0, 0, -1], 20.0, steps=20)
    first = int(np.argmin(sw.stable))
    assert sw.stable[:first].all() and not sw.stable[first]
    assert sw.loads[first - 1] <= c.critical_load <= sw.loads[first]


def test_cli_buckle_and_load(capsys, tmp_path):
    code = main(["buckle", "--lengths", *["300"] * 3, "--direction", "0", "0", "-1",
                 "--max", "15", "--load-steps", "10", "--json",
                 "--design", str(_columns_file(tmp_path))])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["kind"] == "bifurcation" and d["critical_load_N"] > 0
    out = tmp_path / "sweep.png"
    code = main(["load", "--lengths", *["300"] * 3, "--direction", "0", "0", "-1", "--max",
                 "1", "--load-steps", "4", "--out", str(out), "--csv", str(tmp_path / "s.csv"),
                 "--json", "--design", str(_columns_file(tmp_path))])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and len(d["steps"]) == 5 and all(s["stable"] for s in d["steps"])
    assert out.stat().st_size > 10_000
    assert main(["load", "--lengths", *["300"] * 3, "--direction", "0", "0", "0", "--max",
                 "1"]) == 2


def _columns_file(tmp_path):
    text = ['name = "columns"', "[rod]", "diameter_mm = 1.3", "youngs_modulus_GPa = 207.0",
            "poisson_ratio = 0.305"]
    for i in range(3):
        a = 2 * np.pi * i / 3
        x, y = 40 * np.cos(a), 40 * np.sin(a)
        text += ["[[leg]]", f"base_mm = [{x:.12g}, {y:.12g}, 0.0]",
                 f"platform_mm = [{x:.12g}, {y:.12g}, 0.0]", 'base_joint = "clamped"',
                 'platform_joint = "clamped"']
    path = tmp_path / "columns.toml"
    path.write_text("\n".join(text) + "\n")
    return path
