"""The resident process: ``pcm daemon start`` keeps pcm loaded, so a command takes ~0.1 s.

A fresh ``pcm`` process spends about 1.1 s before its first solve, even with numba's
cache warm: imports (0.6 s), numba's one-time set-up of its CPU target (0.4 s) and
loading each kernel from the cache. ``pcm daemon start`` starts one background process
that pays this once: it imports the CLI and the analyses and solves the prototype once
(loading the kernels), then listens on a Unix socket. Each ``pcm`` command (the console
script enters at :func:`pcm.launch.main`, which imports only the standard library) looks
for that socket and, when it finds it, hands over its argument list, working folder,
environment, umask and its stdin, stdout and stderr (file descriptors, passed over the
socket): the resident process forks a child, which runs :func:`pcm.cli.main` with them
and sends back the exit code. Output goes straight to the caller's terminal or pipe;
Ctrl-C, SIGTERM and SIGHUP sent to the caller reach the child and the processes it
starts (its process group), as a terminal's Ctrl-C does. Without a resident process, or
with ``PCM_RESIDENT=0``, the command runs in its own process as before: the answers
are the same either way (tests/test_resident.py compares them).

One resident process serves one version of the code: its socket's name holds a digest
of pcm's source files (names, sizes, modification times), the interpreter and the
numpy, numba and scipy installs, so an edited or upgraded pcm never reaches an old
resident process (that one stops after its idle time; ``pcm daemon stop`` stops all).
The socket lives in a folder only its user can open (mode 0700): ``$PCM_RESIDENT_DIR``,
else ``$XDG_RUNTIME_DIR/pcm``, else ``/tmp/pcm-<uid>``; pcm refuses a folder that
another user owns or others can enter. The resident process stops after ``--idle``
minutes without a command (30 by default); its log is ``<digest>.log`` beside the socket.

What a command inherits from the resident process rather than from its caller: what
numba, numpy and pcm read from the environment when they are imported (``NUMBA_*``,
``OPENBLAS_NUM_THREADS``, ...). Unix only (``fork`` and descriptor passing).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import socket
import struct
import sys
import time

__all__ = ["DEFAULT_IDLE_MIN", "available", "code_digest", "folder", "forward", "log_path",
           "ping", "receive", "remove", "send", "start", "stop"]

#: Minutes without a command after which a resident process stops.
DEFAULT_IDLE_MIN = 30.0
#: Seconds ``start`` waits for a new resident process to load (a cold numba cache compiles
#: the kernels first: about a minute on 2 cores).
START_TIMEOUT_S = 900.0
#: The exit code a caller reports when its command's child ended without sending one:
#: pcm.cli.EXIT_INTERNAL (this module is below the CLI and cannot import it; a test
#: checks that they agree).
EXIT_LOST = 4
_HEADER = struct.Struct("!I")          # length of the JSON request that follows
_SOURCE_SUFFIXES = (".py", ".toml", ".js", ".css")


def available() -> bool:
    """Whether this platform has what the resident process needs (Unix sockets, fork)."""
    return hasattr(socket, "AF_UNIX") and hasattr(socket, "send_fds") and hasattr(os, "fork")


def folder(create: bool = False) -> str:
    """The folder of the sockets and logs (see the module doc); with ``create``, made if
    missing. Raises PermissionError if another user owns it or others can enter it."""
    path = os.environ.get("PCM_RESIDENT_DIR") or (
        os.path.join(os.environ["XDG_RUNTIME_DIR"], "pcm") if os.environ.get("XDG_RUNTIME_DIR")
        else os.path.join("/tmp", f"pcm-{os.getuid()}"))
    if create:
        os.makedirs(path, mode=0o700, exist_ok=True)
    st = os.stat(path)
    if st.st_uid != os.getuid() or st.st_mode & 0o077:
        raise PermissionError(f"{path}: the resident process's folder must belong to this user "
                              "and be closed to others (chmod 700)")
    return path


def code_digest(root: str | None = None) -> str:
    """Hex SHA-256 of what a resident process's answers depend on: the interpreter, and
    the name, size and modification time of every source file under ``root`` (default:
    pcm's package folder) and of the numpy, numba and scipy packages' entry files. Costs
    about a millisecond (stat calls only)."""
    h = hashlib.sha256(sys.executable.encode())
    root = root or os.path.dirname(os.path.abspath(__file__))
    for top, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(_SOURCE_SUFFIXES):
                path = os.path.join(top, name)
                st = os.stat(path)
                relative = os.path.relpath(path, root)
                h.update(f"{relative}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
    import importlib.util
    for package in ("numpy", "numba", "scipy"):
        spec = importlib.util.find_spec(package)
        if spec is not None and spec.origin:
            st = os.stat(spec.origin)
            h.update(f"{spec.origin}\0{st.st_size}\0{st.st_mtime_ns}\0".encode())
    return h.hexdigest()


def log_path(socket_path: str) -> str:
    """The log of the resident process on ``socket_path``: beside it, ``<digest>.log``."""
    return socket_path[:-len(".sock")] + ".log"


def _paths(create: bool = False) -> tuple[str, str]:
    """(socket, log) of the resident process of this code version."""
    path = os.path.join(folder(create), code_digest()[:24] + ".sock")
    return path, log_path(path)


# ---------------------------------------------------------------- the wire

def send(sock: socket.socket, message: dict, fds=()) -> None:
    """Send one message (length-prefixed JSON), with descriptors ``fds`` if any."""
    data = json.dumps(message).encode()
    data = _HEADER.pack(len(data)) + data
    sent = socket.send_fds(sock, [data], list(fds)) if fds else sock.send(data)
    if sent < len(data):
        sock.sendall(data[sent:])


def receive(sock: socket.socket, max_fds: int = 0) -> tuple[dict | None, list[int]]:
    """The one message of a request or an answer (None if the peer closed first), and the
    descriptors that came with it; what follows it on ``sock`` is dropped (see _messages)."""
    buf, fds = b"", []
    while len(buf) < _HEADER.size or len(buf) < _HEADER.size + _HEADER.unpack_from(buf)[0]:
        if max_fds and not fds:
            chunk, fds, _, _ = socket.recv_fds(sock, 65536, max_fds)
        else:
            chunk = sock.recv(65536)
        if not chunk:
            return None, fds
        buf += chunk
    n = _HEADER.unpack_from(buf)[0]
    return json.loads(buf[_HEADER.size:_HEADER.size + n]), fds


def _messages(sock: socket.socket):
    """The messages that come on ``sock``, in order, until the peer closes."""
    stream = sock.makefile("rb")
    while True:
        header = stream.read(_HEADER.size)
        if len(header) < _HEADER.size:
            return
        body = stream.read(_HEADER.unpack(header)[0])
        yield json.loads(body)


def _connect(path: str, timeout: float | None = None) -> socket.socket | None:
    """A connection to the resident process at ``path``, or None if none listens there."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    try:
        sock.connect(path)
    except OSError:         # no socket file, nobody listening, a timeout, a reset
        sock.close()
        return None
    return sock


def _ask(path: str, message: dict, timeout: float = 10.0) -> dict | None:
    """The resident process's one-message answer to ``message``, or None."""
    sock = _connect(path, timeout)
    if sock is None:
        return None
    with sock:
        try:
            send(sock, message)
            return receive(sock)[0]
        except (OSError, ValueError):
            return None


# ---------------------------------------------------------------- the caller's side

def forward(argv: list[str]) -> int | None:
    """Run ``argv`` in the resident process; its exit code, or None if none is running (or
    this process cannot hand over: a closed stdin, stdout or stderr, a deleted folder)."""
    try:
        path = _paths()[0]
        cwd = os.getcwd()
        for fd in (0, 1, 2):
            os.fstat(fd)
    except OSError:         # no folder yet (never started), one refused, or nothing to pass
        return None
    sock = _connect(path)
    if sock is None:
        return None
    umask = os.umask(0)
    os.umask(umask)
    request = {"argv": argv, "cwd": cwd, "env": dict(os.environ), "umask": umask}
    child, pending = [], []

    def relay(signum, frame):   # to the child's process group: its workers too, as a tty does
        if child:
            os.killpg(child[0], signum)
        else:                   # before the child's pid came: delivered when it comes
            pending.append(signum)

    with sock:
        try:
            for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                signal.signal(signum, relay)
            send(sock, request, fds=(0, 1, 2))
            for message in _messages(sock):
                if "pid" in message:
                    child.append(message["pid"])
                    for signum in pending:
                        os.killpg(child[0], signum)
                elif "exit" in message:
                    return int(message["exit"])
        except (OSError, ValueError) as e:
            print(f"pcm: lost the resident process ({e})", file=sys.stderr)
    print(f"pcm: the resident process's child {child[0] if child else '?'} ended without an "
          "exit code (see `pcm daemon status` for its log; PCM_RESIDENT=0 bypasses it)",
          file=sys.stderr)
    return EXIT_LOST


def ping(path: str | None = None) -> dict | None:
    """The resident process's status (pid, socket, log, started, idle_min, served), or None.
    Raises PermissionError for a folder that :func:`folder` refuses."""
    try:
        path = path or _paths()[0]
    except FileNotFoundError:                   # no folder: never started
        return None
    return _ask(path, {"ping": True})


def start(idle_min: float = DEFAULT_IDLE_MIN, say=print) -> dict:
    """Start the resident process of this code version unless it runs; its status.
    ``say`` gets one line while it loads. Raises RuntimeError if it failed to start (with
    the end of its log)."""
    import subprocess
    if not available():
        raise RuntimeError("the resident process needs Unix sockets and fork (not on this "
                           "platform)")
    if not idle_min > 0:
        raise ValueError(f"--idle must be > 0 minutes, not {idle_min}")
    path, log = _paths(create=True)
    status = ping(path)
    if status is not None:
        return dict(status, already=True)
    say("pcm daemon: loading pcm and its kernels (about a minute if numba's cache is empty)")
    with open(log, "ab") as out:
        # -P: this folder is not put first on its sys.path, where a module of it could
        # shadow one that a later command imports
        proc = subprocess.Popen([sys.executable, "-P", "-m", "pcm.resident_server", path,
                                 str(idle_min)], stdin=subprocess.DEVNULL, stdout=out, stderr=out,
                                start_new_session=True, close_fds=True)
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        status = ping(path)
        if status is not None:
            return dict(status, already=False)
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    else:
        proc.kill()
    with open(log, "rb") as f:
        tail = f.read()[-2000:].decode(errors="replace")
    raise RuntimeError(f"the resident process did not start (exit code {proc.poll()}); the "
                       f"end of its log {log}:\n{tail}")


def stop() -> list[int]:
    """Stop every resident process in the folder (any code version); their pids."""
    try:
        where = folder()
    except FileNotFoundError:
        return []
    stopped = []
    for name in sorted(os.listdir(where)):
        if name.endswith(".sock"):
            path = os.path.join(where, name)
            answer = _ask(path, {"stop": True})
            if answer is None:      # nobody listens: a socket left by a killed process
                remove(path)
            else:
                stopped.append(answer["pid"])
    return stopped


def remove(path: str) -> None:
    """Delete ``path`` if it is there."""
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass
