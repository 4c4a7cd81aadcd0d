"""``pcm study``: a study of designs (pcm.analysis.study), its record and report."""

from __future__ import annotations

from ...analysis.study import study
from ...io.progress import Progress
from ..extras import require
from . import BadInput, done


def _split(text) -> list:
    return [s.strip() for s in (text or "").split(",") if s.strip()]


def run(args) -> int:
    if args.executor == "dask":
        if not args.scheduler:
            raise BadInput("--executor dask needs --scheduler ADDRESS (a Dask scheduler)")
        require("dask", "pcm study --executor dask")
    elif args.scheduler:
        raise BadInput("--scheduler: only with --executor dask")
    if args.optimise is not None:
        require("optimise", "pcm study --optimise")
    res = study(args.design, args.vary, _split(args.metrics) or None, args.out,
                samples=args.samples, sampler=args.sampler, seed=args.seed,
                optimise=args.optimise, optimiser=args.optimiser, storage=args.storage,
                objectives=_split(args.objectives), constraints=args.constraint or (),
                executor=args.executor, scheduler=args.scheduler, jobs=args.jobs,
                settings={"tension_limit_N": args.tension_limit},
                progress=Progress(not args.json, label="study: designs"))
    from ..study_report import write_study_report
    report = write_study_report(res)
    said = [f"design {d['id']} failed: {d['reason']}" for d in res.failed] + \
        [f"design {d['id']}: not computed: {d['reason']}" for d in res.partial]
    return done(args, res.to_dict(), f"{res.text()}\nreport: {report}", flagged=said)
