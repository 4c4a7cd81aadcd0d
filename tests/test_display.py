"""Rich display in notebooks (issue 36, item 3): a design, a solution and a batch of
solves show as HTML tables with their verdicts (Jupyter calls _repr_html_)."""

from __future__ import annotations

import numpy as np

import pcm
from pcm.analysis.workspace import workspace_slice


def test_a_design_shows_its_legs(prototype):
    html = prototype._repr_html_()
    assert html.count("<tr>") == 1 + prototype.n_legs       # header and one row a leg
    assert "torsion-free / clamped" in html and "&#x27;prototype&#x27;" in html


def test_a_solution_shows_its_verdict_and_legs(prototype):
    sol = prototype.inverse([0, 0, 0.4]).check()
    html = sol._repr_html_()
    assert sol.verdict.split(" (")[0] in html and "405.282388" in html
    assert html.count("<tr>") == 1 + 6 and "largest strain (%)" in html
    bad = prototype.inverse([0.05, 0, 0.4], np.radians([20, 0, 0]), max_iter=1,
                            fallback=False)             # one Newton step: not there yet
    assert not bad.converged and bad.status.value in bad._repr_html_()


def test_a_batch_shows_its_summary_and_first_rows(prototype):
    poses = np.tile([0.0, 0.0, 0.4, 0.0, 0.0, 0.0], (25, 1))
    poses[:, 1] = np.linspace(0, 0.01, 25)
    path = pcm.solve_path(prototype, poses=poses)
    html = path._repr_html_()
    assert "25 of 25 points converged" in html
    assert html.count("<tr>") == 1 + path.HTML_ROWS and "5 more rows" in html
    ws = workspace_slice(prototype, ("x", "y"), (-0.01, 0.01), (-0.01, 0.01), 2)
    assert "workspace slice" in ws._repr_html_() and "leg lengths" in ws._repr_html_()


def test_text_is_escaped(tmp_path):
    """A design's description is shown as text, never as markup."""
    from pathlib import Path
    source = Path(pcm.__file__).parent / "model" / "designs" / "prototype.toml"
    path = tmp_path / "d.toml"
    path.write_text(source.read_text().replace('description = "',
                                               'description = "<script>x</script> ', 1))
    html = pcm.load_design(path)._repr_html_()
    assert "<script>" not in html and "&lt;script&gt;" in html
