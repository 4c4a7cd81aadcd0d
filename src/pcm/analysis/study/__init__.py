"""Design studies: many designs made from one by varying its parameters, each evaluated
for the same metrics at a stated reference state, recorded as it finishes, then the
power laws that the metrics follow in the parameters and the trade-offs between them.

``study(design, vary={...}, metrics=[...], out=DIR)`` returns a :class:`StudyResult`.
Modules: :mod:`.keys` (the parameters and how each is applied), :mod:`.plan` (grids and
quasi-random samples), :mod:`.metrics` (one definition per metric, with units),
:mod:`.store` (the SQLite record in DIR), :mod:`.laws` (scaling fits, Pareto sets),
:mod:`.run` (the study itself, on an executor). docs/studies.md describes them all.
"""

from __future__ import annotations

from .keys import DERIVED_KEYS, TOML_KEYS, VALID_KEYS
from .laws import EXACT_LAWS
from .metrics import DEFAULT_METRICS, METRICS, SETTINGS
from .run import StudyResult, dask_executor, study

__all__ = ["study", "StudyResult", "METRICS", "DEFAULT_METRICS", "SETTINGS", "VALID_KEYS",
           "TOML_KEYS", "DERIVED_KEYS", "EXACT_LAWS", "dask_executor"]
