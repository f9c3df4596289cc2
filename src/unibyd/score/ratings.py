"""Human ratings for AS in one SQLite file: rollouts to rate (`items`: four PNG frames each, and a
private label naming the run that only exports show), and 0-10 scores by volunteers (`ratings`).

Raters see items in an order of their own (a hash of rater and item), each once; a rater's second
score of an item replaces the first. Writes are transactions, so a killed page loses no rating.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import sqlite3
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from unibyd.errors import UniBYDError

_SCHEMA = """
CREATE TABLE IF NOT EXISTS items (id TEXT PRIMARY KEY, label TEXT NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS frames (item TEXT NOT NULL REFERENCES items(id), k INTEGER NOT NULL, png BLOB NOT NULL,
                                   PRIMARY KEY (item, k));
CREATE TABLE IF NOT EXISTS ratings (item TEXT NOT NULL REFERENCES items(id), rater TEXT NOT NULL,
                                    score REAL NOT NULL CHECK (score >= 0 AND score <= 10), time REAL NOT NULL,
                                    PRIMARY KEY (item, rater));
"""


class RatingError(UniBYDError, ValueError):
    """A rating or an item the store cannot take."""


def item_id(label: str) -> str:
    """The opaque id of the item labelled `label` (what raters see instead of the label)."""
    return hashlib.sha1(label.encode()).hexdigest()[:12]


class RatingStore:
    """The ratings database at `path` (created on first use)."""

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._db() as db:
            db.executescript(_SCHEMA)

    @contextmanager
    def _db(self) -> Iterator[sqlite3.Connection]:
        db = sqlite3.connect(self.path, timeout=30.0)
        try:
            with db:  # one transaction: committed, or rolled back on error
                yield db
        finally:
            db.close()

    def add_item(self, label: str, frames: Sequence[bytes]) -> str:
        """Register (or replace the frames of) the item `label` with PNG `frames`; returns its id."""
        if not frames or any(not f.startswith(b"\x89PNG") for f in frames):
            raise RatingError(f"item {label!r}: frames must be PNG files")
        iid = item_id(label)
        with self._db() as db:
            db.execute("INSERT OR IGNORE INTO items VALUES (?, ?, ?)", (iid, label, time.time()))
            db.execute("DELETE FROM frames WHERE item = ?", (iid,))
            db.executemany("INSERT INTO frames VALUES (?, ?, ?)", [(iid, k, f) for k, f in enumerate(frames)])
        return iid

    def items(self) -> list[str]:
        with self._db() as db:
            return [r[0] for r in db.execute("SELECT id FROM items ORDER BY created, id")]

    def frame(self, item: str, k: int) -> bytes | None:
        with self._db() as db:
            row = db.execute("SELECT png FROM frames WHERE item = ? AND k = ?", (item, k)).fetchone()
        return bytes(row[0]) if row else None

    def frame_count(self, item: str) -> int:
        with self._db() as db:
            return int(db.execute("SELECT COUNT(*) FROM frames WHERE item = ?", (item,)).fetchone()[0])

    def pending(self, rater: str) -> list[str]:
        """Items `rater` has not rated, in the rater's own order."""
        with self._db() as db:
            done = {r[0] for r in db.execute("SELECT item FROM ratings WHERE rater = ?", (rater,))}
        todo = [i for i in self.items() if i not in done]
        return sorted(todo, key=lambda i: hashlib.sha1(f"{rater}/{i}".encode()).hexdigest())

    def rate(self, item: str, rater: str, score: float) -> None:
        """Store `rater`'s `score` (0-10) of `item`."""
        rater = rater.strip()
        if not rater:
            raise RatingError("a rating needs the rater's name")
        if not 0.0 <= score <= 10.0:
            raise RatingError(f"score {score} outside 0-10")
        if item not in self.items():
            raise RatingError(f"no item {item!r}")
        with self._db() as db:
            db.execute("INSERT OR REPLACE INTO ratings VALUES (?, ?, ?, ?)", (item, rater, float(score), time.time()))

    def scores(self, item: str) -> list[float]:
        """Every rater's score of `item`."""
        with self._db() as db:
            return [float(r[0]) for r in db.execute("SELECT score FROM ratings WHERE item = ? ORDER BY rater", (item,))]

    def export(self) -> list[dict[str, object]]:
        """Every rating with its item's label: item, label, rater, score, time."""
        with self._db() as db:
            rows = db.execute(
                "SELECT r.item, i.label, r.rater, r.score, r.time FROM ratings r JOIN items i ON i.id = r.item "
                "ORDER BY i.label, r.rater"
            ).fetchall()
        return [dict(zip(("item", "label", "rater", "score", "time"), r, strict=True)) for r in rows]

    def export_text(self, fmt: str) -> str:
        """The export as `csv` or `json` text."""
        rows = self.export()
        if fmt == "json":
            return json.dumps(rows, indent=1)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=["item", "label", "rater", "score", "time"])
        w.writeheader()
        w.writerows(rows)
        return buf.getvalue()
