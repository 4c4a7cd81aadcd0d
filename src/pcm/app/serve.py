"""``pcm serve``: the live view as a local web app (starlette on uvicorn).

``GET /?token=TOKEN`` is the live page (:func:`pcm.app.html_view.live_page`: the three.js
view of :mod:`pcm.app.html_view` plus the controls of ``html_live.js``); ``/ws?token=TOKEN`` is
a WebSocket on which each browser tab gets its own :class:`pcm.app.live.LiveSession`.

Who may use it. Only the page the server itself serves:

- every request's ``Host`` must be the address the server listens on (``127.0.0.1``,
  ``localhost`` or ``[::1]`` and the port; with ``allow_remote``, also the address given
  and, for a wildcard address, this machine's names): no DNS rebinding;
- a WebSocket handshake that carries an ``Origin`` (a browser's always does) must come
  from that same address (``http://127.0.0.1:PORT``, ...); ``Origin: null`` is refused;
- the page and the socket need the per-process random token (``secrets``, 32 bytes)
  printed with the address, as Jupyter's; the page reads it from its own URL;
- the page is sent with a Content-Security-Policy allowing only its own inline scripts
  and style (a nonce per response) and its WebSocket, ``X-Frame-Options: DENY`` and
  ``Referrer-Policy: no-referrer``.

Anything else is refused with HTTP 403 and one log line (``pcm.serve`` logger).

Work is bounded. Messages are JSON text frames. Each connection runs one job at a time
(a message's solve or simulation, in a worker thread, off the event loop); a message
that arrives while one runs waits, and a newer one supersedes it (the waiting one is
answered ``{"type": "superseded", "id": ..., "by": ...}`` at once). Replies to jobs come
in order; a frame that is not JSON or not text is answered at once with an error. At most
``max_connections`` connections (default :data:`MAX_CONNECTIONS`) are open: one more gets
``{"type": "busy"}`` and is closed (code 1013). At most ``max_jobs`` simulations (default
:data:`MAX_JOBS`, the long jobs) run at once across the server: one more is answered
``{"type": "busy", "error": "busy: ..."}`` (try again later); moves (hello, ik, fk: one
solve each, milliseconds) are not counted, so a tab stays live while others simulate:
they take turns on :data:`MOVE_WORKERS` threads shared by all connections (the solves
hold the GIL; more threads would only hand it to and fro). A disconnect cancels the
connection's job at its next simulation frame (:class:`pcm.app.live.Cancelled`; the
frames' conversion and encoding stop too) and drops what waited, quietly; the memory a
simulation took is handed back to the system when it ends. The server binds to
127.0.0.1 unless told otherwise; another address needs ``allow_remote``. Ctrl-C stops
it (uvicorn's graceful shutdown).
"""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import math
import secrets
import socket
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from urllib.parse import parse_qs

from ..analysis.reference import with_reference
from ..model.design import Design
from ..model.limits import ParameterError, check_range
from .extras import require
from .live import BadMessage, LiveSession, _ident
from ..io.progress import REDRAW_S

__all__ = ["create_app", "run", "MAX_CONNECTIONS", "MAX_JOBS", "RUN_OPTIONS"]

MAX_MESSAGE = 4 * 1024 * 1024      # bytes of one WebSocket message (a simulate CSV)
#: Default cap on open WebSocket connections (``--max-connections``).
MAX_CONNECTIONS = 8
#: Default cap on simulations running at once across the server (``--max-jobs``).
MAX_JOBS = 2
#: Worker threads answering moves (hello, ik, fk) for all connections, in turn.
MOVE_WORKERS = 2
#: The keyword arguments of :func:`run` that ``pcm serve``'s options of the same name give.
RUN_OPTIONS = ("host", "port", "allow_remote", "max_connections", "max_jobs")
LOOPBACK = ("127.0.0.1", "localhost", "::1")
WILDCARD = ("", "0.0.0.0", "::")
#: Headers of every HTTP response (the page adds its Content-Security-Policy).
HEADERS = {"X-Frame-Options": "DENY", "Referrer-Policy": "no-referrer",
           "X-Content-Type-Options": "nosniff", "Cache-Control": "no-store"}
