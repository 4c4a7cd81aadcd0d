"""``pcm serve``: the live view as a local web app (starlette on uvicorn).

``GET /`` is the live page (:func:`pcm.app.html_view.live_page`: the three.js view of
:mod:`pcm.app.html_view` plus the controls of ``live.js``); ``/ws`` is a WebSocket on which
each browser tab gets its own :class:`pcm.app.live.LiveSession`. Messages are JSON text
frames, one reply per message, in order; the solves run in a worker thread, off the
event loop, so that several tabs and the server's own work go on while one solves. A
message that is not JSON, not text or not understood gets an ``{"type": "error"}``
reply and the connection stays open. The server binds to 127.0.0.1 unless told
otherwise; Ctrl-C stops it (uvicorn's graceful shutdown).
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import sys
import time
from concurrent.futures import ThreadPoolExecutor

from ..analysis.reference import with_reference
from ..model.design import Design
from ..model.limits import ParameterError, check_range
from .extras import require
from .live import LiveSession
from ..io.progress import REDRAW_S

__all__ = ["create_app", "run"]

MAX_MESSAGE = 4 * 1024 * 1024      # bytes of one WebSocket message (a simulate CSV)


def _reply_text(reply: dict) -> str:
    return json.dumps(reply, allow_nan=False, separators=(",", ":"))


def create_app(design: Design):
    """The ASGI application serving ``design``: solves its start state once (the
    design's nominal equilibrium, :class:`pcm.app.live.LiveSession`), then answers. Needs
    the ``serve`` extra (:class:`pcm.app.extras.MissingExtra` otherwise)."""
    require("serve", "pcm.app.serve.create_app (the live view)")
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, Response
    from starlette.routing import Route, WebSocketRoute
    from starlette.websockets import WebSocketDisconnect

    from . import html_view
    first = LiveSession(design)
    page = html_view.live_page(first.handle({"type": "hello"}))

    async def index(request):
        return HTMLResponse(page)

    async def favicon(request):
        return Response(status_code=204)

    async def session(ws):
        await ws.accept()
        live = LiveSession(design, first.good)
        loop = asyncio.get_running_loop()
        # one worker thread per tab: its solves in order, off the event loop
        worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pcm-live")
        try:
            while True:
                event = await ws.receive()
                if event["type"] == "websocket.disconnect":
                    break
                text = event.get("text")
                if text is None:
                    await ws.send_text(_reply_text({"type": "error", "id": None, "error":
                                                    "bad message: expected JSON text, "
                                                    "got a binary frame"}))
                    continue
                try:
                    msg = json.loads(text)
                except (ValueError, RecursionError) as e:
                    await ws.send_text(_reply_text({"type": "error", "id": None, "error":
                                                    f"bad message: not JSON ({e})"}))
                    continue

                sent = [-math.inf]

                def progress(done, total, ws=ws, sent=sent):
                    # one message per REDRAW_S at most (and the last step), not per step
                    now = time.monotonic()
                    if done < total and now - sent[0] < REDRAW_S:
                        return
                    sent[0] = now
                    reply = {"type": "progress", "fraction": done / max(total, 1)}
                    asyncio.run_coroutine_threadsafe(ws.send_text(_reply_text(reply)), loop)

                reply = await loop.run_in_executor(worker, live.handle, msg, progress)
                await ws.send_text(_reply_text(reply))
        except WebSocketDisconnect:
            pass
        finally:
            worker.shutdown(wait=False)

    return Starlette(routes=[Route("/", index), Route("/favicon.ico", favicon),
                             WebSocketRoute("/ws", session)])


def run(design: Design, host: str = "127.0.0.1", port: int = 8000, *, position=None,
        rotation=None, lengths=None) -> int:
    """Serve ``design`` on ``host``:``port`` (0: a free port) until Ctrl-C; prints the
    address on stdout when it listens. Returns 0 after a clean stop. Raises
    :class:`pcm.app.extras.MissingExtra` without the ``serve`` extra; ParameterError for a
    port outside 0..65535 or an address that cannot be bound (``host`` or ``port``). An address other than this
    machine's own is warned about on stderr. position, rotation, lengths : the start
    state's reference (m, rad, m) in place of ``[nominal]``
    (:func:`pcm.analysis.reference.with_reference`; a DesignError without either)."""
    check_range("port", port, 0, 65535)
    design = with_reference(design, position, rotation, lengths)
    if host not in ("127.0.0.1", "localhost", "::1"):
        print(f"pcm serve: listening on {host}: whoever reaches this machine can use the "
              f"page", file=sys.stderr)
    require("serve", "pcm serve (the live view)")
    import uvicorn
    print("pcm serve: solving the start state...", file=sys.stderr, flush=True)
    try:
        app = create_app(design)
    except KeyboardInterrupt:
        print("pcm serve: stopped", file=sys.stderr, flush=True)
        return 0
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
    shown = f"[{host}]" if family == socket.AF_INET6 else host
    print(f"pcm serve: {design.name} on http://{shown}:{sock.getsockname()[1]}/ "
          f"(Ctrl-C stops)", flush=True)
    # hand the GIL between the event loop and a tab's solver thread within 0.5 ms, not
    # Python's default 5 ms (a waiting answer would wait for it)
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
