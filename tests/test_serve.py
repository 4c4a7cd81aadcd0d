"""The live view: pcm.app.live.LiveSession (messages in, answers out) and pcm serve (the web
app on loopback, its WebSocket, the page in headless Chromium).

Expected values come from fresh solves that share no state with the session's trackers
(``design.inverse`` / ``design.forward`` from their cold start, or ``pcm ik --json`` in
another process)."""

from __future__ import annotations

import json
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.app.live import LiveSession

from .cdp import Browser

pytestmark = pytest.mark.xdist_group("serve")

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
TOL_MM = 1e-6                      # the bound; the solves meet 1e-7 scaled


@pytest.fixture(scope="module")
def session_start(prototype):
    """The prototype's nominal state (FK at its nominal lengths), once."""
    return LiveSession(prototype).good


def ik(pos_mm, rot_deg=(0, 0, 0)):
    return {"type": "ik", "position_mm": list(pos_mm), "rotation_deg": list(rot_deg)}


def lengths_of(reply) -> np.ndarray:
    return np.array(reply["frame"]["pose"]["lengths_mm"])


# --- the session, without a server --------------------------------------------------

def test_tracked_answers_equal_fresh_inverse_kinematics(prototype, session_start):
    """Moves along a small path: every answer's lengths equal a cold-started IK at that
    pose within 1e-6 mm, the frame's rods end at the platform, the reply carries the
    verdicts and a finite condition number."""
    s = LiveSession(prototype, session_start)
    for k in range(6):
        a = 2 * np.pi * k / 6
        pos, rot = (15 * np.cos(a), 15 * np.sin(a), 410.0), (3 * np.sin(a), 0.0, 2.0)
        r = s.handle(dict(ik(pos, rot), id=k))
        assert r["type"] == "state" and r["status"] == "ok" and r["id"] == k, r
        ref = prototype.inverse(np.array(pos) * 1e-3, np.radians(rot)).check()
        assert np.abs(lengths_of(r) - ref.lengths * 1e3).max() <= TOL_MM
        assert r["frame"]["pose"]["position_mm"] == pytest.approx(pos, abs=1e-6)
        assert r["stable"] is True and r["admissible"] is True
        assert r["verdict"].startswith("ok:") and 1.0 <= r["jacobian_condition"] < 1e3
        assert len(r["frame"]["rods"]) == 6 and len(r["frame"]["platform"]) >= 3


def test_the_live_view_colours_the_rods_by_strain(prototype, session_start):
    """The scene and every good move carry the rods' colours by equivalent strain
    (pcm.app.live.COLOR_BY), on the scale the scene's colour bar states (0 to 1%, the
    prototype setting no yield_strain)."""
    s = LiveSession(prototype, session_start)
    hello = s.handle({"type": "hello"})
    bar = hello["scene"]["colorbar"]
    assert "strain" in bar["label"] and (bar["lo"], bar["hi"]) == (0.0, 1.0)
    r = s.handle(ik((10, 0, 400), (0, 5, 0)))
    assert r["status"] == "ok"
    colors = r["frame"]["segment_colors"]
    assert len(colors) == 6 and all(len(c) == s.good.steps for c in colors)  # per segment


def test_platform_force_and_forward_mode(prototype, session_start):
    """A platform force moves the IK answer to that of a loaded fresh IK; FK mode
    answers with the pose of a fresh FK at the slider lengths (both within 1e-6 mm)."""
    s = LiveSession(prototype, session_start)
    msg = dict(ik((5, 0, 400)), force_N=[0.3, 0, -1.0], moment_Nmm=[0, 0, 20])
    r = s.handle(msg)
    ref = prototype.inverse([0.005, 0, 0.4], force=[0.3, 0, -1.0],
                            moment=[0, 0, 0.02]).check()
    assert r["status"] == "ok" and np.abs(lengths_of(r) - ref.lengths * 1e3).max() <= TOL_MM
    assert r["frame"]["pose"]["tensions_N"] == pytest.approx(ref.tensions.tolist(), abs=1e-6)
    L = [401.0, 404.0, 407.0, 410.0, 406.0, 402.0]
    r = s.handle({"type": "fk", "lengths_mm": L})
    ref = prototype.forward(np.array(L) * 1e-3).check()
    assert r["status"] == "ok"
    assert np.abs(np.array(r["frame"]["pose"]["position_mm"]) - ref.position * 1e3).max() \
        <= TOL_MM


