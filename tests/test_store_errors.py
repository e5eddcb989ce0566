"""A results store that is not one (another file, a truncated copy, another program's database, missing
columns), a store locked by another process, a read-only results folder: one line naming the file,
exit 2, and the file byte for byte as it was."""

import contextlib
import hashlib
import io
import os
import sqlite3
import subprocess
import sys

import pytest
from conftest import SEED, require
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmark.cli import main
from benchmark.runner.store import Store
from solvers.errors import InputError

pytestmark = pytest.mark.xdist_group("store")  # one worker builds the module's fixture

EXPERIMENT = f"""
name = "storecheck"
[[group]]
instances = ["{SEED}"]
fleet = [2]
solvers = [{{ name = "greedy", repetitions = 2 }}]
"""


def cli(*args, env=None):
    """`uavbench ARGS` in this process (an uncaught exception fails the test): (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    saved = {k: os.environ.get(k) for k in env or {}}
    os.environ.update(env or {})
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([str(a) for a in args])
    finally:
        for k, v in saved.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def good_store(tmp_path_factory):
    """A real store written by `uavbench bench` (2 greedy jobs), and its experiment file."""
    tmp = tmp_path_factory.mktemp("store")
    exp = tmp / "storecheck.toml"
    exp.write_text(EXPERIMENT)
    r = cli("bench", exp, "--results", tmp / "results", "--no-progress")
    assert r.returncode == 0, r.stderr
    db = tmp / "results" / "storecheck.sqlite"
    with sqlite3.connect(db) as con:  # fold the WAL into the file: a copy of it is the whole store
        con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    return exp, db


def check_refused(exp, results, reason, commands=("report", "bench", "export")):
    db = results / "storecheck.sqlite"
    before = digest(db)
    for command in commands:
        args = {
            "report": ("report", "storecheck", "--results", results, "--out", results / "site"),
            "bench": ("bench", exp, "--results", results, "--no-progress"),
            "export": (
                "export",
                "--experiment",
                "storecheck",
                "--results",
                results,
                "--out",
                results / "x.csv",
            ),
        }[command]
        r = cli(*args, env={"UAVBENCH_STORE_TIMEOUT": "0.3"})
        assert r.returncode == 2, (command, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(str(db)), (command, r.stderr)
        assert reason in lines[0] and "Traceback" not in r.stderr, (command, lines[0])
        assert digest(db) == before, f"{command} changed the file"
    return lines[0]


def _results(tmp_path, content: bytes = b"", *sql: str):
    """A results folder whose store file holds `content`, then has `sql` run on it."""
    results = tmp_path / "results"
    results.mkdir()
    (results / "storecheck.sqlite").write_bytes(content)
    if sql:
        with sqlite3.connect(results / "storecheck.sqlite") as con:
            for statement in sql:
                con.execute(statement)
    return results


@pytest.mark.parametrize(
    "what, reason",
    [
        ("text", "not a SQLite file"),
        ("header only", "truncated"),
        ("half", "not a readable uavbench results store"),
    ],
)
def test_a_file_that_is_not_a_whole_store_is_refused_and_kept(tmp_path, good_store, what, reason):
    data = good_store[1].read_bytes()
    content = {"text": b"name,value\n1,2\n" * 100, "header only": data[:100], "half": data[: len(data) // 2]}
    line = check_refused(good_store[0], _results(tmp_path, content[what]), reason)
    assert "--results" in line or "truncated" in line  # says how to go on


def test_another_programs_database_is_refused_and_kept(tmp_path, good_store):
    results = _results(tmp_path, b"", "CREATE TABLE invoices (id INTEGER, total REAL)")
    check_refused(good_store[0], results, "not a uavbench results store (its tables: invoices)")


def test_a_results_table_without_our_columns_is_refused_and_kept(tmp_path, good_store):
    results = _results(
        tmp_path,
        b"",
        "CREATE TABLE results (key TEXT PRIMARY KEY, f2 REAL)",
        "CREATE TABLE runs (run_id INTEGER PRIMARY KEY, experiment TEXT, started TEXT)",
    )
    check_refused(good_store[0], results, "results.run_id: column missing")


HOLD_LOCK = """
import sqlite3, sys, time

