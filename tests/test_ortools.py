import numpy as np
import pytest
from conftest import DATA, SEED
from tiny import tiny_problem

from benchmark.library.readers import read_instance
from solvers.errors import InputError
from solvers.interface import Budget
from solvers.ortools_routing import cost_scale
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate


@pytest.mark.parametrize(
    "n_tasks, n_uavs, closed, seed", [(8, 3, False, 1), (8, 2, True, 2), (7, 4, False, 3), (6, 3, True, 4)]
)
def test_min_sum_and_min_max_reach_the_exact_optimum(n_tasks, n_uavs, closed, seed):
    """An iteration budget (10 solutions a start, the time limit only a cap): the same search on any load.
    Measured: both objectives at dp's optimum on all four maps (to 1e-16) with 10 solutions a start; with
    2 or 5, min-max misses it by up to 14 % (so the budget is what this test checks, not luck)."""
    p = tiny_problem(n_tasks, closed, seed)
    solver = get_solver("ortools", solution_limit=10)
    s = solver.solve(p, n_uavs, "sum", Budget(time_limit=30))
    m = solver.solve(p, n_uavs, "max", Budget(time_limit=30))
    for r in (s, m):
        rep = validate(p, r.routes, n_uavs, r.f1, r.f2)
        assert rep.valid, rep.violations
    exact = get_solver("dp")
    assert s.f1 == pytest.approx(exact.solve(p, n_uavs, "sum").f1, rel=1e-9)
    assert m.f2 <= s.f2 + 1e-9
    assert m.f2 == pytest.approx(exact.solve(p, n_uavs, "max").f2, rel=1e-9)


def test_the_result_is_the_best_of_its_own_trace():
    """OR-Tools' final assignment is its best in integer costs; the harness returns the best in real ones
    (returning the final one, this map gave 116.6041 where the trace had reached the optimum 116.5831)."""
    p = tiny_problem(6, True, 4)
    r = get_solver("ortools").solve(p, 3, "max", Budget(time_limit=0.6))
    assert r.f2 == min(h[2] for h in r.history)


def test_seed_map_min_max_with_obstacles_and_anytime_trace():
    p = Problem.from_instance(read_instance(SEED), "grid")
    r = get_solver("ortools").solve(p, 4, "max", Budget(time_limit=1.0))
    assert validate(p, r.routes, 4, r.f1, r.f2).valid
    t = [h[0] for h in r.history]
    f2 = [h[2] for h in r.history]
    assert t == sorted(t) and all(b <= a for a, b in zip(f2, f2[1:]))
    assert f2[-1] == pytest.approx(r.f2)


def test_the_time_limit_is_what_ends_every_start():
    """Guided local search never stops on its own: each start runs to its share of the budget and stops
    there, so the run spends the budget (less the < 0.01 s a start per skipped share) and every start
    reports the limit as its end. How far past the limit it ends is load, left to `make perf`."""
    p = Problem.from_instance(read_instance(DATA / "eil51.tsp"))
    r = get_solver("ortools").solve(p, 3, "max", Budget(time_limit=0.3))
    assert r.status == "feasible" and validate(p, r.routes, 3, r.f1, r.f2).valid
    statuses = r.info["statuses"]
    assert 1 <= len(statuses) <= len(r.info["strategies"])
    assert set(statuses) == {"ROUTING_PARTIAL_SUCCESS_LOCAL_OPTIMUM_NOT_REACHED"}  # stopped by the limit
    assert r.wall_time >= 0.3 - 0.01 * (len(r.info["strategies"]) - len(statuses)) - 1e-3  # ms rounding
    t = [h[0] for h in r.history]
    assert t == sorted(t) and t[-1] <= r.wall_time


def test_integer_scaling_error_stays_under_its_bound():
    p = Problem.from_instance(read_instance(DATA / "eil51.tsp"))
    scale = cost_scale(p.matrix)
    assert scale == 1e5  # largest eil51 distance is ~ 86: 86e5 < 1e7
    r = get_solver("ortools", first_solution="PATH_CHEAPEST_ARC").solve(p, 2, "sum", Budget(time_limit=0.5))
    for route in r.routes:
        arcs = list(zip(route, route[1:]))
        scaled = sum(np.rint(p.matrix[a, b] * scale) for a, b in arcs) / scale
        assert abs(scaled - p.route_length(route)) <= 0.5 * len(arcs) / scale


def test_flight_time_limit(tmp_path):
    from dataclasses import replace

    base = tiny_problem(8, False, 5)
    f2 = get_solver("ortools").solve(base, 3, "max", Budget(time_limit=0.5)).f2
    inst = base.instance
    ok = Problem(replace(inst, fleet=replace(inst.fleet, speed=1.0, max_flight_time=f2 * 1.05)), base.costs)
    r = get_solver("ortools").solve(ok, 3, "sum", Budget(time_limit=0.5))
    assert validate(ok, r.routes, 3).valid and max(ok.route_length(x) for x in r.routes) <= f2 * 1.05 + 1e-9
    tight = Problem(replace(inst, fleet=replace(inst.fleet, speed=1.0, max_flight_time=1.0)), base.costs)
    r = get_solver("ortools").solve(tight, 3, "sum", Budget(time_limit=0.5))
    assert r.status == "infeasible" and "round trip alone" in r.info["reason"] and not r.routes


def test_bad_parameters():
    with pytest.raises(InputError, match="first_solution"):
        get_solver("ortools", first_solution="FASTEST")
    with pytest.raises(InputError, match="weight"):
        get_solver("ortools", weight=1.5)


def test_balanced_start_for_min_max():
    from solvers.greedy import balanced_routes

    p = Problem.from_instance(read_instance(DATA / "eil51.tsp"))
    routes = balanced_routes(p, 5)
    assert routes == balanced_routes(p, 5) and validate(p, routes, 5).valid
    lengths = [p.route_length(r) for r in routes]
    assert max(lengths) < 0.25 * sum(lengths)  # near 1 / 5 each (0.228 measured)
    # 100 solutions (the time limit only a cap): the same search on any load
    solver = get_solver("ortools", first_solution="BALANCED_GREEDY", solution_limit=100)
    r = solver.solve(p, 5, "max", Budget(time_limit=30))
    assert r.status == "feasible" and validate(p, r.routes, 5, r.f1, r.f2).valid
    assert r.f2 <= max(lengths) + 1e-9  # the search starts there and only improves
    assert r.f2 < 0.8 * max(lengths)  # and it does improve: 135.69 = 0.764 x 177.58 measured
