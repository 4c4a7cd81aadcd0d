"""Fuzzing of the design-file loader and the CLI (issue: only clean errors, never a
traceback or a hang). The generators live in benchmarks/fuzz.py, which runs them at
scale (python benchmarks/fuzz.py --n 10000); here they run with fewer examples."""

import importlib.util
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("pcm_fuzz", ROOT / "benchmarks" / "fuzz.py")
fuzz = importlib.util.module_from_spec(_spec)
sys.modules["pcm_fuzz"] = fuzz  # dataclasses look their module up there
_spec.loader.exec_module(fuzz)

HANG_SECONDS = 120.0  # a hang never returns; allow for a first compile on a busy machine
FUZZ = dict(deadline=None, database=None,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                   HealthCheck.filter_too_much, HealthCheck.large_base_example])


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(autouse=True)
def _in_repo(monkeypatch):
    monkeypatch.chdir(ROOT)  # the generators name examples/designs/*.toml relatively


@settings(max_examples=1200, **FUZZ)
@given(fuzz.design_inputs())
def test_design_loader_accepts_or_raises_design_error(workdir, inp):
    assert fuzz.check_design(inp, workdir) in ("accepted", "DesignError")


@settings(max_examples=600, **FUZZ)
@given(fuzz.cli_argvs())
def test_cli_exits_cleanly(workdir, argv):
    fuzz.check_cli(fuzz.run_cli(argv, workdir), HANG_SECONDS)


def test_generated_toml_round_trips():
    for name, data in fuzz.BASES.items():
        assert tomllib.loads(fuzz.to_toml(data)) == data, name
    odd = {"a\nb": [float("inf"), -1, "x\"\\\x7f\x00"], "t": {"k": {"q": True}}}
    assert tomllib.loads(fuzz.to_toml(odd)) == odd


@pytest.mark.parametrize("old, new", [
    ("youngs_modulus_GPa = 207.0", "youngs_modulus_GPa = 1e300"),  # inf in SI
    ("diameter_mm = 1.3", "diameter_mm = 1e200"),  # d**4 overflows
    ("diameter_mm = 1.3", "diameter_mm = 1e-300"),  # EI underflows to 0
])
def test_found_by_fuzzing_out_of_range_rod(tmp_path, capsys, old, new):
    from pcm.app.cli import main
    from pcm.model.design import DesignError, design_from_dict
    text = fuzz.PROTOTYPE.replace(old, new)
    with pytest.raises(DesignError, match="rod"):
        design_from_dict(tomllib.loads(text))
    (tmp_path / "d.toml").write_text(text)
    assert main(["design", "check", str(tmp_path / "d.toml")]) == 2
    assert "pcm: error:" in capsys.readouterr().err


@pytest.mark.parametrize("argv, text", [
    (["fk", "--lengths", *["1e300"] * 6], "out of range"),
    (["fk", "--lengths", *["1e-300"] * 6], "out of range"),
    (["ik", "--position", "0", "0", "1e300"], "out of range"),
    (["fk", "--lengths", *["406"] * 6, "--steps", "1000000000"], "--steps"),
    (["render", "--lengths", *["406"] * 6, "--out", "{tmp}/no/dir/x.png"], "cannot write"),
    (["workspace", "--vary", "x", "y", "--range", "-1", "1", "-1", "1", "--grid", "2",
      "--csv", "{tmp}/no/dir/x.csv"], "cannot write"),
    (["fk", "--lengths", "406", "a\nb"], "invalid float value: 'a\\nb'"),
])
def test_found_by_fuzzing_cli(tmp_path, argv, text):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    r = fuzz.run_cli(argv, tmp_path)
    assert r.code == 2 and text in r.stderr
    fuzz.check_cli(r, HANG_SECONDS)