db = sqlite3.connect(sys.argv[1], isolation_level=None)
db.execute("PRAGMA journal_mode=DELETE")  # a rollback journal: an exclusive lock keeps readers out too
db.execute("BEGIN EXCLUSIVE")
print("locked", flush=True)
sys.stdin.read()  # hold it until the test closes our stdin
"""


def test_a_store_locked_by_another_process_is_one_line(tmp_path, good_store):
    exp, db = good_store
    results = _results(tmp_path, db.read_bytes())
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, results / db.name], stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )
    try:
        assert holder.stdout.readline().strip() == b"locked"
        check_refused(exp, results, "locked by another process for more than 0.3 s", ("bench", "report"))
    finally:
        holder.communicate(timeout=30)
    r = cli("report", "storecheck", "--results", results, "--out", tmp_path / "site")
    assert r.returncode == 0, r.stderr  # the lock gone, the same store reads


@contextlib.contextmanager
def read_only(folder):
    """`folder` made read-only in a way that binds root too (a read-only bind mount), or by its mode."""
    if os.geteuid() != 0:
        folder.chmod(0o555)
        yield
        folder.chmod(0o755)
        return
    bound = subprocess.run(["mount", "--bind", folder, folder], capture_output=True, text=True)
    require(
        "bind-mount", bound.returncode == 0, f"root here cannot bind-mount a folder read-only: {bound.stderr}"
    )
    try:
        subprocess.run(["mount", "-o", "remount,ro,bind", folder, folder], check=True)
        yield
    finally:
        subprocess.run(["umount", folder], check=True)


def test_a_read_only_results_folder(tmp_path, good_store):
    exp, db = good_store
    results = _results(tmp_path, db.read_bytes())
    with read_only(results):
        with pytest.raises(OSError):
            (results / "probe").write_text("x")  # truly read-only, even for root
        before = digest(results / db.name)
        r = cli("bench", exp, "--results", results, "--no-progress", "--force")
        assert r.returncode == 2 and "cannot be written (read-only" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        r = cli("report", "storecheck", "--results", results, "--out", tmp_path / "site")
        assert r.returncode == 0, r.stderr  # reading needs no write access
        assert (tmp_path / "site" / "index.html").is_file()
        assert digest(results / db.name) == before


def test_an_old_store_is_read_without_a_write_and_migrated_by_bench(tmp_path, good_store):
    """A store from before setup times were kept: `report` reads it untouched, `bench` adds the column."""
    exp, db = good_store
    results = _results(
        tmp_path, db.read_bytes(), "ALTER TABLE results DROP COLUMN setup_time", "PRAGMA journal_mode=DELETE"
    )
    old = results / db.name
    before = digest(old)
    assert cli("report", "storecheck", "--results", results, "--out", tmp_path / "site").returncode == 0
    assert digest(old) == before
    assert cli("bench", exp, "--results", results, "--no-progress").returncode == 0
    assert "setup_time" in Store(old, readonly=True).frame().columns


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_damage_to_a_store_is_an_input_error_or_a_readable_store(tmp_path_factory, good_store, data):
    """Truncate a real store anywhere or overwrite a byte run anywhere: opening and reading it either
    works or raises InputError naming the file, and the file is never changed."""
    raw = bytearray(good_store[1].read_bytes())
    if data.draw(st.booleans(), label="truncate"):
        raw = raw[: data.draw(st.integers(0, len(raw) - 1), label="length")]
    else:
        at = data.draw(st.integers(0, len(raw) - 1), label="offset")
        junk = data.draw(st.binary(min_size=1, max_size=64), label="junk")
        raw[at : at + len(junk)] = junk
    path = tmp_path_factory.mktemp("damaged") / "storecheck.sqlite"
    path.write_bytes(bytes(raw))
    try:
        store = Store(path, readonly=True)
        store.frame()
        store.runs()
        store.close()
    except InputError as e:
        assert str(e).startswith(str(path)) and "\n" not in str(e)
    assert path.read_bytes() == bytes(raw)


def test_an_input_error_is_one_line_whatever_the_reason_quotes():
    """A library's message may hold line breaks (SQLite quoting a damaged schema, found by the damage test
    above on one draw): the error stays one line naming the file."""
    reason = 'not a readable store (malformed schema (runs) - "CREATE TABLE runs (\n  id INTEGER\r\n)")'
    e = InputError("/tmp/x.sqlite", "", reason)
    assert str(e).startswith("/tmp/x.sqlite: ") and "\n" not in str(e) and "\r" not in str(e)
    assert "CREATE TABLE runs ( id INTEGER )" in str(e)
