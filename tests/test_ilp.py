import functools
from dataclasses import replace

import pytest
from conftest import SEED
from tiny import all_solutions, enumerated, tiny_problem

from benchmark.library.readers import read_instance
from solvers.errors import InputError
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate

BACKENDS = ["ilp-highs", "ilp-cbc", "ilp-cvxpy"]
CASES = [
    (5, 2, False, 1),
    (6, 3, True, 2),
    pytest.param(6, 2, True, 3, marks=pytest.mark.slow),
    (5, 4, False, 4),
    pytest.param(7, 3, False, 6, marks=pytest.mark.slow),
]


@functools.cache
def _front(n_tasks, n_uavs, closed, seed):
    """The enumerated Pareto front of a tiny case (the referee, 0.1-1 s): computed once per process for
    the lexicographic and the epsilon-constraint tests."""
    return enumerated(tiny_problem(n_tasks, closed, seed), n_uavs)[2]


@pytest.mark.parametrize("n_tasks, n_uavs, closed, seed", CASES)
def test_every_backend_and_model_gives_the_lexicographic_optimum(n_tasks, n_uavs, closed, seed):
    # sum: min f1, then min f2 among those (the front's first point); max: min f2, then min f1 (its last)
    p, front = tiny_problem(n_tasks, closed, seed), _front(n_tasks, n_uavs, closed, seed)
    for name in BACKENDS:
        for model in ("compact", "paper"):
            for objective, want in (("sum", front[0]), ("max", front[-1])):
                r = get_solver(name, model=model).solve(p, n_uavs, objective, Budget(time_limit=60))
                assert r.status == "optimal", (name, model, objective, r.info)
                rep = validate(p, r.routes, n_uavs, r.f1, r.f2)
                assert rep.valid, rep.violations
                assert (rep.f1, rep.f2) == pytest.approx(want, abs=1e-6), (name, model, objective)
                primary = want[0] if objective == "sum" else want[1]
                assert r.bound is not None and r.bound <= primary + 1e-6, (name, r.bound)
                # and the bound is the proof: within the 1e-6 relative MIP gap (on the solver's combined
                # lexicographic objective: CBC's bound 1.02e-6 below the primary, HiGHS' 3e-12, measured)
                assert r.bound >= primary * (1 - 2e-6), (name, model, objective, r.bound, primary)


def test_seed_map_min_max_optimum_has_the_least_total_distance():
    # N_v = 5: f2 = 20.2426 is reached with f1 = 93.60 and with f1 = 86.43; the exact answer is the latter
    p = Problem.from_instance(read_instance(SEED), "grid")
    for name in BACKENDS:
        r = get_solver(name).solve(p, 5, "max", Budget(time_limit=60))
        assert r.status == "optimal"
        assert p.objectives(r.routes) == pytest.approx((86.4264069, 20.2426407), abs=1e-6)


@pytest.mark.parametrize("n_tasks, n_uavs, closed, seed", CASES[:3])
@pytest.mark.parametrize("name", BACKENDS)
def test_epsilon_constraint_front_is_the_enumerated_front(n_tasks, n_uavs, closed, seed, name):
    p, front = tiny_problem(n_tasks, closed, seed), _front(n_tasks, n_uavs, closed, seed)
    points, complete = get_solver(name).pareto(p, n_uavs)
    assert complete and len(points) == len(front)
    for (a, b, routes), want in zip(points, front):
        assert (a, b) == pytest.approx(want, abs=1e-6)
        assert validate(p, routes, n_uavs).valid and p.objectives(routes) == pytest.approx((a, b))


def test_seed_map_models_and_backends_agree():
    p = Problem.from_instance(read_instance(SEED), "grid")
    for m in (2, 5):
        for objective in ("sum", "max"):
            values = set()
            for name, model in (("ilp-highs", "compact"), ("ilp-highs", "paper"), ("ilp-cbc", "compact")):
                r = get_solver(name, model=model).solve(p, m, objective, Budget(time_limit=60))
                assert r.status == "optimal" and validate(p, r.routes, m).valid
                values.add(round(r.f1 if objective == "sum" else r.f2, 6))
            assert len(values) == 1, values


def test_eq9_balance_and_flight_time_limit():
    p = tiny_problem(6, False, 7)
    free = get_solver("ilp-highs").solve(p, 3, "sum")
    balanced = Problem(p.instance, p.costs, balance=True)
    every = [p.objectives(routes) for routes in all_solutions(p, 3)]
    # the optima under each constraint, by enumeration: eq. 9 (f1 >= lambda f2, lambda = 3 / 2), a limit
    with_eq9 = min(f1 for f1, f2 in every if f1 >= 1.5 * f2 - 1e-9)
    for model in ("compact", "paper"):
        r = get_solver("ilp-highs", model=model).solve(balanced, 3, "sum")
        rep = validate(balanced, r.routes, 3)
        assert r.status == "optimal" and rep.valid and rep.f1 >= 1.5 * rep.f2 - 1e-6
        assert rep.f1 >= free.f1 - 1e-9
        assert rep.f1 == pytest.approx(with_eq9, rel=1e-6)  # the 1e-6 MIP gap
    f2 = get_solver("ilp-highs").solve(p, 3, "max").f2
    inst = p.instance
    limited = Problem(replace(inst, fleet=replace(inst.fleet, speed=1.0, max_flight_time=f2 * 1.02)), p.costs)
    within = min(f1 for f1, g in every if g <= f2 * 1.02 * (1 + 1e-9))
    for model in ("compact", "paper"):
        r = get_solver("ilp-highs", model=model).solve(limited, 3, "sum")
        assert r.status == "optimal" and validate(limited, r.routes, 3).valid
        assert r.f1 == pytest.approx(within, rel=1e-6)
    impossible = Problem(
        replace(inst, fleet=replace(inst.fleet, speed=1.0, max_flight_time=f2 * 0.98)), p.costs
    )
    assert get_solver("ilp-highs").solve(impossible, 3, "sum").status == "infeasible"


def test_warm_start_time_limit_and_trace():
    p = Problem.from_instance(read_instance(SEED), "visibility")
    warm = get_solver("greedy").solve(p, 2, seed=1).routes
    r = get_solver("ilp-highs", warm_start=warm).solve(p, 2, "max", Budget(time_limit=30))
    assert r.status == "optimal" and r.info["trace"]
    t = [h[0] for h in r.history]
    assert t == sorted(t)
    assert r.history[-1][1] == pytest.approx(r.f2, abs=1e-6)
    quick = get_solver("ilp-highs").solve(
        Problem.from_instance(read_instance(SEED), "grid"), 3, "max", Budget(time_limit=1e-3)
    )
    assert quick.status in ("optimal", "feasible", "timeout")


@pytest.mark.parametrize(
    "params, field", [({"model": "4-index"}, "model"), ({"gap": 2}, "gap"), ({"threads": 0}, "threads")]
)
def test_bad_parameters(params, field):
    with pytest.raises(InputError) as err:
        get_solver("ilp-highs", **params)
    assert err.value.field == field
