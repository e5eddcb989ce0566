from dataclasses import replace

import numpy as np
import pytest
from conftest import SEED

from benchmark.library.readers import read_instance
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate


@pytest.fixture(scope="module")
def problem():
    return Problem.from_instance(read_instance(SEED), "grid")


@pytest.fixture(scope="module")
def routes(problem):
    return get_solver("greedy").solve(problem, 4, seed=1).routes


def test_greedy_solution_is_valid_and_objectives_recomputed(problem, routes):
    rep = validate(problem, routes, 4)
    assert rep.valid, rep.violations
    lengths = [sum(problem.matrix[a, b] for a, b in zip(r, r[1:])) for r in routes]
    assert rep.f1 == pytest.approx(sum(lengths)) and rep.f2 == pytest.approx(max(lengths))
    assert rep.t_max == pytest.approx(rep.f2 / 20.0)


def test_skipped_waypoint(problem, routes):
    bad = [list(r) for r in routes]
    longest = max(bad, key=len)
    gone = longest.pop(1)
    rep = validate(problem, bad, 4)
    assert f"waypoint {problem.ids[gone]} visited 0 times" in rep.violations


def test_repeated_waypoint(problem, routes):
    bad = [list(r) for r in routes]
    bad[0].insert(1, routes[1][1])
    assert f"waypoint {problem.ids[routes[1][1]]} visited 2 times" in validate(problem, bad, 4).violations


def test_wrong_depot(problem, routes):
    bad = [list(r) for r in routes]
    bad[2][-1] = bad[2][-2]
    rep = validate(problem, bad, 4)
    assert any(v.startswith("UAV 3: route must run from depot 1 to depot 16") for v in rep.violations)


def test_wrong_number_of_routes(problem, routes):
    assert "4 routes for 5 UAVs" in validate(problem, routes, 5).violations


def test_misreported_f2(problem, routes):
    rep = validate(problem, routes, 4)
    assert validate(problem, routes, 4, claimed_f1=rep.f1, claimed_f2=rep.f2).valid
    bad = validate(problem, routes, 4, claimed_f2=rep.f2 * 0.99)
    assert any(v.startswith("misreported f2") for v in bad.violations)


def test_leg_through_an_obstacle():
    # straight lines ignore the bars
    inst = read_instance(SEED)
    straight = Problem.from_instance(inst, "euclidean")
    i = inst.index_of
    route = [i(1), i(8), i(4), i(16)]  # 8 (3,4) -> 4 (4,8) crosses the bar from (2,7) to (4,7)
    others = [k for k in straight.tasks if k not in route]
    routes = [route, [i(1), *others, i(16)]]
    rep = validate(straight, routes, 2)
    assert "leg 8->4: path collides with an obstacle" in rep.violations
    around = Problem.from_instance(inst, "grid")
    assert validate(around, routes, 2).valid


def test_eq9_balance_and_flight_time_limit(problem):
    inst = problem.instance
    lazy = [[problem.start, *problem.tasks, problem.end]] + [[problem.start, problem.end]] * 3
    balanced = Problem(inst, problem.costs, balance=True)
    rep = validate(balanced, lazy, 4)
    assert any(v.startswith("eq. 9") for v in rep.violations)  # f1 < 2 f2: one UAV does everything
    assert validate(problem, lazy, 4).valid
    limited = Problem(
        replace(inst, fleet=replace(inst.fleet, max_flight_time=rep.f2 / 20.0 * 0.9)), problem.costs
    )
    assert any("exceeds max_flight_time" in v for v in validate(limited, lazy, 4).violations)


def test_greedy_is_the_papers_step_1_and_deterministic(problem):
    solver = get_solver("greedy")
    a, b = solver.solve(problem, 5, seed=7), solver.solve(problem, 5, seed=7)
    assert a.routes == b.routes
    assert any(solver.solve(problem, 5, seed=s).routes != a.routes for s in range(8, 20))
    # each step goes to the nearest unassigned waypoint from where that UAV is
    for r in a.routes:
        assert r[0] == problem.start and r[-1] == problem.end
    many = solver.solve(
        problem, 20, "sum", Budget(), seed=0
    )  # more UAVs than tasks: idle UAVs fly start -> end
    assert sum(len(r) == 2 for r in many.routes) >= 20 - len(problem.tasks)
    assert validate(problem, many.routes, 20).valid


