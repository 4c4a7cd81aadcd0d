"""The markdown report that ``pcm report`` writes: numbered sections, figures saved
beside report.md, progress, and a section that cannot be computed for a design saying
so and why while the report goes on.

Shared by the paper reproduction (:mod:`pcm.app.report`) and the design report of any
design (:mod:`pcm.app.design_report`). Formatting only: no numerics of its own.
"""

from __future__ import annotations

import datetime
import os
import sys
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import plot
from ..model.design import Design
from ..io import files
from ..io.progress import Progress
from ..solver.results import ConvergenceError

__all__ = ["ReportWriter", "ReportPath", "NotComputed", "md_matrix", "md_table", "report_date",
           "is_report_folder"]


def report_date() -> str:
    """The date a report says it was generated on (ISO, UTC): that of the environment's
    SOURCE_DATE_EPOCH (seconds since 1970, the reproducible-builds convention) when it
    is set, so that two runs can be compared byte for byte, else today's."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        try:
            t = datetime.datetime.fromtimestamp(int(epoch), datetime.timezone.utc)
        except (ValueError, OverflowError, OSError):
            raise ValueError(f"SOURCE_DATE_EPOCH: expected whole seconds since 1970, got "
                             f"{epoch!r}") from None
        return t.date().isoformat()
    return datetime.datetime.now(datetime.timezone.utc).date().isoformat()


class NotComputed(Exception):
    """A section (or part of one) that cannot be computed for this design; the message
    says why, in the user's terms."""


#: What a section may fail with and still let the report go on: the design does not
#: allow the study (NotComputed, ValueError from the library's checks), a solve that did
#: not converge, a singular linearisation. Anything else is a bug in pcm and propagates.
SECTION_FAILURES = (NotComputed, ConvergenceError, ValueError, np.linalg.LinAlgError)


def md_matrix(A, rows=None, fmt="{:.4f}", columns=None) -> str:
    """A markdown table of the matrix ``A``: header ``columns`` (default 1..n), each row
    labelled by ``rows`` if given, entries formatted with ``fmt``."""
    A = np.atleast_2d(A)
    columns = [str(i + 1) for i in range(A.shape[1])] if columns is None else columns
    return md_table(([""] if rows else []) + list(columns),
                    [([rows[i]] if rows else []) + [_unsigned_zero(fmt.format(x)) for x in row]
                     for i, row in enumerate(A)])


def _unsigned_zero(text: str) -> str:
    """'-0.0000' (a tiny negative number rounded away) without its sign."""
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def md_table(header, rows) -> str:
    """A markdown table: ``header`` (strings) and ``rows`` (lists of strings)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


#: Most worker processes ``jobs="auto"`` starts: a report has about four independent
#: parts computed ahead (workspace slices or maps, critical loads).
MAX_AUTO_JOBS = 4


@contextmanager
def worker_pool(jobs: int | str | None):
    """A process pool of ``jobs`` workers for a report's work computed ahead (None or 1:
    no pool, everything in this process; "auto": the cores, at most MAX_AUTO_JOBS; 0 or
    below is an error)."""
    if jobs == "auto":
        jobs = min(os.cpu_count() or 1, MAX_AUTO_JOBS)
    if jobs is not None and (isinstance(jobs, str) or jobs < 1):
        raise ValueError(f"jobs: expected at least 1 or 'auto', got {jobs!r}")
    if jobs is None or jobs == 1:
        yield None
        return
    pool = WorkerPool(jobs)
    try:
        yield pool
    finally:    # done, Ctrl-C or an error: work not asked for is not waited for
        pool.terminate()


class WorkerPool:
    """A process pool for a report's work computed ahead: ``submit(fn, *args, **kwargs)``
    returns a handle whose ``result()`` waits for fn's value (or raises its exception),
    as a concurrent.futures Future does; ``workers``: how many processes.

    It is a :class:`multiprocessing.pool.Pool` because that pool's ``terminate()`` ends
    workers that are busy, even one sending its result, and leaves nothing to wait for.
    A ProcessPoolExecutor whose workers are ended so (Ctrl-C must not wait for a
    workspace map) can leave its manager thread blocked on a half-sent result, and the
    interpreter joins that thread at exit: ``pcm report`` then hung after Ctrl-C
    (tests/test_hardening.py reproduces it with large results).
    """

    def __init__(self, workers: int):
        import multiprocessing
        self.workers = workers
        self._pool = multiprocessing.get_context().Pool(workers, initializer=_ignore_sigint)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> "_Pending":
        return _Pending(self._pool.apply_async(fn, args, kwargs))

    def terminate(self) -> None:
        """End the workers now (what they were doing is dropped) and wait for them."""
        self._pool.terminate()
        self._pool.join()


@dataclass(frozen=True)
class _Pending:
    """One piece of work submitted to a :class:`WorkerPool`."""

    job: Any        # a multiprocessing AsyncResult

    def result(self) -> Any:
        return self.job.get()


def _ignore_sigint() -> None:
    """A worker's start: Ctrl-C is for the main process, which ends the workers."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@dataclass