log = logging.getLogger("pcm.serve")
_NOTHING = object()                # no message waiting (None is a message: JSON null)


def _reply_text(reply: dict) -> str:
    try:
        return json.dumps(reply, allow_nan=False, separators=(",", ":"))
    except (ValueError, TypeError):         # never a dead connection for a reply
        return json.dumps({"type": "error", "id": None, "error": "internal error: reply "
                           "not encodable"})


def _names(host: str) -> set[str]:
    """The host names (lower case, IPv6 in brackets) a server bound to ``host`` answers
    as: loopback's, ``host``'s and, for a wildcard address, this machine's."""
    names = set(LOOPBACK) | {host}
    if host in WILDCARD:
        names |= {socket.gethostname(), socket.getfqdn()}
        try:
            names |= set(socket.gethostbyname_ex(socket.gethostname())[2])
        except OSError:
            pass
    return {f"[{n}]" if ":" in n else n.lower() for n in names if n}


def _split_host(text: str) -> tuple[str, str | None]:
    """``name[:port]`` (IPv6 in brackets) as (lower-case name, port or None)."""
    text = text.strip().lower()
    if text.startswith("["):
        name, _, rest = text.partition("]")
        return name + "]", rest[1:] if rest.startswith(":") else None
    name, sep, port = text.rpartition(":")
    return (name, port) if sep else (text, None)


