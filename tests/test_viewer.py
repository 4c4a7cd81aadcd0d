"""The robotics viewer (issue 36, item 5): pcm.viewer.show draws the robot into a viser
server from the scene description pcm serve's page draws (pcm.app.html_view), and its
live mode moves it from GUI sliders through the page's session (pcm.app.live)."""

from __future__ import annotations

import importlib.util
import os
import urllib.request

import numpy as np
import pytest

import pcm
from pcm.app import extras, html_view

if importlib.util.find_spec("viser") is None:
    if os.environ.get("CI", "").lower() == "true":   # the test extra brings it to CI
        pytest.fail("viser is missing: pip install -e \".[test]\"", pytrace=False)
    pytest.skip("the viser extra is not installed", allow_module_level=True)


@pytest.fixture
def live_view(prototype):
    view = pcm.viewer.show(prototype, port=0, live=True)
    yield view
    view.stop()


def _rods(view):
    return [np.array(view.scene.nodes[f"rods/leg{i + 1}"].points) for i in range(6)]


def test_show_draws_the_scene_description(prototype):
    """A still view of a solution serves viser's page on loopback and has a node per rod,
    plate, leg label and frame, at the scene description's points (mm there, metres in
    viser), and stops."""
    sol = prototype.inverse([0.0, 0.005, 0.39]).check()
    scene = html_view.scene_data(sol, color_by="strain")
    with pcm.viewer.show(prototype, sol, port=0, color_by="strain") as view:
        assert view.server.get_port() > 0 and view.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(view.url, timeout=5) as page:   # viser's client page
            assert page.status == 200 and b"<html" in page.read().lower()
        nodes = view.scene.nodes
        assert {f"rods/leg{i}" for i in range(1, 7)} | {
            "plates/base", "plates/platform", "platform_frame", "base_frame"} <= set(nodes)
        assert sum(name.startswith("labels/") for name in nodes) == 6
        for i, rod in enumerate(scene["rods"]):
            seg = np.array(nodes[f"rods/leg{i + 1}"].points, dtype=float)
            p = np.asarray(rod["points"]) * 1e-3
            assert seg.shape == (len(p) - 1, 2, 3)
            assert np.abs(seg[:, 0] - p[:-1]).max() < 1e-6      # float32
            assert np.abs(seg[-1, 1] - p[-1]).max() < 1e-6
        assert np.allclose(nodes["platform_frame"].position, sol.position, atol=1e-7)
        n = len(scene["plates"][1]["points"])
        assert nodes["plates/platform"].vertices.shape == (n + 1, 3)     # a fan


def test_the_live_sliders_move_the_robot_and_a_bad_target_keeps_it(live_view, prototype):
    """Moving the x slider re-solves (as pcm serve's session does) and moves the rods and
    the platform frame by that much; an unreachable tilt keeps the last good state and
    the status says why."""
    view = live_view
    assert set(view.controls) == {"x", "y", "z", "rx", "ry", "rz", "fx", "fy", "fz"}
    before = _rods(view)
    x0 = view.scene.nodes["platform_frame"].position[0]
    view.controls["x"].value = view.controls["x"].value + 10.0     # mm; calls the update
    assert view.last_reply["status"] == "ok", view.status.value
    after = _rods(view)
    assert max(np.abs(a - b).max() for a, b in zip(after, before)) > 5e-3
    assert view.scene.nodes["platform_frame"].position[0] == pytest.approx(x0 + 0.010,
                                                                           abs=1e-6)
    assert view.session.good.position[0] == pytest.approx(x0 + 0.010, abs=1e-9)

    view.controls["rx"].value = 45.0                              # beyond the fold
    assert view.last_reply["status"] == "unreachable"
    assert view.status.value.startswith("unreachable")
    assert "last good state" in view.status.value
    assert all(np.array_equal(a, b) for a, b in zip(_rods(view), after))

    view.controls["rx"].value = 0.0
    view.controls["fz"].value = -0.5                              # N: the platform sags
    assert view.last_reply["status"] == "ok", view.status.value
    assert view.session.good.position[2] == pytest.approx(view.controls["z"].value * 1e-3,
                                                          abs=1e-9)   # IK holds the pose
    assert not np.allclose(view.session.good.tensions,
                           prototype.inverse(view.session.good.position).tensions)


def test_pcm_viewer_is_the_app_module_and_the_extra_is_named():
    from pcm.app import viewer
    assert pcm.viewer is viewer and "viewer" in dir(pcm)
    assert extras.EXTRAS["viser"] == ("viser",)
    import tomllib
    from pathlib import Path
    text = (Path(__file__).parents[1] / "pyproject.toml").read_text()
    project = tomllib.loads(text)["project"]
    optional = project["optional-dependencies"]
    assert optional["viser"][0].startswith("viser") and "viser" in optional["test"][-1]
    assert not any(d.startswith("viser") for d in project["dependencies"])   # an extra only
    extras.require("viser", "pcm.viewer")          # installed here: no MissingExtra


def test_without_viser_show_names_the_pip_command(monkeypatch, prototype):
    """Without viser (not installed by default), show raises MissingExtra with the pip
    command, before starting anything."""
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(extras.importlib.util, "find_spec",
                        lambda name, *a: None if name == "viser" else find_spec(name, *a))
    with pytest.raises(extras.MissingExtra, match=r'pip install "pcm-robotics\[viser\]"'):
        pcm.viewer.show(prototype, port=0)


def test_a_design_driven_by_its_lengths_gets_length_sliders():
    """Eight legs (no inverse kinematics): one slider per leg length (mm); moving one
    moves the rods (forward kinematics, as the page's FK mode)."""
    from .conftest import paired_design
    design = paired_design(4)
    start = pcm.forward(design, np.full(8, 0.4)).check()
    with pcm.viewer.live(design, start, port=0) as view:
        assert view.mode == "fk"
        assert set(view.controls) == {f"L{i}" for i in range(1, 9)} | {"fx", "fy", "fz"}
        before = np.array(view.scene.nodes["rods/leg1"].points)
        view.controls["L1"].value = view.controls["L1"].value + 10.0
        assert view.last_reply["status"] == "ok", view.status.value
        assert view.session.good.lengths[0] == pytest.approx(0.41, abs=1e-12)
        assert np.abs(np.array(view.scene.nodes["rods/leg1"].points) - before).max() > 1e-3
