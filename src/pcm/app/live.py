"""The live session behind ``pcm serve``: one browser tab's targets in, answers out.

A :class:`LiveSession` holds a design, warm-started trackers (:class:`pcm.solver.tracking.Tracker`)
for inverse kinematics (poses, 6-leg designs) and forward kinematics (leg lengths), and
the last good answer. :meth:`LiveSession.handle` takes one message (a dict decoded from
JSON) and returns the reply (a JSON-ready dict); it never raises on bad input, so a web
front end (:mod:`pcm.app.serve`) only moves JSON. Units are those of the CLI: mm, degrees,
N, N mm, base frame.

Messages (``type`` selects; ``id``, any JSON value that encodes back to JSON -- no NaN or
infinity, at most :data:`MAX_ID` characters -- is echoed):

- ``{"type": "hello"}``: the scene of the last good state (``scene``, as
  :func:`pcm.app.html_view.scene_data`), the ``modes`` this design offers and slider
  ``ranges``.
- ``{"type": "ik", "position_mm": [x, y, z], "rotation_deg": [rx, ry, rz],
  "force_N": [fx, fy, fz], "moment_Nmm": [mx, my, mz]}`` (the load optional, default
  none): leg lengths holding that pose (rotation vector in degrees).
- ``{"type": "fk", "lengths_mm": [...], "force_N": ..., "moment_Nmm": ...}``: the pose.
- ``{"type": "simulate", "kind": "lengths" | "poses", "csv": TEXT, "dt_s": S,
  "duration_s": S}`` (duration optional): a :func:`pcm.solver.dynamics.simulate` run from the
  CSV text (the columns of ``pcm simulate --lengths-file`` / ``--poses-file``); the reply
  is ``{"type": "animation", "scene": ...}`` (:func:`pcm.app.html_view.animation_data`).

A solve's reply is ``{"type": "state", "ok": ..., "status": ..., ...}``: ``status`` is
``"ok"`` (converged, stable, admissible, on the branch followed: ``frame`` holds the new
rods, platform, pose and the rods' colours by strain, :data:`COLOR_BY`, and the robot
moves there), ``"flagged"`` (converged but with
``flags``: the robot stays at the last good state, ``frame`` is absent) or
``"unreachable"`` (no equilibrium on the branch followed; the robot stays). Every state
reply has ``verdict`` (one line), ``jacobian_condition`` (see :func:`jacobian_condition`)
of the state shown and ``solve_ms``. A bad message gets ``{"type": "error", "error":
...}``. Numbers beyond what the solver takes (:data:`pcm.solver.statics.LIMITS`: 1e9 mm,
1e9 N, 1e12 N mm, lengths 1e-3 mm to 1e9 mm) are bad messages naming the field, as is an
``id`` that cannot be echoed; anything else that goes wrong in a solve is an error reply
too (``"internal error: ..."``), so :meth:`LiveSession.handle` never raises. A solve whose
``cancel`` event is set stops at its next frame (simulate) with ``{"type": "error",
"cancelled": true}``.
"""

from __future__ import annotations

import io as _stdio
import json
import logging
import math
import time

import numpy as np
from numpy.typing import NDArray

from . import html_view
from ..analysis.reference import with_reference
from ..io import MM, length_columns, units
from ..model.design import Design
from ..model.limits import MAX_FRAMES  # time steps a simulate message may ask for (the CLI's)
from ..solver.results import ConvergenceError, Solution
from ..solver.statics import LIMITS, MIN_LENGTH, forward, inverse
from ..solver.tracking import Tracker

__all__ = ["LiveSession", "BadMessage", "Cancelled", "jacobian_condition"]

log = logging.getLogger("pcm.serve")
MAX_ID = 1_000               # characters of JSON an id may take (it is echoed)
#: Largest magnitudes a message may carry, in its units (mm, deg, N, N mm): the solver's
#: own limits (pcm.solver.statics.LIMITS, SI), beyond which its arithmetic overflows.
MESSAGE_LIMITS = {"position_mm": LIMITS["length"] * MM, "lengths_mm": LIMITS["length"] * MM,
                  "rotation_deg": math.degrees(LIMITS["rotation"]),
                  "force_N": LIMITS["force"], "moment_Nmm": LIMITS["moment"] * MM}

MAX_CSV = 2_000_000          # characters of CSV a simulate message may carry
#: What the rods are coloured by (pcm.app.plot.COLOR_BY): the equivalent strain (%), on
#: a scale from 0 to the rods' yield strain (or 1% where none is set), the same for
#: every state, so a leg nearing its limit shows it.
COLOR_BY = "strain"