def create_app(design: Design, *, token: str | None = None, host: str = "127.0.0.1",
               port: int | None = None, max_connections: int = MAX_CONNECTIONS,
               max_jobs: int = MAX_JOBS) -> _Guarded:
    """The ASGI application serving ``design``: solves its start state once (the
    design's nominal equilibrium, :class:`pcm.app.live.LiveSession`), then answers. Needs
    the ``serve`` extra (:class:`pcm.app.extras.MissingExtra` otherwise).

    token : the secret the page and the socket need (``?token=``); default a new random
    one, ``app.state.token``. host, port : the address served (the ``Host`` and
    ``Origin`` accepted; port None: any). max_connections : WebSocket connections open at
    once; max_jobs : simulations running at once (see the module doc).
    ``app.state.work`` counts ``connections``, ``jobs`` (running in a worker thread) and
    ``simulations`` as they are now."""
    require("serve", "pcm.app.serve.create_app (the live view)")
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, PlainTextResponse, Response
    from starlette.routing import Route, WebSocketRoute

    from . import html_view
    token = secrets.token_urlsafe(32) if token is None else token
    names = _names(host)
    first = LiveSession(design)
    marker = secrets.token_hex(16)          # where each response's nonce goes
    page = html_view.live_page(first.handle({"type": "hello"}), nonce=marker).split(marker)
    work = {"connections": 0, "jobs": 0, "simulations": 0}
    # the solves hold the GIL: more threads than this only hand it to and fro (six tabs
    # moving at once answered a third as many moves in all on 6 threads as on 2)
    moves = ThreadPoolExecutor(max_workers=MOVE_WORKERS, thread_name_prefix="pcm-move")
    sims = ThreadPoolExecutor(max_workers=max_jobs, thread_name_prefix="pcm-simulate")
    sim_lock = threading.Lock()

    def ours(where: str) -> bool:
        """Whether ``name[:port]`` is this server's address."""
        name, got = _split_host(where)
        return name in names and (port is None or got == str(port)
                                  or (got is None and port == 80))

    def refusal(scope) -> str | None:
        """Why a request is refused (None: it is not)."""
        headers = {k.decode("latin-1"): v.decode("latin-1") for k, v in scope["headers"]}
        if not ours(headers.get("host", "")):
            return f"Host {headers.get('host')!r} is not this server's address"
        origin = headers.get("origin")
        if scope["type"] == "websocket" and origin is not None:
            scheme, _, where = origin.partition("://")
            if scheme != "http" or not ours(where):
                return f"Origin {origin!r} is not this page's"
        if scope["path"] in ("/", "/ws"):
            given = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token")
            if not given or not hmac.compare_digest(given[0].encode(), token.encode()):
                return "no token or a wrong one (open the address pcm serve printed)"
        return None

    async def index(request):
        nonce = secrets.token_urlsafe(16)
        where = request.headers["host"]
        csp = (f"default-src 'none'; script-src 'nonce-{nonce}'; style-src 'nonce-{nonce}'; "
               f"connect-src ws://{where}; img-src 'self' data: blob:; base-uri 'none'; "
               f"form-action 'none'; frame-ancestors 'none'")
        return HTMLResponse(nonce.join(page), headers={"Content-Security-Policy": csp})

    async def favicon(request):
        return Response(status_code=204)

    async def session(ws):
        await ws.accept()
        if work["connections"] >= max_connections:
            log.warning("refused a connection: %d open (--max-connections)",
                        work["connections"])
            await ws.send_text(_reply_text({"type": "busy", "id": None, "error":
                                            f"busy: {work['connections']} connections open "
                                            f"(pcm serve --max-connections "
                                            f"{max_connections}); try again later"}))
            await ws.close(code=1013, reason="busy")
            return
        work["connections"] += 1
        try:
            await _Connection(ws, LiveSession(design, first.good)).serve()
        finally:
            work["connections"] -= 1

    class _Connection:
        """One socket: a reader (this coroutine) and one job at a time."""

        def __init__(self, ws, live):
            self.ws, self.live = ws, live
            self.loop = asyncio.get_running_loop()
            self.cancel = threading.Event()      # set on disconnect: stops the job
            self.pending = _NOTHING              # the newest message waiting
            self.runner = None                   # the task running this socket's jobs
            self.lock = asyncio.Lock()
            self.open = True

        async def send(self, text: str) -> None:
            if not self.open:
                return
            try:
                async with self.lock:
                    await self.ws.send_text(text)
            except Exception:  # noqa: BLE001 - the client went away: quietly
                self.open = False
                self.cancel.set()

        async def serve(self) -> None:
            try:
                while True:
                    event = await self.ws.receive()
                    if event["type"] == "websocket.disconnect":
                        break
                    await self.take(event)
            except Exception:  # noqa: BLE001 - a broken connection ends quietly
                pass
            finally:
                self.open = False
                self.cancel.set()
                self.pending = _NOTHING
                if self.runner is not None:
                    self.runner.cancel()

        async def take(self, event) -> None:
            text = event.get("text")
            if text is None:
                await self.send(_reply_text({"type": "error", "id": None, "error":
                                             "bad message: expected JSON text, got a "
                                             "binary frame"}))
                return
            try:
                msg = json.loads(text)
            except (ValueError, RecursionError) as e:
                await self.send(_reply_text({"type": "error", "id": None, "error":
                                             f"bad message: not JSON ({e})"}))
                return
            if self.runner is None:              # nothing runs: this one starts now
                self.runner = asyncio.create_task(self.run_jobs(msg))
                return
            if self.pending is not _NOTHING:
                await self.send(_reply_text({"type": "superseded",
                                             "id": _echo(self.pending),
                                             "by": _echo(msg)}))
            self.pending = msg

        async def run_jobs(self, msg) -> None:
            """``msg``'s job, then the one waiting (if any) and so on."""
            try:
                while self.open:
                    await self.job(msg)
                    if self.pending is _NOTHING:
                        break
                    msg, self.pending = self.pending, _NOTHING
            finally:
                self.runner = None

        async def job(self, msg) -> None:
            simulation = isinstance(msg, dict) and msg.get("type") == "simulate"
            if simulation:
                with sim_lock:
                    full = work["simulations"] >= max_jobs
                    work["simulations"] += not full
                if full:
                    await self.send(_reply_text({
                        "type": "busy", "id": _echo(msg), "error":
                        f"busy: {max_jobs} simulation(s) running on this server (pcm "
                        f"serve --max-jobs {max_jobs}); try again when one ends"}))
                    return
            sent = [-math.inf]

            def progress(done, total):
                # one message per REDRAW_S at most (and the last step), not per step
                now = time.monotonic()
                if self.cancel.is_set() or (done < total and now - sent[0] < REDRAW_S):
                    return
                sent[0] = now
                text = _reply_text({"type": "progress", "id": _echo(msg),
                                    "fraction": done / max(total, 1)})
                try:
                    asyncio.run_coroutine_threadsafe(self.send(text), self.loop)
                except RuntimeError:             # the loop is closed: the server stops
                    self.cancel.set()

            def task():
                with sim_lock:
                    work["jobs"] += 1
                try:
                    reply = self.live.handle(msg, progress, self.cancel)
                    return _encoded(reply, self.cancel)
                finally:
                    with sim_lock:
                        work["jobs"] -= 1

            def ended(_future):
                # run or cancelled before it ran: the simulation's slot is free again
                if simulation:
                    with sim_lock:
                        work["simulations"] -= 1
                    _trim()

            future = (sims if simulation else moves).submit(task)
            future.add_done_callback(ended)
            text = await asyncio.wrap_future(future)
            if text is not None:
                await self.send(text)

    async def guard(scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await app(scope, receive, send)
        why = refusal(scope)
        if why is None:
            async def send_headers(message):
                if message["type"] == "http.response.start":
                    message = dict(message, headers=list(message.get("headers", [])) + [
                        (k.lower().encode(), v.encode()) for k, v in HEADERS.items()])
                await send(message)
            return await app(scope, receive, send_headers)
        client = scope.get("client") or ("?", 0)
        log.warning("refused %s %s from %s: %s", "WebSocket" if scope["type"] ==
                    "websocket" else scope.get("method", "GET"), scope["path"], client[0], why)
        body = PlainTextResponse(f"403 Forbidden: {why}\n", status_code=403, headers=HEADERS)
        if scope["type"] == "http":
            return await body(scope, receive, send)
        await receive()                              # websocket.connect
        if "websocket.http.response" in scope.get("extensions", {}):
            return await body(scope, receive, send)   # starlette sends it as a denial
        await send({"type": "websocket.close", "code": 1008})   # HTTP 403 before accept

    app = Starlette(routes=[Route("/", index), Route("/favicon.ico", favicon),
                            WebSocketRoute("/ws", session)])
    app.state.token, app.state.work = token, work
    return _Guarded(guard, app.state)


class _Guarded:
    """What :func:`create_app` returns: an ASGI application that is ``call`` (the
    checks in front of the starlette app) with that app's ``state`` (``token``,
    ``work``)."""

    def __init__(self, call, state):
        self._call, self.state = call, state

    async def __call__(self, scope, receive, send):
        return await self._call(scope, receive, send)


def _encoded(reply: dict, cancel) -> str | None:
    """The reply's JSON text, None once ``cancel`` is set: an animation's frames are
    encoded one by one, so that a disconnect stops that too (5,000 frames: 27 MB,
    0.7 s)."""
    frames = reply.get("scene", {}).get("frames") if reply.get("type") == "animation" \
        else None
    if cancel.is_set():
        return None
    if not isinstance(frames, list):
        return _reply_text(reply)
    marker = json.dumps(secrets.token_hex(16))
    head, tail = _reply_text(dict(reply, scene=dict(reply["scene"], frames=json.loads(
        marker)))).split(marker)
    parts = []
    for frame in frames:
        if cancel.is_set():
            return None
        try:
            parts.append(json.dumps(frame, allow_nan=False, separators=(",", ":")))
        except (ValueError, TypeError):
            return _reply_text({"type": "error", "id": reply.get("id"), "error":
                                "internal error: a frame not encodable"})
    return f"{head}[{','.join(parts)}]{tail}"


def _echo(msg):
    """The id to echo for ``msg`` (None if it has none that can be echoed:
    :func:`pcm.app.live._ident`)."""
    try:
        return _ident(msg.get("id") if isinstance(msg, dict) else None)
    except BadMessage:
        return None


def _trim() -> None:
    """Hand freed memory back to the system after a simulation (glibc's malloc_trim;
    nothing elsewhere): its frames are many small blocks the allocator would keep."""
    import gc
    gc.collect()
    try:
        import ctypes
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass


class _Stderr(logging.StreamHandler):
    """The server's log lines on whatever sys.stderr is when they are written."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value):
        pass


def run(design: Design, host: str = "127.0.0.1", port: int = 8000, *, position=None,
        rotation=None, lengths=None, allow_remote: bool = False,
        max_connections: int = MAX_CONNECTIONS, max_jobs: int = MAX_JOBS) -> int:
    """Serve ``design`` on ``host``:``port`` (0: a free port) until Ctrl-C; prints the
    address with its token (``http://127.0.0.1:PORT/?token=...``) on stdout when it
    listens. Returns 0 after a clean stop. Raises :class:`pcm.app.extras.MissingExtra`
    without the ``serve`` extra; ParameterError for a port outside 0..65535, an address
    that cannot be bound (``host`` or ``port``), a ``host`` other than loopback without
    ``allow_remote`` (which then warns on stderr: whoever reaches it with the token can
    use the page, over unencrypted http), ``max_connections`` outside 1..1000 or
    ``max_jobs`` outside 1..64. position, rotation, lengths : the start state's reference
    (m, rad, m) in place of ``[nominal]`` (:func:`pcm.analysis.reference.with_reference`;
    a DesignError without either). See the module doc for the security model and caps."""
    check_range("port", port, 0, 65535)
    check_range("max_connections", max_connections, 1, 1000)
    check_range("max_jobs", max_jobs, 1, 64)
    design = with_reference(design, position, rotation, lengths)
    if host not in LOOPBACK:
        if not allow_remote:
            raise ParameterError("host", f"{host!r} is not this machine's loopback "
                                         f"(127.0.0.1, localhost, ::1): give --allow-remote "
                                         f"to listen on it knowingly")
        print(f"pcm serve: listening on {host}: whoever reaches this machine and has the "
              f"token can use the page (plain http, not encrypted)", file=sys.stderr)
    require("serve", "pcm serve (the live view)")
    import uvicorn
    if not any(isinstance(h, _Stderr) for h in log.handlers):
        handler = _Stderr()
        handler.setFormatter(logging.Formatter("pcm serve: %(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(128)      # connections wait in the backlog until uvicorn takes them
    except OSError as e:
        sock.close()
        raise ParameterError("host" if isinstance(e, socket.gaierror) else "port",
                             f"cannot listen on {host}:{port} ({e.strerror or e})") from None
    try:
        print("pcm serve: solving the start state...", file=sys.stderr, flush=True)
        try:
            app = create_app(design, host=host, port=sock.getsockname()[1],
                             max_connections=max_connections, max_jobs=max_jobs)
        except KeyboardInterrupt:
            print("pcm serve: stopped", file=sys.stderr, flush=True)
            return 0
        shown = f"[{host}]" if family == socket.AF_INET6 else host
        print(f"pcm serve: {design.name} on http://{shown}:{sock.getsockname()[1]}/"
              f"?token={app.state.token} (Ctrl-C stops)", flush=True)
        # hand the GIL between the event loop and a tab's solver thread within 0.5 ms,
        # not Python's default 5 ms (a waiting answer would wait for it)
        sys.setswitchinterval(5e-4)
        config = uvicorn.Config(app, log_level="warning", ws_max_size=MAX_MESSAGE,
                                lifespan="off")
        try:
            uvicorn.Server(config).run(sockets=[sock])
        except KeyboardInterrupt:
            # uvicorn shuts down gracefully on SIGINT, then raises the signal again (as
            # KeyboardInterrupt, or before its handlers are installed): a clean stop here
            pass
    finally:
        sock.close()
    print("pcm serve: stopped", file=sys.stderr, flush=True)
    return 0
