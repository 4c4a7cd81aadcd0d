"""Progress bars (pcm.io.progress): drawn on a terminal, silent on pipes and under --json."""

import concurrent.futures as cf
import io
import sys

import numpy as np
import pytest

from pcm.app.cli import main
from pcm.io.progress import Progress, as_callback
from pcm.analysis.sweep import sweep


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_bar_draws_count_rate_and_eta_then_ends_the_line(monkeypatch):
    """tqdm's bar on a terminal: the label, the count and, at the end, one line with
    the total (the rate and time left in tqdm's format)."""
    tty = FakeTTY()
    bar = Progress(stream=tty, label="points")
    for done in range(1, 5):
        bar.count(done, 4, "points")
    text = tty.getvalue()
    assert text.startswith("\rpoints:") and "4/4" in text
    assert text.endswith("\n") and text.count("\n") == 1 and "it/s" in text


def test_in_a_notebook_the_bar_is_tqdms_widget(monkeypatch):
    """In a Jupyter kernel (faked: IPython's ZMQ shell) with ipywidgets, the default
    stream's bar is tqdm.notebook's widget; on a terminal, tqdm's text bar."""
    import types

    import tqdm
    import tqdm.notebook

    from pcm.io import progress
    made = []

    class Widget(tqdm.tqdm):       # stands in for the widget (no browser here)
        def __init__(self, *a, **kw):
            made.append(kw)
            super().__init__(*a, file=io.StringIO(), **kw)

    shell = type("ZMQInteractiveShell", (), {})()
    monkeypatch.setitem(sys.modules, "IPython", types.SimpleNamespace(get_ipython=lambda: shell))
    monkeypatch.setattr(tqdm.notebook, "tqdm", Widget)
    monkeypatch.setattr(progress.importlib.util, "find_spec",
                        lambda name: object() if name == "ipywidgets" else None)
    assert progress.in_notebook()
    bar = Progress(label="points")          # stderr is no terminal here: the notebook counts
    assert bar.enabled
    bar.count(2, 2, "points")
    assert made and made[0]["desc"] == "points" and made[0]["total"] == 2


def test_bar_is_silent_off_a_terminal_or_when_disabled():
    for stream, enabled in ((io.StringIO(), True), (FakeTTY(), False)):
        bar = Progress(enabled, stream=stream)
        bar.count(1, 2)
        bar.count(2, 2)
        bar.stage("stage")
        assert stream.getvalue() == ""


def test_stage_lines_and_an_unfinished_bar_keeps_its_line():
    tty = FakeTTY()
    bar = Progress(stream=tty)
    bar.stage("first")
    bar.count(1, 3)
    bar.stage("second")
    lines = tty.getvalue().split("\n")
    assert lines[0].startswith("pcm: [") and lines[0].endswith("] first ...")
    assert "1/3" in lines[1]
    assert lines[2].endswith("] second ...") and lines[3] == ""


def test_as_callback():
    assert as_callback(None) is None and as_callback(False) is None
    def f(done, total):
        pass

    assert as_callback(f) is f
    assert isinstance(as_callback(True, "x"), Progress)
    with pytest.raises(TypeError, match="progress"):
        as_callback("yes")


def _poses(k=5):
    poses = np.zeros((k, 6))
    poses[:, 2] = np.linspace(0.39, 0.41, k)
    return poses


def test_sweep_progress_true_draws_on_a_terminal_only(prototype, monkeypatch):
    tty = FakeTTY()
    monkeypatch.setattr(sys, "stderr", tty)
    with cf.ThreadPoolExecutor(1) as ex:
        res = sweep(prototype, poses=_poses(), executor=ex, chunk_size=2, progress=True)
    assert res.n_failed == 0
    text = tty.getvalue()
    assert "inverse sweep: points:" in text and "5/5" in text and text.endswith("\n")
    assert text.count("\n") == 1
    pipe = io.StringIO()
    monkeypatch.setattr(sys, "stderr", pipe)
    with cf.ThreadPoolExecutor(1) as ex:
        sweep(prototype, poses=_poses(), executor=ex, chunk_size=2, progress=True)
    assert pipe.getvalue() == ""


def test_sweep_progress_callable_gets_every_chunk(prototype):
    calls = []
    with cf.ThreadPoolExecutor(1) as ex:
        sweep(prototype, poses=_poses(), executor=ex, chunk_size=2,
              progress=lambda done, total: calls.append((done, total)))
    assert calls == [(2, 5), (4, 5), (5, 5)]


WORKSPACE = ["workspace", "--vary", "x", "y", "--range", "-5", "5", "-5", "5", "--grid", "2"]


def test_cli_workspace_bar_on_a_terminal_quiet_under_json(monkeypatch, capsys):
    tty = FakeTTY()
    monkeypatch.setattr(sys, "stderr", tty)
    assert main(WORKSPACE) == 0
    text = tty.getvalue()
    assert text.startswith("\rworkspace: points:") and "4/4" in text
    assert text.endswith("\n") and text.count("\n") == 1
    tty2 = FakeTTY()
    monkeypatch.setattr(sys, "stderr", tty2)
    assert main(WORKSPACE + ["--json"]) == 0
    assert tty2.getvalue() == ""
    monkeypatch.undo()
    capsys.readouterr()
    assert main(WORKSPACE) == 0  # capsys's stderr is not a terminal
    assert capsys.readouterr().err == ""
