"""pcm serve's hardening (issue 33): only its own page may use it (Host, Origin, token,
security headers), its work is bounded and cancellable (one job per connection, caps on
connections and simulations, a disconnect stops the work), and every message, hostile
ones included, gets a reply with the connection left open; LiveSession.handle never
raises (a hypothesis property over the message schema).

The server runs in this process (uvicorn in a thread, on a free loopback port) so that
its work counters (``app.state.work``) can be read; one test starts ``pcm serve`` as its
own process to measure the six-clients scenario (CPU time, memory, a seventh client's
latency)."""

from __future__ import annotations

import contextlib
import json
import logging
import math
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from pcm.app.live import LiveSession

pytest.importorskip("uvicorn")
pytest.importorskip("websockets")
import uvicorn  # noqa: E402
from websockets.exceptions import ConnectionClosed, InvalidStatus  # noqa: E402
from websockets.sync.client import connect  # noqa: E402

from pcm.app.serve import create_app  # noqa: E402

pytestmark = pytest.mark.xdist_group("serve")

ROOT = Path(__file__).resolve().parents[1]
HEAD = "time_s," + ",".join(f"L{i}_mm" for i in range(1, 7))


def lengths_csv(end_s: float) -> str:
    """A lengths file of the prototype: 406 mm, three legs to 410 mm at ``end_s``."""
    return (f"{HEAD}\n0,{','.join(['406'] * 6)}\n"
            f"{end_s},{','.join(['410'] * 3 + ['406'] * 3)}\n")


def long_simulation(frames: int = 5000) -> dict:
    return {"type": "simulate", "kind": "lengths", "csv": lengths_csv(frames * 0.01),
            "dt_s": 0.01}


def ik(pos_mm, rot_deg=(0, 0, 0), **kw):
    return {"type": "ik", "position_mm": list(pos_mm), "rotation_deg": list(rot_deg), **kw}


class InProcess:
    """create_app(prototype, **kw) on uvicorn in a thread, on a free loopback port."""

    def __init__(self, design, **kw):
        sock = socket.socket()
        sock.bind(("127.0.0.1", 0))
        sock.listen(128)
        self.port = sock.getsockname()[1]
        self.app = create_app(design, port=self.port, **kw)
        self.token = self.app.state.token
        self.base = f"http://127.0.0.1:{self.port}"
        self.ws = f"ws://127.0.0.1:{self.port}/ws?token={self.token}"
        self.server = uvicorn.Server(uvicorn.Config(self.app, log_level="warning",
                                                    lifespan="off"))
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [sock]},
                                       daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            assert time.monotonic() < deadline, "the server did not start"
            time.sleep(0.01)

    def get(self, path, headers=None):
        """(status, headers, body) of GET path."""
        req = urllib.request.Request(self.base + path, headers=headers or {})
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return r.status, r.headers, r.read().decode()
        except urllib.error.HTTPError as e:
            return e.code, e.headers, e.read().decode()

    def connect(self, url=None, **kw):
        return connect(url or self.ws, max_size=None, open_timeout=30, **kw)

    def idle(self, timeout=5.0) -> float:
        """Seconds until no job runs (fails after ``timeout``)."""
        t0 = time.monotonic()
        while self.app.state.work["jobs"] or self.app.state.work["simulations"]:
            assert time.monotonic() - t0 < timeout, self.app.state.work
            time.sleep(0.005)
        return time.monotonic() - t0

    def stop(self):
        self.server.should_exit = True
        self.thread.join(timeout=30)


@pytest.fixture(scope="module")
def served(prototype):
    s = InProcess(prototype, max_connections=4, max_jobs=1)
    yield s
    s.stop()


def exchange(ws, msg) -> dict:
    ws.send(msg if isinstance(msg, str) else json.dumps(msg))
    return json.loads(ws.recv(timeout=60))


