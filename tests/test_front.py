"""Pareto fronts past dp: the exact front by branch-and-price equals dp's (open and closed tours, obstacle
maps, flight-time limits); certified bound sets lie below it and their certificates cannot be forged
(f1 claims at or above the optimum are refused); `uavbench front`."""

import json
from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest
from conftest import ROOT, SEED, run_cli
from tiny import tiny_problem

from benchmark.library.generate import generate, generated_problem
from benchmark.library.readers import read_instance
from solvers.bounds.certificate import judge
from solvers.bounds.front import BoundSet, bound_set, exact_front, hypervolume_gap, top_bound
from solvers.errors import InputError
from solvers.problem import Problem
from solvers.registry import front_solvers, get_solver

DP = get_solver("dp")


def limited(problem: Problem, factor: float) -> Problem:
    """The mission with a flight-time limit of `factor` times the min-sum optimum's longest route."""
    free = DP.solve(problem, 3, "sum").f2
    fleet = replace(problem.instance.fleet, max_flight_time=free * factor / problem.speed)
    return Problem(replace(problem.instance, fleet=fleet), problem.costs)


CASES = {
    "open-12": lambda: tiny_problem(12, False, 3),
    "closed-12": lambda: tiny_problem(12, True, 4),
    "obstacles-12": lambda: generated_problem(14, 1, False),
    "obstacles-10": lambda: generated_problem(12, 1, False),  # a front of 5 points
    "limit-11": lambda: limited(tiny_problem(11, True, 6), 0.8),
    "limit-10": lambda: limited(tiny_problem(10, True, 6), 0.8),  # the limit takes 4 of the 8 free points
    "open-14": lambda: tiny_problem(14, False, 7),
}


def same_front(a, b) -> bool:
    return len(a) == len(b) and all(
        x[0] == pytest.approx(y[0], rel=1e-6) and x[1] == pytest.approx(y[1], rel=1e-6) for x, y in zip(a, b)
    )


@pytest.mark.parametrize(
    "case",
    [c if c in ("obstacles-10", "limit-10") else pytest.param(c, marks=pytest.mark.slow) for c in CASES],
)
def test_the_exact_front_equals_dp_s(case):  # an obstacle map and a flight-time limit here; all in test-slow
    problem = CASES[case]()
    exact, complete = DP.pareto(problem, 3)
    assert complete and len(exact) >= 2, "a front of one point tests little"
    points, proven = get_solver("bnp").pareto(problem, 3, 240)
    assert proven
    assert same_front(exact, points), ([p[:2] for p in exact], [p[:2] for p in points])
    for f1, f2, routes in points:  # the routes are what the point says, and keep the limit
        assert problem.objectives(routes) == pytest.approx((f1, f2))
        cap = problem.max_route_length
        assert cap is None or max(map(problem.route_length, routes)) <= cap * (1 + 1e-9)


def test_from_a_poor_start_too():
    problem = tiny_problem(10, False, 2)
    exact, _ = DP.pareto(problem, 2)
    front = exact_front(problem, 2, 120, [exact[0][2]])  # only the min-sum end as an incumbent
    assert front.complete and same_front(exact, front.points)


def test_an_infeasible_limit_gives_an_empty_proven_front():
    problem = limited(tiny_problem(8, True, 5), 0.2)
    assert DP.pareto(problem, 3) == ([], True)
    assert get_solver("bnp").pareto(problem, 3, 60) == ([], True)


def least_f1(front, t: float) -> float:
    """P(T) = min f1 s.t. f2 <= T from an exact front."""
    return min(f1 for f1, f2, _ in front if f2 <= t * (1 + 1e-12))


