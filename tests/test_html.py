"""The interactive HTML view: self-contained, carries the solution's numbers, and renders
in headless Chromium without console errors (pcm render --html, pcm design show --html)."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pcm.app import html_view
from pcm.model import so3
from pcm.app.cli import main
from .cdp import CHROMIUM_FLAGS, SOFTWARE_GL_NOTICE

CHROMIUM = Path("/usr/bin/chromium")       # Debian's package; .ci/run installs it
BEND_MM = ["386", "386", "406", "426", "426", "406"]
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def fk(prototype):
    return prototype.forward(np.array(BEND_MM, float) * 1e-3).check()


@pytest.fixture(scope="module")
def ik(prototype):
    return prototype.inverse([0, 0, 0.4], np.radians([10, 0, 0])).check()


def embedded(page: str) -> dict:
    """The scene JSON embedded in a page."""
    m = re.search(r'<script type="application/json" id="pcm-data">(.*?)</script>', page, re.DOTALL)
    assert m, "no embedded scene"
    return json.loads(m.group(1))


def test_page_is_self_contained(fk):
    page = html_view.html_string(fk)
    assert page.startswith("<!DOCTYPE html>")
    # no http(s), no file, no CDN URL; three.js names the XHTML namespace (an
    # identifier, never fetched)
    assert "://" not in page.replace('"http://www.w3.org/1999/xhtml"', "")
    assert not re.search(r"<(script|img|iframe)[^>]*\bsrc\s*=", page, re.IGNORECASE)
    # CSS url(...) (three.js has methods named getDataURL and toDataURL, not fetches)
    assert not re.search(r"<link\b|@import|(?<![a-z])url\(", page, re.IGNORECASE)
    assert page.count("<script") == 3     # the data block, three.js and the view's script


def test_embedded_scene_matches_the_solution(fk):
    d = embedded(html_view.html_string(fk))
    states = fk.rod_states()
    assert d["units"] == "mm" and len(d["rods"]) == fk.design.n_legs == 6
    R = fk.R
    for i, (rod, st) in enumerate(zip(d["rods"], states)):
        pts = np.array(rod["points"])
        assert rod["leg"] == i + 1 and pts.shape == (fk.steps + 1, 3)
        assert np.abs(pts - st["p"] * 1e3).max() <= 1e-9          # mm, the whole centreline
        # and physically: the rod starts at its base hole and ends on the platform (mm)
        assert np.abs(pts[0] - fk.design.legs[i].base * 1e3).max() < 1e-9
        tip = (fk.position + R @ fk.design.legs[i].platform) * 1e3
        assert np.abs(pts[-1] - tip).max() < 1e-6
        assert "segment_values" not in rod and rod["color"].startswith("#")
    pose = d["pose"]
    assert pose["converged"] is True
    assert np.abs(np.array(pose["position_mm"]) - fk.position * 1e3).max() <= 1e-9
    assert np.abs(np.array(pose["rotation_deg"]) - np.degrees(so3.log(R))).max() <= 1e-9
    assert pose["lengths_mm"] == pytest.approx([float(x) for x in BEND_MM], abs=1e-9)
    assert pose["tensions_N"] == pytest.approx(fk.tensions.tolist(), abs=1e-12)
    assert [lab["text"] for lab in d["labels"]] == [str(i) for i in range(1, 7)]
    assert all(lab["at"][2] == 0.0 for lab in d["labels"])       # on the base plane
    base, top = d["plates"]
    assert base["name"] == "base" and np.allclose(np.array(base["points"])[:, 2], 0.0)
    assert np.array(base["toward_rods"]) == pytest.approx([0, 0, 1], abs=1e-12)
    # the platform plate passes through the rod tips, its normal points down to the rods
    assert np.array(top["toward_rods"]) @ R[:, 2] == pytest.approx(-1.0, abs=1e-9)
    lo, hi = np.array(d["bounds"]["lo"]), np.array(d["bounds"]["hi"])
    assert np.all(lo <= np.vstack([s["p"] for s in states]).min(axis=0) * 1e3)
    assert all(lo[k] - 1e-9 <= t <= hi[k] + 1e-9 for k in range(3) for t in d["ticks"][k])
    assert d["colorbar"] is None and d["view"] == {"elev": 20.0, "azim": -60.0}


def test_color_by_axial_embeds_segment_forces(ik):
    d = embedded(html_view.html_string(ik, color_by="axial"))
    for rod, st, tension in zip(d["rods"], ik.rod_states(), ik.tensions):
        axial = np.einsum("kj,kj->k", st["R"][:, :, 2], st["n"])   # n . tangent (N)
        seg = np.array(rod["segment_values"])
        assert seg == pytest.approx(0.5 * (axial[:-1] + axial[1:]), rel=1e-12, abs=1e-12)
        assert len(rod["segment_colors"]) == len(seg)
        assert axial[0] == pytest.approx(tension, abs=1e-9)   # the actuator force (N)
    cb = d["colorbar"]
    assert cb["label"].endswith("(N)") and cb["hi"] > 0 and cb["lo"] == -cb["hi"]
    top = max(abs(v) for rod in d["rods"] for v in rod["segment_values"])
    assert cb["hi"] == pytest.approx(top, rel=1e-12)
    d = embedded(html_view.html_string(ik, color_by="moment"))
    assert d["colorbar"]["label"].endswith("(N mm)")
    with pytest.raises(ValueError, match="color_by"):
        html_view.html_string(ik, color_by="stress")


def test_color_by_strain_is_the_equivalent_strain_on_a_fixed_scale(ik):
    """Coloured by strain: each segment's value is the mean of its ends' equivalent
    strain (%, pcm.solver.strain.along from the rod states), the scale 0 to 1% for the
    prototype (no yield_strain set: pcm.app.plot.STRAIN_SCALE_PCT), and a frame of the
    live view carries the same colours as the scene."""
    d = embedded(html_view.html_string(ik, color_by="strain"))
    for rod, st in zip(d["rods"], ik.rod_states()):
        eq = 100 * st.strain["equivalent"]
        assert rod["segment_values"] == pytest.approx(0.5 * (eq[:-1] + eq[1:]), rel=1e-12)
    assert (d["colorbar"]["lo"], d["colorbar"]["hi"]) == (0.0, 1.0)
    assert "strain (%)" in d["colorbar"]["label"]
    frame = html_view.frame_data(ik, color_by="strain")
    assert frame["segment_colors"] == [rod["segment_colors"] for rod in d["rods"]]


def test_title_cannot_break_out_of_the_page(fk):
    title = 'bad </script><script>alert(1)</script> <!-- & "q"'
    page = html_view.html_string(fk, title=title)
    assert page.count("<script") == 3 and "alert(1)</script>" not in page
    assert embedded(page)["title"] == title


def test_write_html_unwritable_path_raises(fk, tmp_path):
    with pytest.raises(OSError):
        html_view.write_html(fk, tmp_path / "no" / "such" / "dir.html")


# --- headless Chromium -------------------------------------------------------------

def needs_chromium():
    if CHROMIUM.exists():
        return
    if os.environ.get("CI"):
        pytest.fail(f"{CHROMIUM} missing in CI: .ci/run should have installed chromium")
    pytest.skip(f"{CHROMIUM} not installed (Debian package chromium; .ci/run installs it)")


def chromium(url_path: Path, tmp_path: Path, *args) -> subprocess.CompletedProcess:
    """Run headless Chromium on a local file with console logging on stderr."""
    needs_chromium()
    cmd = [str(CHROMIUM), *CHROMIUM_FLAGS,
           f"--user-data-dir={tmp_path / 'chromium-profile'}",
           "--enable-logging=stderr", "--v=0", "--virtual-time-budget=3000", *args,
           url_path.resolve().as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=tmp_path,
                          check=False)


def console_problems(stderr: str) -> list:
    """Lines of Chromium's stderr that report page console output or an uncaught error.

    Chromium logs every console call as ``INFO:CONSOLE(...)`` whatever its level, so the
    page must log nothing at all. Not counted: the browser's own notice that software
    WebGL (SwiftShader, headless without a GPU) reads the canvas back to composite it
    ("GL Driver Message (OpenGL, Performance, ...): GPU stall due to ReadPixels"), which
    a bare WebGL page clearing its canvas gets too."""
    return [line for line in stderr.splitlines()
            if (":CONSOLE" in line or "Uncaught" in line) and SOFTWARE_GL_NOTICE not in line]


def test_console_check_catches_a_broken_page(fk, tmp_path):
    """The check below can fail: the real page with its draw call misspelt, and a page
    that calls console.error, are both reported (and the first never sets the marker)."""
    page = html_view.html_string(fk)
    assert page.count("var drawn = build();") == 1
    broken = tmp_path / "broken.html"
    broken.write_text(page.replace("var drawn = build();", "var drawn = buildx();"))
    r = chromium(broken, tmp_path, "--dump-dom")
    problems = console_problems(r.stderr)
    assert any("Uncaught ReferenceError: buildx is not defined" in p for p in problems), r.stderr
    assert 'data-rendered="1"' not in r.stdout
    noisy = tmp_path / "noisy.html"
    noisy.write_text("<!DOCTYPE html><body><script>console.error('x')</script></body>")
    assert console_problems(chromium(noisy, tmp_path, "--dump-dom").stderr)
    # and the DevTools-protocol check of the interaction test
    from .cdp import Browser
    with Browser(CHROMIUM, tmp_path / "cdp-profile") as b:
        for page in (broken, noisy):
            b.open(page.resolve().as_uri(), marker="document.readyState === 'complete'")
        found = b.problems()
    assert len(found) == 2 and "buildx is not defined" in found[0], found
    assert found[1].startswith("console.error"), found


@pytest.mark.parametrize("color_by", [None, "axial"])
def test_page_renders_in_headless_chromium(fk, tmp_path, color_by):
    path = tmp_path / "view.html"
    html_view.write_html(fk, path, color_by=color_by)
    r = chromium(path, tmp_path, "--dump-dom")
    assert r.returncode == 0, r.stderr[-2000:]
    assert console_problems(r.stderr) == []
    assert re.search(r'<body[^>]*data-rendered="1"', r.stdout), r.stdout[:2000]
    assert '<span id="rod-count">6</span>' in r.stdout
    # the panel was filled: one table row per leg plus the header, lengths in mm
    assert r.stdout.count("<tr>") == 7 and "426.000" in r.stdout
    assert ("axial force" in r.stdout) == (color_by == "axial")


def test_screenshot_shows_the_rods(fk, tmp_path):
    """A screenshot (800 x 600) is a real picture, and every leg's colour is drawn in the
    scene part of it (right of the panel, which also shows the colours as swatches):
    the tubes are lit, so a pixel may be the colour mixed with up to 40 % white."""
    from matplotlib.colors import to_rgb
    from matplotlib.image import imread

    from pcm.app.plot import leg_color
    path = tmp_path / "view.html"
    html_view.write_html(fk, path)
    shot = tmp_path / "shot.png"
    r = chromium(path, tmp_path, f"--screenshot={shot}", "--window-size=800,600")
    assert r.returncode == 0 and shot.exists(), r.stderr[-2000:]
    assert console_problems(r.stderr) == []
    img = imread(shot)[..., :3]
    assert img.shape[:2] == (600, 800) and img.std() > 0.05
    scene = img[:, 400:].reshape(-1, 3)
    for i in range(6):
        c = np.array(to_rgb(leg_color(i)))
        # lit parts are mixed with white: colour c + (1 - c) f
        f = np.clip((scene - c) @ (1 - c) / ((1 - c) @ (1 - c)), 0.0, 0.4)[:, None]
        near = np.all(np.abs(scene - (c + (1 - c) * f)) < 0.05, axis=1)
        assert near.sum() > 200, (i, near.sum())        # a 4 px rod ~ 300 px tall


def test_drag_rotates_wheel_zooms_and_reset_restores(fk, tmp_path):
    """Driven over the DevTools protocol: a mouse drag changes the picture (the view
    orbits), the wheel changes it again (zoom), "reset view" brings back the first
    picture; no console error or uncaught exception on the way."""
    from matplotlib.image import imread

    from .cdp import Browser
    needs_chromium()
    path = tmp_path / "view.html"
    html_view.write_html(fk, path)
    shots = []
    with Browser(CHROMIUM, tmp_path / "cdp-profile") as b:
        b.open(path.resolve().as_uri())

        def shot():
            b.next_frame()
            out = tmp_path / f"shot{len(shots)}.png"
            b.screenshot(out)
            shots.append(imread(out)[..., :3])

        shot()
        b.drag((560, 300), (680, 330))
        shot()
        b.mouse("mouseWheel", 560, 300, deltaX=0, deltaY=-400)
        shot()
        b.evaluate("document.getElementById('reset').click()")
        shot()
        assert b.evaluate("document.getElementById('rod-count').textContent") == "6"
        assert b.problems() == []
    first, dragged, zoomed, reset = shots

    def change(a, c):
        return float(np.abs(a - c).mean())

    assert change(first, dragged) > 5e-3 and change(dragged, zoomed) > 5e-3
    assert change(first, reset) < 1e-4


# --- command line ------------------------------------------------------------------

def test_render_html_in_process(capsys, tmp_path):
    out = tmp_path / "bend.html"
    code = main(["render", "--lengths", *BEND_MM, "--html", str(out), "--color-by", "axial",
                 "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["html"] == str(out) and "figure" not in d
    scene = embedded(out.read_text())
    assert len(scene["rods"]) == 6 and scene["colorbar"]["label"].endswith("(N)")
    # the JSON's 10 significant digits (pcm.io.SIGNIFICANT): 1e-7 mm at 400 mm
    assert scene["pose"]["position_mm"] == pytest.approx(d["position_mm"], rel=1e-9)
    assert scene["title"] == "prototype: forward kinematics"


def test_render_png_and_html_together(capsys, tmp_path):
    png, page = tmp_path / "a.png", tmp_path / "a.html"
    assert main(["render", "--position", "0", "0", "400", "--out", str(png), "--html",
                 str(page)]) == 0
    text = capsys.readouterr().out
    assert f"figure: {png}" in text and f"html: {page}" in text
    assert png.stat().st_size > 1000 and embedded(page.read_text())["pose"]["converged"]


def test_render_html_as_a_subprocess(tmp_path):
    out = tmp_path / "tilt.html"
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "render", "--position", "0", "0",
                        "400", "--rotation", "10", "0", "0", "--html", str(out),
                        "--color-by", "moment"], capture_output=True, text=True, timeout=300,
                       check=False)
    assert r.returncode == 0, r.stderr
    assert f"html: {out}" in r.stdout
    pose = embedded(out.read_text())["pose"]
    assert pose["rotation_deg"] == pytest.approx([10, 0, 0], abs=1e-6)
    assert pose["position_mm"] == pytest.approx([0, 0, 400], abs=1e-6)


def test_design_show_html(capsys, tmp_path):
    out = tmp_path / "tripod.html"
    code = main(["design", "show", str(ROOT / "examples" / "designs" / "tripod.toml"),
                 "--html", str(out), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["html"] == str(out)
    scene = embedded(out.read_text())
    assert len(scene["rods"]) == 3 and scene["title"] == "tripod: FK at the nominal lengths"


@pytest.mark.parametrize("argv, text", [
    (["render", "--position", "0", "0", "400"], "give --out FIG.png, --html FILE.html or --mesh"),
    (["design", "show", "examples/designs/tripod.toml"], "design show: nothing to write"),
    (["render", "--position", "0", "0", "400", "--html", "/no/such/dir/v.html"],
     "--html: cannot write /no/such/dir/v.html"),
])
def test_html_bad_input_exits_2(capsys, monkeypatch, argv, text):
    monkeypatch.chdir(ROOT)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err and err.count("\n") == 1


def test_simulation_animation_plays_its_frames(tmp_path):
    """pcm.app.html_view.write_animation: the page of a simulated motion embeds every frame
    (rods from the simulation, mm), and in Chromium the time slider moves the robot: the
    picture changes, the panel shows that frame's platform position, and nothing is
    logged."""
    from matplotlib.image import imread

    import pcm
    from pcm.solver import dynamics

    from .cdp import Browser
    d = pcm.load_design(ROOT / "examples" / "dynamics" / "till_dynamics.toml")
    L0 = d.inverse([0, 0, 0.5]).check().lengths
    lengths = dynamics.Table([0.0, 0.2], [L0, L0 + np.r_[0.01, 0.01, 0, 0, 0, 0]])
    sim = dynamics.simulate(d, lengths, 1 / 120, 0.2)
    assert sim.completed
    path = tmp_path / "anim.html"
    html_view.write_animation(sim, path)
    data = embedded(path.read_text())
    assert len(data["frames"]) == len(sim.times) == 25
    last = data["frames"][-1]
    assert np.abs(np.array(last["rods"]) - sim.rods[-1] * 1e3).max() <= 1e-3 + 1e-9
    assert last["pose"]["position_mm"] == pytest.approx((sim.position[-1] * 1e3).tolist())
    needs_chromium()
    with Browser(CHROMIUM, tmp_path / "cdp-profile") as b:
        b.open(path.resolve().as_uri())
        b.next_frame()
        b.screenshot(tmp_path / "a.png")
        b.evaluate("var s = document.getElementById('frame'); s.value = '24';"
                   "s.dispatchEvent(new Event('input'))")
        b.next_frame()
        b.screenshot(tmp_path / "b.png")
        assert b.evaluate("document.body.dataset.frame") == "24"
        shown = b.evaluate("document.getElementById('pose').textContent")
        assert "%.3f" % (sim.position[-1, 0] * 1e3) in shown, shown
        assert b.problems() == []
    change = np.abs(imread(tmp_path / "a.png")[..., :3] - imread(tmp_path / "b.png")[..., :3])
    assert float(change.mean()) > 1e-3
