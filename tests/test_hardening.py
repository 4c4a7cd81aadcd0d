"""Issue 33, the command line and its files: work is bounded (a simulation's frames, a
design's legs, a design file's size, line length and nesting, an input table's rows,
each refused with exit 2 in well under 2 s and a message); every output is whole or
absent (a temporary file or folder renamed into place); Ctrl-C stops a command within a
second with exit 130 and one line, leaving no partial or mixed output; a closed stdout
keeps the exit code. Ends with a bounded fuzz of the design loader and the CSV reader."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from pcm.app.cli import main
from pcm.io import fixed, files, read_csv
from pcm.model.design import DesignError, load_design
from pcm.model.limits import MAX_FRAMES, MAX_LEGS, MAX_ROWS, ParameterError

ROOT = Path(__file__).resolve().parents[1]
MOVE = str(ROOT / "examples" / "dynamics" / "move_x.csv")
PROTOTYPE = (ROOT / "src" / "pcm" / "model" / "designs" / "prototype.toml").read_text()
QUAD = str(ROOT / "examples" / "designs" / "quad.toml")
FAST = 2.0      # s: what the issue allows for a refusal
STOP = 1.0      # s: from SIGINT to the process's end


HEAD = ('name = "many"\n[rod]\ndiameter_mm = 1.3\nyoungs_modulus_GPa = 207.0\n'
        'poisson_ratio = 0.305\ndensity_kg_m3 = 7800.0\n[nominal]\n'
        'position_mm = [0.0, 0.0, 400.0]\n')


def _pattern(legs: int) -> str:
    """A [pattern] design of ``legs`` legs with nominal lengths (so check solves)."""
    return (HEAD + f"lengths_mm = [{', '.join(['406.0'] * legs)}]\n[pattern]\nlegs = {legs}\n"
            'base_radius_mm = 87\nbase_joint = "torsion-free"\nplatform_joint = "clamped"\n')


def _legs(n: int) -> str:
    """A design of ``n`` [[leg]] tables."""
    return HEAD + "".join(
        f"[[leg]]\nbase_mm = [{100 * math.cos(k / n * 6.283):.6f}, "
        f"{100 * math.sin(k / n * 6.283):.6f}, 0]\nplatform_mm = [0, 0, 0]\n"
        f'base_joint = "clamped"\nplatform_joint = "clamped"\n' for k in range(n))


def timed_main(capsys, argv):
    t = time.perf_counter()
    code = main(argv)
    return code, time.perf_counter() - t, capsys.readouterr()


# ------------------------------------------------------------------- bounded work

def test_simulate_above_the_frame_cap_exits_2_at_once(capsys):
    """--duration 1e9 (1.2e11 steps at 8.3 ms; it tried to allocate 745 GiB and exited 4):
    exit 2 naming --duration and the cap; the library refuses the same before work."""
    code, dt, cap = timed_main(capsys, ["simulate", "--poses-file", MOVE, "--dt", "0.008333",
                                        "--duration", "1e9"])
    assert code == 2 and dt < FAST
    assert f"--duration: at most {MAX_FRAMES} time steps" in cap.err
    from pcm.solver import dynamics
    with pytest.raises(ParameterError, match="at most 5000 time steps") as e:
        dynamics.simulate(load_design(), np.full(6, 0.406), 1e-3, 5.002)
    assert e.value.param == "duration" and dynamics.MAX_FRAMES == MAX_FRAMES == 5000


@pytest.mark.parametrize("name, text, said", [
    ("huge", PROTOTYPE + "# " + "x" * 80 + "\n" * (1 << 20), "larger than 1048576 bytes"),
    ("dotted", "a" + ".a" * 50_000 + " = 1\n" + PROTOTYPE, "line 1: longer than 10000"),
    ("deep", "x = " + "[" * 100_000 + "]" * 100_000 + "\n" + PROTOTYPE, "line 1: longer"),
    ("deep_lines", PROTOTYPE + "[extra]\nx = " + "[\n" * 5000 + "]\n" * 5000,
     "nested deeper than 32"),
    ("legs_1000", _pattern(1000), f"pattern.legs: at most {MAX_LEGS} legs, got 1000"),
    ("leg_tables_1000", _legs(1000), f"leg: at most {MAX_LEGS} legs, got 1000"),
])
def test_oversized_designs_exit_2_before_parsing(capsys, tmp_path, name, text, said):
    """Each was minutes, gigabytes or a RecursionError (exit 4); now exit 2 within 2 s,
    one line naming the file and what is too large."""
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    code, dt, cap = timed_main(capsys, ["design", "check", str(path)])
    assert code == 2 and dt < FAST, (code, dt)
    assert cap.err.startswith(f"pcm: error: {path}: ") and said in cap.err
    assert cap.err.count("\n") == 1


def test_brackets_in_strings_and_comments_are_not_nesting(tmp_path):
    """The nesting scan skips strings (all four kinds) and comments: 40 deep there is
    parsed (the second file then refused for its unknown key, not for its depth)."""
    deep = "[" * 40 + "{" * 40 + "}" * 40 + "]" * 40
    path = tmp_path / "d.toml"
    path.write_text(PROTOTYPE.replace('description = "', f'# {deep}\ndescription = "{deep} \\" ')
                    .replace("[rod]", f"[rod]  # {deep}", 1) + f"\n# '{deep}\n")
    assert load_design(path).name == "prototype"
    path.write_text(PROTOTYPE.replace('description = "', f"description = '''{deep}\n{deep}"
                                      f"''' # \"\nx = \"\"\"{deep}\n\"\"\"\ny = \""))
    with pytest.raises(DesignError, match="x: unknown key"):
        load_design(path)


def test_a_report_grid_above_the_workspace_cap_exits_2(capsys, tmp_path):
    code, dt, cap = timed_main(capsys, ["report", "--out", str(tmp_path / "r"),
                                        "--grid", "202"])
    assert code == 2 and "--grid: expected 2..201, got 202" in cap.err
    assert not (tmp_path / "r").exists()


# ------------------------------------------------------------------- input tables

def test_a_table_is_read_row_by_row_and_capped(tmp_path, capsys):
    """MAX_ROWS + 1 rows, the last one bad: refused at the row past the cap (before the
    bad one), naming the file and line; a small cap by parameter the same."""
    path = tmp_path / "poses.csv"
    row = "0,0,400,0,0,0\n"
    path.write_text("x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n" + row * (MAX_ROWS + 1) + "x\n")
    code, dt, cap = timed_main(capsys, ["ik", "--poses", str(path)])
    assert code == 2 and dt < FAST
    assert f"{path}: line {MAX_ROWS + 2}: more than {MAX_ROWS} data rows" in cap.err
    with pytest.raises(ValueError, match=r"line 4: more than 2 data rows"):
        read_csv(path, ["x_mm"], max_rows=2)


def test_bytes_that_are_not_utf8_are_named_by_file_and_line(tmp_path, capsys):
    path = tmp_path / "poses.csv"
    path.write_bytes(b"x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n0,0,400,0,0,0\n0,0,4\xff0,0,0,0\n")
    code, _, cap = timed_main(capsys, ["ik", "--poses", str(path)])
    assert code == 2
    assert f"{path}: line 3: not UTF-8 text (byte b'\\xff' at column 6)" in cap.err
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbfa,b\r\n1,2\r\n\r\n3,4\r\n\r\n")
    assert read_csv(bom, ["a", "b"]).tolist() == [[1, 2], [3, 4]]


def test_text_columns_never_run_together():
    """1e9 mm in a 10-wide column kept a space before it (fewer decimals, then exponent)."""
    assert fixed(1e9, 3, 10) == " 1.000e+09" and fixed(-1e9, 6, 13) == "  -1000000000"
    assert fixed(1.5, 3, 10) == "     1.500" and fixed(-1e-9, 3, 10) == "     0.000"
    for v in (1e300, -123456789.123, 99999.9999):
        assert fixed(v, 3, 10).startswith(" ")


# ------------------------------------------------------------------- outputs

def test_csv_replaces_a_symlink_without_following_it_and_says_so(tmp_path, capsys):
    target, link = tmp_path / "target.csv", tmp_path / "link.csv"
    target.write_text("keep\n")
    link.symlink_to(target)
    code = main(["fk", "--lengths", *["406"] * 6, "--csv", str(link)])
    cap = capsys.readouterr()
    assert code == 0 and f"table: {link}" in cap.out
    assert "was a symbolic link" in cap.err and "its target is left as it was" in cap.err
    assert not link.is_symlink() and link.read_text().startswith("leg,")
    assert target.read_text() == "keep\n"


def test_a_write_is_whole_or_absent_and_keeps_the_mode(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("old\n")
    path.chmod(0o640)
    with pytest.raises(RuntimeError):
        with files.atomic_open(path) as f:
            f.write("half")
            raise RuntimeError("interrupted")
    assert path.read_text() == "old\n" and os.listdir(tmp_path) == ["out.csv"]
    files.write_text(path, "new\n")
    assert path.read_text() == "new\n" and (path.stat().st_mode & 0o777) == 0o640
    assert os.listdir(tmp_path) == ["out.csv"]


def test_render_writes_the_path_it_reports(tmp_path, capsys):
    """--out adir (a folder) wrote adir.png and reported "adir"; now refused. A name
    without an extension is a PNG of that very name."""
    (tmp_path / "adir").mkdir()
    code, _, cap = timed_main(capsys, ["render", "--lengths", *["406"] * 6, "--out",
                                       str(tmp_path / "adir")])
    assert code == 2 and "it is a folder" in cap.err
    assert sorted(os.listdir(tmp_path)) == ["adir"]
    fig = tmp_path / "fig"
    code, _, cap = timed_main(capsys, ["render", "--lengths", *["406"] * 6, "--out", str(fig),
                                       "--json"])
    assert code == 0 and json.loads(cap.out)["figure"] == str(fig)
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(os.listdir(tmp_path)) == ["adir", "fig"]


def test_a_report_folder_with_other_files_is_refused_before_work(tmp_path, capsys,
                                                                monkeypatch):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, dt, cap = timed_main(capsys, ["report", "--out", str(out)])
    assert code == 2 and dt < FAST and "not a previous report's (notes.txt)" in cap.err
    assert os.listdir(out) == ["notes.txt"] and os.listdir(tmp_path) == ["mine"]
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.chdir(empty)      # replacing the current folder would pull it away
    code, _, cap = timed_main(capsys, ["report", "--out", "."])
    assert code == 2 and "it is the current folder or holds it" in cap.err
    assert os.listdir(empty) == [] and sorted(os.listdir(tmp_path)) == ["empty", "mine"]


def test_a_closed_stdout_keeps_the_exit_code():
    """The flagged quad IK exits 3; with its stdout's reader gone it exited 0."""
    read, write = os.pipe()
    os.close(read)
    r = subprocess.run([sys.executable, "-m", "pcm", "ik", "--design", QUAD, "--position", "5",
                        "3", "250", "--rotation", "2", "1", "3", "--free", "rz", "x"],
                       stdout=write, stderr=subprocess.PIPE, text=True, timeout=120)
    os.close(write)
    assert r.returncode == 3 and "Traceback" not in r.stderr


