"""``pcm report`` (the paper recomputed, or a design's report) and ``pcm serve`` (the
live view until Ctrl-C)."""

from __future__ import annotations

from ...model.design import load_design
from . import EXIT_OK, BadInput


def report(args) -> int:
    from ..report import build_report
    design = None if args.design is None else load_design(args.design)
    jobs = "auto" if args.jobs is None else args.jobs
    print(f"report: {build_report(args.out, design, True, args.grid, args.load_steps, jobs)}")
    return EXIT_OK


def serve(args) -> int:
    from .. import serve
    try:
        return serve.run(load_design(args.design), host=args.host, port=args.port)
    except OSError as e:
        raise BadInput(f"--host/--port: cannot listen on {args.host}:{args.port} "
                       f"({e.strerror or e})") from None
