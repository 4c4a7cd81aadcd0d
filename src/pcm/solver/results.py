"""Results of the solver layer: a :class:`State` (a configuration of the model, not
necessarily an equilibrium) and a :class:`Solution` (an immutable solve result with its
residuals and verdicts), the :class:`Status` of a solve and :class:`ConvergenceError`.

Units are SI: m, rad, N, N m; base frame. Rotations map the platform frame to the base
frame; ``rotvec`` is the rotation vector, R = exp(hat(rotvec)).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Protocol, runtime_checkable

import numpy as np

from .. import io
from ..engine import kernels, packing
from ..model import so3
from ..model.design import Design
from .strain import RodState, Strain, strain_of
from .verdicts import Flag, Geometry, StabilityReport, flags_of

__all__ = ["Result", "Status", "ConvergenceError", "State", "Drawing", "Solution",
           "SolveOptions", "Strategy",
           "DEFAULT_SCHEME", "DEFAULT_STEPS", "DEFAULT_TOL", "DEFAULT_MAX_ITER"]

#: Integration scheme: Butcher's sixth-order RK6 ("rk6") or classical RK4 ("rk4").
#: At equal cost (20 RK6 steps = 140 right-hand sides, 40 RK4 steps = 160) RK6 is 4x more
#: accurate on the prototype's most bent legs (2.5e-5 mm against 1.1e-4 mm); see
#: tests/test_convergence.py.
DEFAULT_SCHEME = "rk6"
#: Steps per leg. Chosen from the convergence study in tests/test_convergence.py: with 20
#: RK6 steps the prototype's IK lengths are within 5e-5 mm of the converged (h -> 0)
#: values over the paper's workspace and the trajectory benchmark (legs 600 mm long and
#: strongly bent); errors fall as h^6.
DEFAULT_STEPS = 20
#: Values shown to users (to_dict, table, to_csv) whose magnitude is below this many
#: tolerances times their scale are the solve's noise, shown as 0 (a tension of 2.7e-16 N).
NOISE_TOLS = 10.0
#: Largest scaled residual accepted (lengths / mean leg length, forces / (EI / l^2),
#: moments / (EI / l), angles in rad). On the prototype: 4e-8 mm, 2e-11 N, 7e-9 N mm.
DEFAULT_TOL = 1e-10
DEFAULT_MAX_ITER = 60


@runtime_checkable
class Result(Protocol):
    """What a result of pcm offers its reader (a Solution, a Batch of solves, a load
    sweep, a traced branch, stiffness, the Jacobian, modes, a simulation): ``to_dict()``
    JSON-ready in user units (mm, degrees, N, N mm), ``text()`` for people, and
    ``to_csv(path)`` a table with the units in its column names (OSError if the path
    cannot be written). The CLI prints and writes nothing else."""

    def to_dict(self) -> dict: ...

    def text(self) -> str: ...

    def to_csv(self, path) -> None: ...


@dataclass(frozen=True)
class SolveOptions:
    """How a solve runs, as one value that travels with a path of solves
    (:func:`pcm.analysis.sweep.solve_path`, ``pcm ik --poses``): the keyword arguments of
    :func:`pcm.solver.statics.solve` of the same names, checked there. None means the
    default (``DEFAULT_STEPS`` RK steps per leg, ``DEFAULT_SCHEME``, ``DEFAULT_TOL``,
    ``DEFAULT_MAX_ITER``).

    start : cold start, "beam" or "straight"; steps : integration steps per leg; scheme :
    "rk6" or "rk4"; tol : largest scaled residual accepted; max_iter : Newton iterations;
    fallback : whether a failed start tries the others and continuation.
    """
    start: str = "beam"
    steps: int | None = None
    scheme: str | None = None
    tol: float | None = None
    max_iter: int | None = None
    fallback: bool = True

    def kwargs(self) -> dict:
        """The options as keyword arguments of forward, inverse and solve."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def replaced(self, **given) -> "SolveOptions":
        """These options with each keyword given (not None) in its field's place: how a
        keyword beside ``options=`` takes precedence, everywhere one does."""
        return dataclasses.replace(self, **{k: v for k, v in given.items() if v is not None})


