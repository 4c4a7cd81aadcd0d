"""The study's record: one SQLite database (the standard library's) in the study's
folder, ``DIR/study.sqlite``, one row per design, written as each design finishes (so an
interrupted study loses at most the designs in flight). A design's id is a digest of the
base design's contents and its parameters: the same command run again finds what it
has and evaluates only what is missing.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from pathlib import Path

__all__ = ["Store", "design_id", "STORE_NAME"]

STORE_NAME = "study.sqlite"

_SCHEMA = """CREATE TABLE IF NOT EXISTS designs (
    id TEXT PRIMARY KEY, base TEXT NOT NULL, parameters TEXT NOT NULL,
    metrics TEXT NOT NULL, not_computed TEXT NOT NULL, verdicts TEXT NOT NULL,
    details TEXT NOT NULL, status TEXT NOT NULL, reason TEXT, seconds REAL,
    pcm_version TEXT, finished REAL)"""
_JSON = ("parameters", "metrics", "not_computed", "verdicts", "details")
_COLUMNS = ("id", "base", "parameters", "metrics", "not_computed", "verdicts", "details",
            "status", "reason", "seconds", "pcm_version", "finished")


def base_digest(base: dict) -> str:
    """A short digest of a design file's contents (canonical JSON)."""
    return hashlib.sha256(json.dumps(base, sort_keys=True, default=str).encode()).hexdigest()[:16]


def design_id(base: str, parameters: dict) -> str:
    """The id of the design ``parameters`` applied to the base of digest ``base``."""
    text = json.dumps({"base": base, "parameters": {k: float(v) for k, v in
                                                   sorted(parameters.items())}},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


class Store:
    """The designs of a study folder (created if missing)."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / STORE_NAME
        self._db = sqlite3.connect(self.path, timeout=60)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute(_SCHEMA)
        self._db.commit()

    def get(self, ids) -> dict:
        """{id: row} of the ids stored."""
        out = {}
        ids = list(ids)
        for a in range(0, len(ids), 500):
            chunk = ids[a:a + 500]
            q = f"SELECT {', '.join(_COLUMNS)} FROM designs WHERE id IN " \
                f"({', '.join('?' * len(chunk))})"
            for values in self._db.execute(q, chunk):
                row = dict(zip(_COLUMNS, values))
                for k in _JSON:
                    row[k] = json.loads(row[k])
                out[row["id"]] = row
        return out

    def put(self, row: dict) -> None:
        """Write one design's row (replacing one of the same id) and commit."""
        values = {**row, "finished": time.time()}
        for k in _JSON:
            values[k] = json.dumps(values.get(k) or {}, sort_keys=True)
        self._db.execute(f"INSERT OR REPLACE INTO designs ({', '.join(_COLUMNS)}) VALUES "
                         f"({', '.join('?' * len(_COLUMNS))})",
                         [values.get(c) for c in _COLUMNS])
        self._db.commit()

    def close(self) -> None:
        self._db.close()