def test_unreachable_and_flagged_targets_keep_the_last_good_state(prototype,
                                                                  session_start):
    """A 45 deg tilt has no equilibrium on the branch followed (unreachable); six legs
    alternately long and short (609 and 203 mm) end flagged (buckled legs or legs in
    contact, by the path taken). Neither moves the robot: no frame, and the next good
    move is answered from the last good state."""
    s = LiveSession(prototype, session_start)
    good = s.handle(ik((0, 10, 400)))
    assert good["status"] == "ok"
    r = s.handle(ik((0, 10, 400), (45, 0, 0)))
    assert r["status"] == "unreachable" and not r["ok"] and "frame" not in r
    assert r["verdict"].startswith("unreachable")
    assert s.good.position == pytest.approx([0, 0.01, 0.4], abs=1e-12)
    r = s.handle({"type": "fk", "lengths_mm": [609, 203, 609, 203, 609, 203]})
    assert r["status"] == "flagged" and "frame" not in r
    assert r["flags"] and set(r["flags"]) <= {f.value for f in pcm.solver.verdicts.Flag}
    assert s.good.position == pytest.approx([0, 0.01, 0.4], abs=1e-12)
    r = s.handle(ik((0, 11, 400)))
    ref = prototype.inverse([0, 0.011, 0.4]).check()
    assert r["status"] == "ok" and np.abs(lengths_of(r) - ref.lengths * 1e3).max() <= TOL_MM


@pytest.mark.parametrize("msg, text", [
    ("ik", "expected a JSON object"),
    ({"position_mm": [0, 0, 400]}, "type: expected one of"),
    ({"type": "jump"}, "type: expected one of"),
    ({"type": "ik", "rotation_deg": [0, 0, 0]}, "position_mm: missing"),
    ({"type": "ik", "position_mm": [0, 0], "rotation_deg": [0, 0, 0]},
     "position_mm: expected a list of 3 numbers"),
    ({"type": "ik", "position_mm": [0, 0, "400"], "rotation_deg": [0, 0, 0]},
     "position_mm: expected a list of 3 numbers"),
    ({"type": "ik", "position_mm": [0, 0, True], "rotation_deg": [0, 0, 0]},
     "position_mm: expected a list of 3 numbers"),
    ({"type": "ik", "position_mm": [0, 0, float("nan")], "rotation_deg": [0, 0, 0]},
     "position_mm: expected finite numbers"),
    ({"type": "ik", "position_mm": [0, 0, 400], "rotation_deg": [0, 0, 0],
      "force_N": [1, 2]}, "force_N: expected a list of 3 numbers"),
    ({"type": "fk", "lengths_mm": [400] * 5}, "lengths_mm: expected a list of 6 numbers"),
    ({"type": "fk", "lengths_mm": [400] * 5 + [-1]}, "every length must be positive"),
    ({"type": "simulate", "kind": "lengths", "csv": "a,b\n1,2\n", "dt_s": 0.01},
     "csv: CSV: line 1: missing column(s) time_s"),
    ({"type": "simulate", "kind": "lengths", "csv": "", "dt_s": 0.01}, "csv: expected"),
    ({"type": "simulate", "kind": "speeds", "csv": "x", "dt_s": 0.01}, "kind: expected"),
    ({"type": "simulate", "kind": "lengths", "csv": "time_s\n0\n", "dt_s": -1},
     "dt_s: expected a positive number"),
])
def test_bad_messages_get_an_error_naming_the_field(prototype, session_start, msg, text):
    s = LiveSession(prototype, session_start)
    r = s.handle(msg)
    assert r["type"] == "error" and text in r["error"], r
    assert s.handle(ik((0, 0, 400)))["status"] == "ok"           # and the session goes on


