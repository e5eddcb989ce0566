"""The subset-DP solver: against naive enumeration on tiny instances, against every ILP on small maps."""

from dataclasses import replace

import numpy as np
import pytest
from tiny import all_solutions, enumerated, tiny_problem

from benchmark.library.generate import generated_problem
from solvers.errors import InputError
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate

TINY = [
    (5, 2, False, 1),
    (6, 3, True, 2),
    (6, 2, True, 3),
    (5, 4, False, 4),
    pytest.param(7, 3, False, 6, marks=pytest.mark.slow),  # the largest enumeration: make test-slow
    (4, 5, True, 8),
]


def _front(points):
    return np.array([(a, b) for a, b, _ in points])


@pytest.mark.parametrize("n_tasks, n_uavs, closed, seed", TINY)
def test_lexicographic_optima_and_front_equal_enumeration(n_tasks, n_uavs, closed, seed):
    p = tiny_problem(n_tasks, closed, seed)
    _, _, front = enumerated(p, n_uavs)
    dp = get_solver("dp")
    for objective, want in (("sum", front[0]), ("max", front[-1])):
        r = dp.solve(p, n_uavs, objective)
        assert r.status == "optimal" and validate(p, r.routes, n_uavs, r.f1, r.f2).valid
        assert p.objectives(r.routes) == pytest.approx(want, abs=1e-9)
        assert r.bound == pytest.approx(want[0] if objective == "sum" else want[1], abs=1e-9)
    points, complete = dp.pareto(p, n_uavs)
    assert complete and np.allclose(_front(points), front, atol=1e-8)
    for f1, f2, routes in points:
        assert validate(p, routes, n_uavs).valid and p.objectives(routes) == pytest.approx((f1, f2))


@pytest.mark.parametrize("n_tasks, n_uavs, closed, seed", TINY[:4])
def test_flight_time_limit_excludes_longer_routes(n_tasks, n_uavs, closed, seed):
    p = tiny_problem(n_tasks, closed, seed)
    # every solution's route lengths, enumerated once: a limit changes which solutions fly, not their lengths
    lengths = [list(map(p.route_length, s)) for s in all_solutions(p, n_uavs)]
    f2 = round(min(map(max, lengths)), 9)  # the min-max optimum, as `enumerated` rounds it
    for factor in (1.3, 1.0, 0.9):
        limit = f2 * factor
        inst = replace(p.instance, fleet=replace(p.instance.fleet, max_flight_time=limit / p.speed))
        q = Problem(inst, p.costs)
        ok = [sum(ls) for ls in lengths if max(ls) <= limit * (1 + 1e-9)]
        r = get_solver("dp").solve(q, n_uavs, "sum")
        if not ok:
            assert r.status == "infeasible" and not r.routes
            continue
        best = min(ok)
        assert r.status == "optimal" and r.f1 == pytest.approx(best, abs=1e-9)
        assert validate(q, r.routes, n_uavs).valid


def test_refusals_are_one_line_errors():
    p = tiny_problem(6, False, 1)
    with pytest.raises(InputError, match="dp: tasks: 6 tasks; dp is limited to 5"):
        get_solver("dp", max_tasks=5).solve(p, 2, "sum")
    with pytest.raises(InputError, match="dp: balance: eq. 9"):
        get_solver("dp").solve(Problem(p.instance, p.costs, balance=True), 2, "sum")
    with pytest.raises(InputError, match="max_tasks: must be an integer in"):
        get_solver("dp", max_tasks=40)


# (waypoints, seed, closed): 6 to 14 tasks on generated obstacle maps (grid model), open and closed
MAPS = [
    (8, 1, False),
    pytest.param(9, 2, True, marks=pytest.mark.slow),
    (11, 3, False),
    pytest.param(13, 4, True, marks=pytest.mark.slow),
    pytest.param(16, 5, False, marks=pytest.mark.slow),
]


@pytest.mark.parametrize("n_waypoints, seed, closed", MAPS)
def test_every_ilp_backend_and_model_equals_dp_on_obstacle_maps(n_waypoints, seed, closed):
    p = generated_problem(n_waypoints, seed, closed)
    n_tasks = len(p.tasks)
    dp = get_solver("dp")
    for n_uavs in (2, 3, 4):
        for objective in ("sum", "max"):
            want = p.objectives(dp.solve(p, n_uavs, objective).routes)
            # every backend on the maps of <= 8 tasks, the paper model on the smallest (it is slow on f2)
            for name in ("ilp-highs", "ilp-cbc", "ilp-cvxpy") if n_tasks <= 8 else ("ilp-highs",):
                for model in ("compact", "paper") if n_tasks <= 6 else ("compact",):
                    r = get_solver(name, model=model).solve(p, n_uavs, objective, Budget(time_limit=120))
                    assert r.status == "optimal", (name, model, n_uavs, objective)
                    assert p.objectives(r.routes) == pytest.approx(want, abs=1e-6), (name, model, n_uavs)


@pytest.mark.parametrize("n_waypoints, seed, closed", MAPS[:3])
def test_ilp_fronts_equal_dp_fronts_on_obstacle_maps(n_waypoints, seed, closed):
    p = generated_problem(n_waypoints, seed, closed)
    for n_uavs in (2, 3):
        want, complete = get_solver("dp").pareto(p, n_uavs)
        assert complete
        names = ("ilp-highs", "ilp-cbc", "ilp-cvxpy") if len(p.tasks) <= 7 else ("ilp-highs",)
        for name in names:
            got, complete = get_solver(name).pareto(p, n_uavs, time_limit=120)
            assert complete and len(got) == len(want), name
            assert np.allclose(_front(got), _front(want), atol=1e-6), name