@dataclass(frozen=True)
class Strategy:
    """How a solve found its answer, as a record (``Solution.strategy_record``); its
    ``str`` is the sentence ``Solution.strategy`` and the messages show.

    method : how the answer was reached: "beam start" or "straight start" (Newton from a
        cold start), "continuation from the reference configuration", "warm start",
        "continuation from the guess", "continuation from an easy configuration", "from
        the given start" (Newton from a State given as guess), or a caller's own
        ("tracking", "continuation").
    steps : continuation steps taken (the methods that continue; 0 otherwise).
    cold : for a warm method that fell back to the cold plan, that plan's record.
    start_elsewhere : the cold start ("beam" or "straight") that had converged to another
        equilibrium (method "continuation from the reference configuration"), or None.
    given_failed : Newton from the given start did not converge (the answer is ``cold``'s).
    reference_failed : the reference configuration did not converge (branch not verified).
    reference_ends : where the reference configuration's branch ends (a fold), as the
        fraction of the way to the target; None when it reaches it or was not followed.
    guess_ends : the same for the path from the guess.
    unverified : the branch was not verified (a given start without a reference).
    """

    method: str
    steps: int = 0
    cold: "Strategy | None" = None
    start_elsewhere: str | None = None
    given_failed: bool = False
    reference_failed: bool = False
    reference_ends: float | None = None
    guess_ends: float | None = None
    unverified: bool = False

    def __str__(self) -> str:
        ended = None if self.guess_ends is None else (
            f"the path from the guess ends (a fold) {100 * self.guess_ends:.0f}% of the way "
            f"to this target")
        if self.cold is not None:
            text = str(self.cold) + ("" if ended is None else f"; {ended}")
            if self.given_failed:
                text += "; Newton from the given start did not converge"
            return text
        if ended is not None:   # fallback=False: where the path ended
            return ended
        text = self.method
        if self.method in ("continuation from the guess",
                           "continuation from the reference configuration"):
            text += f" in {io.count(self.steps, 'step')}"
        elif self.method == "continuation from an easy configuration":
            text = f"continuation in {io.count(self.steps, 'step')} from an easy configuration"
        if self.start_elsewhere:
            text += f"; the {self.start_elsewhere} start had converged to another equilibrium"
        if self.reference_failed:
            text += "; branch not verified: the reference configuration did not converge"
        if self.reference_ends is not None:
            text += (f"; not the branch of the reference configuration, which ends (a fold) "
                     f"{100 * self.reference_ends:.0f}% of the way to this target")
        if self.unverified:
            text += "; branch not verified"
        return text

    def to_dict(self) -> dict:
        """JSON-ready: every field (``cold`` nested)."""
        out = dataclasses.asdict(self)
        out["cold"] = None if self.cold is None else self.cold.to_dict()
        return out


def noise_floors(model, lengths, tol: float) -> tuple:
    """(length m, force N, moment N m, angle rad): the resolution of a solve at
    tolerance ``tol``, NOISE_TOLS x tol times the scales of the packed design ``model``
    (:meth:`pcm.engine.packing.Packed.scales`; each (...,) for lengths (..., n); radians
    as they are); values below it are noise (shown as 0)."""
    ls, fs, ms = np.moveaxis(model.scales(lengths) * (NOISE_TOLS * tol), -1, 0)
    return ls, fs, ms, NOISE_TOLS * tol


class Status(enum.Enum):
    """Outcome of a solve; the value is a message for people."""

    CONVERGED = "converged"
    MAX_ITER = "not converged: iteration limit reached"
    STALLED = ("not converged: no damped Newton or Levenberg-Marquardt step reduced the "
               "error (no solution nearby, or a fold)")
    SINGULAR = ("not converged: singular Jacobian (a bifurcation or buckled leg, or an "
                "ill-posed problem)")
    NONFINITE = "not converged: the residual became non-finite (the rods blew up)"
    FLIPPED = ("not converged: the residual vanished at a spurious root, a tip frame (or "
               "the guide's rotation) turned by a half turn from the one it must match")
    BRANCH_ENDED = ("not converged: the branch followed from the guess ends before the "
                    "target (a fold), and no other start was tried (fallback=False)")


