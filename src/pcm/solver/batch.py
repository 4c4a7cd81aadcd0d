"""Batched results: many solves of one design in one value, :class:`Batch`.

One class serves every batch of solves: :func:`pcm.sweep` (points in any order, on an
executor), :func:`pcm.solve_path` (a path in order) and
:func:`pcm.analysis.workspace.workspace_slice` (a 2-D grid of poses, ``grid`` set).
Per-point arrays have the batch's ``shape`` in front: (N,) for a list of points,
(len(a), len(b)) for a grid. Failed points hold NaN; a failed point never stops a batch.

Units are SI (m, rad, N), base frame; poses are rows [x, y, z, rx, ry, rz] (m; rotation
vector in rad). Its ``to_dict``, ``to_csv`` and ``text`` speak the CLI's units (mm,
degrees, N).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .. import io
from ..io import POSE_UNITS
from ..model import so3
from .results import noise_floors
from .strain import KINDS, Strain
from .verdicts import assess_chain

__all__ = ["Batch", "Grid", "blank", "put", "put_chain", "merge"]

#: The per-point arrays of a batch, in the order of its fields.
ARRAYS = ("lengths", "tensions", "position", "rotvec", "converged", "residual",
          "iterations", "stable", "admissible", "on_branch", "clearance", "strain",
          "strain_at")
#: The arrays computed with the verdicts (None without them).
VERDICT_ARRAYS = ("stable", "admissible", "clearance", "flags", "strain", "strain_at")


@dataclass(frozen=True, eq=False)
class Grid:
    """The axes of a 2-D batch (a workspace slice): ``vary`` the two pose coordinates
    varied (names from x, y, z, rx, ry, rz), ``a`` and ``b`` their values (m or rad),
    ``nominal`` (6,) the pose [x, y, z, rx, ry, rz] (m, rad) the others keep."""

    vary: tuple[str, str]
    nominal: np.ndarray
    a: np.ndarray
    b: np.ndarray

    def columns(self) -> tuple[str, str]:
        """The two coordinates' column names, with their units (x_mm, rz_deg)."""
        a, b = self.vary
        return f"{a}_{POSE_UNITS[a][0]}", f"{b}_{POSE_UNITS[b][0]}"


