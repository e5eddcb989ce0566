import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time

import pandas as pd
import pytest
from conftest import ROOT, SEED, run_cli

FAULTY = "test-crash=tests.faulty_solvers:Crash,test-hang=tests.faulty_solvers:Hang"

GRID = "[" + ", ".join(f"{k / 1000:g}" for k in range(1000)) + "]"
SMALL_EXPERIMENT = """
name = "{name}"
seed = 5
grace = {grace}
[[group]]
instances = ["{SEED}"]
models = ["grid", "visibility"]
fleet = [2, 4]
objectives = ["max"]
solvers = [
  {{ name = "aco", repetitions = 2, iterations = 100 }},
  {{ name = "aco-ls", iterations = 50, objectives = ["sum", "max"] }},
  {{ name = "ilp-highs", time_limit = 30.0 }},
  {{ name = "greedy", repetitions = 2 }},
  {extra}
]
"""


def _experiment(tmp_path, name="small", grace=60.0, extra=""):
    path = tmp_path / f"{name}.toml"
    path.write_text(SMALL_EXPERIMENT.format(name=name, grace=grace, extra=extra, SEED=SEED))
    return path


SHARED = pytest.mark.xdist_group("small-bench")  # the tests that read `small`: one worker builds it


def _rows(results, name):
    with sqlite3.connect(results / f"{name}.sqlite") as db:
        return pd.read_sql_query("SELECT * FROM results", db)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The results folder of one local bench of SMALL_EXPERIMENT (28 jobs, 2 at a time), read by several
    tests: a test that writes to it works on a copy."""
    tmp = tmp_path_factory.mktemp("small")
    r = run_cli("bench", _experiment(tmp), "--results", tmp / "results", "--no-progress", "-j", "2")
    assert r.returncode == 0, r.stderr
    assert "small: 28 jobs, 0 already stored, 28 to run" in r.stdout
    return tmp / "results"


@SHARED
@pytest.mark.slow
def test_local_and_dask_give_identical_results(tmp_path, small):
    exp = _experiment(tmp_path)
    a, b = small, tmp_path / "dask"
    r = run_cli("bench", exp, "--results", b, "--no-progress", "--executor", "dask", "-j", "2")
    assert r.returncode == 0, r.stderr
    x, y = _rows(a, "small").set_index("key"), _rows(b, "small").set_index("key")
    assert len(x) == 2 * 2 * (2 + 2 + 1 + 2) and set(x.index) == set(y.index)
    for col in ("status", "f1", "f2", "routes", "archive", "valid"):
        assert x[col].sort_index().tolist() == y[col].sort_index().tolist(), col
    assert (x.valid == 1).all() and set(x.status) <= {"optimal", "feasible"}
    assert "best f2" in r.stdout


@SHARED
def test_rerun_skips_stored_jobs_and_force_reruns(tmp_path, small):
    shutil.copy(small / "small.sqlite", tmp_path)
    exp = _experiment(tmp_path)
    again = run_cli("bench", exp, "--results", tmp_path, "--no-progress")
    assert "28 already stored, 0 to run" in again.stdout
    before = _rows(tmp_path, "small").set_index("key")
    # the same experiment cut to its greedy jobs: the same 8 keys, rerun in place, the other 20 untouched
    greedy = tmp_path / "greedy" / "small.toml"
    greedy.parent.mkdir()
    greedy.write_text(re.sub(r"solvers = \[.*?\n\]", 'solvers = [{ name = "greedy", repetitions = 2 }]',
                             exp.read_text(), flags=re.S))  # fmt: skip
    forced = run_cli("bench", greedy, "--results", tmp_path, "--no-progress", "--force")
    assert "28 jobs" not in forced.stdout and "8 jobs, 0 already stored, 8 to run" in forced.stdout
    after = _rows(tmp_path, "small").set_index("key")
    assert len(after) == 28 and after.index.is_unique and set(after.index) == set(before.index)
    rerun = after.index[after.solver == "greedy"]
    kept = after.index.difference(rerun)
    assert len(rerun) == 8 and (after.run_id[rerun] > before.run_id.max()).all()  # stored by the forced run
    for col in ("run_id", "finished", "f2", "routes"):
        assert after.loc[kept, col].tolist() == before.loc[kept, col].tolist(), col


def test_kill_minus_nine_loses_no_finished_result(tmp_path):
    exp = tmp_path / "slow.toml"
    exp.write_text(f"""
