import pytest
from tiny import enumerated, tiny_problem

from solvers.bruteforce import optimum, pareto_front
from solvers.registry import get_solver
from solvers.validator import validate


@pytest.mark.parametrize(
    "n_tasks, n_uavs, closed, seed",
    [(5, 2, False, 1), (5, 3, True, 2), (6, 2, True, 3), (4, 4, False, 4), (6, 3, False, 5)],
)
def test_subset_dp_and_partitions_match_naive_enumeration(n_tasks, n_uavs, closed, seed):
    p = tiny_problem(n_tasks, closed, seed)
    f1, f2, front = enumerated(p, n_uavs)
    for objective, want in (("sum", f1), ("max", f2)):
        value, routes = optimum(p, n_uavs, objective)
        assert value == pytest.approx(want, abs=1e-9)
        rep = validate(p, routes, n_uavs)
        assert rep.valid and (rep.f1 if objective == "sum" else rep.f2) == pytest.approx(want, abs=1e-9)
    got = pareto_front(p, n_uavs)
    assert len(got) == len(front)
    for (a, b, _), want in zip(got, front):
        assert (a, b) == pytest.approx(want, abs=1e-8)
    for a, b, routes in got:
        rep = validate(p, routes, n_uavs)
        assert rep.valid and (rep.f1, rep.f2) == pytest.approx((a, b), abs=1e-9)


def test_registered_and_optimal_status():
    p = tiny_problem(6, False, 9)
    res = get_solver("bruteforce").solve(p, 2, "max")
    assert res.status == "optimal" and res.f2 == pytest.approx(res.bound)
