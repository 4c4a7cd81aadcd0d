"""User units and file formats: the one place where SI values become mm, degrees, N and
N mm, where JSON gets its null for NaN, and where CSV tables are written (one header
row, units in the column names), and where numbers are rounded for people: JSON and CSV
floats to SIGNIFICANT digits, text to fixed decimals without a sign on zero, and values
below a solver's resolution (:func:`zero_noise`) as 0.

Every result type's ``to_dict()`` (JSON-ready, user units) and ``to_csv(path)`` use
these; the CLI, the report and the benchmarks print what they give.
"""

from __future__ import annotations

import csv
import itertools
import json
import math

import numpy as np

__all__ = ["MM", "DEG", "NMM", "POSE_COLUMNS", "LOAD_COLUMNS", "TWIST_ROWS", "WRENCH_ROWS", "POSE_UNITS",
           "SIGNIFICANT", "length_columns", "tension_columns", "pose_user", "to_list", "json_text", "read_csv", "write_csv", "cell", "fixed", "vector",
           "zero_noise", "not_converged", "MAX_LINE_BYTES"]

#: SI -> user units: m -> mm, rad -> deg, N m -> N mm.
MM = 1e3
DEG = 180.0 / math.pi
NMM = 1e3

#: Pose coordinates as columns (the platform-frame origin, mm; the rotation vector, deg).
POSE_COLUMNS = ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]
#: A platform load as columns (N at the platform origin, N mm; base frame).
LOAD_COLUMNS = ["fx_N", "fy_N", "fz_N", "mx_Nmm", "my_Nmm", "mz_Nmm"]


def length_columns(n: int) -> list[str]:
    """The columns of n leg lengths, L1_mm..Ln_mm (commanded lengths, mm; legs from 1)."""
    return [f"L{i + 1}_mm" for i in range(n)]


def tension_columns(n: int) -> list[str]:
    """The columns of n leg forces, T1_N..Tn_N (axial, tension positive, N; legs from 1)."""
    return [f"T{i + 1}_N" for i in range(n)]


#: Body-twist rows of the manipulator Jacobian (per mm of leg length: mm/mm, deg/mm).
TWIST_ROWS = ["vx_mm", "vy_mm", "vz_mm", "wx_deg", "wy_deg", "wz_deg"]
#: Wrench rows of a stiffness (N, N mm).
WRENCH_ROWS = ["Fx_N", "Fy_N", "Fz_N", "Mx_Nmm", "My_Nmm", "Mz_Nmm"]
#: Unit of each pose coordinate as users see it, and the factor from SI to it.
#: Significant digits of floats in JSON and CSV: the solvers' default tolerance is 1e-10
#: of their scales, so digits past the tenth are noise (1.3000000000000003 mm -> 1.3).
SIGNIFICANT = 10
POSE_UNITS = {"x": ("mm", MM), "y": ("mm", MM), "z": ("mm", MM),
              "rx": ("deg", DEG), "ry": ("deg", DEG), "rz": ("deg", DEG)}


def pose_user(position, rotvec) -> list:
    """[x, y, z (mm), rx, ry, rz (deg)] of a position (m) and a rotation vector (rad)."""
    return to_list(np.r_[np.asarray(position, float) * MM, np.asarray(rotvec, float) * DEG])


def count(k: int, noun: str, plural: str | None = None) -> str:
    """``k`` and the noun in the number it takes: "1 step", "2 steps"."""
    return f"{k} {noun if k == 1 else (plural or noun + 's')}"


def _round(v: float) -> float:
    return float(f"{v:.{SIGNIFICANT}g}") + 0.0  # + 0.0: no -0.0


