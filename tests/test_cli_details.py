"""The small things a user trips on: units hints, numbers in exponent notation, --csv
only where it writes, --version, printed values rounded to what the solver resolves, and
one name per quantity in every table."""

import importlib.metadata
import re
import json
from pathlib import Path

import pytest

from pcm.app.cli import build_parser, main

EXAMPLES = Path(__file__).parents[1] / "examples" / "designs"
NEUTRAL = ["--lengths"] + ["406"] * 6


def test_lengths_in_metres_get_a_hint(capsys):
    main(["fk", "--lengths"] + ["0.406"] * 6)
    err = capsys.readouterr().err
    assert "look like metres" in err and "did you mean --lengths 406 406 406" in err


def test_position_in_metres_gets_a_hint(capsys):
    main(["ik", "--position", "0", "0", "0.4"])
    assert "did you mean --position 0 0 400?" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["fk"] + NEUTRAL,
                                  ["fk", "--design", str(EXAMPLES / "miniature.toml"),
                                   "--lengths", "25", "25", "25.5", "25.5", "25", "25"],
                                  ["ik", "--position", "0.5", "0", "400"]])
def test_no_hint_for_millimetres(capsys, argv):
    main(argv)
    assert "metres" not in capsys.readouterr().err


def test_negative_exponent_numbers_are_numbers(capsys):
    code = main(["ik", "--position", "0", "0", "4e2", "--force", "0", "0", "-1e-3", "--json"])
    a = json.loads(capsys.readouterr().out)
    code2 = main(["ik", "--position", "0", "0", "400", "--force", "0", "0", "-0.001", "--json"])
    b = json.loads(capsys.readouterr().out)
    assert code == code2 == 0 and a["lengths_mm"] == b["lengths_mm"]


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    first, kernels = capsys.readouterr().out.strip().split("\n")
    assert first == f"pcm {importlib.metadata.version('pcm-robotics')}"
    assert kernels.startswith(("kernels: ahead-of-time (", "kernels: numba JIT ("))


#: Every command that takes --csv, with arguments that make it cheap.
DYN = Path(__file__).resolve().parents[1] / "examples" / "dynamics"
CSV_COMMANDS = {
    "fk": NEUTRAL, "ik": ["--position", "0", "0", "400"], "jacobian": NEUTRAL,
    "stiffness": NEUTRAL,
    "workspace": ["--vary", "x", "y", "--range", "-5", "5", "-5", "5", "--grid", "2"],
    "load": NEUTRAL + ["--direction", "0", "0", "-1", "--max", "1", "--load-steps", "2"],
    "modes": NEUTRAL + ["--count", "2"],
    "simulate": ["--design", str(DYN / "till_dynamics.toml"), "--poses-file",
                 str(DYN / "move_x.csv"), "--dt", "0.05", "--duration", "0.1"],
    "sense": NEUTRAL + ["--forces"] + ["-0.1666666667"] * 6,
    "calibrate": ["--measurements", str(DYN.parent / "calibration" / "measurements.csv"),
                  "--fit", "youngs_modulus", "length_offsets"],
}


def _takes_csv():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return {name for name, p in sub.choices.items()
            if any("--csv" in a.option_strings for a in p._actions)}


def test_csv_is_accepted_only_where_it_writes():
    assert _takes_csv() == set(CSV_COMMANDS)