name = "slow"
[[group]]
instances = ["{SEED}"]
fleet = [2, 3, 4, 5]
solvers = [{{ name = "aco", repetitions = 3, time_limit = 0.4 }}]
""")
    env = dict(os.environ)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "benchmark",
            "bench",
            str(exp),
            "--results",
            str(tmp_path),
            "--no-progress",
            "-j",
            "2",
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    db = tmp_path / "slow.sqlite"
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.3)
        if db.exists():
            try:
                if len(_rows(tmp_path, "slow")) >= 3:
                    break
            except (sqlite3.OperationalError, pd.errors.DatabaseError):
                pass
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = _rows(tmp_path, "slow").set_index("key")
    assert 3 <= len(before) < 12
    r = run_cli("bench", exp, "--results", tmp_path, "--no-progress")
    assert f"{len(before)} already stored, {12 - len(before)} to run" in r.stdout
    after = _rows(tmp_path, "slow").set_index("key")
    assert len(after) == 12 and after.index.is_unique
    assert after.loc[before.index, "finished"].tolist() == before.finished.tolist()  # untouched
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def test_crashing_and_hanging_solvers_are_isolated(tmp_path, monkeypatch):
    """A solver that aborts the process and one that never returns cost their own jobs only: each is
    recorded (error with the signal, timeout at the hard limit) and every other job runs and is valid."""
    monkeypatch.setenv("UAVBENCH_EXTRA_SOLVERS", FAULTY)  # read anew by the registry, here and in workers
    monkeypatch.syspath_prepend(str(ROOT))  # tests.faulty_solvers, for this process's experiment checks
    exp = tmp_path / "faulty.toml"
    exp.write_text(
        SMALL_EXPERIMENT.format(name="faulty", grace=3.0, extra="", SEED=SEED)
        .replace('models = ["grid", "visibility"]', 'models = ["grid"]')
        .split("solvers = [")[0]
        + 'solvers = [{ name = "greedy", repetitions = 2, time_limit = 60.0 }, { name = "test-crash" }, '
        '{ name = "test-hang" }, { name = "aco", iterations = 50, time_limit = 60.0 }]\n'
    )  # the healthy jobs' hard limit is then 78 s, whatever the load; the hanging one's 3 s (the grace)
    r = run_cli("bench", exp, "--results", tmp_path, "--no-progress")
    assert r.returncode == 0, r.stderr
    df = _rows(tmp_path, "faulty")
    crash, hang, rest = (
        df[df.solver == "test-crash"],
        df[df.solver == "test-hang"],
        df[~df.solver.str.startswith("test")],
    )
    assert len(crash) == 2 and set(crash.status) == {"error"} and crash.message.str.contains("SIGABRT").all()
    assert (
        len(hang) == 2 and set(hang.status) == {"timeout"} and hang.message.str.contains("hard limit").all()
    )
    assert len(rest) == 6 and (rest.valid == 1).all(), rest[["solver", "status", "message"]].to_string()
    log = [json.loads(line) for line in (tmp_path / "faulty.log").read_text().splitlines()]
    assert len(log) == 10


def test_worker_start_up_is_not_charged_to_the_job(tmp_path, monkeypatch):
    """A worker that takes 2 s to import (more than the hard limit) still gives its first job the whole 1.5 s
    hard limit."""
    from benchmark.runner.experiment import load_experiment
    from benchmark.runner.worker import WorkerProcess

    (tmp_path / "sitecustomize.py").write_text("import time\ntime.sleep(2.0)\n")
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    exp = tmp_path / "one.toml"
    exp.write_text(f"""