def refused(served, url, **kw) -> int:
    """The HTTP status of a refused WebSocket handshake (fails if it is accepted)."""
    with pytest.raises(InvalidStatus) as e:
        with served.connect(url, **kw):
            pass
    return e.value.response.status_code


# --- who may use it -------------------------------------------------------------------

def test_the_page_needs_its_token_and_its_own_host(served, caplog):
    """GET / without the token, with a wrong one, or with a foreign Host (DNS
    rebinding) is 403 with a log line; with the token it is the page, whose headers
    forbid framing and referrers and whose CSP allows only its own inline scripts and
    style (the nonce they carry, new per response) and its own WebSocket."""
    with caplog.at_level(logging.WARNING, logger="pcm.serve"):
        assert served.get("/")[0] == 403
        assert served.get("/?token=x" + served.token)[0] == 403
        status, _, body = served.get(f"/?token={served.token}", {"Host": "evil.example"})
        assert status == 403 and "Host" in body
        status, _, body = served.get(f"/?token={served.token}",
                                     {"Host": f"127.0.0.1:{served.port + 1}"})
        assert status == 403
    assert sum("refused GET /" in r.getMessage() for r in caplog.records) == 4
    status, headers, page = served.get(f"/?token={served.token}")
    assert status == 200
    assert headers["X-Frame-Options"] == "DENY"
    assert headers["Referrer-Policy"] == "no-referrer"
    csp = dict(part.strip().split(" ", 1) for part in
               headers["Content-Security-Policy"].split(";"))
    nonce = csp["script-src"].removeprefix("'nonce-").removesuffix("'")
    assert csp["default-src"] == "'none'" and csp["frame-ancestors"] == "'none'"
    assert csp["style-src"] == csp["script-src"] and len(nonce) >= 16
    assert csp["connect-src"] == f"ws://127.0.0.1:{served.port}"
    assert "unsafe" not in headers["Content-Security-Policy"]
    assert page.count("<script") == 4 and page.count(f'<script nonce="{nonce}">') == 3
    assert page.count(f'nonce="{nonce}"') == page.count("nonce=") == 5   # + data, style
    assert page.count(f'<style nonce="{nonce}">') == page.count("<style") == 1
    assert served.token not in page                  # the page reads it from its URL
    again = served.get(f"/?token={served.token}")[1]["Content-Security-Policy"]
    assert again != headers["Content-Security-Policy"]            # a nonce per response
    assert served.get(f"/?token={served.token}", {"Host": "localhost:%d" % served.port}
                      )[0] == 200


def test_the_socket_is_only_for_its_own_page(served, caplog):
    """The WebSocket handshake is refused (HTTP 403, a log line each) from a foreign
    Origin, a null Origin, a foreign Host, an https Origin, without the token or with
    a wrong one; from the page's own origins (127.0.0.1, localhost) and from a
    non-browser client (no Origin) with the token, it is answered."""
    base = f"ws://127.0.0.1:{served.port}/ws"
    with caplog.at_level(logging.WARNING, logger="pcm.serve"):
        assert refused(served, served.ws, origin="http://evil.example") == 403
        assert refused(served, served.ws, origin="null") == 403
        assert refused(served, served.ws, origin=f"https://127.0.0.1:{served.port}") == 403
        assert refused(served, served.ws, origin=f"http://127.0.0.1:{served.port + 1}") == 403
        assert refused(served, base) == 403
        assert refused(served, base + "?token=" + served.token[:-1]) == 403
        # a foreign Host over the real connection (what a rebound DNS name sends)
        sock = socket.create_connection(("127.0.0.1", served.port))
        assert refused(served, f"ws://evil.example:{served.port}/ws?token={served.token}",
                       sock=sock) == 403
    lines = [r.getMessage() for r in caplog.records if "refused WebSocket" in r.getMessage()]
    assert len(lines) == 7 and any("Origin 'null'" in x for x in lines)
    assert any("Host 'evil.example" in x for x in lines)
    for origin in (f"http://127.0.0.1:{served.port}", f"http://localhost:{served.port}", None):
        with served.connect(origin=origin) as ws:
            assert exchange(ws, {"type": "hello", "id": 1})["type"] == "scene"


