"""Progress on stderr for long runs: a one-line bar with count, rate and time left.

Drawn only when the stream is a terminal, so pipes, files, CI logs and ``--json`` output
stay clean. Used by the CLI (workspace maps, load sweeps, the report) and by
``pcm.sweep(..., progress=True)``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

__all__ = ["Progress", "as_callback"]

BAR_WIDTH = 24
#: Least time (s) between two redraws of the bar; the last step is always drawn.
REDRAW_S = 0.1


def _duration(s: float) -> str:
    if s < 10:
        return f"{s:.1f} s"
    if s < 60:
        return f"{s:.0f} s"
    m, s = divmod(round(s), 60)
    return f"{m} min {s:02d} s" if m < 60 else f"{m // 60} h {m % 60:02d} min"


class Progress:
    """A progress bar on one line of ``stream`` (default: ``sys.stderr``).

    ``count(done, total, label)`` redraws ``label [#####-----] done/total  rate/s  ETA``
    in place and ends the line when done == total with the time taken (rate in items
    per second since the first call; the time taken since the construction, the last
    ``stage`` or the end of the previous bar).
    ``stage(text)`` prints one line per stage of a multi-stage job, with the elapsed
    time. A Progress is also a ``progress(done, total)`` callback, drawn with the
    ``label`` given here. Nothing is printed unless ``enabled`` and the stream is a
    terminal (``isatty()``).
    """

    def __init__(self, enabled: bool = True, stream=None, label: str = ""):
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        self.enabled = bool(enabled and isatty is not None and isatty())
        self.label = label
        self._start = time.monotonic()
        self._restart(self._start)
        self._drawn = -float("inf")  # time of the last redraw
        self._width = 0  # length of the line on screen, to blank a longer old one

    def __call__(self, done: int, total: int) -> None:
        self.count(done, total, self.label)

    def count(self, done: int, total: int, label: str = "") -> None:
        """Show that ``done`` of ``total`` items are finished."""
        if not self.enabled:
            return
        now = time.monotonic()
        if self._first is None:
            self._first = (now, done)
        last = done >= total
        if not last and now - self._drawn < REDRAW_S:
            return
        self._drawn = now
        # the rate is measured from the first report on, so that set-up before the first
        # item (a compile, a pool start, an earlier computation) does not skew the ETA
        t1, d1 = self._first
        rate = (done - d1) / (now - t1) if done > d1 and now > t1 else None
        filled = BAR_WIDTH * done // total if total > 0 else BAR_WIDTH
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        line = f"{label} [{bar}] {done}/{total}" if label else f"[{bar}] {done}/{total}"
        if rate is not None:
            line += f"  {rate:.0f}/s" if rate >= 10 else f"  {rate:.2g}/s"
        if last:
            line += f"  in {_duration(now - self._t0)}"
        elif rate is not None:
            line += f"  ETA {_duration((total - done) / rate)}"
        self._write("\r" + line.ljust(self._width), end="\n" if last else "")
        self._width = 0 if last else len(line)
        if last:
            self._restart(now)

    def stage(self, text: str) -> None:
        """Announce the next stage of a multi-stage job, on its own line."""
        if not self.enabled:
            return
        if self._width:  # a bar left unfinished: keep it, start a new line
            self._write("", end="\n")
            self._width = 0
        now = time.monotonic()
        self._write(f"pcm: [{_duration(now - self._start)}] {text} ...", end="\n")
        self._restart(now)

    def _restart(self, now: float) -> None:
        """The next bar's clock starts now."""
        self._t0, self._first = now, None

    def _write(self, text: str, end: str) -> None:
        print(text, end=end, file=self.stream, flush=True)


def as_callback(progress, label: str = "") -> Callable[[int, int], None] | None:
    """The ``progress=`` option of a library function as a ``(done, total)`` callback:
    None or False -> None; True -> a :class:`Progress` bar on stderr titled ``label``
    (drawn only when stderr is a terminal); a callable is returned unchanged."""
    if progress is None or progress is False:
        return None
    if progress is True:
        return Progress(label=label)
    if callable(progress):
        return progress
    raise TypeError(f"progress: expected True, False, None or a callable (done, total), "
                    f"got {progress!r}")