@pytest.mark.parametrize(
    "case",
    [pytest.param(c, marks=pytest.mark.slow) for c in ("open-12", "closed-12", "limit-11")] + ["limit-10"],
)
def test_bound_sets_lie_below_the_exact_front_and_are_checked(case):
    problem = CASES[case]()
    exact, _ = DP.pareto(problem, 3)
    ladder = [f2 * (1 - 1e-7) for _, f2, _ in exact] + [f2 for _, f2, _ in exact]
    bounds = bound_set(problem, 3, ladder, top_bound(problem, [r for *_, r in exact]), 120)
    assert bounds.unchecked == 0 and len(bounds.steps) >= 2
    top = top_bound(problem, [r for *_, r in exact])
    assert bounds.steps[-1] == (top, bounds.beyond)  # the top certified: its F holds past it
    assert bounds.lowest < exact[-1][1]  # no solution has f2 <= lowest: the min-max optimum is above it
    # lowest is a checked f2 certificate's, well above the round trip: `lower_bound`'s, or an f1 claim
    # F >= N_v T (f1 <= N_v f2, so no solution has f2 <= T)
    low = bounds.f2_certificate
    assert low is not None and bounds.lowest == low.value and judge(problem, low)[0] == "accepted"
    assert bounds.lowest > problem.round_trip and (not low.f1 or Fraction(low.f1) >= 3 * Fraction(low.bound))
    values = [f for _, f in bounds.steps]
    assert values == sorted(values, reverse=True)  # monotone: F does not grow with T
    for t, f in bounds.steps:
        assert f < least_f1(exact, t) * (1 + 1e-9)
    for cert in bounds.certificates:
        assert judge(problem, cert)[0] == "accepted"
    # every solution of the front is dominated by a corner; the exact front's certified gap is >= 0
    corners = bounds.corners()
    for f1, f2, _ in exact:
        assert ((corners[:, 0] <= f1 * (1 + 1e-9)) & (corners[:, 1] <= f2 * (1 + 1e-9))).any()
    gap = hypervolume_gap(np.array([p[:2] for p in exact]), bounds)
    assert gap["gap"] >= -1e-9 * gap["bound_hv"]
    # without the top's certificate (as when it is not found in time) they still dominate every point
    for cut in (BoundSet(bounds.steps[:-1], bounds.lowest), BoundSet([], bounds.lowest)):
        corners = cut.corners()
        for f1, f2, _ in exact:
            assert ((corners[:, 0] <= f1 * (1 + 1e-9)) & (corners[:, 1] <= f2 * (1 + 1e-9))).any()
    # stored and joined as the runner keeps them, nothing is lost
    stored = {"lowest": bounds.lowest, "steps": bounds.steps, "beyond": bounds.beyond}
    joined = BoundSet.union([stored, {"lowest": bounds.lowest, "steps": bounds.steps[:-1]}])
    assert np.array_equal(joined.corners(), bounds.corners())