def test_other_addresses_need_allow_remote(prototype, capsys):
    """serve.run on an address other than loopback is refused (naming host) without
    allow_remote; the caps are checked before anything."""
    from pcm.app import serve
    from pcm.model.limits import ParameterError
    with pytest.raises(ParameterError, match="allow-remote") as e:
        serve.run(prototype, host="0.0.0.0", port=0)
    assert e.value.param == "host"
    for key, bad in (("max_connections", 0), ("max_jobs", 0), ("max_jobs", 65)):
        with pytest.raises(ParameterError) as e:
            serve.run(prototype, port=0, **{key: bad})
        assert e.value.param == key
    names = serve._names("0.0.0.0")
    assert {"127.0.0.1", "localhost", "[::1]", "0.0.0.0", socket.gethostname().lower()} \
        <= names


# --- bounded, cancellable work --------------------------------------------------------

def test_a_disconnect_cancels_the_simulation_within_a_frame(served):
    """A 5,000-frame simulation whose client disconnects after its first progress
    report stops: no job runs 0.5 s later (one frame is ~1 ms)."""
    with served.connect() as ws:
        ws.send(json.dumps(long_simulation()))
        assert json.loads(ws.recv(timeout=60))["type"] == "progress"
        assert served.app.state.work["simulations"] == 1
    assert served.idle(timeout=0.5) < 0.5


@pytest.mark.parametrize("kind", ["lengths", "poses"])
def test_a_set_cancel_event_stops_the_session_at_the_next_frame(prototype, kind):
    """LiveSession.handle(msg, progress, cancel): the event set during the first
    progress report ends the job there (no further step), with a 'cancelled' error
    reply; a poses file stops in its inverse kinematics as well."""
    s = LiveSession(prototype)
    if kind == "lengths":
        msg = long_simulation()
    else:
        rows = "\n".join(f"{t * 0.01:.2f},{t * 0.001:.4f},0,406,0,0,0" for t in range(5001))
        msg = {"type": "simulate", "kind": "poses", "dt_s": 0.01,
               "csv": "time_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n" + rows}
    cancel, seen = threading.Event(), []

    def progress(done, total):
        seen.append(done)
        cancel.set()
    t0 = time.perf_counter()
    r = s.handle(dict(msg, id=3), progress, cancel)
    assert r == {"type": "error", "error": "cancelled", "cancelled": True, "id": 3}
    assert len(seen) == 1 and time.perf_counter() - t0 < 5.0
    assert s.handle(ik((0, 1, 400)))["status"] == "ok"           # and the session goes on


def test_an_animation_is_encoded_frame_by_frame_and_stops_when_cancelled(prototype):
    """serve._encoded gives the same text as one json.dumps of the reply (frames
    encoded one by one, so that a cancel stops it between frames) and None once the
    cancel event is set; html_view.animation_data's check stops the conversion."""
    from pcm.app import serve
    from pcm.app.html_view import animation_data
    from pcm.solver import dynamics
    r = LiveSession(prototype).handle(dict(long_simulation(10), id="x"))
    cancel = threading.Event()
    assert serve._encoded(r, cancel) == serve._reply_text(r)
    cancel.set()
    assert serve._encoded(r, cancel) is None
    sim = dynamics.simulate(prototype, np.full(6, 0.406), 0.01, 0.05)
    calls = []

    def check():
        calls.append(1)
        if len(calls) > 3:
            raise KeyError("stop")
    with pytest.raises(KeyError):
        animation_data(sim, check=check)
    assert len(calls) == 4


