"""The ranges pcm's functions accept for their counts and sizes, and the error and
warnings that name the parameter they are about.

A :class:`ParameterError` is a ValueError whose ``param`` is the keyword of the function
that refused it (``steps``, ``load_steps``, ``grid``, ...); its text names that keyword
(``steps: must be 1..1000, got 0``), and :meth:`ParameterError.named` gives the same text
under another name, so that the command line can say ``--steps: must be 1..1000, got 0``.
:class:`PcmWarning` (and :class:`UnitsHint`, a hint that numbers given in mm look like
metres) carry a ``param`` the same way; they go through :mod:`warnings`.
"""

from __future__ import annotations

__all__ = ["MAX_STEPS", "MAX_FRAMES", "MAX_LEGS", "MAX_ROWS", "ParameterError", "PcmWarning",
           "UnitsHint", "check_range", "check_steps", "check_frames"]

#: Largest number of integration steps per leg accepted: a solve's cost grows linearly
#: with it (2 s at 100,000 for one converging FK solve), so a mistyped huge value would
#: otherwise run for hours.
MAX_STEPS = 1_000
#: Most time steps a simulation may take (``duration / dt``): each keeps a frame of the
#: robot (about 150 kB for six legs at the default steps), so a mistyped duration would
#: otherwise ask for hundreds of GiB (1e9 s at 8.3 ms: 745 GiB) before its first step.
#: The live server (``pcm serve``) takes the same cap.
MAX_FRAMES = 5_000
#: Most legs a design may have (real ones have 3 to 12): a solve's cost grows with the
#: cube of the legs (each Newton step's dense system), and a solve is one compiled call
#: that Ctrl-C cannot cut short. A Newton solve that runs its 60 iterations took 0.23 s
#: at 32 legs, 0.66 s at 48 and 1.3 s at 64 (``pcm design check``, five of them: 1.2 s,
#: 3.3 s, 6.6 s); a 1,000-leg design check ran for ten minutes without output.
MAX_LEGS = 32
#: Most data rows an input table (CSV: poses, lengths, loads) may have; the file is
#: read row by row and refused at row MAX_ROWS + 1, before it fills memory.
MAX_ROWS = 100_000
#: Placeholder in a message template for the parameter's name.
PARAM = "{param}"


class _Named:
    """A message about one parameter: ``param`` and a template in which ``{param}``
    stands for its name."""

    def _setup(self, param: str, template: str) -> str:
        self.param, self.template = param, template
        return self.named(param)

    def named(self, name: str) -> str:
        """The message with the parameter called ``name`` (a CLI flag, say): ``name: ...``,
        or the template as it is where it starts with the name."""
        text = self.template.replace(PARAM, name)
        return text if self.template.startswith(PARAM) else f"{name}: {text}"


class ParameterError(_Named, ValueError):
    """A parameter's value is refused; ``param`` names it (see the module's docstring)."""

    def __init__(self, param: str, template: str):
        super().__init__(self._setup(param, template))


class PcmWarning(_Named, UserWarning):
    """A warning about one parameter's value; the computation goes on."""

    kind = "warning"

    def __init__(self, param: str, template: str):
        super().__init__(self._setup(param, template))


class UnitsHint(PcmWarning):
    """Numbers given in one unit that look like another (mm that look like metres)."""

    kind = "hint"


def check_range(param: str, value, lo: int, hi: int | None = None, what: str = ""):
    """``value`` (returned) if ``lo <= value <= hi`` (no upper bound for None), or None;
    else ParameterError ``expected lo..hi[ what], got value``."""
    if value is not None and not (lo <= value and (hi is None or value <= hi)):
        span = f"at least {lo}" if hi is None else f"{lo}..{hi}"
        raise ParameterError(param, f"expected {span}{what}, got {value}")
    return value


def check_steps(steps, even: bool = False, param: str = "steps"):
    """Integration steps per leg: None (the default) or 1..MAX_STEPS (``even``: an even
    number 2..MAX_STEPS, as the dynamics' RK4 takes)."""
    if steps is None:
        return None
    if even and not (2 <= steps <= MAX_STEPS and steps % 2 == 0):
        raise ParameterError(param, f"must be even, 2..{MAX_STEPS}, got {steps}")
    if not 1 <= steps <= MAX_STEPS:
        raise ParameterError(param, f"must be 1..{MAX_STEPS}, got {steps}")
    return steps


def check_frames(dt: float, duration: float, param: str = "duration") -> int:
    """The number of time steps ``round(duration / dt)`` (s, s) of a simulation, or a
    ParameterError naming ``param`` when it is above MAX_FRAMES (or not a number)."""
    count = duration / dt if dt > 0 else float("inf")
    if not count <= MAX_FRAMES + 0.5:
        raise ParameterError(param, f"at most {MAX_FRAMES} time steps, got duration / dt = "
                                    f"{duration:g} s / {dt:g} s = {count:.4g} steps")
    return int(round(count))