def test_forged_f1_claims_are_refused():
    """A certificate of F(T) is accepted; the same duals claiming F >= P(T), or any other duals claiming
    P(T), are refused: no L(pi) of the relaxation exceeds the optimum."""
    problem = tiny_problem(11, False, 8)
    exact, _ = DP.pareto(problem, 3)
    t = exact[len(exact) // 2][1]
    bounds = bound_set(problem, 3, [t], top_bound(problem, [r for *_, r in exact]), 60)
    cert = next(c for c in bounds.certificates if c.value == pytest.approx(t))
    assert judge(problem, cert)[0] == "accepted"
    assert judge(problem, cert, max_labels=1)[0] == "beyond"  # past its label budget: refused
    optimum = Fraction(least_f1(exact, t))
    for forged in (optimum, optimum * Fraction(1001, 1000), Fraction(cert.f1) + optimum):
        kind, reason = judge(problem, replace(cert, f1=str(forged)))
        assert kind == "wrong" and "F unit" in reason
    rng = np.random.default_rng(1)
    for _ in range(5):
        pi = tuple(int(x) for x in np.asarray(cert.pi) + rng.integers(-(10**9), 10**9, len(cert.pi)))
        assert judge(problem, replace(cert, pi=pi, f1=str(optimum)))[0] == "wrong"
    # the claim is f2 <= T => f1 > F: the same certificate read as an f2 claim (no f1) proves nothing here
    assert judge(problem, replace(cert, f1=""))[0] == "wrong"


def test_bnp_is_a_front_solver_and_refuses_what_it_does_not_prove():
    assert "bnp" in front_solvers()
    problem = tiny_problem(6, False, 1)
    with pytest.raises(InputError, match="balance"):
        get_solver("bnp").pareto(replace(problem, balance=True), 2)


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    """A generated obstacle map of 8 tasks (the seed map has 14): the front commands' and the runner's
    bound sets price its routes in a fraction of the seed map's time."""
    path = tmp_path_factory.mktemp("front") / "small.toml"
    path.write_text(generate(10, 4, 3, "uniform", 40.0, 30.0, False, (2,)))
    return path


def test_front_cli_exact_and_bounded(small_map):
    exact = json.loads(run_cli("front", small_map, "--uavs", "2", "--solver", "dp", "--json").stdout)
    bnp = run_cli("front", small_map, "--uavs", "2", "--solver", "bnp", "--time-limit", "120", "--json")
    assert bnp.returncode == 0, bnp.stderr
    out = json.loads(bnp.stdout)
    assert out["exact"] and exact["exact"] and out["bound_set"] == []
    assert same_front(exact["front"], out["front"])
    aco = run_cli("front", small_map, "--uavs", "2", "--solver", "aco-ls", "--iterations", "20",
                  "--bound-time", "60", "--json")  # fmt: skip
    assert aco.returncode == 0, aco.stderr
    got = json.loads(aco.stdout)
    assert not got["exact"] and got["bound_set"] and 0 <= got["hv_gap"]["relative_gap"] <= 1
    for t, f in got["bound_set"]:  # below the exact front
        assert f < min(a for a, b in exact["front"] if b <= t * (1 + 1e-12)) * (1 + 1e-9)
    text = run_cli("front", small_map, "--uavs", "2", "--solver", "aco-ls", "--iterations", "20",
                   "--bound-time", "30")  # fmt: skip
    assert text.returncode == 0 and "bound set" in text.stdout and "hypervolume gap" in text.stdout


@pytest.mark.parametrize(
    "args, field",
    [
        (["--uavs", "0"], "--uavs"),
        (["--uavs", "2", "--bound-time", "-1"], "--bound-time"),
        (["--uavs", "2", "--solver", "nope"], "nope"),
    ],
)
def test_front_cli_bad_options_exit_2_in_one_line(args, field):
    out = run_cli("front", SEED, *args)
    assert out.returncode == 2 and field in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_front_cli_refuses_bnp_on_dynamic_missions():
    dynamic = sorted((ROOT / "instances" / "dynamic").glob("*.toml"))[0]
    out = run_cli("front", dynamic, "--uavs", "2", "--solver", "bnp")
    assert out.returncode == 2 and "static" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_an_experiment_stores_bound_sets_and_the_report_draws_them(tmp_path, small_map):
    import sqlite3

    import pandas as pd

    exp = tmp_path / "frontcheck.toml"
    exp.write_text(
        f'name = "frontcheck"\n[[group]]\ninstances = ["{small_map}"]\nfleet = [2]\n'
        'objectives = ["max"]\nsolvers = [{ name = "aco-ls", repetitions = 2, iterations = 100, '
        "bound_set = 30.0 }]\n"
    )
    r = run_cli("bench", exp, "--results", tmp_path / "results", "--no-progress")
    assert r.returncode == 0, r.stderr
    with sqlite3.connect(tmp_path / "results" / "frontcheck.sqlite") as db:
        rows = pd.read_sql_query("SELECT bound_set FROM results", db)
    problem = Problem.from_instance(read_instance(small_map))
    exact, _ = DP.pareto(problem, 2)
    for text in rows.bound_set:
        stored = json.loads(text)
        assert stored["steps"] and stored["lowest"] < exact[-1][1]
        for t, f in stored["steps"]:
            assert f < least_f1(exact, t) * (1 + 1e-9)
    r = run_cli("report", "frontcheck", "--results", tmp_path / "results", "--out", tmp_path / "site")
    assert r.returncode == 0, r.stderr
    hv = pd.read_csv(next((tmp_path / "site" / "tables").glob("*hypervolume.csv")))
    gaps = hv["certified HV gap"]
    assert len(gaps) and ((gaps >= -1e-9) & (gaps <= 1)).all()
