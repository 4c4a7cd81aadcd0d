"""The resident process itself (see :mod:`pcm.resident`): loads pcm once, then serves
each command in a forked child that takes over the caller's descriptors, folder and
environment and runs :func:`pcm.cli.main`. Started by :func:`pcm.resident.start` as
``python -m pcm.resident_server SOCKET IDLE_MIN``."""

from __future__ import annotations

import os
import signal
import socket
import sys
import time

from .resident import DEFAULT_IDLE_MIN, EXIT_LOST, log_path, ping, receive, remove, send

__all__ = ["serve"]


def _warm() -> None:
    """Import what the commands use and load the kernels a solve needs, once."""
    import contextlib
    import importlib
    import io
    from . import cli
    for name in ("analysis.continuation", "analysis.equilibria", "analysis.loading",
                 "analysis.sensitivity", "analysis.stability", "analysis.workspace",
                 "designinfo", "dynamics", "html_view", "io", "modes", "motion", "plot",
                 "report", "sweep"):
        importlib.import_module(f".{name}", __package__)
    with contextlib.redirect_stdout(io.StringIO()):
        for argv in (["ik", "--position", "0", "0", "400", "--json"],
                     ["fk", "--lengths", *["400"] * 6, "--json"]):
            cli.main(argv)


def serve(path: str, idle_min: float = DEFAULT_IDLE_MIN) -> None:
    """Run the resident process on socket ``path`` until ``idle_min`` minutes pass without
    a command and no child runs, or a stop request or SIGTERM comes."""
    _warm()
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        listener.bind(path)
    except OSError:
        if ping(path) is not None:
            print(f"pcm daemon: another resident process already listens on {path}")
            return
        remove(path)           # left by a process that was killed
        listener.bind(path)
    mine = os.stat(path).st_ino
    listener.listen(16)
    listener.settimeout(1.0)
    stopping = []
    signal.signal(signal.SIGTERM, lambda signum, frame: stopping.append(signum))
    children: set[int] = set()
    status = {"pid": os.getpid(), "socket": path, "log": log_path(path),
              "started": time.time(), "idle_min": idle_min, "served": 0}
    last = time.monotonic()
    print(f"pcm daemon: pid {os.getpid()} listening on {path}", flush=True)
    try:
        while not stopping:
            _reap(children)
            if not children and time.monotonic() - last > 60.0 * idle_min:
                print(f"pcm daemon: idle for {idle_min:g} min: stopping", flush=True)
                break
            try:
                conn, _ = listener.accept()
            except (socket.timeout, InterruptedError):
                continue
            last = time.monotonic()
            if _answer(conn, listener, status, children):
                break
    finally:
        listener.close()
        try:
            if os.stat(path).st_ino == mine:      # not a successor's socket
                os.unlink(path)
        except FileNotFoundError:
            pass
        print("pcm daemon: stopped", flush=True)


def _reap(children: set[int]) -> None:
    for pid in list(children):
        done, _ = os.waitpid(pid, os.WNOHANG)
        if done:
            children.discard(pid)


def _answer(conn: socket.socket, listener: socket.socket, status: dict, children: set) -> bool:
    """Serve one connection; True if it asked the process to stop."""
    with conn:
        conn.settimeout(10.0)
        try:
            request, fds = receive(conn, max_fds=3)
        except (OSError, ValueError) as e:
            print(f"pcm daemon: a request could not be read ({e})", flush=True)
            return False
        if request is None:
            return False
        if request.get("ping") or request.get("stop"):
            send(conn, status)
            return bool(request.get("stop"))
        if len(fds) != 3 or "argv" not in request:
            for fd in fds:
                os.close(fd)
            return False
        status["served"] += 1
        pid = os.fork()
        if pid == 0:
            listener.close()
            _child(conn, request, fds)         # never returns
        for fd in fds:
            os.close(fd)
        children.add(pid)
        return False


def _child(conn: socket.socket, request: dict, fds: list[int]) -> None:
    """In the forked child: become the caller's process, run its command, send the code."""
    code = EXIT_LOST
    try:
        os.setpgid(0, 0)                       # the group the caller's signals go to
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        conn.settimeout(None)
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
            os.close(fd)
        sys.stdout.reconfigure(line_buffering=os.isatty(1))
        os.chdir(request["cwd"])
        os.umask(request["umask"])
        os.environ.clear()
        os.environ.update(request["env"])
        sys.argv = ["pcm", *request["argv"]]
        send(conn, {"pid": os.getpid()})
        from .cli import main
        code = main(request["argv"])
    except SystemExit as e:                    # argparse: --help, --version, bad usage
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if isinstance(e.code, str):
            print(e.code, file=sys.stderr)
    except KeyboardInterrupt:
        code = 128 + signal.SIGINT
    except BaseException:
        import traceback
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except OSError:
                pass
        try:
            send(conn, {"exit": code})
        except OSError:
            pass
        os._exit(0)


if __name__ == "__main__":      # started by resident.start()
    serve(sys.argv[1], float(sys.argv[2]))
