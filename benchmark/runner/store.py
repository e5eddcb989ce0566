"""The results store: SQLite in WAL mode, one row per finished job, written in one transaction.

Only the runner's parent process writes, so a kill at any moment loses at most the jobs still running;
a rerun skips every key already stored.

A file that is not a uavbench store (not SQLite, a truncated copy, another program's database, a table
without our columns), a store locked by another process for longer than the timeout, or a results folder
that cannot be written is refused with one `InputError` line. The file is only read before that check
passes: never overwritten, never "repaired".
"""

from __future__ import annotations

import json
import os
import sqlite3
from pathlib import Path

import pandas as pd

from solvers.errors import InputError

SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
    key TEXT PRIMARY KEY, run_id INTEGER, experiment TEXT, instance TEXT, instance_name TEXT,
    instance_hash TEXT, n_waypoints INTEGER, model TEXT, solver TEXT, params TEXT, n_uavs INTEGER,
    objective TEXT, repetition INTEGER, seed INTEGER, iterations INTEGER, time_limit REAL,
    status TEXT, f1 REAL, f2 REAL, t_max REAL, wall_time REAL, cpu_time REAL, bound REAL, gap REAL,
    setup_time REAL, certified_bound REAL, distance REAL, hover REAL, energy REAL,
    valid INTEGER, violations TEXT, message TEXT, routes TEXT, history TEXT, archive TEXT, finished TEXT,
    bound_set TEXT
);
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY AUTOINCREMENT, experiment TEXT, started TEXT, metadata TEXT
);
"""
JSON_COLUMNS = ("params", "violations", "routes", "history", "archive", "bound_set")
HEADER = b"SQLite format 3\x00"
ADDED_LATER = {
    "results": {
        "setup_time": "REAL",
        "certified_bound": "REAL",
        "distance": "REAL",
        "hover": "REAL",
        "energy": "REAL",
        "bound_set": "TEXT",
    }
}  # columns a store from an older uavbench may lack
HINT = "move it away or pass another --results folder"
DAMAGE = (sqlite3.Error, UnicodeDecodeError)  # a damaged store may hold text that is not UTF-8
READ_ONLY = "cannot be written (read-only file or folder); pass another --results folder"


def _columns(schema: str) -> dict[str, list[str]]:
    """Table -> column names in order, from SCHEMA itself (one source of truth)."""
    db = sqlite3.connect(":memory:")
    db.executescript(schema)
    tables = [t for (t,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
    out = {t: [row[1] for row in db.execute(f"PRAGMA table_info({t})")] for t in tables}
    db.close()
    out.pop("sqlite_sequence", None)
    return out


COLUMNS = _columns(SCHEMA)


def store_timeout() -> float:
    """Seconds to wait for a store that another process holds locked (`UAVBENCH_STORE_TIMEOUT`, 30)."""
    try:
        return float(os.environ.get("UAVBENCH_STORE_TIMEOUT", "30"))
    except ValueError:
        raise InputError("UAVBENCH_STORE_TIMEOUT", "", "must be a number of seconds") from None


class Store:
    """`Store(path)` opens (or creates) a store to write; `Store(path, readonly=True)` only reads it."""

    def __init__(self, path: str | Path, readonly: bool = False):
        self.path = Path(path)
        self.timeout = store_timeout()
        _check_header(self.path)
        if not readonly:
            _check_writable(self.path)
        try:
            self.db = self._connect(readonly)
            self._check_schema(readonly)
        except DAMAGE as e:
            raise self._error(e) from None

    def _connect(self, readonly: bool) -> sqlite3.Connection:
        if not readonly:
            return sqlite3.connect(self.path, timeout=self.timeout)
        uri = self.path.resolve().as_uri()
        try:
            db = sqlite3.connect(f"{uri}?mode=ro", uri=True, timeout=self.timeout)
            db.execute("SELECT count(*) FROM sqlite_master").fetchone()
            return db
        except sqlite3.OperationalError:
            if os.access(self.path.parent, os.W_OK):
                raise
            # a WAL store in a folder we may not write: read it as it is, without the shared-memory file
            return sqlite3.connect(f"{uri}?immutable=1", uri=True)

    def _check_schema(self, readonly: bool) -> None:
        tables = {t for (t,) in self.db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        tables.discard("sqlite_sequence")
        if tables and not tables & COLUMNS.keys():
            names = ", ".join(sorted(tables))
            raise InputError(self.path, "", f"not a uavbench results store (its tables: {names}); {HINT}")
        for table, want in COLUMNS.items():
            if table not in tables:
                if tables:
                    raise InputError(self.path, table, f"table missing: not a uavbench results store; {HINT}")
                continue
            have = {row[1] for row in self.db.execute(f"PRAGMA table_info({table})")}
            missing = [c for c in want if c not in have and c not in ADDED_LATER.get(table, {})]
            if missing:
                more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
                raise InputError(
                    self.path,
                    f"{table}.{missing[0]}",
                    f"column missing{more}: not a uavbench results store; {HINT}",
                )
        if readonly:
            return
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(SCHEMA)
        for table, added in ADDED_LATER.items():
            have = {row[1] for row in self.db.execute(f"PRAGMA table_info({table})")}
            with self.db:
                for column, kind in added.items():
                    if column not in have:
                        self.db.execute(f"ALTER TABLE {table} ADD COLUMN {column} {kind}")

    def _error(self, e: Exception) -> InputError:
        """A SQLite failure (or pandas' wrapping of one) as one line naming the store."""
        text = str(e)
        if "locked" in text or "busy" in text:
            reason = f"locked by another process for more than {self.timeout:g} s (UAVBENCH_STORE_TIMEOUT)"
        elif "readonly" in text or "read-only" in text:
            reason = READ_ONLY
        elif "full" in text:
            reason = "the disk is full; every result stored before this one is kept"
        elif "unable to open" in text:
            reason = f"cannot be opened ({text}); pass another --results folder"
        else:
            reason = f"not a readable uavbench results store ({text}); {HINT}"
        return InputError(self.path, "", reason)

    def _write(self, sql: str, args=()) -> sqlite3.Cursor:
        """One statement in its own transaction; any SQLite failure becomes one line naming the store."""
        try:
            with self.db:
                return self.db.execute(sql, args)
        except DAMAGE as e:
            raise self._error(e) from None

    def _read(self, sql: str, args=()) -> pd.DataFrame:
        try:
            return pd.read_sql_query(sql, self.db, params=args)
        except (*DAMAGE, pd.errors.DatabaseError) as e:
            raise self._error(e) from None

    def keys(self) -> set[str]:
        return set(self._read("SELECT key FROM results").key)

    def start_run(self, experiment: str, metadata: dict) -> int:
        cur = self._write(
            "INSERT INTO runs (experiment, started, metadata) VALUES (?, datetime('now'), ?)",
            (experiment, json.dumps(metadata)),
        )
        return int(cur.lastrowid)

    def put(self, run_id: int, job: dict, key: str, result: dict) -> None:
        row = {k: job[k] for k in JOB_COLUMNS} | {k: result.get(k) for k in RESULT_COLUMNS}
        for k in JSON_COLUMNS:
            row[k] = json.dumps(row[k] if row[k] is not None else [])
        row.update(key=key, run_id=run_id)
        cols = ", ".join(row) + ", finished"
        marks = ", ".join("?" for _ in row) + ", datetime('now')"
        self._write(f"INSERT OR REPLACE INTO results ({cols}) VALUES ({marks})", list(row.values()))

    def frame(self, experiment: str | None = None) -> pd.DataFrame:
        q, args = "SELECT * FROM results", ()
        if experiment:
            q, args = q + " WHERE experiment = ?", (experiment,)
        df = self._read(q, args)
        for column in ADDED_LATER["results"]:  # an older store, read without migrating it
            if column not in df:
                df[column] = None
        for k in JSON_COLUMNS:
            df[k] = df[k].map(lambda text, k=k: self._json(text, k))
        return df

    def _json(self, text, column: str):
        try:
            return json.loads(text) if text is not None else []
        except (TypeError, ValueError):
            reason = f"not JSON: {str(text)[:40]!r}; {HINT}"
            raise InputError(self.path, f"results.{column}", reason) from None

    def runs(self) -> pd.DataFrame:
        df = self._read("SELECT * FROM runs")
        df["metadata"] = df["metadata"].map(lambda text: self._json(text, "metadata") or {})
        return df

    def close(self) -> None:
        self.db.close()


JOB_COLUMNS = ("experiment", "instance", "instance_name", "instance_hash", "n_waypoints", "model", "solver",
               "params", "n_uavs", "objective", "repetition", "seed", "iterations", "time_limit")  # fmt: skip
RESULT_COLUMNS = ("status", "f1", "f2", "t_max", "wall_time", "setup_time", "cpu_time", "bound", "gap",
                  "certified_bound", "distance", "hover", "energy",
                  "valid", "violations", "message", "routes", "history", "archive", "bound_set")  # fmt: skip


def _check_header(path: Path) -> None:
    """An existing non-empty file must start with SQLite's header: anything else is left as it is."""
    if path.is_dir():
        raise InputError(path, "", f"is a folder, not a results store; {HINT}")
    if not path.exists():
        return
    try:
        with open(path, "rb") as f:
            head = f.read(len(HEADER))
    except OSError as e:
        raise InputError(path, "", f"cannot be read: {e.strerror}") from None
    if head and head != HEADER:
        raise InputError(path, "", f"not a SQLite file, so not a uavbench results store; {HINT}")
    if head and path.stat().st_size < 512:  # smaller than SQLite's smallest page: a truncated copy
        raise InputError(path, "", f"truncated ({path.stat().st_size} bytes): not a readable store; {HINT}")


def _check_writable(path: Path) -> None:
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(folder, "", f"results folder cannot be created: {e.strerror}") from None
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError(path, "", READ_ONLY)