name = "one"
grace = 1.5
[[group]]
instances = ["{SEED}"]
models = ["euclidean"]
fleet = [2]
solvers = [{{ name = "greedy" }}]
""")
    _, jobs = load_experiment(exp)
    worker = WorkerProcess()
    t0 = time.perf_counter()
    try:
        result = worker.run(jobs[0].to_dict())
    finally:
        worker.stop()
    assert jobs[0].hard_limit == 1.5 and time.perf_counter() - t0 > 2.0
    assert result["status"] == "feasible", result


@pytest.mark.parametrize(
    "edit, expected",
    [
        (
            lambda t: t.replace('name = "aco"', 'name = "acoo"'),
            "group[0].solvers[0]: solver: unknown solver 'acoo'",
        ),
        (lambda t: t.replace("instances/seed/aguiar16.toml", "instances/nope/*.toml"), "matches no file"),
        (
            lambda t: t.replace("iterations = 100", "iterations = 100, params = { q0 = 2.0 }"),
            "q0: must be a number in [0, 1]",
        ),
        (lambda t: t.replace("seed = 5", "seed = 5\nseeed = 3"), "seeed: unknown field"),
        (
            lambda t: t.replace('objectives = ["max"]', 'objectives = ["pareto"]'),
            "pareto needs a solver with an exact front (bnp, dp, ilp-cbc, ilp-cvxpy, ilp-highs), not aco",
        ),
        (lambda t: t.replace('name = "bad"', 'name = "../escape"'), "name: must be a plain name"),
        (lambda t: t.replace('name = "bad"', 'name = "a/b"'), "name: must be a plain name"),
        (lambda t: t.replace('name = "bad"', 'name = ".hidden"'), "name: must be a plain name"),
        (
            lambda t: t.replace("fleet = [2, 4]", "fleet = [0]"),
            "group[0].fleet[0]: input should be greater than",
        ),
        (
            lambda t: t.replace("iterations = 100", 'iterations = 100, params = { q0 = "x" }'),
            "group[0].solvers[0]: q0: expected a number, got 'x'",
        ),
        (
            lambda t: t.replace("iterations = 100", "iterations = 100, params = { qq = 1 }"),
            "group[0].solvers[0]: qq: unknown parameter",
        ),
        (lambda t: t.replace("seed = 5", "seed = nan"), "seed: input should be a valid integer"),
        (
            lambda t: t.replace("repetitions = 2 }", "repetitions = 1000000000 }"),
            "expands to over 100000 jobs",
        ),
        (lambda t: t.replace("grace = 60.0", "grace = inf"), "grace: input should be a finite number"),
        (  # a dynamic mission under another model: refused at load, not recorded as an error per job
            lambda t: t.replace("instances/seed/aguiar16.toml", "instances/dynamic/dyn-n9-s1.toml"),
            "group[0].models: instances/dynamic/dyn-n9-s1.toml: map.model: dynamic obstacles need the grid",
        ),
        (  # a grid of 10^6 points: refused before a solver is built per point
            lambda t: t.replace(
                "iterations = 100", f"iterations = 100, params = {{ q0 = {GRID}, q1 = {GRID} }}"
            ),
            "group[0].solvers[0]: the experiment expands to over 100000 jobs",
        ),
        (  # the error names the solver whose jobs cross the cap (aco-ls after aco's), not the group's last
            lambda t: t.replace('{ name = "aco", repetitions = 2,', '{ name = "aco", repetitions = 99999,'),
            "group[0].solvers[1]: the experiment expands to over 100000 jobs",
        ),
    ],
)
def test_bad_experiment_files_fail_before_any_job(tmp_path, edit, expected):
    exp = tmp_path / "bad.toml"
    exp.write_text(edit(SMALL_EXPERIMENT.format(name="bad", grace=60.0, extra="", SEED=SEED)))
    r = run_cli("bench", exp, "--results", tmp_path / "results", "--no-progress")
    assert r.returncode == 2 and expected in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert sorted(os.listdir(tmp_path)) == ["bad.toml"]  # nothing written, inside or outside


@SHARED
def test_export_csv_and_parquet(tmp_path, small):
    for fmt in ("csv", "parquet"):
        out = tmp_path / f"x.{fmt}"
        r = run_cli("export", "--experiment", "small", "--format", fmt, "--out", out, "--results", small)
        assert r.returncode == 0, r.stderr
        df = pd.read_csv(out) if fmt == "csv" else pd.read_parquet(out)
        assert len(df) == 28 and {"f1", "f2", "t_max", "routes", "seed"} <= set(df.columns)
        assert all(json.loads(x)[0][0] == 1 for x in df.routes)


def test_quick_experiment_is_shipped_and_valid():
    from benchmark.runner.experiment import load_experiment

    for name in ("quick", "default", "scaling"):
        spec, jobs = load_experiment(name)
        assert jobs and len({j.key for j in jobs}) == len(jobs)
    assert SEED.exists()
