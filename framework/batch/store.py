"""The results store: one SQLite file, one row per finished run (of one or more cycles), safe to kill at any moment.

- WAL journal, one transaction per episode: a ``kill -9`` loses at most the episodes that had not finished;
  a row is either wholly there or not at all.
- ``UNIQUE(config_key, seed)``: running the same batch again stores only what is missing, and two processes
  writing the same episode store it once (``ON CONFLICT DO NOTHING``); ``busy_timeout`` lets several writers
  queue instead of failing.
- The file is checked before anything is written to it: a file that is not SQLite, an SQLite file of another
  application or of another schema version, a read-only file: a :class:`StoreError` naming the file and the
  reason, and the file is left exactly as it was.
- A run that failed (it raised, its worker died, it overran ``--episode-timeout``) is a row of ``failures``
  (one per ``(config_key, seed)``: the last reason, how many attempts), so a summary lists it; the table is
  created on the first failure, so a file without one is still of schema 1 for any reader, and the row goes
  when the run later succeeds.
"""

from __future__ import annotations

import datetime as _dt
import json
import logging
import math
import os
import sqlite3
import stat
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import DataError
from ..validation import describe
from .jobs import Job

__all__ = ["ResultStore", "StoreError", "StoredRow", "FailedRun", "SCHEMA_VERSION", "APPLICATION_ID"]

log = logging.getLogger(__name__)

APPLICATION_ID = 0x494D4E56  # "IMNV": marks the file as ours (PRAGMA application_id)
SCHEMA_VERSION = 1  # PRAGMA user_version; bump on any change to the table below

_SCHEMA = """
CREATE TABLE episodes (
    id           INTEGER PRIMARY KEY,
    config_key   TEXT    NOT NULL,
    seed         INTEGER NOT NULL,
    arbiter      TEXT    NOT NULL,   -- readable labels, for grouping and queries
    scenario     TEXT    NOT NULL,
    settings     TEXT    NOT NULL,
    passed       INTEGER NOT NULL,   -- cycles passed in the run (0/1 for a single pass)
    time_s       REAL    NOT NULL,
    collisions   INTEGER NOT NULL,
    path_m       REAL    NOT NULL,
    fitness      REAL    NOT NULL,
    metrics_json TEXT    NOT NULL,   -- RunMetrics.as_dict() (per_cycle inside), arbiter_stats
    config_json  TEXT    NOT NULL,   -- everything needed to run the episode again
    versions_json TEXT   NOT NULL,   -- python and package versions of the process that ran it
    git_commit   TEXT,
    backend      TEXT    NOT NULL,
    wall_s       REAL    NOT NULL,
    finished_at  TEXT    NOT NULL,
    UNIQUE (config_key, seed)
);
"""
_FAILURES = """
CREATE TABLE IF NOT EXISTS failures (
    id           INTEGER PRIMARY KEY,
    config_key   TEXT    NOT NULL,
    seed         INTEGER NOT NULL,
    arbiter      TEXT    NOT NULL,
    scenario     TEXT    NOT NULL,
    settings     TEXT    NOT NULL,
    error        TEXT    NOT NULL,   -- FAILED <arbiter> <scenario> seed N: <this>
    attempts     INTEGER NOT NULL,
    config_json  TEXT    NOT NULL,
    git_commit   TEXT,
    backend      TEXT    NOT NULL,
    finished_at  TEXT    NOT NULL,
    UNIQUE (config_key, seed)
)
"""
_COLUMNS = (
    "id",
    "config_key",
    "seed",
    "arbiter",
    "scenario",
    "settings",
    "passed",
    "time_s",
    "collisions",
    "path_m",
    "fitness",
    "metrics_json",
    "config_json",
    "versions_json",
    "git_commit",
    "backend",
    "wall_s",
    "finished_at",
)


def _key_of(config: Any, seed: int) -> str | None:
    """The key of a recorded configuration in today's form (None for one that is not an object)."""
    return Job(config, seed).config_key if isinstance(config, dict) else None


class StoreError(DataError):
    """The database cannot be used as asked; the message names the file and why."""


@dataclass(frozen=True)
class FailedRun:
    """A run that did not finish: the reason of its last attempt (``error``) and how many attempts there were."""

    seed: int
    arbiter: str
    scenario: str
    settings: str
    error: str
    attempts: int
    config: dict[str, Any]
    backend: str
    finished_at: str

    @property
    def job(self) -> Job:
        return Job(self.config, self.seed)

    def as_dict(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "arbiter": self.arbiter,
            "scenario": self.scenario,
            "settings": self.settings,
            "error": self.error,
            "attempts": self.attempts,
            "backend": self.backend,
            "finished_at": self.finished_at,
        }


