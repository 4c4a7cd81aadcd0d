"""The figures of a design study (pcm.analysis.study): each metric against a varied
parameter, the fitted power laws on log-log axes, the Pareto front. Drawing only."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

__all__ = ["figure_metrics_against", "figure_scaling", "figure_pareto"]


def _grid(n: int):
    cols = min(n, 3)
    return cols, math.ceil(n / cols)


def _points(designs, key, metric):
    pts = [(d["parameters"][key], d["metrics"][metric]) for d in designs
           if d["status"] != "failed" and d["metrics"].get(metric) is not None
           and d["parameters"].get(key) is not None]
    return np.array(pts, float).reshape(-1, 2)


def figure_metrics_against(designs, key: str, metrics, title=None) -> Figure:
    """One panel per metric: its value at every design (not failed) against ``key``."""
    cols, rows = _grid(len(metrics))
    fig = Figure(figsize=(4.2 * cols, 3.2 * rows), layout="constrained")
    for k, m in enumerate(metrics):
        ax = fig.add_subplot(rows, cols, k + 1)
        p = _points(designs, key, m)
        ax.plot(p[:, 0], p[:, 1], "o", ms=4)
        ax.set_xlabel(key)
        ax.set_ylabel(m, fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"metrics against {key}")
    return fig


def figure_scaling(designs, key: str, fits: dict, title=None) -> Figure:
    """Log-log panels, one per metric fitted against ``key`` (``fits``: {metric: fit}):
    the designs' values and the fitted power law's slope through their geometric mean."""
    metrics = list(fits)
    cols, rows = _grid(max(len(metrics), 1))
    fig = Figure(figsize=(4.2 * cols, 3.2 * rows), layout="constrained")
    for k, m in enumerate(metrics):
        ax = fig.add_subplot(rows, cols, k + 1)
        p = _points(designs, key, m)
        p = p[(p[:, 0] > 0) & (p[:, 1] > 0)]
        ax.loglog(p[:, 0], p[:, 1], "o", ms=4, label="designs")
        f = fits[m]
        x = np.geomspace(p[:, 0].min(), p[:, 0].max(), 20)
        x0, y0 = np.exp(np.log(p[:, 0]).mean()), np.exp(np.log(p[:, 1]).mean())
        law = f" (exact {f['exact']:g})" if "exact" in f else ""
        ax.loglog(x, y0 * (x / x0) ** f["exponent"], "-",
                  label=f"slope {f['exponent']:.4g}{law}")
        ax.set_xlabel(key)
        ax.set_ylabel(m, fontsize=8)
        _plain_ticks(ax, p[:, 0])
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(title or f"power laws in {key} (log-log)")
    return fig


def _plain_ticks(ax, x) -> None:
    """Log axes labelled at the values studied (up to 8) in plain numbers."""
    values = np.unique(x)
    if values.size <= 8:
        ax.set_xticks(values, [f"{v:g}" for v in values])
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())


def figure_pareto(designs, objectives, pareto_ids, title=None) -> Figure:
    """The designs on the first two objectives' axes, the Pareto set marked (with one
    objective: the designs ranked by it)."""
    fig = Figure(figsize=(5.5, 4.2), layout="constrained")
    ax = fig.add_subplot()
    names = [m for _, m in objectives]
    ok = [d for d in designs if d["status"] != "failed"
          and all(d["metrics"].get(m) is not None for m in names)]
    keep = set(pareto_ids)
    if len(names) >= 2:
        for group, style, label in ((False, "o", "designs"), (True, "s", "Pareto set")):
            p = np.array([[d["metrics"][names[0]], d["metrics"][names[1]]] for d in ok
                          if (d["id"] in keep) == group], float).reshape(-1, 2)
            ax.plot(p[:, 0], p[:, 1], style, ms=5 if group else 3, label=label)
        ax.set_xlabel(f"{names[0]} ({objectives[0][0]})")
        ax.set_ylabel(f"{names[1]} ({objectives[1][0]})")
    else:
        v = sorted(d["metrics"][names[0]] for d in ok)
        ax.plot(range(1, len(v) + 1), v, "o")
        ax.set_xlabel("design (ranked)")
        ax.set_ylabel(f"{names[0]} ({objectives[0][0]})")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title or "trade-off")
    return fig