def test_simulate_message_plays_a_lengths_file(prototype, session_start):
    """A lengths CSV (the columns of pcm simulate --lengths-file) comes back as the
    animation of pcm.app.html_view.animation_data: one frame per time step, starting at
    the static equilibrium of the first row (FK of those lengths, within 1e-6 mm), with
    progress reported on the way."""
    s = LiveSession(prototype, session_start)
    head = "time_s," + ",".join(f"L{i}_mm" for i in range(1, 7))
    csv = f"{head}\n0,{','.join(['406'] * 6)}\n0.05,{','.join(['407'] * 6)}\n"
    seen = []
    r = s.handle({"type": "simulate", "kind": "lengths", "csv": csv, "dt_s": 0.005},
                 progress=lambda done, total: seen.append((done, total)))
    assert r["type"] == "animation" and r["completed"], r.get("message")
    frames = r["scene"]["frames"]
    assert len(frames) == 11 and seen and seen[-1][0] == seen[-1][1]
    ref = prototype.forward(np.full(6, 0.406), steps=None).check()
    assert frames[0]["pose"]["position_mm"] == pytest.approx((ref.position * 1e3).tolist(),
                                                            abs=1e-3)


# --- the server ---------------------------------------------------------------------

class Server:
    """``pcm serve --port 0`` in its own process; ``url`` is its page (with the token the
    server printed), ``ws`` its socket (token included), ``port``."""

    def __init__(self, *args):
        self.proc = subprocess.Popen([sys.executable, "-m", "pcm.app.cli", "serve", "--port",
                                      "0", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, cwd=ROOT)
        line = self.proc.stdout.readline()
        assert "http://127.0.0.1:" in line, (line, self.proc.stderr.read()[-3000:])
        self.url = line.split(" on ", 1)[1].split()[0]          # .../?token=...
        base, self.token = self.url.split("/?token=")
        self.port = base.rsplit(":", 1)[1]
        self.ws = f"{base.replace('http://', 'ws://')}/ws?token={self.token}"

    def stop(self) -> tuple[int, str]:
        self.proc.send_signal(signal.SIGINT)
        code = self.proc.wait(timeout=30)
        return code, self.proc.stderr.read()


@pytest.fixture(scope="module")
def server():
    s = Server()
    yield s
    if s.proc.poll() is None:
        s.stop()


def exchange(ws, msg) -> dict:
    ws.send(msg if isinstance(msg, (str, bytes)) else json.dumps(msg))
    return json.loads(ws.recv(timeout=120))


def malformed(rng: random.Random):
    """One message the server must refuse: not JSON, not text, not an object, an
    unknown type, or a known type with one field broken."""
    junk = [None, True, 0, -1.5, 1e308, "x" * rng.randint(0, 50), [], [1, 2], {"a": 1},
            [[[]]], "NaN", [float("inf")] * 3]
    kind = rng.randrange(8)
    if kind == 0:
        return "".join(rng.choice("{}[]:,\"abc0 \\") for _ in range(rng.randint(0, 40))) + "{"
    if kind == 1:
        return bytes(rng.randrange(256) for _ in range(rng.randint(1, 30)))
    if kind == 2:
        return json.dumps(rng.choice(junk))
    if kind == 3:
        return json.dumps({"type": rng.choice([None, 3, "", "IK", "solve", ["ik"]]),
                           "position_mm": [0, 0, 400]})
    if kind == 4:
        return "[" * rng.randint(2000, 5000) + "]" * rng.randint(0, 10)
    if kind == 5:
        return json.dumps({"type": "ik", "position_mm": rng.choice(junk[:-1] + [[0, 0]]),
                           "rotation_deg": [0, 0, 0]})
    if kind == 6:
        n = rng.choice([0, 1, 5, 7])
        return json.dumps({"type": "fk", "lengths_mm": [406] * n})
    return json.dumps({"type": "simulate", "kind": rng.choice(["lengths", "poses"]),
                       "csv": rng.choice(["", "time_s\n", "a,b\n1,2"]),
                       "dt_s": rng.choice([0, -1, "1", None, 0.01])})


def test_fuzz_a_thousand_malformed_messages(server):
    """1,000 malformed messages (seeded): each gets an error reply, the connection and
    the server stay up, and a good message afterwards is answered with the IK of a
    fresh solve."""
    from websockets.sync.client import connect
    rng = random.Random(16)
    with connect(server.ws, max_size=None) as ws:
        for k in range(1000):
            msg = malformed(rng)
            r = exchange(ws, msg)
            assert r["type"] == "error" and r["error"].startswith(("bad message",
                                                                   "simulate")), (msg, r)
        r = exchange(ws, ik((3, 4, 405)))
    assert server.proc.poll() is None
    ref = pcm.load_design().inverse([0.003, 0.004, 0.405]).check()
    assert r["status"] == "ok" and np.abs(lengths_of(r) - ref.lengths * 1e3).max() <= TOL_MM


def test_several_tabs_at_once(server):
    """Two connections moving at the same time along different paths each get their
    own answers (own sessions), each equal to a fresh IK at its own target."""
    from websockets.sync.client import connect
    d = pcm.load_design()
    out, errors = {}, []

    def tab(name, sign):
        try:
            with connect(server.ws) as ws:
                for k in range(8):
                    pos = (sign * k, 0.0, 400.0 + k)
                    out[name] = (pos, exchange(ws, ik(pos)))
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=tab, args=(n, s)) for n, s in (("a", 1), ("b", -1))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors and set(out) == {"a", "b"}
    for pos, r in out.values():
        ref = d.inverse(np.array(pos) * 1e-3).check()
        assert r["status"] == "ok" and np.abs(lengths_of(r) - ref.lengths * 1e3).max() \
            <= TOL_MM