@dataclass(frozen=True, eq=False)
class Batch:
    """Per-point results of many solves of one design, in input order (SI units, base
    frame). Failed points hold NaN.

    kind : "inverse" or "forward". inputs : shape + (6,) poses [x, y, z, rx, ry, rz]
    (m, rad) or shape + (n,) leg lengths (m), as given. lengths : shape + (n,) leg
    lengths (m); tensions : shape + (n,) axial force at each leg's base (N, positive =
    tension). position : shape + (3,) platform-frame origin (m, base frame); rotvec :
    shape + (3,) platform rotation vector (rad). converged : shape, bool. residual :
    shape, largest scaled residual (converged when <= the solver's tolerance).
    iterations : shape, Newton iterations.
    Verdicts (see :class:`pcm.solver.results.Solution`), computed when ``verdicts`` is
    True: stable, admissible, on_branch : shape, bool (False where not converged); clearance :
    shape, smallest rod-rod gap (m, NaN where not tested); flags : nested lists of shape
    ``shape`` whose items are tuples of flag names; strain : shape + (n, 4) each leg's
    largest strains at the outer surface (dimensionless; bending, axial, shear,
    equivalent: :data:`pcm.solver.strain.KINDS`), strain_at : shape + (n,) the arc length
    (m, from the base) where the equivalent is largest (NaN where not converged). path : True for a path solved in
    order (each point's on_branch: on the path's branch). grid : the axes of a 2-D batch
    (a workspace slice), else None. strategies : {how a solve started: points}, where
    counted. design_name : the design's name.
    """

    kind: str
    inputs: np.ndarray
    lengths: np.ndarray
    tensions: np.ndarray
    position: np.ndarray
    rotvec: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    iterations: np.ndarray
    verdicts: bool = False
    path: bool = False
    stable: np.ndarray | None = None
    admissible: np.ndarray | None = None
    on_branch: np.ndarray | None = None
    clearance: np.ndarray | None = None
    flags: list | None = None
    strain: np.ndarray | None = None
    strain_at: np.ndarray | None = None
    grid: Grid | None = None
    strategies: dict = field(default_factory=dict)
    design_name: str = ""

    @classmethod
    def of(cls, kind: str, inputs, arrays: dict, *, verdicts: bool, grid: Grid | None = None,
           **kw) -> "Batch":
        """A batch from :func:`blank`'s flat arrays (filled by :func:`put`), shaped as
        ``inputs`` without its last axis; without verdicts their arrays are None."""
        inputs = np.asarray(inputs)
        shape = inputs.shape[:-1]

        def shaped(key: str) -> np.ndarray:
            return np.asarray(arrays[key]).reshape(shape + np.shape(arrays[key])[1:])

        def verdict(key: str) -> np.ndarray | None:    # one of VERDICT_ARRAYS
            return shaped(key) if verdicts else None

        flags = list(arrays["flags"])
        if len(shape) == 2:
            flags = [flags[i * shape[1]:(i + 1) * shape[1]] for i in range(shape[0])]
        return cls(kind=kind, inputs=inputs, lengths=shaped("lengths"),
                   tensions=shaped("tensions"), position=shaped("position"),
                   rotvec=shaped("rotvec"), converged=shaped("converged"),
                   residual=shaped("residual"), iterations=shaped("iterations"),
                   verdicts=verdicts, stable=verdict("stable"),
                   admissible=verdict("admissible"), on_branch=shaped("on_branch"),
                   clearance=verdict("clearance"), flags=flags if verdicts else None,
                   strain=verdict("strain"), strain_at=verdict("strain_at"), grid=grid,
                   **kw)

    # ------------------------------------------------------------------ the counts

    @property
    def shape(self) -> tuple:
        """The points' layout: (N,) or, for a grid, (len(a), len(b))."""
        return self.converged.shape

    @property
    def n_failed(self) -> int:
        """Number of points that did not converge."""
        return int((~self.converged).sum())

    @property
    def n_flagged(self) -> int:
        """Number of converged points with a flag (unstable, inadmissible, distant,
        overstrained)."""
        return 0 if self.flags is None else sum(1 for f in self._flat_flags() if f)

    def _verdict_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                       np.ndarray, np.ndarray]:
        """(stable, admissible, on_branch, clearance, strain, strain_at) of a batch made
        with its verdicts, which :meth:`of` sets (with :attr:`flags`); ValueError for a
        batch without them."""
        st, ad, ob, cl = self.stable, self.admissible, self.on_branch, self.clearance
        e, at = self.strain, self.strain_at
        if (st is None or ad is None or ob is None or cl is None or e is None or at is None
                or self.flags is None):
            raise ValueError(f"this {self.kind} batch was made without its verdicts")
        return st, ad, ob, cl, e, at

    def _flat_flags(self) -> list:
        if self.flags is None:
            return [None] * self.converged.size
        return [f for row in self.flags for f in row] if self.grid else list(self.flags)

    # ------------------------------------------------------------------ user units

    @property
    def lengths_mm(self) -> np.ndarray:
        """Leg lengths (mm), NaN where not converged."""
        return self.lengths * io.MM

    @property
    def tensions_N(self) -> np.ndarray:
        """Leg tensions (N, positive = tension), NaN where not converged."""
        return self.tensions

    @property
    def _grid(self) -> Grid:
        if self.grid is None:
            raise AttributeError("a batch of points in a list has no grid axes (vary, a, b, "
                                 "nominal)")
        return self.grid

    @property
    def vary(self) -> tuple[str, str]:
        """A grid's two varied coordinates."""
        return self._grid.vary

    @property
    def nominal(self) -> np.ndarray:
        """A grid's nominal pose (m, rad)."""
        return self._grid.nominal

    @property
    def a(self) -> np.ndarray:
        """A grid's first axis (m or rad)."""
        return self._grid.a

    @property
    def b(self) -> np.ndarray:
        """A grid's second axis (m or rad)."""
        return self._grid.b

    @property
    def a_values(self) -> np.ndarray:
        """A grid's first axis in user units (mm or deg)."""
        return self.a * POSE_UNITS[self.vary[0]][1]

    @property
    def b_values(self) -> np.ndarray:
        """A grid's second axis in user units (mm or deg)."""
        return self.b * POSE_UNITS[self.vary[1]][1]

    # ------------------------------------------------------------------ the family

    def summary(self) -> str:
        """One line: how many points converged, failed and were flagged."""
        n = self.converged.size
        if self.grid is not None:
            (ua, _), (ub, _) = (POSE_UNITS[v] for v in self.vary)
            return (f"workspace slice {self.vary[0]} ({ua}) x {self.vary[1]} ({ub}), "
                    f"{self.a.size} x {self.b.size} points: {n - self.n_failed} converged, "
                    f"{self.n_failed} failed, {self.n_flagged} flagged (unstable, "
                    f"inadmissible, overstrained or on a distant branch)")
        text = (f"{self.kind} {'path' if self.path else 'sweep'}: {n - self.n_failed} of {n} "
                f"points converged, {self.n_failed} failed")
        return text + (f", {self.n_flagged} flagged" if self.verdicts
                       else " (verdicts not computed)")

    def text(self, title: str | None = None) -> str:
        """For people. A grid: the summary and the ranges of lengths and tensions; a list:
        the summary (after ``title``) and one line per point: converged, flags, pose (mm,
        deg) and the lengths (mm)."""
        if self.grid is not None:
            L = self.lengths_mm
            ranges = ("no point converged: no leg lengths or tensions to show"
                      if np.isnan(L).all() else
                      f"leg lengths {np.nanmin(L):.3f} to {np.nanmax(L):.3f} mm; tensions "
                      f"{np.nanmin(self.tensions):.3f} to {np.nanmax(self.tensions):.3f} N")
            return f"{title or self.design_name}: {self.summary()}\n{ranges}"
        n = self.lengths.shape[-1]
        rows = [f"{title or self.design_name}: {self.summary()}",
                "  row  converged  flags" + " " * 18 + "".join(f"{c:>10s}" for c in
                                                               io.POSE_COLUMNS)
                + "".join(f"{f'L{i + 1}_mm':>12s}" for i in range(n))]
        for i, f in enumerate(self._flat_flags()):
            shown = "-" if f is None else ("+".join(f) or "ok")
            rows.append(f"{i + 1:5d}  {str(bool(self.converged[i])):>9s}  {shown:23.23s}"
                        + "".join(io.fixed(v, 3, 10) for v in
                                  io.pose_user(self.position[i], self.rotvec[i]))
                        + "".join(io.fixed(v, 6, 12) for v in self.lengths[i] * io.MM))
        return "\n".join(rows)

    #: Rows a notebook shows of a list of points (the first ones; to_csv has them all).
    HTML_ROWS = 20

    def _repr_html_(self) -> str:
        """The batch in a notebook: its summary, and for a list of points the first
        HTML_ROWS rows (converged, flags, pose mm and deg, lengths mm)."""
        from ..model.display import table
        if self.grid is not None:
            return table(self.summary(), [], [], self.text().split("\n", 1)[1])
        n = self.lengths.shape[-1]
        rows = []
        for i, f in enumerate(self._flat_flags()[:self.HTML_ROWS]):
            rows.append([i + 1, bool(self.converged[i]),
                         "-" if f is None else ("+".join(f) or "ok"),
                         *(io.fixed(x, 3, 0).strip() for x in
                           io.pose_user(self.position[i], self.rotvec[i])),
                         *(io.fixed(x, 6, 0).strip() for x in self.lengths[i] * io.MM)])
        more = self.converged.size - len(rows)
        return table(f"{self.design_name}: {self.summary()}",
                     ["row", "converged", "flags", *io.POSE_COLUMNS,
                      *io.length_columns(n)], rows,
                     f"{more} more rows (to_csv writes them all)" if more > 0 else None)

    def to_dict(self) -> dict:
        """JSON-ready, user units, every list shaped as the batch: kind, (a grid:) vary
        and its axes a_values_<unit>, b_values_<unit>; the pose position_mm and
        rotation_deg, lengths_mm, tensions_N, converged, residual, verdicts, with
        verdicts stable, admissible, on_branch, clearance_mm, flags, strain {bending,
        axial, shear, equivalent: shaped as lengths_mm} and strain_at_mm (null where not
        converged), and the counts points, failed, flagged."""
        out: dict[str, object] = {"kind": self.kind}
        if self.grid is not None:
            a, b = self.grid.columns()
            out.update({"vary": list(self.vary),
                        f"a_values_{a.split('_')[1]}": io.to_list(self.a_values),
                        f"b_values_{b.split('_')[1]}": io.to_list(self.b_values)})
        out.update({"position_mm": io.to_list(self.position * io.MM),
                    "rotation_deg": io.to_list(self.rotvec * io.DEG),
                    "lengths_mm": io.to_list(self.lengths_mm),
                    "tensions_N": io.to_list(self.tensions),
                    "converged": self.converged.tolist(),
                    "residual": io.to_list(self.residual), "verdicts": self.verdicts})
        if self.verdicts:
            stable, admissible, on_branch, clearance, strain, strain_at = \
                self._verdict_arrays()
            nest = (lambda f: [[list(x) for x in row] for row in f]) if self.grid else \
                (lambda f: [list(x) for x in f])
            out.update(stable=stable.tolist(), admissible=admissible.tolist(),
                       on_branch=on_branch.tolist(),
                       clearance_mm=io.to_list(clearance * io.MM),
                       flags=nest(self.flags),
                       strain={k: io.to_list(strain[..., j]) for j, k in enumerate(KINDS)},
                       strain_at_mm=io.to_list(strain_at * io.MM))
        out.update(points=int(self.converged.size), failed=self.n_failed,
                   flagged=self.n_flagged)
        return out

    def to_npz(self, path) -> None:
        """Write every array to a NumPy .npz file (SI units; flags as strings joined by
        '+'; a grid's axes as grid_a, grid_b), whole or not at all (see
        :func:`pcm.io.files.atomic_open`). As numpy does, ".npz" is added to a ``path``
        without it."""
        extra: dict[str, np.ndarray] = {}
        if self.verdicts:
            stable, admissible, on_branch, clearance, strain, strain_at = \
                self._verdict_arrays()
            extra = dict(stable=stable, admissible=admissible, on_branch=on_branch,
                         clearance=clearance, strain=strain, strain_at=strain_at,
                         flags=np.array(["+".join(f) for f in self._flat_flags()]
                                        ).reshape(self.shape))
        if self.grid is not None:
            extra.update(grid_vary=np.array(self.vary), grid_a=self.a, grid_b=self.b,
                         grid_nominal=self.nominal)
        from ..io.files import atomic_open
        path = os.fspath(path)
        with atomic_open(path if path.endswith(".npz") else path + ".npz", "wb") as f:
            # allow_pickle (numpy's default) named, so that **extra can only be arrays
            np.savez(f, allow_pickle=True, kind=self.kind, inputs=self.inputs,
                     lengths=self.lengths, tensions=self.tensions, position=self.position,
                     rotvec=self.rotvec, converged=self.converged, residual=self.residual,
                     iterations=self.iterations, **extra)

    def to_csv(self, path) -> None:
        """Write one row per point in user units. A list: the pose x_mm .. rz_deg (mm,
        rotation vector in deg), converged, residual, the lengths L1_mm .. Ln_mm and the
        tensions T1_N .. Tn_N, then (with verdicts) stable, admissible, clearance_mm,
        flags (names joined by '+'), on_branch and each leg's largest equivalent strain
        strain1 .. strainn (dimensionless); the pose and length columns have the
        names of the CLI's path inputs (pcm ik --poses, pcm fk --lengths-file), so a
        path's output is the next one's input. A grid: its two coordinates (their units
        in the names), converged, residual, L1_mm .. Ln_mm, T1_N .. Tn_N, stable,
        admissible, flags, strain1 .. strainn. Failed points hold nan. Raises OSError."""
        n = self.lengths.shape[-1]
        LT = io.length_columns(n) + io.tension_columns(n)
        flat = {k: getattr(self, k).reshape(self.converged.size, *getattr(self, k).shape[
            len(self.shape):]) for k in ("lengths", "tensions", "position", "rotvec",
                                         "converged", "residual")}
        flags = self._flat_flags()
        eps = [f"strain{i + 1}" for i in range(n)]
        if self.strain is not None:
            flat["strain"] = self.strain[..., KINDS.index("equivalent")].reshape(-1, n)
        if self.grid is not None:
            head = list(self.grid.columns()) + ["converged", "residual"] + LT + [
                "stable", "admissible", "flags"] + eps
            stable, admissible, *_ = self._verdict_arrays()   # a grid has its verdicts
            st, ad = stable.ravel(), admissible.ravel()
            coords = [(a, b) for a in self.a_values for b in self.b_values]
            rows = [[*coords[k], bool(flat["converged"][k]), flat["residual"][k],
                     *(flat["lengths"][k] * io.MM), *flat["tensions"][k], bool(st[k]),
                     bool(ad[k]), "+".join(flags[k]), *flat["strain"][k]]
                    for k in range(len(coords))]
            io.write_csv(path, head, rows)
            return
        head = io.POSE_COLUMNS + ["converged", "residual"] + LT
        if self.verdicts:
            head += ["stable", "admissible", "clearance_mm", "flags", "on_branch"] + eps
            stable, admissible, on_branch, clearance, *_ = self._verdict_arrays()
        rows = []
        for i in range(self.converged.size):
            row = [*io.pose_user(flat["position"][i], flat["rotvec"][i]),
                   bool(flat["converged"][i]), flat["residual"][i],
                   *(flat["lengths"][i] * io.MM), *flat["tensions"][i]]
            if self.verdicts:
                row += [bool(stable[i]), bool(admissible[i]), clearance[i] * io.MM,
                        "+".join(flags[i]), bool(on_branch[i]), *flat["strain"][i]]
            rows.append(row)
        io.write_csv(path, head, rows)


