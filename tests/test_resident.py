"""The resident process (pcm.resident, ``pcm daemon``): a command run through it gives
what the same command gives in its own process (``python -m pcm.cli``, which never looks
for a resident process): the same stdout bytes, stderr and exit code, in the caller's
working folder, with Ctrl-C reaching it; and a resident process of other code, or in a
folder others can open, is never used."""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest

from pcm import resident

pytestmark = [pytest.mark.xdist_group("resident"),
              pytest.mark.skipif(not resident.available(), reason="needs Unix sockets and fork")]

ROOT = Path(__file__).resolve().parents[1]
IK = ["ik", "--position", "0", "0", "400", "--json"]


def _pcm(args, env, cwd=None, via="pcm", **kw):
    """``python -m pcm ARGS`` (the launcher) or, with via="pcm.cli", the CLI in-process."""
    return subprocess.run([sys.executable, "-m", via, *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def daemon():
    """A resident process in a private folder (short path: a Unix socket's path is at
    most ~107 bytes); stopped at the end."""
    where = tempfile.mkdtemp(prefix="pcmr")       # mode 0700
    env = dict(os.environ, PCM_RESIDENT_DIR=where)
    r = _pcm(["daemon", "start", "--json"], env)
    assert r.returncode == 0, r.stderr
    yield env
    _pcm(["daemon", "stop"], env)
    shutil.rmtree(where, ignore_errors=True)


def _served(env) -> int:
    status = _pcm(["daemon", "status", "--json"], env)
    out = json.loads(status.stdout)
    assert out["running"], status
    return out["served"]


def test_a_command_through_it_matches_its_own_process(daemon):
    before = _served(daemon)
    via = _pcm(IK, daemon)
    alone = _pcm(IK, dict(daemon, PCM_RESIDENT="0"), via="pcm.cli")
    assert _served(daemon) == before + 1            # it did go through the resident process
    assert (via.returncode, via.stdout, via.stderr) == (alone.returncode, alone.stdout,
                                                         alone.stderr)
    assert via.returncode == 0 and '"lengths_mm"' in via.stdout


@pytest.mark.parametrize("args, code", [
    (["ik", "--position", "0", "0", "400", "--bogus"], 2),      # argparse's usage error
    (["ik", "--position", "0", "0", "400", "--steps", "0"], 2),  # pcm's BadInput
    (["--version"], 0),
])
def test_exit_codes_and_stderr_match(daemon, args, code):
    via = _pcm(args, daemon)
    alone = _pcm(args, daemon, via="pcm.cli")
    assert via.returncode == alone.returncode == code
    assert (via.stdout, via.stderr) == (alone.stdout, alone.stderr)


def test_it_works_in_the_callers_folder(daemon, tmp_path):
    """A relative design path and a relative output file resolve in the caller's folder."""
    shutil.copy(ROOT / "examples" / "designs" / "tripod.toml", tmp_path / "mine.toml")
    args = ["ik", "--design", "mine.toml", "--position", "0", "0", "100", "--csv", "out.csv"]
    via = _pcm(args, daemon, cwd=tmp_path)
    assert via.returncode in (0, 3), via.stderr
    written = (tmp_path / "out.csv").read_text()
    alone = _pcm(args[:-1] + ["alone.csv"], daemon, cwd=tmp_path, via="pcm.cli")
    assert alone.returncode == via.returncode
    assert written == (tmp_path / "alone.csv").read_text()


def test_ctrl_c_reaches_the_command(daemon):
    """SIGINT to the caller stops the command in the resident process's child (here the
    live view's server, which runs until Ctrl-C) and the caller exits with its code."""
    proc = subprocess.Popen([sys.executable, "-m", "pcm", "serve", "--port", "0"], env=daemon,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        while not any("Ctrl-C stops" in line for line in lines):
            line = proc.stdout.readline()
            assert line, f"pcm serve ended early: {lines}"
            lines.append(line)
        url = re.search(r"http://\S+/", lines[-1]).group(0)
        urllib.request.urlopen(url, timeout=30).read()    # the server is up: Ctrl-C is its
        proc.send_signal(signal.SIGINT)                   # graceful stop, exit code 0
        assert proc.wait(timeout=30) == 0
        assert "pcm serve: stopped" in proc.stdout.read()
    finally:
        proc.kill()


def test_a_lost_child_exits_as_an_internal_error():
    """resident cannot import the CLI (it sits below it): its exit code for a child that
    ended without one is the CLI's for an internal error."""
    from pcm.cli import EXIT_INTERNAL
    assert resident.EXIT_LOST == EXIT_INTERNAL


def test_other_code_gets_another_socket(tmp_path):
    """The socket's name is a digest of the sources: touching one changes it."""
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "data.bin").write_text("not a source")
    first = resident.code_digest(str(tmp_path))
    (tmp_path / "data.bin").write_text("changed, but not a source")
    assert resident.code_digest(str(tmp_path)) == first
    os.utime(tmp_path / "a.py", ns=(0, 1))
    assert resident.code_digest(str(tmp_path)) != first


def test_a_folder_others_can_open_is_refused():
    where = tempfile.mkdtemp(prefix="pcmr")
    try:
        os.chmod(where, 0o755)
        env = dict(os.environ, PCM_RESIDENT_DIR=where)
        r = _pcm(["daemon", "start"], env)
        assert r.returncode == 2 and "chmod 700" in r.stderr
        r = _pcm(IK, env)                                # runs in its own process instead
        assert r.returncode == 0 and '"lengths_mm"' in r.stdout
    finally:
        shutil.rmtree(where)


def test_it_stops_when_idle():
    where = tempfile.mkdtemp(prefix="pcmr")
    try:
        env = dict(os.environ, PCM_RESIDENT_DIR=where)
        assert _pcm(["daemon", "start", "--idle", "0.02"], env).returncode == 0   # 1.2 s
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(p.endswith(".sock") for p in os.listdir(where)):
            time.sleep(0.2)
        assert not any(p.endswith(".sock") for p in os.listdir(where))
        assert "idle for 0.02 min" in "".join(Path(where, p).read_text()
                                              for p in os.listdir(where) if p.endswith(".log"))
    finally:
        _pcm(["daemon", "stop"], env)
        shutil.rmtree(where)


def test_the_launcher_imports_no_numerics():
    """The console script's entry imports only the standard library before it knows where
    the command runs: numpy, numba and scipy alone take ~0.6 s, which a command through
    the resident process (~0.08 s in all) would otherwise pay."""
    code = ("import sys, pcm.launch, pcm.resident; "
            "print(sorted(m for m in ('numpy', 'numba', 'scipy', 'matplotlib') "
            "if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", (r.stdout, r.stderr)