@pytest.mark.parametrize("command", sorted(CSV_COMMANDS))
def test_every_csv_option_writes_a_table(tmp_path, capsys, command):
    out = tmp_path / "t.csv"
    assert main([command] + CSV_COMMANDS[command] + ["--csv", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert len(lines) >= 2 and "," in lines[0]


def test_buckle_refuses_csv(capsys):
    with pytest.raises(SystemExit) as e:
        main(["buckle"] + NEUTRAL + ["--direction", "0", "0", "-1", "--max", "1", "--csv",
                                     "x.csv"])
    assert e.value.code == 2


def test_noise_below_the_tolerance_prints_as_zero(capsys):
    """At equal lengths the prototype's legs carry no axial force, by the pattern's
    three-fold symmetry (paper, Section IV): the solve's residue (1e-16 N) is shown as 0,
    never as -0.000000 or 2.7e-16."""
    assert main(["fk"] + NEUTRAL + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["tensions_N"] == [0.0] * 6
    assert d["position_mm"][:2] == [0.0, 0.0] and d["rotation_deg"] == [0.0, 0.0, 0.0]
    assert main(["fk"] + NEUTRAL) == 0
    assert "-0.000000" not in capsys.readouterr().out


def test_json_floats_have_meaningful_digits(capsys):
    """1.3 mm read from the design file comes back as 1.3, not 1.3000000000000003."""
    assert main(["design", "check", str(EXAMPLES / "prototype.toml"), "--json"]) == 0
    text = capsys.readouterr().out
    leg = json.loads(text)["legs"][0]
    assert leg["diameter_mm"] == 1.3 and leg["radius_of_gyration_mm"] == 0.325
    assert "0000000000" not in text


#: One name per quantity in every CSV and JSON output: the pose coordinates, per-leg
#: values (L1_mm, T1_N in per-point tables; length_mm, tension_N in per-leg rows; the
#: JSON's lengths_mm, tensions_N), verdicts and solve status.
VOCABULARY = re.compile(
    r"(d?(x|y|z)_mm|(rx|ry|rz)_deg|L\d+_mm|T\d+_N|leg|length_mm|tension_N|"
    r"base_f[xyz]_N|base_m[xyz]_Nmm|converged|residual|stable|admissible|clearance_mm|"
    r"flags|on_branch|jump|load_N|strain\d+)$")


def test_one_name_per_quantity(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    poses.write_text("x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n0,0,400,0,0,0\n")
    runs = {"ik": ["ik", "--position", "0", "0", "400"],
            "ik --poses": ["ik", "--poses", str(poses)],
            "workspace": ["workspace", "--vary", "x", "y", "--range", "-5", "5", "-5", "5",
                          "--grid", "2"],
            "load": ["load", *NEUTRAL, "--direction", "0", "0", "-1", "--max", "1",
                     "--load-steps", "2"]}
    headers = {}
    for name, argv in runs.items():
        out = tmp_path / f"{name.replace(' ', '_')}.csv"
        assert main(argv + ["--csv", str(out)]) == 0
        headers[name] = out.read_text().splitlines()[0].split(",")
        assert [c for c in headers[name] if not VOCABULARY.match(c)] == [], name
    capsys.readouterr()
    # the same quantity in JSON: plural of the per-leg row's name; pose as position_mm
    # and rotation_deg, whose entries are the CSV's x_mm .. rz_deg
    assert main(runs["ik"] + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"lengths_mm", "tensions_N", "position_mm", "rotation_deg", "stable",
            "admissible", "flags", "clearance_mm", "on_branch", "converged"} <= set(d)
    assert headers["ik --poses"][:6] == headers["ik"][-6:] == headers["load"][5:8] + [
        "rx_deg", "ry_deg", "rz_deg"]


def test_serve_without_its_extra_names_the_pip_command(monkeypatch, capsys):
    """`pcm serve` where the `serve` extra is not installed: exit 2, and the one pip
    command that adds it (the extra's modules hidden from the import system)."""
    import importlib.util

    from pcm.app import extras
    real = importlib.util.find_spec
    monkeypatch.setattr(extras.importlib.util, "find_spec",
                        lambda name, *a: None if name == "uvicorn" else real(name, *a))
    assert main(["serve", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "needs the 'serve' extra (uvicorn not installed)" in err
    assert 'pip install "pcm-robotics[serve]"' in err


def test_the_removed_daemon_says_why(capsys):
    assert main(["daemon", "start"]) == 2
    assert "removed in pcm 0.2.0" in capsys.readouterr().err
