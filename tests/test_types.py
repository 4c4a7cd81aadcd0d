"""The type check of the package: mypy over src/pcm with pyproject.toml's [tool.mypy].

The public API is typed (py.typed ships in the wheel), so a user's type checker reads our
annotations; this test keeps them true. It fails on any mypy error, listing them.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.xdist_group("mypy")
def test_mypy_passes_on_the_package():
    pytest.importorskip("mypy", reason="mypy is in the test extra")
    run = subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary",
                          "--cache-dir", "/dev/null"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, f"mypy found errors:\n{run.stdout}{run.stderr}"


USER_SCRIPT = '''\
import numpy as np
import pcm

robot = pcm.load_design()
ik = robot.inverse([0.0, 0.0, 0.4])
fk: pcm.Solution = pcm.forward(robot, ik.lengths, force=[0.0, 0.0, -1.0])
pose: np.ndarray = fk.transform
path: pcm.SweepResult = pcm.solve_path(robot, poses=np.zeros((2, 6)) + [0, 0, 0.4, 0, 0, 0])
s: pcm.Sensing = pcm.sense(robot, fk.lengths, fk.tensions, sigma_force=0.01)
'''


@pytest.mark.xdist_group("mypy")
def test_a_users_script_sees_the_public_types(tmp_path):
    """py.typed works: a user's type checker reads pcm's annotations, so a script using
    the public names checks clean, and a wrong call is caught (here a design given where
    lengths are expected and a misspelt attribute)."""
    pytest.importorskip("mypy", reason="mypy is in the test extra")
    good, bad = tmp_path / "good.py", tmp_path / "bad.py"
    good.write_text(USER_SCRIPT)
    bad.write_text(USER_SCRIPT + "x: int = fk.transform\ny = pcm.load_design(3.5)\n"
                   "z = fk.positon\n")
    env = dict(os.environ, MYPYPATH=str(ROOT / "src"))
    args = [sys.executable, "-m", "mypy", "--no-error-summary", "--cache-dir", "/dev/null",
            "--config-file", str(ROOT / "pyproject.toml"), "--python-version", "3.11"]
    run = subprocess.run(args + [str(good)], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    run = subprocess.run(args + [str(bad)], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=600)
    found = run.stdout
    assert run.returncode == 1
    assert "bad.py:10: error: Incompatible types in assignment" in found, found
    assert "bad.py:11: error: Argument 1 to \"load_design\"" in found, found
    assert "bad.py:12: error: \"Solution\" has no attribute \"positon\"" in found, found
