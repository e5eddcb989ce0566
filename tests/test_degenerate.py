"""Degenerate geometry: every waypoint at one point, so every leg costs 0. The answer is the solution (and
the front) at (0, 0), from every solver and command, without a division by zero or a log of 0."""

import json

import pytest
from conftest import run_cli

from solvers.registry import SOLVERS

ONE_POINT = """
name = "one-point"
waypoints = [{id = 1, x = 3, y = 4}, {id = 2, x = 3, y = 4}, {id = 3, x = 3, y = 4}, {id = 4, x = 3, y = 4},
             {id = 5, x = 3, y = 4}]
[depots]
start = 1
end = 1
[fleet]
sizes = [2]
[map]
model = "euclidean"
"""


@pytest.fixture
def mission(tmp_path):
    path = tmp_path / "one-point.toml"
    path.write_text(ONE_POINT)
    return path


@pytest.mark.parametrize(  # one answer in Solver.solve for all; bnp's warm-up compiles its pricing: test-slow
    "solver", [s if s != "bnp" else pytest.param(s, marks=pytest.mark.slow) for s in sorted(SOLVERS)]
)
@pytest.mark.parametrize("objective", ["max", "sum"])
def test_every_solver_answers_the_free_solution(mission, solver, objective):
    r = run_cli("solve", mission, "--solver", solver, "--uavs", "2", "--objective", objective, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["valid"] and out["status"] == "optimal" and (out["f1"], out["f2"]) == (0.0, 0.0)
    assert sorted(w for route in out["routes"] for w in route[1:-1]) == [2, 3, 4, 5]


@pytest.mark.parametrize("solver", ["bnp", "dp", "aco-ls"])
def test_the_front_is_the_one_point(mission, solver):
    r = run_cli("front", mission, "--uavs", "2", "--solver", solver, "--time-limit", "5", "--bound-time", "5",
                "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["front"] == [[0.0, 0.0]]


@pytest.mark.parametrize("args", [["--solver", "greedy"], ["--upper", "1", "--branch", "5"], []])
def test_the_bound_is_the_round_trip_and_proves_it(mission, args):
    r = run_cli("bound", mission, "--uavs", "2", "--time-limit", "5", "--solver-time", "1", *args, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["bound"] == 0.0
    if "--upper" not in args:  # a solver's routes reach the round trip: proven
        assert out["proven_optimal"] and out["certified_gap_pct"] == 0.0