class ReportWriter:
    """What the sections of a report share: the design, the output folder, the markdown
    lines and figures written so far, progress, section numbering, and results one
    section hands to a later one (``shared``)."""

    out: Path
    design: Design
    say: Callable[[str], None]
    bar: Progress | None
    md: list = field(default_factory=list)
    figs: list = field(default_factory=list)
    shared: dict = field(default_factory=dict)
    number: int = 0
    skipped: list = field(default_factory=list)
    pool: WorkerPool | None = None      # see ahead()
    _ahead: dict = field(default_factory=dict)
    final: Path | None = None           # the folder written (out, or a link's target)
    # files.replacing_folder's context, from start() until write()
    _folder: AbstractContextManager[Path] | None = None

    @classmethod
    def start(cls, out, design: Design,
              progress: bool | Callable[[str], None] | None,
              pool: WorkerPool | None = None) -> "ReportWriter":
        """A writer of the folder ``out``: it writes into a new folder beside it, which
        replaces ``out`` as a whole when :meth:`write` ends (``out`` may be missing,
        empty or a previous report: report.md and PNG figures; other files are a
        ParameterError ``out``), and is removed when the writer's ``with`` block raises
        (Ctrl-C included), so ``out`` never holds a part of a report or two runs' files.
        progress: True shows a line per stage and bars on stderr when it is a terminal;
        a callable is called with each stage's description; None or False: silent.
        pool: a WorkerPool for the work computed ahead (:meth:`ahead`), or None (all in
        this process)."""
        bar: Progress | None = None
        say: Callable[[str], None]
        if progress is True:
            bar = Progress()
            say = bar.stage
        else:
            say = progress or (lambda m: None)
        folder = files.replacing_folder(out, is_report_folder)
        r = cls(Path(folder.__enter__()), design, say, bar, pool=pool)
        # the path printed: as given, or a link's target (the folder written)
        r.final = files.folder_target(out) if Path(out).is_symlink() else Path(out)
        r._folder = folder
        return r

    def __enter__(self) -> "ReportWriter":
        return self

    def __exit__(self, *exc) -> None:
        """An exception (a bug, Ctrl-C) before :meth:`write` removes what was written."""
        if self._folder is not None and exc[0] is not None:
            folder, self._folder = self._folder, None
            folder.__exit__(*exc)

    def w(self, text: str) -> None:
        """Append a markdown paragraph (or line)."""
        self.md.append(text)

    def fig(self, f, name: str) -> str:
        """Save the figure ``f`` as ``name`` beside report.md; returns the name."""
        plot.save(f, self.out / name)
        self.figs.append(name)
        return name

    def ahead(self, key, fn, *args, **kwargs) -> None:
        """Start ``fn(*args, **kwargs)`` on the pool (when there is one), for a section
        that asks for it later by ``key`` (:meth:`result`). Only for independent work
        whose arguments are known before its section runs (workspace slices and maps,
        critical loads): its result must pickle."""
        if self.pool is not None and key not in self._ahead:
            self._ahead[key] = self.pool.submit(fn, *args, **kwargs)

    def result(self, key, fn, *args, progress=None, **kwargs):
        """``fn(*args, **kwargs)``: the result computed ahead under ``key`` if there is
        one (its exception re-raised here), else computed now with ``progress``."""
        future = self._ahead.pop(key, None)
        if future is not None:
            return future.result()
        return fn(*args, progress=progress, **kwargs)

    def counter(self, label):
        """A (done, total) callback for the progress bar, or None."""
        if self.bar is None:
            return None
        return lambda done, total: self.bar.count(done, total, label)

    def heading(self, title: str) -> int:
        """Start the next numbered section; returns its number."""
        self.number += 1
        self.w(f"## {self.number}. {title}\n")
        return self.number

    def run(self, title: str, body: Callable[["ReportWriter"], None]) -> None:
        """Write the numbered section ``title`` by calling ``body(self)``; if the design
        does not allow it (:data:`SECTION_FAILURES`), the section says so and why, and
        the report goes on."""
        number = self.heading(title)
        self.say(title)
        try:
            body(self)
        except SECTION_FAILURES as e:
            reason = not_computed_reason(e)
            self.w(f"Not computed: {reason}\n")
            self.skipped.append((number, title, reason))

    def write(self, name: str = "report.md") -> "ReportPath":
        """Write the markdown, ending with the list of figures; returns its path, which
        says which sections were not computed and why (:class:`ReportPath`)."""
        self.w(f"Figures: {len(self.figs)} ({', '.join(self.figs)}).\n")
        files.write_text(self.out / name, "\n".join(self.md))
        if self._folder is not None:
            folder, self._folder = self._folder, None
            folder.__exit__(None, None, None)
            assert self.final is not None, "start() sets final with the folder"
            self.out = self.final
        path = ReportPath(self.out / name)
        path.not_computed = [f"section {number} ({title}) not computed: {reason}"
                             for number, title, reason in self.skipped]
        return path


# the concrete class Path() makes here (Path itself cannot be subclassed before 3.12)
if sys.platform == "win32":
    from pathlib import WindowsPath as _LocalPath
else:
    from pathlib import PosixPath as _LocalPath


class ReportPath(_LocalPath):
    """The path of a report written; ``not_computed``: one line per section that could
    not be computed, saying why (empty: every section was)."""

    not_computed: list[str] = []


def is_report_folder(names: list) -> bool:
    """Whether a folder holding the files ``names`` may be replaced by a report: it is
    empty, or it holds report.md and otherwise only PNG figures (a previous report)."""
    return not names or ("report.md" in names and all(
        n == "report.md" or n.endswith(".png") for n in names))


def not_computed_reason(e: Exception) -> str:
    """One sentence, for a report reader, of why a study failed."""
    text = str(e).strip().rstrip(".") or type(e).__name__
    if isinstance(e, ConvergenceError):
        return f"a solve did not converge ({text})"
    if isinstance(e, np.linalg.LinAlgError):
        return f"the linearisation is singular ({text})"
    return text
