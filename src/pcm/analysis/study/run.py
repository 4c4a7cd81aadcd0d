"""The study itself: plan the designs, evaluate the ones the store lacks on an executor,
record each as it finishes, and summarise the store (scaling laws, Pareto set)."""

from __future__ import annotations

import concurrent.futures as cf
import os
import time
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Callable

import numpy as np

from ... import __version__, io
from ...io import files
from ...model.design import DesignError
from . import laws, metrics as metrics_mod
from .plan import parse_vary, plan
from .store import Store, base_digest, design_id

__all__ = ["study", "StudyResult", "dask_executor", "EXECUTORS"]

EXECUTORS = ("processes", "serial", "dask")


@dataclass(frozen=True, eq=False)
class StudyResult:
    """A study's designs and what they show.

    designs : one dict per design, in the plan's order: id, parameters {key: value},
        metrics {name: value or None}, not_computed {name: reason}, verdicts, details,
        status ("ok", "partial", "failed"), reason, seconds, pcm_version.
    scaling : {metric: {key: {exponent, ci95, residual, points[, exact, deviation,
        exact_holds]}}} (:func:`pcm.analysis.study.laws.fit_scaling`).
    pareto : ids of the Pareto set over ``objectives`` [(max|min, metric)] among the
        designs meeting ``constraints`` [(metric, op, value)].
    evaluated, reused : designs evaluated by this run, and found in the store.
    folder : the study's folder (its store, study.json, study.csv), or None.
    """

    designs: list
    scaling: dict
    pareto: list
    evaluated: int
    reused: int
    varied: dict
    metrics: tuple
    objectives: list = field(default_factory=list)
    constraints: list = field(default_factory=list)
    base: str = ""
    gravity_free: bool = True
    folder: Path | None = None
    seconds: float = 0.0
    settings: dict = field(default_factory=dict)

    @property
    def failed(self) -> list:
        """The designs that failed (no usable reference state, or invalid)."""
        return [d for d in self.designs if d["status"] == "failed"]

    @property
    def partial(self) -> list:
        """The designs with a metric not computed."""
        return [d for d in self.designs if d["status"] == "partial"]

    def to_dict(self) -> dict:
        """The JSON of the study (study.json): designs, scaling, pareto, evaluated,
        reused, and what the study states (base, varied, metrics with units, reference,
        settings, objectives, constraints)."""
        keep = ("id", "parameters", "metrics", "not_computed", "verdicts", "details",
                "status", "reason", "seconds", "pcm_version")
        return {"designs": [{k: d.get(k) for k in keep} for d in self.designs],
                "scaling": self.scaling, "pareto": list(self.pareto),
                "evaluated": self.evaluated, "reused": self.reused,
                "base_design": self.base, "gravity_free": self.gravity_free,
                "varied": {k: list(v) for k, v in self.varied.items()},
                "metrics": {m: {"unit": metrics_mod.METRICS[m][0],
                                "definition": metrics_mod.METRICS[m][1]} for m in self.metrics},
                "reference": metrics_mod.REFERENCE,
                "settings": self.settings,
                "objectives": [f"{s}:{m}" for s, m in self.objectives],
                "constraints": [f"{m}{op}{v:g}" for m, op, v in self.constraints],
                "seconds": self.seconds}

    def csv_rows(self) -> tuple[list, list]:
        """(header, rows) of study.csv: id, status, the parameters, the metrics, reason."""
        keys = list(self.varied)
        header = ["id", "status"] + keys + list(self.metrics) + ["reason"]
        rows = [[d["id"], d["status"]] + [d["parameters"].get(k) for k in keys]
                + ["" if d["metrics"].get(m) is None else d["metrics"][m]
                   for m in self.metrics] + [d["reason"] or ""] for d in self.designs]
        return header, rows

    def to_csv(self, path) -> None:
        """study.csv (see :meth:`csv_rows`). Raises OSError."""
        io.write_csv(path, *self.csv_rows())

    def text(self) -> str:
        """A few lines for people: counts, exponents, the Pareto set."""
        lines = [f"study of {self.base}: {len(self.designs)} designs ({self.evaluated} "
                 f"evaluated, {self.reused} from the store), {len(self.failed)} failed, "
                 f"{len(self.partial)} with a metric not computed"]
        for m, by_key in self.scaling.items():
            for k, f in by_key.items():
                ci = "" if f["ci95"] is None else f" [{f['ci95'][0]:.4g}, {f['ci95'][1]:.4g}]"
                law = f" (exact {f['exact']:g})" if "exact" in f else ""
                lines.append(f"  {m} ~ {k}^{f['exponent']:.4f}{ci}{law}")
        if self.objectives:
            lines.append(f"  Pareto set ({len(self.pareto)}): {', '.join(self.pareto)}")
        for d in self.failed:
            lines.append(f"  failed {d['id']} {d['parameters']}: {d['reason']}")
        return "\n".join(lines)

    def write(self, folder=None) -> None:
        """study.json and study.csv in ``folder`` (default: the study's; TypeError when
        neither is given)."""
        where = folder or self.folder
        if where is None:
            raise TypeError("write: the study has no folder (it ran without out); give one")
        folder = Path(where)
        files.write_text(folder / "study.json", io.json_text(self.to_dict()) + "\n")
        self.to_csv(folder / "study.csv")