_STATUS = {kernels.CONVERGED: Status.CONVERGED, kernels.MAX_ITER: Status.MAX_ITER,
           kernels.STALLED: Status.STALLED, kernels.SINGULAR: Status.SINGULAR,
           kernels.NONFINITE: Status.NONFINITE,
           kernels.FLIPPED: Status.FLIPPED,
           kernels.PATH_ENDED: Status.BRANCH_ENDED}


class ConvergenceError(RuntimeError):
    """A solve, or an analysis built on solves, that did not converge: raised by
    ``Solution.check()`` and by analyses that cannot go on (the CLI's exit code 1).
    ``solution`` is the last Solution tried (it may be a converged one an analysis could
    not continue from); the message says what failed."""

    def __init__(self, solution: "Solution", message: str | None = None):
        super().__init__(solution.message if message is None else message)
        self.solution = solution


def _frozen(a, dtype=float) -> np.ndarray:
    """A read-only float copy of a."""
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False, kw_only=True)
class State:
    """A configuration of the model, not necessarily an equilibrium (SI units, base
    frame): a start for a solve (``guess=``), or the shape of a drawing.

    lengths : (n,) leg lengths (m), as commanded: each rod's arc length is its length
    plus its leg's ``length_offset`` (:attr:`rod_lengths`). position : (3,) platform-frame
    origin (m).
    R : (3, 3) platform orientation, platform to base frame; rotvec its rotation vector
    (rad). force, moment : (3,) the applied platform load (N, N m; base frame, at
    the platform origin). unknowns : (n, 6) each leg's base values in the kernels'
    layout (see :mod:`pcm.engine.kernels`). steps, scheme : the integration grid of rod_states.
    """

    design: Design
    lengths: np.ndarray
    position: np.ndarray
    R: np.ndarray
    _x: np.ndarray = field(repr=False)
    force: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(3)))
    moment: np.ndarray = field(default_factory=lambda: _frozen(np.zeros(3)))
    steps: int = DEFAULT_STEPS
    scheme: str = DEFAULT_SCHEME
    _states: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        for name in ("lengths", "position", "R", "_x", "force", "moment"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    def __getstate__(self) -> dict:
        """For pickle: the fields, without the packed design (looked up again where
        the state is unpickled)."""
        out = dict(self.__dict__)
        out.pop("packed", None)
        return out

    @functools.cached_property
    def packed(self) -> packing.Packed:
        """The design in the kernels' arrays (:func:`pcm.engine.packing.pack`), looked up
        once per state: what the solver asks of the design."""
        return packing.pack(self.design)

    @functools.cached_property
    def rotvec(self) -> np.ndarray:
        """(3,) rotation vector (rad) of ``R``: R = exp(hat(rotvec)). Read-only, computed
        once (a state is immutable)."""
        return _frozen(so3.log(self.R))

    @property
    def rod_lengths(self) -> np.ndarray:
        """(n,) the rods' arc lengths (m): :attr:`lengths` plus the legs' length offsets
        (:meth:`pcm.model.design.Design.rod_lengths`); a new array each time."""
        return self.design.rod_lengths(self.lengths)

    @property
    def transform(self) -> np.ndarray:
        """(4, 4) homogeneous transform of the platform frame, platform to base (metres):
        [[R, position], [0, 0, 0, 1]]; a new array each time."""
        return so3.transform(self.position, self.R)

    @property
    def rotation(self):
        """The platform orientation as a ``scipy.spatial.transform.Rotation`` (platform
        to base: ``rotation.apply(v)`` is ``R @ v``; ``as_quat()`` gives the quaternion,
        scalar last)."""
        from scipy.spatial.transform import Rotation
        return Rotation.from_matrix(self.R)

    def rod_states(self, steps: int | None = None) -> list[RodState]:
        """Each leg's state along its arc length, integrated with the solve's grid
        (``steps`` equal steps of its scheme, or as many as given): a list of
        :class:`~pcm.solver.strain.RodState` records with ``s`` (m), ``p`` (k, 3) m, ``R``
        (k, 3, 3), ``n`` (k, 3) N, ``m`` (k, 3) N m, all in the base frame, and
        ``strain`` at the outer surface; they read as dicts too (``st["p"]``)."""
        steps = self.steps if steps is None else int(steps)
        if steps not in self._states:
            P, leg_flags = self.packed.P, self.packed.leg_flags
            out = []
            for i in range(self.design.n_legs):
                a = kernels.rod_states(P[i], leg_flags[i], float(self.lengths[i]),
                                       self._x[i].copy(), steps,
                                       kernels.SCHEME_NAMES.index(self.scheme))
                out.append(RodState(a[:, 0], a[:, 1:4], a[:, 4:13].reshape(-1, 3, 3),
                                    a[:, 13:16], a[:, 16:19], self.design.legs[i].rod))
            self._states[steps] = out
        return self._states[steps]


@dataclass(frozen=True, eq=False, kw_only=True)
class Drawing(State):
    """A shape to draw, not an equilibrium: a State whose rod centrelines are given
    (``shapes``, per leg a dict as :meth:`State.rod_states` returns) instead of
    integrated (a buckling or vibration mode displaced, for the figures)."""

    shapes: tuple = ()

    @classmethod
    def of(cls, state: State, shapes, position=None, R=None) -> "Drawing":
        """``state`` drawn with the rod centrelines ``shapes`` (per leg a dict as
        :meth:`State.rod_states` returns) and, where given, another platform pose
        (position m, R platform to base frame)."""
        return cls(design=state.design, lengths=state.lengths, force=state.force,
                   moment=state.moment, _x=state._x,
                   position=state.position if position is None else position,
                   R=state.R if R is None else R, steps=state.steps, scheme=state.scheme,
                   shapes=tuple(shapes))

    def rod_states(self, steps: int | None = None) -> list[RodState]:
        """The given shapes as :class:`~pcm.solver.strain.RodState` records (no rod, so
        no ``strain``: it is not an equilibrium's); ``steps`` is ignored."""
        return [RodState(st["s"], st["p"], st["R"], st["n"], st["m"]) for st in self.shapes]


@dataclass(frozen=True, eq=False, kw_only=True)
class Solution(State):
    """Result of a forward or inverse kinematics solve (SI units, base frame): immutable,
    its residuals and verdicts computed when it was made.

    lengths : (n,) leg lengths (m).
    position : (3,) platform-frame origin (m). R : (3, 3) platform orientation, mapping
    platform-frame vectors to the base frame; rotvec : its rotation vector (rad).
    base_force, base_moment : (n, 3) internal force n(0) (N) and moment m(0) (N m) at each
        leg's base; the rod exerts them on its base support.
    tensions : (n,) axial force at each base, n(0) . tangent (N, positive = tension):
        the actuator force.
    tip_force, tip_moment : (n, 3) n(L), m(L): what each leg carries into the platform.
    residual : largest scaled residual (the convergence test is residual <= tol).
    residual_blocks : largest residual of each block in user units: ``position_mm``,
        ``orientation_deg``, ``tip_moment_Nmm``, ``force_N``, ``moment_Nmm``.

    Verdicts (None where not computed: an unconverged solve, or a caller that skipped
    them): ``stable``, ``admissible``, ``on_branch`` and ``flags`` (a tuple of
    :class:`~pcm.solver.verdicts.Flag`, empty when all is well), ``clearance`` (m), and the
    reports behind them, ``stability`` and ``geometry`` (see :mod:`pcm.solver.verdicts`).
    """

    kind: str
    status: Status
    iterations: int
    residual: float
    residual_blocks: dict
    tol: float
    jacobian_evaluations: int = 0
    strategy_record: Strategy | None = None
    stability: StabilityReport | None = None
    geometry: Geometry | None = None
    on_branch: bool | None = None
    _jacobian: np.ndarray | None = field(default=None, repr=False)
    _peaks: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "residual_blocks",
                           MappingProxyType(dict(self.residual_blocks)))

    def __getstate__(self) -> dict:
        """For pickle (a result sent back by a worker process): the read-only view of
        the residual blocks as a plain dict."""
        return dict(super().__getstate__(), residual_blocks=dict(self.residual_blocks))

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state, residual_blocks=MappingProxyType(
            dict(state["residual_blocks"])))

    @property
    def strategy(self) -> str:
        """How the solve found its answer, as a sentence (``strategy_record`` has the
        fields); "" when the caller gave none."""
        return "" if self.strategy_record is None else str(self.strategy_record)

    def __repr__(self) -> str:
        """One line: kind, outcome, lengths and pose in mm and degrees, flags (the full
        design and arrays are its attributes)."""
        if not self.converged:
            return f"Solution({self.kind} of {self.design.name!r}: {self.status.value})"
        v = self.shown_values()

        def fmt(a):
            return "[" + ", ".join(f"{x:.6g}" for x in a) + "]"

        flags = ", ".join(f.value for f in self.flags) or "none"
        return (f"Solution({self.kind} of {self.design.name!r}: converged; lengths_mm="
                f"{fmt(self.lengths * io.MM)}, position_mm={fmt(v['position_mm'])}, "
                f"rotation_deg={fmt(v['rotation_deg'])}, flags: {flags})")

    def _repr_html_(self) -> str:
        """The solution in a notebook: its verdict, pose and one row per leg (length
        mm, tension N, largest strain %)."""
        from ..model.display import table
        if not self.converged:
            return table(repr(self), [], [], self.message)
        v = self.shown_values()
        e = self.strain.equivalent
        rows = [[i + 1, f"{L * io.MM:.6f}", f"{T:.6f}", f"{100 * e[i]:.3g}"]
                for i, (L, T) in enumerate(zip(self.lengths, v["tensions_N"]))]
        pose = (f"position {io.vector(v['position_mm'], 4)} mm, rotation "
                f"{io.vector(v['rotation_deg'], 4)} deg")
        return table(f"{self.design.name}: {self.kind}, {self.verdict}",
                     ["leg", "length (mm)", "tension (N)", "largest strain (%)"], rows, pose)

    @functools.cached_property
    def strain(self):
        """The largest strains along each leg (:class:`pcm.solver.strain.Strain`:
        bending, axial, torsional shear, von Mises equivalent at the outer surface, and
        where along the leg): from the verdicts' compiled scan of each rod where the
        solve made them, else from its rod states (:func:`pcm.solver.strain.strain_of`,
        the same definitions in NumPy); computed once."""
        if self._peaks is not None:
            return Strain.of_peaks(self._peaks)
        return strain_of(self)

    @property
    def converged(self) -> bool:
        """True when the residual met the tolerance (``status`` is CONVERGED)."""
        return self.status is Status.CONVERGED

    @property
    def stable(self) -> bool | None:
        """Elastically stable (see :mod:`pcm.solver.verdicts`); None if not tested."""
        return None if self.stability is None else self.stability.stable

    @property
    def admissible(self) -> bool | None:
        """No rod through the base or platform plate, no two rods interpenetrating;
        None if not tested."""
        return None if self.geometry is None else self.geometry.admissible

    @property
    def clearance(self) -> float | None:
        """Smallest rod-rod surface gap (m; negative: interpenetration; inf with one
        leg); None if not tested."""
        return None if self.geometry is None else self.geometry.clearance

    @property
    def flags(self) -> tuple:
        """The :class:`~pcm.solver.verdicts.Flag` s of a converged solution, in the vocabulary's
        order; empty when it is stable, admissible and on the branch followed (or when
        those were not tested)."""
        return flags_of(self.stable, () if self.geometry is None else self.geometry.flags,
                        self.on_branch, self.overstrained)

    @property
    def overstrained(self) -> bool | None:
        """Whether a leg's equivalent strain (:attr:`strain`) exceeds its rod's
        ``yield_strain``; None where no leg's rod sets one, or not converged (the test
        is :meth:`pcm.engine.packing.Packed.overstrained`, the compiled paths' too)."""
        if not self.converged or np.isnan(self.packed.yield_strain).all():
            return None
        over = self.packed.overstrained(self.strain.equivalent)
        assert not isinstance(over, list)   # one equilibrium's (n,) strains: one value
        return over

    @property
    def verdict(self) -> str:
        """One line for people: the verdicts, and what each flag means here."""
        if not self.converged:
            return "not converged"
        parts = []
        if self.stability is None:
            parts.append("stability not tested")
        else:
            parts.append(self.stability.message)
        g = self.geometry
        if g is None:
            parts.append("geometry not tested")
        else:
            gap = ""
            if np.isfinite(g.clearance):
                assert g.contact is not None   # a finite gap is between two legs
                a, b = g.contact
                gap = (f"legs {a} and {b} interpenetrate by {-g.clearance * 1e3:.3g} mm"
                       if g.clearance < 0 else
                       f"smallest rod gap {g.clearance * 1e3:.3g} mm, legs {a} and {b}")
            if not g.flags:
                parts.append(f"admissible ({gap})" if gap else "admissible")
            else:
                bits = []
                if Flag.THROUGH_BASE in g.flags:
                    i = int(np.argmax(g.base_depth))
                    bits.append(f"leg {i + 1} passes {g.base_depth[i] * 1e3:.3g} mm through "
                                f"the base plate")
                if Flag.THROUGH_PLATFORM in g.flags:
                    i = int(np.argmax(g.platform_depth))
                    bits.append(f"leg {i + 1} passes {g.platform_depth[i] * 1e3:.3g} mm "
                                f"through the platform plate")
                if Flag.ROD_CONTACT in g.flags:
                    bits.append(gap)
                parts.append("inadmissible: " + "; ".join(bits))
        if self.overstrained:
            worst = [(e / y, i) for i, (e, y) in enumerate(zip(
                self.strain.equivalent, (leg.rod.yield_strain for leg in self.design.legs)))
                if y is not None]
            ratio, i = max(worst)
            parts.append(f"overstrained: leg {i + 1} strained to {100 * self.strain.equivalent[i]:.3g}% "
                         f"({ratio:.3g} times its yield strain)")
        if self.on_branch is None:
            parts.append("branch not verified")
        else:
            parts.append("on the branch followed" if self.on_branch else
                         "on a distant branch (not connected to the branch followed)")
        flags = ", ".join(f.value for f in self.flags)
        return ("flagged (" + flags + "): " if flags else "ok: ") + "; ".join(parts)

    @property
    def message(self) -> str:
        """One line: how the solve ended, iterations, strategy and residual per block
        (mm, deg, N, N mm); with a hint when it did not converge."""
        r = self.residual_blocks
        how = f" ({self.strategy})" if self.strategy else ""
        text = (f"{self.kind}: {self.status.value} after {self.iterations} iterations{how}; "
                f"largest residuals: position {r['position_mm']:.3g} mm, orientation "
                f"{r['orientation_deg']:.3g} deg, tip moment {r['tip_moment_Nmm']:.3g} N mm, "
                f"platform force {r['force_N']:.3g} N, platform moment "
                f"{r['moment_Nmm']:.3g} N mm (scaled {self.residual:.3g}, tolerance "
                f"{self.tol:.3g})")
        if not self.converged:
            text += (". Hint: start from a nearby converged solution (guess=...), approach "
                     "the target in smaller steps, or check that it is reachable.")
        return text

    def check(self) -> "Solution":
        """Return self if converged, else raise :class:`ConvergenceError` with the residual."""
        if not self.converged:
            raise ConvergenceError(self)
        return self

    def shown_values(self) -> dict:
        """Pose, tensions and base wrenches in user units, the values below the solve's
        resolution (NOISE_TOLS x its tolerance times the length, force and moment scales
        of :func:`pcm.engine.packing.scales`; radians for the rotation) set to 0."""
        ls, fs, ms, angle = noise_floors(self.packed, self.lengths, self.tol)
        z = io.zero_noise
        return {"position_mm": z(self.position, ls) * io.MM,
                "rotation_deg": z(self.rotvec, angle) * io.DEG,
                "tensions_N": z(self.tensions, fs), "base_force_N": z(self.base_force, fs),
                "base_moment_Nmm": z(self.base_moment, ms) * io.NMM}

    def to_dict(self) -> dict:
        """JSON-ready summary in user units (mm, degrees, N, N mm): the keys of the CLI's
        --json (see README.md, "Verdicts and exit codes"). Values below the solve's
        resolution are 0 (see shown_values)."""
        shown = self.shown_values()
        return {
            "converged": self.converged,
            "status": self.status.name.lower(),
            "message": self.message,
            "design": self.design.name,
            "lengths_mm": io.to_list(self.lengths * io.MM),
            "tensions_N": io.to_list(shown["tensions_N"]),
            "position_mm": io.to_list(shown["position_mm"]),
            "rotation_deg": io.to_list(shown["rotation_deg"]),
            "base_force_N": io.to_list(shown["base_force_N"]),
            "base_moment_Nmm": io.to_list(shown["base_moment_Nmm"]),
            "residual": self.residual,
            "residual_blocks": dict(self.residual_blocks),
            "iterations": self.iterations,
            "strategy": self.strategy,
            "strategy_record": (None if self.strategy_record is None
                                else self.strategy_record.to_dict()),
            "steps_per_leg": self.steps,
            "stable": self.stable,
            "admissible": self.admissible,
            "on_branch": self.on_branch,
            "flags": [f.value for f in self.flags],
            "clearance_mm": (None if self.clearance is None
                             else io.to_list(self.clearance * io.MM)),
            "verdict": self.verdict,
            **(self.strain.to_dict() if self.converged
               else {"strain": None, "strain_at_mm": None}),
        }

    CSV_HEADER = (["leg", "length_mm", "tension_N", "base_fx_N", "base_fy_N", "base_fz_N",
                   "base_mx_Nmm", "base_my_Nmm", "base_mz_Nmm"] + io.POSE_COLUMNS)

    def to_csv(self, path) -> None:
        """One row per leg (columns CSV_HEADER: the leg from 1, its length (mm), tension
        (N), base force (N) and moment (N mm), base frame, then the platform pose, the
        same on every row). Raises OSError if the path cannot be written."""
        v = self.shown_values()
        pose = [*v["position_mm"], *v["rotation_deg"]]
        rows = [[i + 1, self.lengths[i] * io.MM, v["tensions_N"][i], *v["base_force_N"][i],
                 *v["base_moment_Nmm"][i], *pose] for i in range(self.design.n_legs)]
        io.write_csv(path, self.CSV_HEADER, rows)

    def text(self) -> str:
        """The solution for people (:meth:`table`): the :class:`Result` protocol's text."""
        return self.table()

    def table(self) -> str:
        """The solution for people: message, verdict, pose and one line per leg (and,
        for a design with length offsets, a line saying the lengths are commanded)."""
        v = self.shown_values()
        rows = [f"{self.design.name}: {self.message}", f"verdict: {self.verdict}", "",
                f"platform position (mm):        {io.vector(v['position_mm'])}",
                f"platform rotation vector (deg): {io.vector(v['rotation_deg'])}", "",
                " leg   length (mm)   tension (N)   base force (N)"]
        for i in range(self.design.n_legs):
            rows.append(f"{i + 1:4d} {io.fixed(self.lengths[i] * io.MM, 6, 13)} "
                        f"{io.fixed(v['tensions_N'][i], 6, 13)}   "
                        f"{io.vector(v['base_force_N'][i])}")
        offsets = self.design.length_offsets
        if np.any(offsets):
            rows.append("lengths as commanded; each rod is longer by its leg's length offset "
                        "(mm): " + " ".join(f"{x * io.MM:.4f}" for x in offsets))
        return "\n".join(rows)

    @property
    def base_force(self) -> np.ndarray:
        """(n, 3) internal force n(0) at each leg's base (N, base frame)."""
        return packing.base_forces(self._x)

    @property
    def base_moment(self) -> np.ndarray:
        """(n, 3) internal moment m(0) at each leg's base (N m, base frame); zero about the
        tangent of a torsion-free base and zero for a spherical one."""
        return self.packed.base_moments(self._x)

    @property
    def base_tangents(self) -> np.ndarray:
        """(n, 3) unit tangent of each rod at its base (base frame): the hole's axis, or
        for a spherical base the tilted one."""
        return self.packed.base_tangents(self._x)

    @property
    def tensions(self) -> np.ndarray:
        """(n,) axial force at each base, n(0) . tangent (N, positive = tension): the
        actuator force."""
        return self.packed.tensions(self._x)

    @property
    def tip_force(self) -> np.ndarray:
        """(n, 3) internal force n(L) at each leg's tip (N, base frame): what the leg
        carries into the platform."""
        return np.array([s["n"][-1] for s in self.rod_states()])

    @property
    def tip_moment(self) -> np.ndarray:
        """(n, 3) internal moment m(L) at each leg's tip (N m, base frame)."""
        return np.array([s["m"][-1] for s in self.rod_states()])
