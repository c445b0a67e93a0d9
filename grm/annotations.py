"""The annotation store: every keyframe decision ever made, in an SQLite database inside the corpus.

Nothing is overwritten: a decision is a new row that names the row it
replaces, so an episode's history is a chain and its current decision is the
chain's head. Writers take SQLite's write lock for the read-head-then-append
step (WAL mode, `BEGIN IMMEDIATE`), so annotators in separate processes never
lose or fork each other's edits.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

STORE_FILE = "annotations.sqlite"
DECISION_STATUSES = ("proposed", "accepted", "rejected", "needs-review")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS decisions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    episode_id TEXT NOT NULL,
    keyframes TEXT NOT NULL,          -- JSON list of frame indices K_0..K_N
    names TEXT NOT NULL,              -- JSON list of the N sub-task names
    status TEXT NOT NULL CHECK (status IN ('proposed', 'accepted', 'rejected', 'needs-review')),
    author TEXT NOT NULL,
    created_at TEXT NOT NULL,         -- UTC, ISO 8601
    note TEXT NOT NULL DEFAULT '',
    origin TEXT NOT NULL,             -- manual | proposal:<signals> | import:<file>
    detail TEXT,                      -- JSON: e.g. per-keyframe confidence and signals of a proposal
    replaces INTEGER REFERENCES decisions(id),
    UNIQUE (replaces)                 -- a decision is replaced at most once: histories never fork
);
CREATE INDEX IF NOT EXISTS decisions_by_episode ON decisions (episode_id, id);
"""


class AnnotationError(ValueError):
    """A decision cannot be recorded as asked; the message says why."""


@dataclass(frozen=True)
class Decision:
    id: int
    episode_id: str
    keyframes: list[int]
    names: list[str]
    status: str
    author: str
    created_at: str
    note: str
    origin: str
    detail: dict[str, Any] | None
    replaces: int | None


def check_keyframes(episode_id: str, keyframes: Sequence[int], names: Sequence[str], n_frames: int) -> None:
    """K_0 < K_1 < ... < K_N inside the episode, with one name per segment."""
    if len(keyframes) < 2:
        raise AnnotationError(f"{episode_id}: need at least 2 keyframes (start and end), got {list(keyframes)}")
    if any(b <= a for a, b in zip(keyframes, keyframes[1:], strict=False)):
        raise AnnotationError(f"{episode_id}: keyframes {list(keyframes)} must be strictly increasing")
    if keyframes[0] < 0 or keyframes[-1] > n_frames - 1:
        raise AnnotationError(
            f"{episode_id}: keyframes {list(keyframes)} must lie in the episode's frames 0..{n_frames - 1}"
        )
    if len(names) != len(keyframes) - 1:
        raise AnnotationError(
            f"{episode_id}: {len(keyframes)} keyframes make {len(keyframes) - 1} segments, got {len(names)} names"
        )
    if any(not name.strip() for name in names):
        raise AnnotationError(f"{episode_id}: sub-task names must not be empty")


class AnnotationStore:
    def __init__(self, path: Path):
        self.path = Path(path)
        self._db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA busy_timeout=60000")
            self._db.executescript(_SCHEMA)
            problems = [row[0] for row in self._db.execute("PRAGMA quick_check").fetchall()]
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise self._damaged(str(exc)) from exc
        if problems != ["ok"]:
            self._db.close()
            raise self._damaged(problems[0])

    def _damaged(self, why: str) -> AnnotationError:
        return AnnotationError(
            f"{self.path}: the annotation store is damaged ({why}); restore it from a backup, or move it away to "
            "start a new one (grm keyframes then uses the datasets' keyframes)"
        )

    @classmethod
    def of_corpus(cls, root: Path) -> AnnotationStore:
        return cls(Path(root) / STORE_FILE)

    def close(self) -> None:
        self._db.close()

    def record(
        self,
        episode_id: str,
        keyframes: Sequence[int],
        names: Sequence[str],
        status: str,
        author: str,
        n_frames: int,
        note: str = "",
        origin: str = "manual",
        detail: dict[str, Any] | None = None,
    ) -> Decision:
        """Append a decision as the episode's new head."""
        if status not in DECISION_STATUSES:
            raise AnnotationError(f"status {status!r} is not one of {', '.join(DECISION_STATUSES)}")
        if not author.strip():
            raise AnnotationError("a decision needs an author")
        keyframes = [int(k) for k in keyframes]
        check_keyframes(episode_id, keyframes, list(names), n_frames)
        now = datetime.now(UTC).isoformat(timespec="microseconds")
        self._db.execute("BEGIN IMMEDIATE")
        try:
            head = self._db.execute("SELECT max(id) FROM decisions WHERE episode_id = ?", (episode_id,)).fetchone()[0]
            cursor = self._db.execute(
                "INSERT INTO decisions (episode_id, keyframes, names, status, author, created_at, note, origin, "
                "detail, replaces) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (episode_id, json.dumps(keyframes), json.dumps(list(names)), status, author, now, note, origin,
                 None if detail is None else json.dumps(detail), head),
            )  # fmt: skip
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        return self._decision(cursor.lastrowid)

    def _decision(self, decision_id: int) -> Decision:
        return _row(self._db.execute("SELECT * FROM decisions WHERE id = ?", (decision_id,)).fetchone())

    def head(self, episode_id: str) -> Decision | None:
        row = self._db.execute(
            "SELECT * FROM decisions WHERE episode_id = ? ORDER BY id DESC LIMIT 1", (episode_id,)
        ).fetchone()
        return None if row is None else _row(row)

    def heads(self) -> dict[str, Decision]:
        latest = "SELECT max(id) FROM decisions GROUP BY episode_id"
        rows = self._db.execute(f"SELECT * FROM decisions WHERE id IN ({latest}) ORDER BY episode_id").fetchall()
        return {r[1]: _row(r) for r in rows}

    def history(self, episode_id: str) -> list[Decision]:
        rows = self._db.execute("SELECT * FROM decisions WHERE episode_id = ? ORDER BY id", (episode_id,)).fetchall()
        return [_row(r) for r in rows]

    def accepted(self) -> dict[str, Decision]:
        """Episodes whose current decision is accepted (what the keyframes stage uses first)."""
        return {e: d for e, d in self.heads().items() if d.status == "accepted"}


def _row(row: tuple) -> Decision:
    return Decision(
        id=row[0], episode_id=row[1], keyframes=json.loads(row[2]), names=json.loads(row[3]), status=row[4],
        author=row[5], created_at=row[6], note=row[7], origin=row[8],
        detail=None if row[9] is None else json.loads(row[9]), replaces=row[10],
    )  # fmt: skip
