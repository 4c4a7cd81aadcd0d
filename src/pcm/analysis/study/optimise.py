"""The optimiser of a study: Optuna's multi-objective samplers (NSGA-II, or TPE) over
the continuous ranges of a study's parameters, each trial a design of the study.

Trials are asked in batches of the executor's width (a fixed BATCH, so that the same
seed gives the same trials on any executor), evaluated like any design of the study
(from the store where it has them), and told in the order asked: a design that fails, or
lacks an objective, is a failed trial; the constraints reach the sampler as Optuna's
constraint values (<= 0 feasible). Optuna's storage (default ``DIR/optuna.sqlite``; any
URL it takes, a database server's for trials on several machines) keeps the trials, so
a study run again goes on from the trials it has.
"""

from __future__ import annotations


from .keys import INTEGER_KEYS
from .store import design_id

__all__ = ["optimise_trials", "OPTIMISERS", "BATCH"]

OPTIMISERS = ("nsga2", "tpe")
#: Trials asked before any is told: the designs evaluated in parallel.
BATCH = 8


def _constraint_values(row, constraints) -> list[float]:
    """Optuna's constraint values of a row (<= 0: met)."""
    out = []
    for name, op, v in constraints:
        x = row["metrics"].get(name)
        if x is None:
            out.append(1.0)
        elif op in (">=", ">"):
            out.append(v - x if op == ">=" else v - x + (1e-12 if x == v else 0.0))
        elif op in ("<=", "<"):
            out.append(x - v if op == "<=" else x - v + (1e-12 if x == v else 0.0))
        else:
            out.append(abs(x - v))
    return out


def optimise_trials(runner, pool, base, vary, trials, objectives, constraints, seed,
                    optimiser, storage, out) -> list[dict]:
    """Run ``trials`` trials (in all, counting those ``storage`` has) and return every
    trial's design row, in trial order."""
    try:
        import optuna
    except ImportError:
        raise ValueError("optimise: needs Optuna (extra pcm-robotics[optimise]: pip "
                         "install optuna)") from None
    if not isinstance(trials, int) or trials < 1:
        raise ValueError(f"optimise: a number of trials >= 1, got {trials!r}")
    if optimiser not in OPTIMISERS:
        raise ValueError(f"optimiser: one of {', '.join(OPTIMISERS)}, got {optimiser!r}")
    if not objectives:
        raise ValueError("optimise: needs objectives (max:METRIC or min:METRIC)")
    lists = [k for k, v in vary.items() if not isinstance(v, tuple)]
    if lists:
        raise ValueError(f"{lists[0]}: the optimiser takes ranges LO:HI")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    modern = hasattr(optuna.trial.Trial, "set_constraint")    # Optuna 5
    cons = (lambda t: t.user_attrs.get("constraints", [1.0] * len(constraints))) \
        if constraints and not modern else None
    sampler = optuna.samplers.NSGAIISampler(seed=seed, constraints_func=cons) \
        if optimiser == "nsga2" else \
        optuna.samplers.TPESampler(seed=seed, multivariate=True, constraints_func=cons)
    if storage is None and out is not None:
        storage = f"sqlite:///{out}/optuna.sqlite"
    name = f"pcm-{runner.digest}-{optimiser}-{seed}"
    study = optuna.create_study(directions=["maximize" if s == "max" else "minimize"
                                            for s, _ in objectives],
                                sampler=sampler, storage=storage, study_name=name,
                                load_if_exists=True)
    runner.total = trials
    rows = []
    for stored in study.trials:         # the ones stored: their designs
        if stored.state.is_finished() and "parameters" in stored.user_attrs:
            rows += runner.run([stored.user_attrs["parameters"]], None)
    while len(rows) < trials:
        batch = [study.ask() for _ in range(min(BATCH, trials - len(rows)))]
        sets = [{k: (float(t.suggest_int(k, int(round(lo)), int(round(hi))))
                     if k in INTEGER_KEYS else t.suggest_float(k, lo, hi))
                 for k, (lo, hi) in vary.items()} for t in batch]
        got = runner.run(sets, pool)
        by_id = {r["id"]: r for r in got}
        for t, p in zip(batch, sets):
            row = by_id[design_id(runner.digest, p)]
            rows.append(row)
            t.set_user_attr("parameters", p)
            values = [row["metrics"].get(m) for _, m in objectives]
            if row["status"] == "failed" or any(v is None for v in values):
                study.tell(t, state=optuna.trial.TrialState.FAIL)
                continue
            if constraints:
                values_c = _constraint_values(row, constraints)
                if modern:
                    for (name, op, v), c in zip(constraints, values_c):
                        t.set_constraint(f"{name}{op}{v:g}", c)
                else:
                    t.set_user_attr("constraints", values_c)
            study.tell(t, values)
    return rows