def test_one_job_per_connection_the_newest_waiting_message_wins(served):
    """While a simulation runs, a move waits; a newer move supersedes it (answered
    'superseded' at once, naming the newer id); the newest is answered after the
    simulation, with its own id."""
    with served.connect() as ws:
        ws.send(json.dumps(dict(long_simulation(300), id="sim")))
        ws.send(json.dumps(ik((1, 0, 400), id="a")))
        ws.send(json.dumps(ik((2, 0, 400), id="b")))
        replies = []
        while not replies or replies[-1].get("id") != "b":
            replies.append(json.loads(ws.recv(timeout=120)))
    kinds = [(r["type"], r["id"]) for r in replies if r["type"] != "progress"]
    assert kinds == [("superseded", "a"), ("animation", "sim"), ("state", "b")], kinds
    assert next(r for r in replies if r["type"] == "superseded")["by"] == "b"
    assert replies[-1]["status"] == "ok"
    assert replies[-1]["frame"]["pose"]["position_mm"][0] == pytest.approx(2.0, abs=1e-6)


def test_caps_on_simulations_and_connections(served):
    """max_jobs=1: a second simulation elsewhere gets a busy reply while moves are still
    answered; max_connections=4: a fifth connection gets a busy reply and is closed
    (1013)."""
    with served.connect() as a, served.connect() as b:
        a.send(json.dumps(long_simulation()))
        assert json.loads(a.recv(timeout=60))["type"] == "progress"
        r = exchange(b, dict(long_simulation(), id=7))
        assert r["type"] == "busy" and "--max-jobs 1" in r["error"] and r["id"] == 7
        t0 = time.monotonic()
        assert exchange(b, ik((3, 0, 400)))["status"] == "ok"
        assert time.monotonic() - t0 < 0.5
        with served.connect() as c, served.connect() as d:
            with served.connect() as e:
                r = json.loads(e.recv(timeout=30))
                assert r["type"] == "busy" and "--max-connections 4" in r["error"]
                with pytest.raises(ConnectionClosed) as closed:
                    e.recv(timeout=30)
                assert closed.value.rcvd.code == 1013
            assert exchange(c, {"type": "hello"})["type"] == "scene"
            assert exchange(d, {"type": "hello"})["type"] == "scene"
    served.idle()
    with served.connect() as ws:                       # the slots are free again
        assert exchange(ws, dict(long_simulation(5)))["type"] in ("progress", "animation")


# --- every message gets a reply -------------------------------------------------------

HOSTILE = [
    ('{"type": "ik", "position_mm": [1e308, 0, 400], "rotation_deg": [0, 0, 0]}',
     "position_mm: out of range"),
    ('{"type": "fk", "lengths_mm": [1e-300, 406, 406, 406, 406, 406]}',
     "lengths_mm: out of range"),
    ('{"type": "ik", "position_mm": [0, 0, 400], "rotation_deg": [0, 0, 0], '
     '"force_N": [1e30, 0, 0]}', "force_N: out of range"),
    ('{"type": "ik", "position_mm": [0, 0, 400], "rotation_deg": [0, 0, 0], '
     '"moment_Nmm": [0, 0, 1e300]}', "moment_Nmm: out of range"),
    ('{"type": "ik", "position_mm": [0, 0, 400], "rotation_deg": [1e300, 0, 0]}',
     "rotation_deg: out of range"),
    ('{"type": "ik", "position_mm": [0, 0, 400], "rotation_deg": [0, 0, 0], "id": 1e400}',
     "id: expected a JSON value without NaN"),
    ('{"type": "ik", "position_mm": [0, 0, 400], "rotation_deg": [0, 0, 0], "id": NaN}',
     "id: expected a JSON value without NaN"),
    ('{"type": "ik", "position_mm": [0, 0, 400], "rotation_deg": [0, 0, 0], "id": -Infinity}',
     "id: expected a JSON value without NaN"),
    ('{"type": "ik", "position_mm": [0, 0, 400], "rotation_deg": [0, 0, 0], "id": "%s"}'
     % ("x" * 2000), "id: at most"),
    ('{"type": "ik", "position_mm": [0, 0, %s], "rotation_deg": [0, 0, 0]}' % ("9" * 400),
     "position_mm: expected finite numbers"),
    ('{"type": "fk", "lengths_mm": [1e400, 406, 406, 406, 406, 406]}',
     "lengths_mm: expected finite numbers"),
    ('{"type": "simulate", "kind": "lengths", "csv": "%s", "dt_s": 5e-324}'
     % lengths_csv(1).replace("\n", "\\n"), "duration_s / dt_s: at most 5000"),
    ('{"type": "simulate", "kind": "lengths", "csv": "%s", "dt_s": %s}'
     % (lengths_csv(1).replace("\n", "\\n"), "1" + "0" * 400), "dt_s: expected a positive"),
]


