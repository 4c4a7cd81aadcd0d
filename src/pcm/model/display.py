"""Rich display in notebooks: the small HTML tables that Jupyter shows for a design, a
solution and a batch of solves (their ``_repr_html_``), built from escaped text only (no
script, no style beyond the table's own).
"""

from __future__ import annotations

import html

__all__ = ["table"]


def table(caption: str, header, rows, note: str | None = None) -> str:
    """An HTML table: ``caption`` above, ``header`` (column names) and ``rows`` (lists of
    cells, each shown with ``str``), ``note`` below; every text escaped."""
    def cells(tag, values):
        return "".join(f"<{tag}>{html.escape(str(v))}</{tag}>" for v in values)
    head = f"<tr>{cells('th', header)}</tr>" if header else ""
    body = "".join(f"<tr>{cells('td', r)}</tr>" for r in rows)
    foot = f"<p>{html.escape(note)}</p>" if note else ""
    return (f"<div class=\"pcm\"><table><caption style=\"text-align:left\">"
            f"<b>{html.escape(caption)}</b></caption>{head}{body}</table>{foot}</div>")