# ---------------------------------------------------------------- building a batch

def blank(k: int, n: int) -> dict:
    """Flat per-point arrays of k points of an n-leg design, every point failed (NaN),
    for :func:`put` and :meth:`Batch.of`."""
    return {"lengths": np.full((k, n), np.nan), "tensions": np.full((k, n), np.nan),
            "position": np.full((k, 3), np.nan), "rotvec": np.full((k, 3), np.nan),
            "converged": np.zeros(k, dtype=bool), "residual": np.full(k, np.nan),
            "iterations": np.zeros(k, dtype=int), "stable": np.zeros(k, dtype=bool),
            "admissible": np.zeros(k, dtype=bool), "on_branch": np.zeros(k, dtype=bool),
            "clearance": np.full(k, np.nan), "flags": [()] * k,
            "strain": np.full((k, n, len(KINDS)), np.nan), "strain_at": np.full((k, n), np.nan)}


def put(out: dict, i: int, s, verdicts: bool) -> None:
    """Point i of ``out`` from the Solution s (left failed when s did not converge): the
    values below the solve's resolution as 0 (Solution.shown_values)."""
    out["converged"][i] = s.converged
    out["residual"][i] = s.residual
    out["iterations"][i] = s.iterations
    if s.converged:
        shown = s.shown_values()
        out["lengths"][i] = s.lengths
        out["tensions"][i] = shown["tensions_N"]
        out["position"][i] = shown["position_mm"] / io.MM
        out["rotvec"][i] = shown["rotation_deg"] / io.DEG
        out["on_branch"][i] = bool(s.on_branch)
        if verdicts:
            out["stable"][i] = bool(s.stable)
            out["admissible"][i] = bool(s.admissible)
            out["clearance"][i] = s.clearance
            out["flags"][i] = tuple(f.value for f in s.flags)
            e = s.strain
            out["strain"][i] = e.stacked()
            out["strain_at"][i] = e.at