class BadMessage(ValueError):
    """A message that is not one this session understands (the reply says why)."""


class Cancelled(Exception):
    """Raised between a simulation's frames when the job's ``cancel`` event is set."""


def _vector(msg: dict, key: str, n: int, default=None) -> NDArray[np.float64]:
    """msg[key] as a float array of n finite numbers (``default`` when absent; without
    one, BadMessage)."""
    if key not in msg or msg[key] is None:
        if default is None:
            raise BadMessage(f"{key}: missing (expected {n} numbers)")
        return np.array(default, dtype=float)
    v = msg[key]
    if (not isinstance(v, list) or len(v) != n
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise BadMessage(f"{key}: expected a list of {n} numbers, got {_short(v)}")
    try:
        a = np.array(v, dtype=float)
    except OverflowError:                 # an integer beyond any float
        a = np.full(n, math.inf)
    if not np.all(np.isfinite(a)):
        raise BadMessage(f"{key}: expected finite numbers, got {_short(v)}")
    limit = MESSAGE_LIMITS.get(key)
    if limit is not None and np.abs(a).max(initial=0.0) > limit:
        raise BadMessage(f"{key}: out of range, magnitudes up to {limit:g} accepted, got "
                         f"{_short(v)}")
    return a


def _number(msg: dict, key: str, default: float | None = None, positive=True) -> float:
    """msg[key] as a finite (positive) float (``default`` when absent; without one,
    BadMessage)."""
    if key not in msg or msg[key] is None:
        if default is None:
            raise BadMessage(f"{key}: missing (expected a number)")
        return default
    v = msg[key]
    try:
        finite = isinstance(v, (int, float)) and math.isfinite(v)
    except OverflowError:                 # an integer beyond any float
        finite = False
    if isinstance(v, bool) or not finite or (positive and v <= 0):
        raise BadMessage(f"{key}: expected a {'positive ' if positive else ''}number, "
                         f"got {_short(v)}")
    return float(v)


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def jacobian_condition(sol: Solution) -> float:
    """Condition number of the body Jacobian d(twist)/d(lengths) of ``sol``
    (:func:`pcm.analysis.sensitivity.body_jacobian`), its rotation rows multiplied by the
    platform radius so that both halves are lengths: 1 for an isotropic robot, large
    near a singularity (inf at one)."""
    from ..analysis.sensitivity import manipulator_jacobian
    radius = float(np.linalg.norm(sol.design.platform_points, axis=1).max())
    return manipulator_jacobian(sol).condition_number(radius)


class LiveSession:
    """One client's session on ``design``: see the module docstring for the messages.

    start : the first state shown (a converged Solution of ``design``); default: the
    design's nominal forward kinematics, else its nominal inverse kinematics."""

    def __init__(self, design: Design, start: Solution | None = None):
        self.design = design
        if start is None:
            start = _nominal(design)
        self.good = start.check()
        self.ik_ok = design.n_legs == 6 and not design.platform_held
        self._trackers: dict[str, Tracker] = {}
        self._loads: dict[str, tuple] = {}
        # (solution, its jacobian_condition)
        self._condition: tuple[Solution | None, float] = (None, math.nan)

    # --- the messages ---------------------------------------------------------------
    def handle(self, msg, progress=None, cancel=None) -> dict:
        """The reply to one message (never raises: see the module doc).
        ``progress(done, total)`` is called during a simulation's time steps (and during
        the inverse kinematics of a poses file); ``cancel``, a :class:`threading.Event`
        (anything with ``is_set()``), stops a simulation at its next frame: the reply is
        then ``{"type": "error", "cancelled": True}``."""
        ident = msg.get("id") if isinstance(msg, dict) else None
        try:
            ident = _ident(ident)
        except BadMessage as e:
            return {"type": "error", "error": f"bad message: {e}", "id": None}
        try:
            if not isinstance(msg, dict):
                raise BadMessage(f"expected a JSON object, got {_short(msg)}")
            kind = msg.get("type")
            handler = {"hello": self._hello, "ik": self._ik, "fk": self._fk,
                       "simulate": self._simulate}.get(kind) if isinstance(kind, str) else None
            if handler is None:
                raise BadMessage(f"type: expected one of hello, ik, fk, simulate, got "
                                 f"{_short(kind)}")
            if kind == "simulate":
                reply = self._simulate(msg, _checked(progress, cancel), cancel)
            else:
                reply = handler(msg)
        except BadMessage as e:
            reply = {"type": "error", "error": f"bad message: {e}"}
        except Cancelled:
            reply = {"type": "error", "error": "cancelled", "cancelled": True}
        except Exception as e:  # noqa: BLE001 - a reply, never a dead connection
            log.exception("internal error answering a %r message", _short(msg.get("type"))
                          if isinstance(msg, dict) else "non-object")
            reply = {"type": "error", "error": f"internal error: {type(e).__name__}: "
                                                f"{_short(str(e))}"}
        reply["id"] = ident
        return reply

    def _hello(self, msg) -> dict:
        sol = self.good
        d = self.design
        r = round(float(np.linalg.norm(d.base_points, axis=1).max()) * MM)
        z, L = float(sol.position[2]) * MM, sol.lengths * MM
        ranges = {"position_mm": [[-r, r], [-r, r], [round(0.3 * z), round(1.5 * z)]],
                  "rotation_deg": [[-45, 45]] * 3,
                  "force_N": [[-5, 5]] * 3,
                  "lengths_mm": [[round(0.5 * v), round(1.5 * v)] for v in L]}
        state = self._state(sol, "ok", 0.0)
        if sol.flags:                   # a start that is itself flagged says so
            state.update(ok=False, status="flagged", flags=[f.value for f in sol.flags])
        return {"type": "scene",
                "scene": html_view.scene_data(sol, color_by=COLOR_BY, title=d.name),
                "modes": ["ik", "fk", "simulate"] if self.ik_ok else ["fk", "simulate"],
                "ranges": ranges, "state": state}

    def _wrench(self, msg) -> tuple[np.ndarray, np.ndarray]:
        """The message's platform force (N) and moment (N m), base frame."""
        force = _vector(msg, "force_N", 3, (0.0, 0.0, 0.0))
        moment = units.moment_from_Nmm(_vector(msg, "moment_Nmm", 3, (0.0, 0.0, 0.0)))
        return force, moment

    def _ik(self, msg) -> dict:
        if not self.ik_ok:
            raise BadMessage(f"ik: the design {self.design.name!r} has "
                             f"{self.design.n_legs} legs; inverse kinematics needs 6 "
                             f"(drive the lengths: type fk)")
        position = units.m_from_mm(_vector(msg, "position_mm", 3))
        rotvec = units.rad_from_deg(_vector(msg, "rotation_deg", 3))
        return self._solve("inverse", *self._wrench(msg),
                           lambda tr: tr.inverse(position, rotvec),
                           lambda kw: inverse(self.design, position, rotvec, **kw))

    def _fk(self, msg) -> dict:
        L = units.m_from_mm(_vector(msg, "lengths_mm", self.design.n_legs))
        if np.any(L <= 0):
            raise BadMessage("lengths_mm: every length must be positive")
        if np.any(L < MIN_LENGTH):
            raise BadMessage(f"lengths_mm: out of range, lengths from {MIN_LENGTH * MM:g} "
                             f"mm accepted, got {_short(msg['lengths_mm'])}")
        return self._solve("forward", *self._wrench(msg), lambda tr: tr.forward(L),
                           lambda kw: forward(self.design, L, **kw))

    def _solve(self, mode, force, moment, step, solve) -> dict:
        """Move the ``mode`` tracker to a target (``step(tracker)``), or, when the
        platform load changed or there is no tracker yet, continue the last good state to
        it by a full solve (``solve(kwargs)``); the reply of :meth:`_state`."""
        t0 = time.perf_counter()
        key = (tuple(force), tuple(moment))
        tracker = self._trackers.get(mode)
        try:
            if tracker is None or self._loads.get(mode) != key:
                sol = solve(dict(force=force, moment=moment, guess=self.good))
                if not (sol.converged and sol.on_branch is not False):
                    raise ConvergenceError(sol)
                tracker = Tracker(sol, mode=mode)
                self._trackers[mode], self._loads[mode] = tracker, key
            else:
                step(tracker)
                sol = tracker.solution()
        except ConvergenceError as e:
            # the tracker kept its last state; a fresh one starts from the good state
            self._trackers.pop(mode, None)
            return self._state(self.good, "unreachable", t0, why=_reason(e))
        if sol.flags:
            self._trackers.pop(mode, None)          # never continue from a flagged state
            return self._state(self.good, "flagged", t0, flagged=sol)
        self.good = sol
        for other in [m for m in self._trackers if m != mode]:
            del self._trackers[other]               # the other mode restarts from here
        return self._state(sol, "ok", t0)

    def _state(self, shown: Solution, status: str, t0: float, why: str = "",
               flagged: Solution | None = None) -> dict:
        # an unreachable or flagged move shows the good state again: its number is kept
        if self._condition[0] is not shown:
            self._condition = (shown, jacobian_condition(shown))
        out = {"type": "state", "ok": status == "ok", "status": status,
               "jacobian_condition": _finite(self._condition[1]),
               "stable": shown.stable, "admissible": shown.admissible}
        if status == "ok":
            out["frame"] = html_view.frame_data(shown, color_by=COLOR_BY)
            out["verdict"] = shown.verdict
        elif status == "flagged":
            assert flagged is not None, "a flagged reply names the flagged solution"
            out["flags"] = [f.value for f in flagged.flags]
            out["verdict"] = flagged.verdict
        else:
            out["verdict"] = why
        out["solve_ms"] = 1e3 * (time.perf_counter() - t0) if t0 else 0.0
        return out

    def _simulate(self, msg, progress=None, cancel=None) -> dict:
        from ..solver import dynamics
        from ..io import POSE_COLUMNS, read_csv
        kind = msg.get("kind")
        if kind not in ("lengths", "poses"):
            raise BadMessage(f"kind: expected lengths or poses, got {_short(kind)}")
        text = msg.get("csv")
        if not isinstance(text, str) or not text.strip() or len(text) > MAX_CSV:
            raise BadMessage(f"csv: expected the CSV file's text (at most {MAX_CSV} "
                             f"characters)")
        dt = _number(msg, "dt_s")
        n = self.design.n_legs
        if kind == "lengths":
            columns, to_si = length_columns(n), units.m_from_mm
        else:
            if not self.ik_ok:
                raise BadMessage("kind: poses need a 6-leg design; give lengths")
            columns, to_si = POSE_COLUMNS, units.pose_from_mm_deg
        try:
            rows = read_csv(_stdio.StringIO(text), ["time_s"] + columns)
            table = dynamics.Table(rows[:, 0], to_si(rows[:, 1:]))
        except ValueError as e:
            raise BadMessage(f"csv: {e}") from None
        duration = _number(msg, "duration_s", default=float(table.times[-1]))
        if duration / dt > MAX_FRAMES:
            raise BadMessage(f"duration_s / dt_s: at most {MAX_FRAMES} steps, got "
                             f"{duration / dt:.0f}")
        try:
            if kind == "poses":
                from ..analysis.motion import lengths_for_poses
                table = lengths_for_poses(self.design, table, dt, duration, progress=progress)
            sim = dynamics.simulate(self.design, table, dt, duration, progress=progress)
        except (ValueError, ConvergenceError) as e:
            return {"type": "error", "error": f"simulate: {e}"}
        def check():
            if cancel is not None and cancel.is_set():
                raise Cancelled       # converting the frames stops as well
        return {"type": "animation", "completed": sim.completed, "message": sim.message,
                "scene": html_view.animation_data(sim, check=check)}


def _ident(ident):
    """The message's id if it can be echoed (JSON without NaN or infinity, at most
    MAX_ID characters), else BadMessage naming ``id``."""
    try:
        text = json.dumps(ident, allow_nan=False)
    except (ValueError, TypeError, RecursionError):
        raise BadMessage(f"id: expected a JSON value without NaN or infinity, got "
                         f"{_short(ident)}") from None
    if len(text) > MAX_ID:
        raise BadMessage(f"id: at most {MAX_ID} characters of JSON, got {len(text)}")
    return ident


def _checked(progress, cancel):
    """``progress`` that first raises Cancelled once ``cancel`` is set."""
    if cancel is None:
        return progress

    def step(done, total):
        if cancel.is_set():
            raise Cancelled
        if progress is not None:
            progress(done, total)
    return step


def _finite(x: float):
    return x if math.isfinite(x) else None


def _reason(e: ConvergenceError) -> str:
    sol = e.solution
    return f"unreachable: {sol.message}" if not sol.converged else \
        f"unreachable on the branch followed: {sol.verdict}"


def _nominal(design: Design) -> Solution:
    from .designinfo import nominal_solutions
    sols = nominal_solutions(with_reference(design))
    for key in ("fk", "ik"):
        sol = sols[key]
        if sol is not None and sol.converged:
            return sol
    raise ValueError(f"design {design.name!r}: no converged reference state to start from "
                     f"(give other reference lengths or another pose)")