# ------------------------------------------------------------------- Ctrl-C

READY = ("import sys; from pcm.app.cli import main; sys.stderr.write('ready\\n'); "
         "sys.stderr.flush(); sys.exit(main(sys.argv[1:]))")


def _interrupt(argv, cwd, working, module=False):
    """Run ``pcm ARGV``; once ``working()`` holds, SIGINT; (exit code, seconds to exit,
    stderr)."""
    cmd = [sys.executable] + (["-m", "pcm"] if module else ["-c", READY]) + argv
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        if not module:
            assert p.stderr.readline() == "ready\n"
        deadline = time.monotonic() + 60
        while not working() and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.05)
        assert p.poll() is None, "finished before it was interrupted"
        t = time.monotonic()
        p.send_signal(signal.SIGINT)
        p.wait(timeout=30)
        return p.returncode, time.monotonic() - t, p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def _stopped(code, dt, err):
    assert code == 130 and dt < STOP, (code, dt, err)
    assert err.rstrip().endswith("pcm: interrupted") and "Traceback" not in err


def _after(seconds):
    t = time.monotonic() + seconds
    return lambda: time.monotonic() > t


def test_ctrl_c_stops_a_report_and_keeps_the_previous_one(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("previous")
    (out / "old.png").write_bytes(b"png")

    def working():     # the new folder beside out holds a figure (being) written
        parts = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
        return bool(parts) and any(True for _ in parts[0].iterdir())
    code, dt, err = _interrupt(["report", "--out", str(out)], tmp_path, working, module=True)
    _stopped(code, dt, err)
    assert sorted(os.listdir(tmp_path)) == ["out"]
    assert sorted(os.listdir(out)) == ["old.png", "report.md"]
    assert (out / "report.md").read_text() == "previous"


def test_ctrl_c_stops_design_check(tmp_path):
    """MAX_LEGS (32) legs whose solves run their 60 iterations (five of 0.23 s: 1.2 s
    in all): interrupted 0.6 s in."""
    path = tmp_path / "p32.toml"
    path.write_text(_pattern(MAX_LEGS))
    _stopped(*_interrupt(["design", "check", str(path)], tmp_path, _after(0.6)))


def test_ctrl_c_stops_simulate_and_leaves_its_outputs_as_they_were(tmp_path):
    (tmp_path / "s.csv").write_text("old\n")
    argv = ["simulate", "--poses-file", MOVE, "--dt", "0.008333", "--duration", "40",
            "--steps", "200", "--csv", "s.csv", "--out", "s.png", "--html", "s.html"]  # 10 s
    _stopped(*_interrupt(argv, tmp_path, _after(1.5)))
    assert sorted(os.listdir(tmp_path)) == ["s.csv"]
    assert (tmp_path / "s.csv").read_text() == "old\n"


BIG_RESULTS = """\
import sys, time
from pcm.app.report_writer import worker_pool

def big(n):
    return b"x" * n

if __name__ == "__main__":
    try:
        with worker_pool(2) as pool:
            jobs = [pool.submit(big, 100_000_000) for _ in range(2)]
            time.sleep(float(sys.argv[1]))
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        print("interrupted", flush=True)
"""


@pytest.mark.parametrize("after", [0.1, 0.3])
def test_ctrl_c_ends_a_report_pool_busy_sending_results(tmp_path, after):
    """Ctrl-C while the report's workers send large results (100 MB each, as a big
    workspace map might be): the pool ends them and the process exits at once. With
    ProcessPoolExecutor's workers ended so, its manager thread blocked on the half-sent
    result and the interpreter's exit waited for it forever (both delays hung)."""
    script = tmp_path / "big.py"
    script.write_text(BIG_RESULTS)
    t = time.monotonic()
    run = subprocess.run([sys.executable, str(script), str(after)], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0 and run.stdout == "interrupted\n", run.stderr
    assert time.monotonic() - t < 20


# ------------------------------------------------------------------- fuzz

FUZZ = settings(max_examples=60, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
TOML_BITS = st.sampled_from(["[", "]", "{", "}", "[[leg]]", "\"", "'", "'''", '"""', "#",
                             "=", ".", ",", "\n", " ", "a", "1", "1e999", "\\", "\xff",
                             "legs = 9999", "[pattern]", "name = 'x'"])


@FUZZ
@given(prefix=st.integers(0, len(PROTOTYPE)), bits=st.lists(TOML_BITS, max_size=60),
       depth=st.integers(0, 3000))
def test_fuzz_design_loader_accepts_or_refuses(tmp_path, prefix, bits, depth):
    """Any mix of a design's text, TOML punctuation and nesting: a Design or a
    DesignError, never another exception, and quickly."""
    path = tmp_path / "fuzz.toml"
    text = PROTOTYPE[:prefix] + "".join(bits) + "\nx = " + "[" * depth + "]" * depth
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    t = time.perf_counter()
    try:
        load_design(path)
    except DesignError:
        pass
    assert time.perf_counter() - t < FAST


CSV_BITS = st.sampled_from(["a", "b", ",", "\n", "\r\n", '"', "1", "-2.5", "nan", "inf",
                            "1e400", " ", "\ufeff", "x"])


@FUZZ
@given(head=st.booleans(), bits=st.lists(CSV_BITS, max_size=80),
       raw=st.binary(max_size=40))
def test_fuzz_csv_reader_returns_finite_numbers_or_refuses(tmp_path, head, bits, raw):
    path = tmp_path / "fuzz.csv"
    path.write_bytes(((b"a,b\n" if head else b"") + "".join(bits).encode() + raw))
    try:
        rows = read_csv(path, ["a", "b"], max_rows=5)
    except ValueError as e:
        assert str(e).startswith(f"{path}: ")
    else:
        assert rows.shape[1] == 2 and 1 <= rows.shape[0] <= 5 and np.isfinite(rows).all()


def test_the_kernel_cache_must_be_the_users_alone(tmp_path):
    from pcm.engine.kernels.jit import _not_private
    tmp_path.chmod(0o700)
    assert _not_private(tmp_path) == ""
    tmp_path.chmod(0o777)
    assert _not_private(tmp_path) == "writable by others (mode 777)"
    tmp_path.chmod(0o770)
    assert _not_private(tmp_path) == "writable by its group (mode 770)"
    tmp_path.chmod(0o700)