def put_chain(out: dict, c, ok, verdicts: bool, on_branch: bool) -> None:
    """The points ``ok`` of the chain c (:func:`pcm.solver.statics.chain`) into
    ``out``, as :func:`put` stores a Solution (the values below the solve's resolution
    as 0), on_branch that of the chain's first point."""
    if not ok.any():
        return
    model = c.first.packed
    L, X = c.lengths[ok], c.X[ok]
    ls, fs, _, angle = noise_floors(model, L, c.first.tol)
    out["converged"][ok] = True
    out["residual"][ok] = c.residual[ok]
    out["iterations"][ok] = c.iterations[ok]
    out["lengths"][ok] = L
    out["tensions"][ok] = io.zero_noise(model.tensions(X), fs[:, None])
    out["position"][ok] = io.zero_noise(c.position[ok], ls[:, None])
    out["rotvec"][ok] = io.zero_noise(so3.log(c.R[ok]), angle)
    out["on_branch"][ok] = on_branch
    if verdicts:
        v = assess_chain(model, c, on_branch)
        out["stable"][ok] = v["stable"][ok]
        out["admissible"][ok] = v["admissible"][ok]
        out["clearance"][ok] = v["clearance"][ok]
        e = Strain.of_peaks(c.verdicts["peaks"][ok])
        out["strain"][ok] = e.stacked()
        out["strain_at"][ok] = e.at
        for j in np.nonzero(ok)[0]:
            out["flags"][j] = tuple(f.value for f in v["flags"][j])


def merge(parts: list[dict]) -> dict:
    """Chunks' arrays (from :func:`blank`) joined in order."""
    out: dict[str, np.ndarray | list] = {k: np.concatenate([p[k] for p in parts])
                                         for k in ARRAYS}
    out["flags"] = [f for p in parts for f in p["flags"]]
    return out
