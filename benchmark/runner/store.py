"""The results store: SQLite in WAL mode, one row per finished job, written in one transaction.

Only the runner's parent process writes, so a kill at any moment loses at most the jobs still running;
a rerun skips every key already stored.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pandas as pd

SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
    key TEXT PRIMARY KEY, run_id INTEGER, experiment TEXT, instance TEXT, instance_name TEXT,
    instance_hash TEXT, n_waypoints INTEGER, model TEXT, solver TEXT, params TEXT, n_uavs INTEGER,
    objective TEXT, repetition INTEGER, seed INTEGER, iterations INTEGER, time_limit REAL,
    status TEXT, f1 REAL, f2 REAL, t_max REAL, wall_time REAL, cpu_time REAL, bound REAL, gap REAL,
    setup_time REAL,
    valid INTEGER, violations TEXT, message TEXT, routes TEXT, history TEXT, archive TEXT, finished TEXT
);
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY AUTOINCREMENT, experiment TEXT, started TEXT, metadata TEXT
);
"""
JSON_COLUMNS = ("params", "violations", "routes", "history", "archive")


class Store:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=30)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(SCHEMA)
        columns = {row[1] for row in self.db.execute("PRAGMA table_info(results)")}
        if "setup_time" not in columns:  # a store written before setup times were kept
            with self.db:
                self.db.execute("ALTER TABLE results ADD COLUMN setup_time REAL")

    def keys(self) -> set[str]:
        return {k for (k,) in self.db.execute("SELECT key FROM results")}

    def start_run(self, experiment: str, metadata: dict) -> int:
        with self.db:
            cur = self.db.execute(
                "INSERT INTO runs (experiment, started, metadata) VALUES (?, datetime('now'), ?)",
                (experiment, json.dumps(metadata)),
            )
        return int(cur.lastrowid)

    def put(self, run_id: int, job: dict, key: str, result: dict) -> None:
        row = {
            **{
                k: job[k]
                for k in (
                    "experiment",
                    "instance",
                    "instance_name",
                    "instance_hash",
                    "n_waypoints",
                    "model",
                    "solver",
                    "params",
                    "n_uavs",
                    "objective",
                    "repetition",
                    "seed",
                    "iterations",
                    "time_limit",
                )
            },
            **{
                k: result.get(k)
                for k in (
                    "status",
                    "f1",
                    "f2",
                    "t_max",
                    "wall_time",
                    "setup_time",
                    "cpu_time",
                    "bound",
                    "gap",
                    "valid",
                    "violations",
                    "message",
                    "routes",
                    "history",
                    "archive",
                )
            },
        }
        for k in JSON_COLUMNS:
            row[k] = json.dumps(row[k] if row[k] is not None else [])
        row.update(key=key, run_id=run_id)
        cols = ", ".join(row) + ", finished"
        marks = ", ".join("?" for _ in row) + ", datetime('now')"
        with self.db:  # one transaction per job
            self.db.execute(f"INSERT OR REPLACE INTO results ({cols}) VALUES ({marks})", list(row.values()))

    def frame(self, experiment: str | None = None) -> pd.DataFrame:
        q, args = "SELECT * FROM results", ()
        if experiment:
            q, args = q + " WHERE experiment = ?", (experiment,)
        df = pd.read_sql_query(q, self.db, params=args)
        for k in JSON_COLUMNS:
            df[k] = df[k].map(json.loads)
        return df

    def runs(self) -> pd.DataFrame:
        df = pd.read_sql_query("SELECT * FROM runs", self.db)
        df["metadata"] = df["metadata"].map(json.loads)
        return df

    def close(self) -> None:
        self.db.close()
