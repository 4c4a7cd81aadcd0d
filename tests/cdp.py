"""A minimal client of the Chrome DevTools Protocol over ``--remote-debugging-pipe``
(standard library only), for tests that interact with a page in headless Chromium.

Messages are JSON objects separated by NUL bytes; Chromium reads commands on its fd 3
and writes replies and events on its fd 4. Every read has a deadline, so a hung browser
fails the test instead of hanging it.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import subprocess
import time


#: Headless, no GPU: WebGL on SwiftShader (software), which Chromium only offers when
#: asked (--enable-unsafe-swiftshader; fine for the tests' own local pages); no
#: background connections (this machine's network is closed).
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                  "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync")
#: Chromium's own notice about software WebGL, not output of the page (see test_html).
SOFTWARE_GL_NOTICE = "GL Driver Message (OpenGL, Performance"


class Browser:
    """Headless Chromium with one page; ``call`` sends a command to it and returns the
    result; ``events`` collects every event received (console calls, exceptions, ...)."""

    def __init__(self, exe, profile_dir, width=800, height=600, timeout=60.0):
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        # the child's ends moved to fds >= 10 (never 3 or 4), then bash makes them
        # Chromium's fds 3 and 4 and execs it
        ends = [fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_child_r, from_child_w)]
        os.close(to_child_r)
        os.close(from_child_w)
        wire = f'exec "$0" "$@" 3<&{ends[0]} 4>&{ends[1]}'
        self.proc = subprocess.Popen(
            ["/bin/bash", "-c", wire, str(exe), *CHROMIUM_FLAGS, "--remote-debugging-pipe",
             f"--user-data-dir={profile_dir}", f"--window-size={width},{height}",
             "about:blank"],
            pass_fds=ends, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        for fd in ends:
            os.close(fd)
        self.timeout = timeout
        self.events: list[dict] = []
        self._buf = b""
        self._id = 0
        self._session = None
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self._session = self.call("Target.attachToTarget", targetId=target,
                                  flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            self.call(f"{domain}.enable")

    def call(self, method, **params):
        """Send one command (to the page once attached) and return its result."""
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if self._session:
            msg["sessionId"] = self._session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + self.timeout
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def _read(self, deadline) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_child], [], [], left)[0]:
                raise TimeoutError("no reply from Chromium")
            chunk = os.read(self._from_child, 1 << 16)
            if not chunk:
                raise EOFError("Chromium closed the pipe")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def evaluate(self, expression):
        """Value of a JavaScript expression in the page (promises awaited)."""
        r = self.call("Runtime.evaluate", expression=expression, awaitPromise=True,
                      returnByValue=True)
        return r["result"].get("value")

    def open(self, url, marker="document.body && document.body.dataset.rendered === '1'"):
        """Load ``url`` and wait until the JavaScript expression ``marker`` is true."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + self.timeout
        while not self.evaluate(marker):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url}: {marker} never became true")
            time.sleep(0.05)

    def next_frame(self):
        """Wait until the page has drawn the frames its events asked for."""
        self.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")

    def screenshot(self, path):
        data = self.call("Page.captureScreenshot", format="png")["data"]
        with open(path, "wb") as f:
            f.write(base64.b64decode(data))

    def mouse(self, kind, x, y, **extra):
        self.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, **extra)

    def drag(self, start, end, steps=10):
        """A left-button drag from ``start`` to ``end`` (CSS px) in ``steps`` moves."""
        (x0, y0), (x1, y1) = start, end
        self.mouse("mousePressed", x0, y0, button="left", buttons=1, clickCount=1)
        for k in range(1, steps + 1):
            self.mouse("mouseMoved", x0 + (x1 - x0) * k / steps, y0 + (y1 - y0) * k / steps,
                       button="left", buttons=1)
        self.mouse("mouseReleased", x1, y1, button="left", buttons=0, clickCount=1)

    def problems(self) -> list:
        """Console errors and warnings, uncaught exceptions and error log entries so far."""
        out = []
        for e in self.events:
            method, p = e.get("method"), e.get("params", {})
            if method == "Runtime.exceptionThrown":
                out.append(p["exceptionDetails"].get("exception", {}).get("description")
                           or p["exceptionDetails"].get("text"))
            elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "warning",
                                                                           "assert"):
                out.append(f"console.{p['type']}: {p.get('args')}")
            elif method == "Log.entryAdded" and p["entry"].get("level") == "error":
                out.append(f"log: {p['entry'].get('text')}")
        return out

    def close(self):
        self._session = None               # Browser.close goes to the browser itself
        try:
            self.call("Browser.close")
        except (OSError, RuntimeError, TimeoutError, EOFError):
            pass
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._to_child)
        os.close(self._from_child)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