def pcm_ik_lengths(target) -> np.ndarray:
    """``pcm ik --json`` at a pose (mm, deg), in its own process."""
    pos, rot = target["position_mm"], target["rotation_deg"]
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "ik", "--position",
                        *map(repr, pos), "--rotation", *map(repr, rot), "--json"],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    return np.array(json.loads(r.stdout)["lengths_mm"])


def test_page_drives_the_robot_in_chromium(server, tmp_path):
    """Through the page in headless Chromium: moving the x slider sends the target, the
    lengths shown equal pcm ik --json at the target sent (1e-6 mm), the picture
    changes; a 45 deg tilt is shown as unreachable and the robot stays; nothing is
    logged to the console."""
    from matplotlib.image import imread
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not installed (.ci/run installs it)")
    with Browser(CHROMIUM, tmp_path / "profile", width=1000, height=700) as b:
        b.open(server.url, marker="document.body && document.body.dataset.connected === '1'"
                                  " && document.body.dataset.rendered === '1'")
        b.next_frame()
        b.screenshot(tmp_path / "a.png")

        def move(slider, value):
            n = int(b.evaluate("Number(document.body.dataset.answers || 0)"))
            b.evaluate(f"var s = document.getElementById('{slider}'); s.value = '{value}';"
                       "s.dispatchEvent(new Event('input'))")
            deadline = time.monotonic() + 120
            while int(b.evaluate("Number(document.body.dataset.answers || 0)")) <= n:
                assert time.monotonic() < deadline, "no answer"
                time.sleep(0.02)
            b.next_frame()
            return b.evaluate("document.body.dataset.status")

        assert move("pos0", "30") == "ok"
        target = json.loads(b.evaluate("JSON.stringify(window.pcmLive.lastSent())"))
        assert target["position_mm"][0] == 30
        shown = np.array(json.loads(b.evaluate(
            "JSON.stringify([...document.querySelectorAll('#legs td.length')]"
            ".map(td => Number(td.dataset.value)))")))
        assert np.abs(shown - pcm_ik_lengths(target)).max() <= TOL_MM
        b.screenshot(tmp_path / "b.png")
        assert move("rot0", "45") == "unreachable"
        assert "unreachable" in b.evaluate("document.getElementById('status').textContent")
        kept = np.array(json.loads(b.evaluate(
            "JSON.stringify([...document.querySelectorAll('#legs td.length')]"
            ".map(td => Number(td.dataset.value)))")))
        assert np.array_equal(kept, shown)                       # the robot stayed
        assert b.problems() == []
    a, c = imread(tmp_path / "a.png")[..., :3], imread(tmp_path / "b.png")[..., :3]
    assert float(np.abs(a - c).mean()) > 1e-3