@pytest.mark.parametrize("text, error", HOSTILE, ids=[e for _, e in HOSTILE])
def test_hostile_messages_get_an_error_naming_the_field(served, text, error):
    """Each message of the issue's list (and its kin) is answered with a bad-message
    error naming the field, and the connection goes on: the next move is answered."""
    with served.connect() as ws:
        r = exchange(ws, text)
        assert r["type"] == "error" and r["error"].startswith("bad message: " + error), r
        assert exchange(ws, ik((0, 4, 400), id=2))["status"] == "ok"


#: Values a field may be given: numbers of every kind (huge, tiny, non-finite, huge
#: integers), wrong types, lists of the wrong length.
ANY = st.one_of(st.none(), st.booleans(), st.integers(min_value=-10**400, max_value=10**400),
                st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20),
                st.sampled_from([1e308, -1e308, 1e-300, 5e-324, 0.0, -0.0, 406.0, 400]))
NUMBER = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.integers(min_value=-10**400, max_value=10**400),
                   st.sampled_from([0.0, 406.0, 1.0, -1.0, 1e-300, 1e300]))
VECTOR = st.one_of(ANY, st.lists(NUMBER, min_size=0, max_size=7),
                   st.lists(st.one_of(NUMBER, ANY), min_size=3, max_size=3),
                   st.lists(st.floats(-500, 500), min_size=6, max_size=6),
                   st.lists(st.floats(-50, 450), min_size=3, max_size=3))
FIELDS = {"position_mm": VECTOR, "rotation_deg": VECTOR, "force_N": VECTOR,
          "moment_Nmm": VECTOR, "lengths_mm": VECTOR,
          "kind": st.one_of(ANY, st.sampled_from(["lengths", "poses"])),
          "csv": st.one_of(ANY, st.sampled_from(
              ["", "time_s\n0\n", lengths_csv(0.02), lengths_csv(0.02).replace("410", "nan"),
               "time_s,x,y,z,rx,ry,rz\n0,0,0,406,0,0,0\n0.02,1,0,406,0,0,0\n"])),
          "dt_s": st.one_of(NUMBER, st.sampled_from([0.005, 0.01, 1e-300])),
          "duration_s": st.one_of(NUMBER, st.sampled_from([0.01, 1e300])),
          "id": st.one_of(ANY, st.lists(ANY, max_size=3),
                          st.dictionaries(st.text(max_size=3), ANY, max_size=2))}
MESSAGES = st.one_of(
    ANY, st.lists(ANY, max_size=3),
    st.fixed_dictionaries({"type": st.one_of(ANY, st.sampled_from(
        ["hello", "ik", "fk", "simulate"]))}, optional=FIELDS))


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(msg=MESSAGES)
def test_handle_never_raises(prototype, msg):
    """Over the message schema (every field any value, the known types and others):
    LiveSession.handle returns a reply with a type, the id echoed when it can be
    (else None), that encodes as JSON without NaN; a bad field's error names a field."""
    s = _session(prototype)
    r = s.handle(msg)
    text = json.dumps(r, allow_nan=False)
    assert isinstance(r, dict) and r["type"] in ("scene", "state", "animation", "error")
    if r["type"] == "error":
        assert not r["error"].startswith("internal error"), (msg, r)
        head = r["error"].removeprefix("bad message: ").split(":")[0]
        assert head in set(FIELDS) | {"type", "duration_s / dt_s", "simulate"} \
            or head.startswith("expected a JSON object"), r["error"]
    assert len(text) < 50_000_000


