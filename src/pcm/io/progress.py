"""Progress for long runs: tqdm's bar (count, rate, time left), one mechanism for the CLI
and the library.

On a terminal it is tqdm's text bar on stderr; in a Jupyter notebook, tqdm's widget
(where ipywidgets is installed; its text bar otherwise); anywhere else (pipes, files,
CI logs, ``--json`` output) nothing. Used by the CLI (workspace maps, load sweeps, the
report, paths, simulations) and by ``progress=True`` in the library (``pcm.sweep``, ...).
"""

from __future__ import annotations

import importlib.util
import sys
import time
from collections.abc import Callable
from typing import Protocol

__all__ = ["Progress", "as_callback", "in_notebook"]

#: Least time (s) between two redraws of the bar; the last step is always drawn.
REDRAW_S = 0.1


def _duration(s: float) -> str:
    if s < 10:
        return f"{s:.1f} s"
    if s < 60:
        return f"{s:.0f} s"
    m, s = divmod(round(s), 60)
    return f"{m} min {s:02d} s" if m < 60 else f"{m // 60} h {m % 60:02d} min"


def in_notebook() -> bool:
    """True inside a Jupyter kernel (IPython's ZMQ shell), where a bar is a widget."""
    shell = sys.modules.get("IPython")
    get = getattr(shell, "get_ipython", None)
    return get is not None and type(get()).__name__ == "ZMQInteractiveShell"


class _Bar(Protocol):
    """What Progress uses of a tqdm bar (tqdm ships no type information)."""

    n: int

    def update(self, n: int = 1) -> object: ...

    def close(self) -> None: ...


def _bar_class(notebook: bool) -> Callable[..., _Bar]:
    """tqdm's notebook widget bar in a notebook with ipywidgets, else its text bar."""
    if notebook and importlib.util.find_spec("ipywidgets") is not None:
        from tqdm.notebook import tqdm
        return tqdm
    from tqdm import tqdm
    return tqdm


class Progress:
    """A progress bar (tqdm) on ``stream`` (default: ``sys.stderr``, or a widget in a
    notebook).

    ``count(done, total, label)`` moves the bar to ``done`` of ``total`` (a new bar when
    the total or the label changes) and closes it when done == total, leaving its line
    with the time taken. ``stage(text)`` prints one line per stage of a multi-stage job,
    with the time since the Progress was made. A Progress is also a ``progress(done,
    total)`` callback, drawn with the ``label`` given here. Nothing is shown unless
    ``enabled`` and the stream is a terminal (``isatty()``) or, with the default stream,
    the code runs in a notebook (:func:`in_notebook`).
    """

    def __init__(self, enabled: bool = True, stream=None, label: str = ""):
        self.notebook = stream is None and in_notebook()
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        self.enabled = bool(enabled and (self.notebook or (isatty is not None and isatty())))
        self.label = label
        self._start = time.monotonic()
        self._bar: _Bar | None = None
        self._key: tuple[int, str] | None = None

    def __call__(self, done: int, total: int) -> None:
        self.count(done, total, self.label)

    def count(self, done: int, total: int, label: str = "") -> None:
        """Show that ``done`` of ``total`` items are finished."""
        if not self.enabled:
            return
        if self._bar is None or self._key != (total, label):
            self._close()
            kw = {} if self.notebook else {"file": self.stream}
            self._bar = _bar_class(self.notebook)(total=total, desc=label or None,
                                                  mininterval=REDRAW_S, leave=True,
                                                  dynamic_ncols=True, **kw)
            self._key = (total, label)
        self._bar.update(max(0, done - self._bar.n))
        if done >= total:
            self._close()

    def stage(self, text: str) -> None:
        """Announce the next stage of a multi-stage job, on its own line."""
        if not self.enabled:
            return
        self._close()
        line = f"pcm: [{_duration(time.monotonic() - self._start)}] {text} ..."
        if self.notebook:
            print(line, file=sys.stderr, flush=True)
        else:
            print(line, file=self.stream, flush=True)

    def _close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar, self._key = None, None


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
