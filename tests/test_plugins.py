"""Plug-in solvers: registered by entry point or environment, refused in one line when broken, and unable to
claim more than their class declares (a lying `optimal` is stored as `feasible`)."""

import json
import os
import sqlite3
import textwrap

import pytest
from conftest import SEED, SMALL, run_cli

from benchmark.library.readers import read_instance
from solvers.errors import InputError
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver, registered

SWEEP = '''
import numpy as np
from typing import Optional

from solvers.interface import SolveResult, Solver


class Sweep(Solver):
    """Waypoints shuffled and dealt round-robin; claims whatever its status says."""

    def __init__(self, status: str = "optimal", spread: Optional[int] = None, bound: float = 1.0):
        self.status, self.spread, self.claim = status, spread, bound

    def _solve(self, problem, n_uavs, objective, budget, rng):
        tasks = rng.permutation(problem.tasks).tolist()
        routes = [[problem.start, *tasks[k::n_uavs], problem.end] for k in range(n_uavs)]
        return SolveResult(routes, self.status, bound=self.claim)


class NotASolver:
    pass


class Liar(Sweep):
    proves_optimality = True  # declared: its `optimal` is stored as it says
'''


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """The module `sweep_plugin` importable from tmp_path; sets UAVBENCH_EXTRA_SOLVERS to `value`."""
    (tmp_path / "sweep_plugin.py").write_text(SWEEP)
    (tmp_path / "broken_plugin.py").write_text("import no_such_module_anywhere\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # this process, and the runner's workers:
    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))
    )

    def register(value: str) -> None:
        monkeypatch.setenv("UAVBENCH_EXTRA_SOLVERS", value)

    return register


def test_an_unearned_optimal_and_bound_are_demoted_with_a_note(plugin):
    plugin("sweep=sweep_plugin:Sweep")
    problem = Problem.from_instance(read_instance(SEED), "euclidean")
    res = get_solver("sweep").solve(problem, 2, "max", Budget(iterations=1), seed=3)
    assert res.status == "feasible" and res.bound is None
    assert "claimed optimal" in res.info["status_note"] and "claimed a bound" in res.info["status_note"]
    res = get_solver("sweep", status="infeasible").solve(problem, 2, "max", seed=3)
    assert res.status == "feasible" and "claimed infeasible" in res.info["status_note"]
    res = get_solver("sweep", status="great").solve(problem, 2, "max", seed=3)
    assert res.status == "error" and "unknown status 'great'" in res.info["status_note"]


def test_a_declared_proof_is_kept(plugin):
    plugin("liar=sweep_plugin:Liar")
    problem = Problem.from_instance(read_instance(SEED), "euclidean")
    res = get_solver("liar").solve(problem, 2, "max", seed=3)
    assert res.status == "optimal" and res.bound == 1.0 and "status_note" not in res.info


def test_a_lying_plugin_is_stored_feasible_in_a_bench(plugin, tmp_path):
    plugin("sweep=sweep_plugin:Sweep")
    exp = tmp_path / "exp" / "plugin.toml"
    exp.parent.mkdir()
    (exp.parent / "mission.toml").write_text(SEED.read_text())
    exp.write_text(
        textwrap.dedent("""
        name = "plugin"
        [[group]]
        instances = ["mission.toml"]   # beside the experiment file
        models = ["visibility"]
        fleet = [2]
        solvers = [{ name = "sweep", repetitions = 2 }, { name = "greedy" }]
        """)
    )
    r = run_cli("bench", exp, "--results", tmp_path / "results", "--no-progress", "-j", "1")
    assert r.returncode == 0, r.stderr
    with sqlite3.connect(tmp_path / "results" / "plugin.sqlite") as db:
        rows = db.execute("SELECT solver, status, message, valid FROM results").fetchall()
    sweeps = [row for row in rows if row[0] == "sweep"]
    assert len(sweeps) == 2 and all(s[1] == "feasible" and "claimed optimal" in s[2] for s in sweeps)
    assert all(valid == 1 for *_, valid in rows), rows


def test_experiment_paths_resolve_against_the_experiment_folder(tmp_path):
    exp = tmp_path / "study.toml"
    exp.write_text('name = "study"\n[[group]]\ninstances = ["gen12.toml"]\nsolvers = [{ name = "greedy" }]\n')
    r = run_cli("bench", exp, "--results", tmp_path / "r", "--no-progress")
    assert r.returncode == 2 and "'gen12.toml' matches no file" in r.stderr
    (tmp_path / "gen12.toml").write_text(SMALL)  # four waypoints, two fleet sizes: a short bench and report
    r = run_cli("bench", exp, "--results", tmp_path / "r", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "r" / "study.sqlite").is_file()
    r = run_cli("report", exp, "--results", tmp_path / "r", "--out", tmp_path / "site")  # the file names it
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "site" / "index.html").is_file()


@pytest.mark.parametrize(
    "value, expected",
    [
        ("sweep", "UAVBENCH_EXTRA_SOLVERS: 'sweep': expected NAME=MODULE:CLASS"),
        ("sweep=sweep_plugin", "UAVBENCH_EXTRA_SOLVERS: sweep: expected MODULE:CLASS, got 'sweep_plugin'"),
        ("=sweep_plugin:Sweep", "UAVBENCH_EXTRA_SOLVERS: '': a solver name is"),
        ("dp=sweep_plugin:Sweep", "UAVBENCH_EXTRA_SOLVERS: dp: the name is taken by built-in"),
        ("b=broken_plugin:X", "b: cannot load broken_plugin:X: ModuleNotFoundError: No module named"),
        ("n=sweep_plugin:NotASolver", "n: sweep_plugin:NotASolver is not a subclass of solvers.interface"),
        ("m=sweep_plugin:Missing", "m: cannot load sweep_plugin:Missing: AttributeError"),
    ],
)
def test_bad_plugin_entries_are_one_line(plugin, value, expected):
    plugin(value)
    name = value.split("=")[0] or "x"
    r = run_cli("solve", SEED, "--solver", name, "--uavs", "2", "--model", "euclidean")
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert expected in r.stderr, r.stderr


def test_parameter_types_are_checked_without_future_annotations(plugin):
    plugin("sweep=sweep_plugin:Sweep")
    with pytest.raises(InputError, match="spread: expected an integer or null, got 'x'"):
        get_solver("sweep", spread="x")
    with pytest.raises(InputError, match="bound: expected a number, got True"):
        get_solver("sweep", bound=True)
    with pytest.raises(InputError, match="unknown parameter"):
        get_solver("sweep", colour=1)
    assert get_solver("sweep", spread=None, bound=2).claim == 2


def test_entry_points_register_installed_plugins(plugin, tmp_path):
    dist = tmp_path / "sweep_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: sweep-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[uavbench.solvers]\nsweep-ep = sweep_plugin:Sweep\n")
    assert registered()["sweep-ep"] == ("sweep_plugin:Sweep", "entry point uavbench.solvers:sweep-ep")
    r = run_cli("solve", SEED, "--solver", "sweep-ep", "--uavs", "2", "--model", "visibility", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["status"] == "feasible" and out["valid"]
