"""The benchmarks cannot rot: each runs in its quick mode (one repetition, a small
problem) and prints one JSON object that parses, with its figures and its own accuracy
check passed. Their speed is measured by running them, never asserted here."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"

#: benchmark: the figures its JSON must hold (positive numbers)
FIGURES = {
    "trajectory": ["solves_per_second", "max_length_error_mm"],
    "fk_cold": ["median_ms", "max_ms"],
    "stability": ["verdict_ms", "cold_fk_ms", "newton_ms", "ratio_to_cold_fk"],
    "workspace": ["slice_s", "poses_per_second_serial", "poses_per_second_parallel",
                  "poses_per_second_serial_no_verdicts"],
    "cli": ["warm_s"],
}


def _run(args):
    r = subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=BENCH,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_benchmark_quick_json(name):
    d = _run([f"{name}.py", "--quick", "--json"])
    assert d["accuracy_ok"] is True and d["quick"] is True and d["machine"]["cpus"] >= 1
    for key in FIGURES[name]:
        assert isinstance(d[key], float) and d[key] > 0, key
    for key, value in d.items():
        if key.endswith("_spread"):
            assert value["min"] <= value["median"] <= value["max"] and value["runs"] == 1


def test_every_benchmark_is_covered():
    scripts = {p.stem for p in BENCH.glob("*.py") if not p.stem.startswith("_")}
    assert scripts == set(FIGURES) | {"fuzz"}


def test_fuzz_benchmark_json():
    d = _run(["fuzz.py", "--n", "3", "--json"])
    assert set(d) == {"design", "cli"}
    for kind in d.values():
        assert kind["inputs"] == 3 and kind["n_failures"] == 0