def _base(design) -> tuple[dict, str]:
    """(contents, label) of the base design: a TOML path, a dict, or None (the
    prototype)."""
    if design is None:
        text = resources.files("pcm.model.designs").joinpath("prototype.toml").read_text()
        return tomllib.loads(text), "prototype (built in)"
    if isinstance(design, dict):
        return design, "a design given as a dict"
    p = Path(design)
    try:
        return tomllib.loads(p.read_text()), str(p)
    except OSError as e:
        raise DesignError(f"{design}: cannot read design file ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise DesignError(f"{design}: not valid TOML: {e}") from None


def dask_executor(scheduler: str):
    """A ``concurrent.futures`` executor on the Dask cluster at ``scheduler`` (its
    address; extra ``pcm-robotics[dask]``)."""
    import distributed
    return distributed.Client(scheduler).get_executor()


def _executor(executor, jobs, scheduler):
    """(executor or None: in this process, a function that closes it or None)."""
    if isinstance(executor, cf.Executor):
        return executor, None
    if executor == "dask":
        if not scheduler:
            raise ValueError("executor dask: needs scheduler (a Dask scheduler's address)")
        import distributed
        client = distributed.Client(scheduler)
        return client.get_executor(), client.close
    if scheduler:
        raise ValueError("scheduler: only with executor dask")
    if executor in (None, "processes"):
        if jobs == 1:
            return None, None
        pool = cf.ProcessPoolExecutor(max_workers=jobs or os.cpu_count() or 1)
        return pool, lambda: pool.shutdown(cancel_futures=True)
    if executor == "serial":
        return None, None
    raise ValueError(f"executor: one of {', '.join(EXECUTORS)} or a "
                     f"concurrent.futures.Executor, got {executor!r}")


class _Runner:
    """Evaluates the parameter sets the store lacks, on an executor, recording each row
    as it finishes; counts what it evaluated and reused."""

    def __init__(self, base, metrics, settings, digest, out, progress):
        self.base, self.metrics, self.settings, self.digest = base, metrics, settings, digest
        self.store = Store(out) if out is not None else None
        self.progress, self.evaluated, self.reused, self.total = progress, 0, 0, 0

    def run(self, sets, pool) -> list[dict]:
        """The rows of ``sets`` (in their order), from the store or evaluated now."""
        ids = [design_id(self.digest, p) for p in sets]
        have = self.store.get(ids) if self.store is not None else {}
        rows = {i: r for i, r in have.items() if set(self.metrics) <= set(r["metrics"])}
        self.reused += len(rows)
        todo = list({i: p for i, p in zip(ids, sets) if i not in rows}.items())
        if pool is None:
            for i, p in todo:
                self._record(rows, i, metrics_mod.evaluate(self.base, p, self.metrics,
                                                           self.settings))
        else:
            futures = {pool.submit(metrics_mod.evaluate, self.base, p, self.metrics,
                                   self.settings): i for i, p in todo}
            for fut in cf.as_completed(futures):
                self._record(rows, futures[fut], fut.result())
        return [rows[i] for i in dict.fromkeys(ids)]

    def _record(self, rows, i, row):
        row.update(id=i, base=self.digest)
        rows[i] = row
        if self.store is not None:
            self.store.put(row)
        self.evaluated += 1
        if self.progress is not None:
            self.progress(self.evaluated, max(self.total - self.reused, self.evaluated))

    def close(self):
        if self.store is not None:
            self.store.close()


def study(design=None, vary=None, metrics=None, out=None, *, samples: int | None = None,
          sampler: str = "sobol", seed: int = 0, objectives=(), constraints=(),
          optimise: int | None = None, optimiser: str = "nsga2", storage: str | None = None,
          executor=None, scheduler: str | None = None, jobs: int | None = None,
          settings: dict | None = None,
          progress: Callable[[int, int], None] | None = None) -> StudyResult:
    """A study of designs made from ``design`` (a TOML file's path, its parsed contents,
    or None: the prototype).

    vary : {KEY: [values]} for a full grid, {KEY: (lo, hi)} with ``samples`` for a
        quasi-random design of experiments (``sampler`` "sobol" or "lhs", ``seed``), or
        the CLI's "KEY=V1,V2" / "KEY=LO:HI" strings. Keys: :data:`VALID_KEYS`
        (:mod:`pcm.analysis.study.keys`).
    metrics : names of :data:`METRICS` (default :data:`DEFAULT_METRICS`).
    out : the study's folder: its store (study.sqlite; designs already there are not
        evaluated again), study.json and study.csv. None: nothing kept.
    objectives : "max:NAME" / "min:NAME" of the Pareto set; constraints: "NAME>=VALUE"
        (or <=, >, <, ==) a design of the set must meet.
    optimise : a number of trials of Optuna's multi-objective sampler (``optimiser``
        "nsga2" or "tpe", seeded with ``seed``) over ``vary``'s ranges, in place of a grid
        or samples: each trial a design of the study (extra ``pcm-robotics[optimise]``);
        ``storage``: Optuna's storage URL (default: ``DIR/optuna.sqlite``), which trials
        on several machines may share.
    executor : "processes" (default: a process pool of ``jobs`` workers, all cores
        by default; jobs=1 runs in this process), "serial", "dask" (the Dask cluster
        whose scheduler is at the address ``scheduler``; extra ``pcm-robotics[dask]``),
        or any ``concurrent.futures.Executor`` (:func:`dask_executor` gives a Dask
        cluster's).
    settings : entries of :data:`SETTINGS` to change (the pose set, the workspace grid,
        the load steps, a tension limit in N); part of each design's id.
    progress : called as progress(done, total) as designs finish.
    A design that fails is recorded with its reason and never stops the study; bad keys,
    values or metric names raise ValueError before anything runs.
    """
    t0 = time.perf_counter()
    base, label = _base(design)
    vary = parse_vary(vary)
    metrics = tuple(metrics or metrics_mod.DEFAULT_METRICS)
    for m in metrics:
        metrics_mod.check_metric(m)
    objectives = laws.parse_objectives(objectives)
    constraints = laws.parse_constraints(constraints)
    for name in [m for _, m in objectives] + [m for m, _, _ in constraints]:
        if name not in metrics:
            raise ValueError(f"{name}: an objective or constraint must be one of the "
                             f"study's metrics ({', '.join(metrics)})")
    settings = metrics_mod.merged_settings(settings)
    digest = base_digest({"design": base, "settings": settings})
    runner = _Runner(base, metrics, settings, digest, out, progress)
    if optimise is None:
        sets = plan(base, vary, samples, sampler, seed)
        runner.total = len(sets)
    pool, close = _executor(executor, jobs, scheduler)
    try:
        if optimise is None:
            designs = runner.run(sets, pool)
        else:
            from .optimise import optimise_trials
            designs = optimise_trials(runner, pool, base, vary, optimise, objectives,
                                      constraints, seed, optimiser, storage, out)
    finally:
        if close is not None:
            close()
        runner.close()
    gravity = np.asarray(base.get("gravity", {}).get("vector_m_s2", [0, 0, 0]), float)
    gfree = not np.any(gravity)
    scaling = laws.with_exact_laws(laws.fit_scaling(designs, list(vary), metrics), gfree)
    result = StudyResult(designs, scaling, laws.pareto(designs, objectives, constraints),
                         runner.evaluated, runner.reused, vary, metrics, objectives, constraints, label,
                         gfree, None if out is None else Path(out),
                         time.perf_counter() - t0, settings)
    if out is not None:
        result.write()
    return result