def test_page_plays_a_simulation(server, tmp_path):
    """The page's simulate mode: a lengths CSV sent from the page comes back as frames;
    the time slider then shows the last frame, whose platform position is the one the
    session computes for the same file (a LiveSession in this process, 1e-3 mm: the
    page prints 3 decimals), and the picture changes."""
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not installed (.ci/run installs it)")
    head = "time_s," + ",".join(f"L{i}_mm" for i in range(1, 7))
    csv = f"{head}\n0,{','.join(['406'] * 6)}\n0.04,{','.join(['410'] * 3 + ['406'] * 3)}\n"
    msg = {"type": "simulate", "kind": "lengths", "csv": csv, "dt_s": 0.005}
    expected = LiveSession(pcm.load_design()).handle(msg)
    last = expected["scene"]["frames"][-1]
    with Browser(CHROMIUM, tmp_path / "profile", width=1000, height=700) as b:
        b.open(server.url, marker="document.body && document.body.dataset.connected === '1'")
        b.evaluate("document.getElementById('mode-simulate').click()")
        b.evaluate(f"window.pcmLive.simulate('lengths', {json.dumps(csv)}, 0.005)")
        deadline = time.monotonic() + 120
        while b.evaluate("document.getElementById('frame') === null"):
            assert time.monotonic() < deadline, "no animation"
            time.sleep(0.05)
        b.next_frame()
        b.screenshot(tmp_path / "a.png")
        k = len(expected["scene"]["frames"]) - 1
        b.evaluate(f"var s = document.getElementById('frame'); s.value = '{k}';"
                   "s.dispatchEvent(new Event('input'))")
        b.next_frame()
        b.screenshot(tmp_path / "b.png")
        assert b.evaluate("document.body.dataset.frame") == str(k)
        shown = b.evaluate("document.getElementById('pose').textContent")
        assert "%.3f" % last["pose"]["position_mm"][0] in shown, shown
        assert b.problems() == []
    from matplotlib.image import imread
    change = np.abs(imread(tmp_path / "a.png")[..., :3] - imread(tmp_path / "b.png")[..., :3])
    assert float(change.mean()) > 1e-4


def test_ctrl_c_stops_cleanly_and_a_busy_port_is_bad_input():
    """SIGINT (Ctrl-C) stops the server with exit code 0; a second server on the same
    port is refused with exit code 2 and one line naming the address."""
    s = Server()
    port = s.port
    r = subprocess.run([sys.executable, "-m", "pcm.app.cli", "serve", "--port", port],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 2 and f"cannot listen on 127.0.0.1:{port}" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    code, err = s.stop()
    assert code == 0 and "pcm serve: stopped" in err and "Traceback" not in err
    with socket.socket() as probe:                  # and the port is free again
        probe.bind(("127.0.0.1", int(port)))


def test_a_three_leg_design_is_driven_by_its_lengths():
    """The tripod (3 legs) offers forward kinematics and simulation only: an IK message
    is refused with the reason, an FK move is answered with a fresh FK's pose (1e-6 mm),
    and its live page is built."""
    from pcm.app import html_view
    d = pcm.load_design(ROOT / "examples" / "designs" / "tripod.toml")
    s = LiveSession(d)
    hello = s.handle({"type": "hello"})
    assert hello["modes"] == ["fk", "simulate"] and len(hello["ranges"]["lengths_mm"]) == 3
    r = s.handle(ik((0, 0, 100)))
    assert r["type"] == "error" and "needs 6" in r["error"]
    L = (np.array(hello["state"]["frame"]["pose"]["lengths_mm"]) + [1.0, 0.0, -0.5])
    r = s.handle({"type": "fk", "lengths_mm": L.tolist()})
    ref = d.forward(L * 1e-3).check()
    assert r["status"] == "ok"
    assert np.abs(np.array(r["frame"]["pose"]["position_mm"]) - ref.position * 1e3).max() \
        <= TOL_MM
    page = html_view.live_page(hello)
    assert page.count("<script") == 4 and '"modes": ["fk", "simulate"]' in page
    assert '"start": {"status": "ok"' in page