@dataclass(frozen=True)
class StoredRow:
    id: int
    seed: int
    arbiter: str
    scenario: str
    settings: str
    metrics: dict[str, Any]
    config: dict[str, Any]
    versions: dict[str, str]
    git_commit: str | None
    backend: str
    wall_s: float

    @property
    def job(self) -> Job:
        return Job(self.config, self.seed)


def _read_only_file(path: Path) -> bool:
    # The mode bits too, not only access(): root may write anywhere, but a file marked read-only is a request.
    return not os.access(path, os.W_OK) or not path.stat().st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH)


class ResultStore:
    """Episodes stored in ``path``. ``readonly`` opens an existing file for summaries only."""

    def __init__(self, path: str | os.PathLike[str], *, readonly: bool = False, busy_timeout_s: float = 30.0) -> None:
        self.path = Path(path)
        self.readonly = readonly
        where = f"results database {describe(str(self.path), 120)}"
        try:
            self.path.stat()
        except FileNotFoundError:
            pass
        except (OSError, ValueError) as exc:  # a name too long for the file system, a NUL byte, a loop
            raise StoreError(f"cannot use {where}: {getattr(exc, 'strerror', None) or exc}") from None
        if readonly:
            if not self.path.is_file():
                raise StoreError(f"{where} does not exist")
            if _read_only_file(self.path) or not os.access(self.path.parent, os.W_OK):
                self._con = self._connect(f"file:{self.path.resolve()}?mode=ro", where, uri=True)
            else:  # a read-write connection that refuses writes: it can remove the WAL files it opens on close
                self._con = self._connect(str(self.path), where)
                self._con.execute("PRAGMA query_only = 1")
            self._check(where, allow_empty=False)
            return
        if self.path.is_dir():
            raise StoreError(f"{where} is a directory")
        exists = self.path.exists()
        if exists and _read_only_file(self.path):
            raise StoreError(
                f"{where} is read-only; results cannot be added (use --summary-only to read it, or give another --db)"
            )
        parent = self.path.parent if str(self.path.parent) else Path(".")
        if not parent.is_dir():
            raise StoreError(f"{where}: folder {str(parent)!r} does not exist")
        if not os.access(parent, os.W_OK):
            raise StoreError(f"{where}: folder {str(parent)!r} is not writable (SQLite needs it for its journal)")
        self._con = self._connect(str(self.path), where)
        self._con.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
        fresh = self._check(where, allow_empty=True)
        try:
            self._con.execute("PRAGMA journal_mode = WAL")
            self._con.execute("PRAGMA synchronous = NORMAL")  # with WAL: durable per transaction across crashes
            if fresh:
                with self._con:
                    self._con.executescript(
                        f"BEGIN; {_SCHEMA} CREATE INDEX episodes_group ON episodes(scenario, arbiter, settings);"
                        f"PRAGMA application_id = {APPLICATION_ID}; PRAGMA user_version = {SCHEMA_VERSION}; COMMIT;"
                    )
        except sqlite3.Error as exc:
            self._con.close()
            raise StoreError(f"cannot initialise {where}: {exc}") from None

    @staticmethod
    def _connect(target: str, where: str, uri: bool = False) -> sqlite3.Connection:
        try:
            con = sqlite3.connect(target, uri=uri, isolation_level=None, timeout=30.0)
        except sqlite3.Error as exc:
            raise StoreError(f"cannot open {where}: {exc}") from None
        return con

    def _check(self, where: str, allow_empty: bool) -> bool:
        """Is the file ours and of this schema? Returns True for a brand-new (empty) database. Reads only."""
        try:
            tables = {r[0] for r in self._con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            app = self._con.execute("PRAGMA application_id").fetchone()[0]
            version = self._con.execute("PRAGMA user_version").fetchone()[0]
            cols = [r[1] for r in self._con.execute("PRAGMA table_info(episodes)")] if "episodes" in tables else []
        except sqlite3.DatabaseError as exc:
            self._con.close()
            raise StoreError(f"{where} is not a usable SQLite database ({exc}); it was left untouched") from None
        if not tables and app == 0 and version == 0:
            if not allow_empty:
                self._con.close()
                raise StoreError(f"{where} holds no results")
            return True
        if app != APPLICATION_ID:
            self._con.close()
            raise StoreError(
                f"{where} is not an immunav results database (tables: {', '.join(sorted(tables))}); "
                f"it was left untouched"
            )
        if version != SCHEMA_VERSION:
            self._con.close()
            raise StoreError(
                f"{where} has schema version {version}, this immunav reads version {SCHEMA_VERSION}; "
                f"it was left untouched (give another --db)"
            )
        if tuple(cols) != _COLUMNS:
            self._con.close()
            missing = [c for c in _COLUMNS if c not in cols]
            extra = [c for c in cols if c not in _COLUMNS]
            what = "; ".join(
                part
                for part in (
                    f"missing column(s) {', '.join(missing)}" if missing else "",
                    f"unknown column(s) {', '.join(extra[:5])}" if extra else "",
                    "columns in another order" if not missing and not extra else "",
                )
                if part
            )
            raise StoreError(
                f"{where} is damaged: its episodes table (schema version {version}) has {what}; "
                f"it was left untouched (give another --db)"
            )
        return False

    # ------------------------------------------------------------------ writing
    def add(self, job: Job, result: dict[str, Any], *, backend: str, git_commit: str | None) -> bool:
        """Store one finished episode in its own transaction. False if it was already there."""
        m = result["metrics"]
        arb, scen, settings = job.label
        passes = int(m["passes"]) if "passes" in m else int(bool(m["passed"]))
        row = (
            job.config_key,
            job.seed,
            arb,
            scen,
            settings,
            passes,
            float(m["time_s"]),
            int(m["collisions"]),
            float(m["path_m"]),
            float(m["fitness"]),
            json.dumps(m, sort_keys=True),
            job.config_json,
            json.dumps(result.get("versions", {}), sort_keys=True),
            git_commit,
            backend,
            float(result.get("wall_s", 0.0)),
            _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        )
        try:
            with self._con:  # BEGIN ... COMMIT (ROLLBACK on error): one transaction per episode
                self._con.execute("BEGIN IMMEDIATE")
                cur = self._con.execute(
                    f"INSERT INTO episodes ({', '.join(_COLUMNS[1:])}) VALUES ({', '.join('?' * (len(_COLUMNS) - 1))}) "
                    "ON CONFLICT (config_key, seed) DO NOTHING",
                    row,
                )
                if self._has_failures():
                    self._con.execute(
                        "DELETE FROM failures WHERE config_key = ? AND seed = ?", (job.config_key, job.seed)
                    )
        except (sqlite3.Error, OverflowError) as exc:
            raise StoreError(f"cannot write to results database {str(self.path)!r}: {exc}") from None
        return cur.rowcount == 1

    def add_failure(self, job: Job, error: str, *, backend: str, git_commit: str | None) -> None:
        """Record that ``job`` failed (or failed again) with ``error``, in its own transaction."""
        arb, scen, settings = job.label
        now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        try:
            with self._con:
                self._con.execute("BEGIN IMMEDIATE")
                self._con.execute(_FAILURES)
                self._con.execute(
                    "INSERT INTO failures (config_key, seed, arbiter, scenario, settings, error, attempts, "
                    "config_json, git_commit, backend, finished_at) VALUES (?, ?, ?, ?, ?, ?, 1, ?, ?, ?, ?) "
                    "ON CONFLICT (config_key, seed) DO UPDATE SET error = excluded.error, "
                    "attempts = attempts + 1, git_commit = excluded.git_commit, backend = excluded.backend, "
                    "finished_at = excluded.finished_at",
                    (job.config_key, job.seed, arb, scen, settings, error, job.config_json, git_commit, backend, now),
                )
        except (sqlite3.Error, OverflowError) as exc:
            raise StoreError(f"cannot write to results database {str(self.path)!r}: {exc}") from None

    def _has_failures(self) -> bool:
        return (
            self._con.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'failures'").fetchone()
            is not None
        )

    # ------------------------------------------------------------------ reading
    def done_keys(self) -> set[tuple[str, int]]:
        return {(k, s) for k, s in self._con.execute("SELECT config_key, seed FROM episodes")}

    def missing(self, jobs: Iterable[Job]) -> list[Job]:
        """The jobs not stored yet (a row stored under a configuration's earlier key counts,
        :attr:`~.jobs.Job.legacy_key`)."""
        done = self.done_keys()
        return [j for j in jobs if (j.config_key, j.seed) not in done and (j.legacy_key, j.seed) not in done]

    def count(self) -> int:
        return self._con.execute("SELECT count(*) FROM episodes").fetchone()[0]

    def rows(self, config_keys: Iterable[str] | None = None) -> list[StoredRow]:
        """Stored episodes (all, or those of the given configurations), in id order."""
        sql = (
            "SELECT id, seed, arbiter, scenario, settings, metrics_json, config_json, versions_json, git_commit, "
            "backend, wall_s, config_key FROM episodes ORDER BY id"
        )
        keys = None if config_keys is None else set(config_keys)
        rows = (self._stored(r) for r in self._execute(sql))
        return [r for r in rows if keys is None or r.job.config_key in keys]  # rows of an earlier key too

    def failures(self, config_keys: Iterable[str] | None = None) -> list[FailedRun]:
        """The runs that failed and have not been stored since (all, or those of the given configurations)."""
        if not self._has_failures():
            return []
        keys = None if config_keys is None else set(config_keys)
        sql = (
            "SELECT f.seed, f.arbiter, f.scenario, f.settings, f.error, f.attempts, f.config_json, f.backend, "
            "f.finished_at, f.config_key FROM failures f WHERE NOT EXISTS (SELECT 1 FROM episodes e WHERE "
            "e.config_key = f.config_key AND e.seed = f.seed) ORDER BY f.id"
        )
        out = []
        for r in self._execute(sql):
            try:
                config = json.loads(r[6])
            except (TypeError, ValueError, RecursionError):
                config = {}
            if keys is not None and r[9] not in keys and _key_of(config, r[0]) not in keys:
                continue
            out.append(FailedRun(r[0], r[1], r[2], r[3], r[4], r[5], config, r[7], r[8]))
        return out

    def row(self, row_id: int) -> StoredRow:
        found = [r for r in self._rows_where("id = ?", (row_id,))]
        if not found:
            n = self.count()
            raise StoreError(
                f"results database {str(self.path)!r} has no row {row_id} ({n} rows{'; ids from 1' if n else ''})"
            )
        return found[0]

    def _rows_where(self, where: str, args: tuple) -> list[StoredRow]:
        sql = (
            "SELECT id, seed, arbiter, scenario, settings, metrics_json, config_json, versions_json, git_commit, "
            f"backend, wall_s FROM episodes WHERE {where}"
        )
        return [self._stored(r) for r in self._execute(sql, args)]

    def _execute(self, sql: str, args: tuple = ()) -> list[tuple]:
        try:
            return self._con.execute(sql, args).fetchall()
        except (sqlite3.Error, OverflowError) as exc:
            raise StoreError(f"cannot read results database {str(self.path)!r}: {exc}") from None

    def _stored(self, r: tuple) -> StoredRow:
        """One row, its JSON columns parsed; a row edited into something else is a :class:`StoreError`."""
        try:
            parsed = [json.loads(r[k]) for k in (5, 6, 7)]
            if not all(isinstance(p, dict) for p in parsed) or not isinstance(r[1], int):
                raise ValueError("a JSON column is not an object")
            _check_metrics(parsed[0])
        except (TypeError, ValueError, RecursionError) as exc:
            raise StoreError(f"results database {str(self.path)!r}: row {r[0]} is damaged ({exc})") from None
        return StoredRow(r[0], r[1], r[2], r[3], r[4], parsed[0], parsed[1], parsed[2], r[8], r[9], r[10])

    def close(self) -> None:
        self._con.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_METRIC_FIELDS = ("passed", "time_s", "collisions", "fitness")


def _check_metrics(m: dict[str, Any]) -> None:
    """A row's metrics hold what the summaries read: ``passed``, ``time_s``, ``collisions``, ``fitness`` as
    finite numbers (and each of ``per_cycle``, if there, ``passed`` and ``time_s``); a ``ValueError`` names the
    field."""

    def number(d: Any, key: str, where: str) -> None:
        v = d.get(key) if isinstance(d, dict) else None
        if not isinstance(v, (int, float)) or (isinstance(v, float) and not math.isfinite(v)):
            raise ValueError(f"{where}{key} is {describe(v)}, not a finite number")

    for key in _METRIC_FIELDS:
        number(m, key, "metrics.")
    cycles = m.get("per_cycle", [])
    if not isinstance(cycles, list):
        raise ValueError(f"metrics.per_cycle is {describe(cycles)}, not a list")
    for i, c in enumerate(cycles):
        for key in ("passed", "time_s"):
            number(c, key, f"metrics.per_cycle[{i}].")