_SESSIONS = {}


def _session(design):
    if "s" not in _SESSIONS:
        _SESSIONS["s"] = LiveSession(design)
    return _SESSIONS["s"]


# --- the six clients of the issue, against pcm serve in its own process ---------------

def _proc_stats(pid) -> tuple[float, float]:
    """(CPU seconds so far, resident memory MB) of process ``pid`` (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / 100.0       # utime, stime (clock ticks)
    rss = next(int(line.split()[1]) for line in
               Path(f"/proc/{pid}/status").read_text().splitlines()
               if line.startswith("VmRSS:")) / 1024
    return cpu, rss


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_six_clients_that_disconnect_leave_no_work_behind():
    """Six clients start 5,000-frame simulations (all six run: --max-jobs 6), read
    their progress for 3 s and disconnect; meanwhile a seventh client's moves are each
    answered within 0.5 s; 2 s later the server uses no CPU (< 5% over 1 s), its
    memory is within 100 MB of what it was idle, and its log has no traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "pcm.app.cli", "serve", "--port", "0",
                             "--max-jobs", "6"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    try:
        line = proc.stdout.readline()
        assert "?token=" in line, (line, proc.stderr.read()[-3000:])
        url = line.split(" on ", 1)[1].split()[0]
        base, token = url.split("/?token=")
        ws_url = f"{base.replace('http://', 'ws://')}/ws?token={token}"
        with connect(ws_url, max_size=None) as ws:        # warm: a short simulation
            ws.send(json.dumps(long_simulation(20)))
            while json.loads(ws.recv(timeout=300))["type"] == "progress":
                pass
            assert exchange(ws, ik((1, 1, 400)))["status"] == "ok"
        time.sleep(1.0)
        _, idle_mb = _proc_stats(proc.pid)
        with contextlib.ExitStack() as stack:    # six at once, then all gone
            six = [stack.enter_context(connect(ws_url, max_size=None)) for _ in range(6)]
            for ws in six:
                ws.send(json.dumps(long_simulation()))
            started = [json.loads(ws.recv(timeout=60))["type"] for ws in six]
            t_end = time.monotonic() + 3.0
            while time.monotonic() < t_end:
                for ws in six:
                    with contextlib.suppress(TimeoutError):
                        while True:
                            ws.recv(timeout=0.001)
                time.sleep(0.05)
            _, running_mb = _proc_stats(proc.pid)
        assert started == ["progress"] * 6, started
        t_gone = time.monotonic()
        worst = 0.0
        with connect(ws_url, max_size=None) as ws:
            k = 0
            while time.monotonic() - t_gone < 2.0:
                t0 = time.monotonic()
                r = exchange(ws, ik((5 * math.cos(k), 5 * math.sin(k), 400), id=k))
                worst = max(worst, time.monotonic() - t0)
                assert r["status"] == "ok" and r["id"] == k
                k += 1
        cpu0, _ = _proc_stats(proc.pid)
        time.sleep(1.0)
        cpu1, rss = _proc_stats(proc.pid)
        print(f"seventh client: {k} moves, slowest {1e3 * worst:.0f} ms; CPU after "
              f"{cpu1 - cpu0:.2f} s/s; memory {idle_mb:.0f} MB idle, {running_mb:.0f} MB "
              f"running, {rss:.0f} MB after")
        assert worst < 0.5
        assert cpu1 - cpu0 < 0.05
        assert rss - idle_mb < 100
    finally:
        proc.send_signal(2)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
    err = proc.stderr.read()
    assert "Traceback" not in err and "Exception" not in err, err[-3000:]