def test_greedy_picks_nearest_for_a_single_uav(problem):
    r = get_solver("greedy").solve(problem, 1, seed=3).routes[0]
    left = set(problem.tasks)
    for a, b in zip(r[:-2], r[1:-1]):
        left.discard(b)
        assert problem.matrix[a, b] <= min([problem.matrix[a, k] for k in left] + [np.inf]) + 1e-12


def _limited(problem, seconds):
    inst = problem.instance
    return Problem(replace(inst, fleet=replace(inst.fleet, max_flight_time=seconds)), problem.costs)


@pytest.mark.parametrize("n_uavs", [4, 6, 8])
def test_greedy_keeps_to_the_flight_time_limit_when_it_can(problem, n_uavs):
    # a limit that the unconstrained greedy breaks, but that some assignment meets
    free = [
        max(map(problem.route_length, get_solver("greedy").solve(problem, n_uavs, seed=s).routes))
        for s in range(10)
    ]
    exact = get_solver("ilp-highs").solve(problem, n_uavs, "max", Budget(time_limit=60))
    limit_m = (exact.f2 + min(free)) / 2
    limited = _limited(problem, limit_m / problem.speed)
    for s in range(10):
        r = get_solver("greedy").solve(limited, n_uavs, seed=s)
        rep = validate(limited, r.routes, n_uavs)
        assert (r.status == "feasible") == rep.valid, (r.status, rep.violations)


@pytest.mark.parametrize("name", ["greedy", "aco", "ortools"])
def test_no_solver_calls_routes_feasible_that_break_the_limit(problem, name):
    exact = get_solver("ilp-highs").solve(problem, 2, "max", Budget(time_limit=60))
    limited = _limited(problem, exact.f2 * 0.99 / problem.speed)  # below the min-max optimum: infeasible
    # nothing meets the limit, so no budget finds anything: a short one (ortools spends all of it)
    r = get_solver(name).solve(limited, 2, "max", Budget(time_limit=0.3, iterations=20), seed=1)
    assert r.status == "no_solution"  # a heuristic proves nothing: not "infeasible"
    if r.routes:
        assert not validate(limited, r.routes, 2).valid


@pytest.mark.parametrize("name", ["greedy", "aco", "aco-ls", "ortools", "pyvrp", "dp", "ilp-highs"])
def test_statuses_under_a_limit_no_solver_can_meet(problem, name):
    """Below the min-max optimum: exact solvers prove `infeasible`, heuristics say `no_solution`; below one
    waypoint's own round trip every solver says `infeasible` (checkable directly), with the reason."""
    exact = get_solver("dp").solve(problem, 2, "max")
    below = _limited(problem, exact.f2 * 0.99 / problem.speed)
    exact_solver = get_solver(name).proves_infeasibility
    # heuristics find nothing in any budget (a short one: ortools spends all of it); an exact solver gets
    # a generous cap and stops at its proof (ilp-highs: 0.7 s)
    budget = Budget(time_limit=30 if exact_solver else 0.3, iterations=20)
    r = get_solver(name).solve(below, 2, "max", budget, seed=1)
    assert r.status == ("infeasible" if exact_solver else "no_solution"), (r.status, r.info)
    c = problem.matrix
    trip = max(c[problem.start, k] + c[k, problem.end] for k in problem.tasks)
    unreachable = _limited(problem, 0.9 * trip / problem.speed)
    r = get_solver(name).solve(unreachable, 2, "max", budget, seed=1)
    assert r.status == "infeasible" and "round trip alone" in r.info["reason"] and not r.routes


def test_a_battery_only_limit_is_named_in_the_violation(problem):
    """No max_flight_time, only a battery: the violation names the battery and the distance it allows."""
    inst = problem.instance
    lazy = [[problem.start, *problem.tasks, problem.end]] + [[problem.start, problem.end]] * 3
    length = problem.route_length(lazy[0])
    battery = inst.fleet.airframe.power(inst.fleet.speed) * length / inst.fleet.speed / 3600 * 0.9
    limited = Problem(replace(inst, fleet=replace(inst.fleet, battery=battery)), problem.costs)
    violations = validate(limited, lazy, 4).violations
    assert any("exceeds the battery" in v and "at most" in v for v in violations), violations