def to_list(a):
    """A JSON-ready nested list of an array (or a float) rounded to SIGNIFICANT digits,
    NaN and inf as None."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 0:
        v = float(a)
        return _round(v) if math.isfinite(v) else None
    return [to_list(x) for x in a]


def json_text(obj, indent: int | None = 1) -> str:
    """``obj`` as JSON text, every float in it rounded to SIGNIFICANT digits (NaN and inf
    as null, numpy scalars and arrays as numbers and lists)."""
    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple, np.ndarray)):
            return [clean(v) for v in x]
        if isinstance(x, (bool, np.bool_)):
            return bool(x)
        if isinstance(x, (int, np.integer)):
            return int(x)
        if isinstance(x, (float, np.floating)):
            return _round(float(x)) if math.isfinite(x) else None
        return x
    return json.dumps(clean(obj), indent=indent, allow_nan=False)


def zero_noise(a, floor: float) -> np.ndarray:
    """``a`` with the values of magnitude at most ``floor`` (a solver's resolution in
    their unit, e.g. its tolerance times the force scale) set to exactly 0."""
    a = np.asarray(a, dtype=float)
    return np.where(np.abs(a) <= floor, 0.0, a)


def fixed(x: float, decimals: int = 6, width: int = 0) -> str:
    """``x`` to ``decimals`` places, right-aligned in ``width``; a value that rounds to
    zero prints as 0 without a sign (never -0.000000). With a ``width``, the text keeps
    a space before it so that columns never run together: a value too wide for it
    (1e9 mm in a 10-wide column) takes fewer decimals, then exponent notation."""
    x = float("nan") if x is None else float(x)
    if not math.isfinite(x):
        return f"{x:{width}}"
    if round(x, decimals) == 0.0:
        x = 0.0
    text = f"{x:.{decimals}f}"
    if width and len(text) >= width:
        shorter = [f"{x:.{d}f}" for d in range(decimals - 1, -1, -1)] + \
            [f"{x:.{p}e}" for p in range(max(width - 7, 0), -1, -1)]
        text = next((t for t in shorter if len(t) < width), shorter[-1])
        return f"{text:>{width}}" if len(text) < width else " " + text
    return f"{text:>{width}}"


def vector(v, decimals: int = 6) -> str:
    """``[a, b, c]`` of :func:`fixed` values."""
    return "[" + ", ".join(fixed(x, decimals) for x in v) + "]"


def cell(x) -> str:
    """One CSV cell: floats to SIGNIFICANT digits (nan for None or NaN), booleans as
    true/false, the rest as text."""
    if x is None:
        return "nan"
    if isinstance(x, (bool, np.bool_)):
        return "true" if x else "false"
    if isinstance(x, (float, np.floating)):
        return f"{_round(float(x)):.{SIGNIFICANT}g}"
    return str(x)


def read_csv(path, columns: list[str], max_rows: int | None = None) -> np.ndarray:
    """The named columns of a CSV file with one header row, as an (N, len(columns)) float
    array in the file's row order (other columns are ignored, so a pcm output table can
    be read back). The file (UTF-8, a byte-order mark allowed) is read row by row: at
    most ``max_rows`` data rows (default :data:`pcm.model.limits.MAX_ROWS`, 100,000) are
    taken, a longer file being refused at the first row past them. Raises ValueError
    naming the file and line on a missing column, a cell that is not a finite number,
    bytes that are not UTF-8, a malformed row, too many rows, or no data rows; OSError
    when it cannot be read. ``path`` may also be an open text stream (its messages then
    say "CSV")."""
    from ..model.limits import MAX_ROWS
    max_rows = MAX_ROWS if max_rows is None else max_rows
    if hasattr(path, "read"):
        return _read_rows(path, "CSV", columns, max_rows)
    with open(path, "rb") as f:
        return _read_rows(_text_lines(f, path), path, columns, max_rows)


#: Longest line (bytes) of an input table: a row of a few numbers is far shorter.
MAX_LINE_BYTES = 65_536


def _text_lines(f, path):
    """The lines of the binary file ``f`` decoded as UTF-8 one by one, so that an error
    names the line; a line longer than MAX_LINE_BYTES is refused before it is read whole."""
    for n in itertools.count(1):
        raw = f.readline(MAX_LINE_BYTES + 1)
        if not raw:
            return
        if len(raw) > MAX_LINE_BYTES:
            raise ValueError(f"{path}: line {n}: longer than {MAX_LINE_BYTES} bytes")
        try:
            yield raw.decode("utf-8-sig" if n == 1 else "utf-8")
        except UnicodeDecodeError as e:
            raise ValueError(f"{path}: line {n}: not UTF-8 text (byte "
                             f"{raw[e.start:e.start + 1]!r} at column {e.start + 1})") from None


def _read_rows(lines, path, columns, max_rows) -> np.ndarray:
    reader = csv.reader(lines)
    out: list[np.ndarray] = []
    idx: list[int] | None = None
    line = 1
    while True:
        try:
            row = next(reader, None)
        except csv.Error as e:
            raise ValueError(f"{path}: line {reader.line_num}: not a CSV row ({e})") from None
        if row is None:
            break
        line = reader.line_num
        if not any(c.strip() for c in row):
            continue                      # blank lines (trailing ones, say) are skipped
        if idx is None:
            head = [c.strip() for c in row]
            missing = [c for c in columns if c not in head]
            if missing:
                raise ValueError(f"{path}: line {line}: missing column(s) {', '.join(missing)}; "
                                 f"the header needs {','.join(columns)} (got {','.join(head)})")
            idx = [head.index(c) for c in columns]
            continue
        if len(out) == max_rows:
            raise ValueError(f"{path}: line {line}: more than {max_rows} data rows (the most "
                             f"an input table may have)")
        values = np.empty(len(columns))
        for j, k in enumerate(idx):
            cell_text = row[k].strip() if k < len(row) else ""
            try:
                v = float(cell_text)
            except ValueError:
                v = float("nan")
            if not math.isfinite(v):
                raise ValueError(f"{path}: line {line}: column {columns[j]}: expected a "
                                 f"finite number, got {cell_text[:40]!r}"
                                 f"{' (cut)' if len(cell_text) > 40 else ''}")
            values[j] = v
        out.append(values)
    if idx is None:
        raise ValueError(f"{path}: empty file; expected a header row {','.join(columns)}")
    if not out:
        raise ValueError(f"{path}: no data rows after the header")
    return np.array(out)


def write_csv(path, header: list, rows: list) -> None:
    """Write one header row, then ``rows`` (see :func:`cell`), whole or not at all
    (:func:`pcm.io.files.atomic_open`: a temporary file renamed over ``path``; a symbolic
    link there is replaced, not followed). Raises OSError when the path cannot be
    written."""
    from .files import atomic_open
    with atomic_open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows([cell(x) for x in row] for row in rows)


def not_converged(converged, what: str, listed: bool = False, note: str = "") -> str | None:
    """For people: how many of a batch's points did not converge ("3 of 40 WHAT did not
    converge (marked in the output)"; ``listed``: their numbers from 1, the first 20;
    ``note`` added in the brackets), or None when all did."""
    bad = np.flatnonzero(~np.asarray(converged, dtype=bool))
    if bad.size == 0:
        return None
    which = (f"{what} {', '.join(str(i + 1) for i in bad[:20])}{', ...' if bad.size > 20 else ''}"
             f"; " if listed else "")
    return (f"{bad.size} of {np.size(converged)} {what} did not converge ({which}marked in "
            f"the output{', ' + note if note else ''})")
