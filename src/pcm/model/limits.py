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

__all__ = ["MAX_STEPS", "ParameterError", "PcmWarning", "UnitsHint", "check_range",
           "check_steps"]

#: Largest number of integration steps per leg accepted: a solve's cost grows linearly
#: with it (2 s at 100,000 for one converging FK solve), so a mistyped huge value would
#: otherwise run for hours.
MAX_STEPS = 1_000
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
