"""PyVRP behind the solver interface: against the exact dp on tiny open and closed instances."""

from dataclasses import replace

import pytest
from conftest import SEED
from tiny import tiny_problem

from benchmark.library.readers import read_instance
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate


@pytest.mark.parametrize(
    "n_tasks, n_uavs, closed, seed", [(6, 2, True, 1), (6, 3, False, 3), (7, 2, False, 4)]
)
def test_min_sum_and_min_max_reach_the_optimum(n_tasks, n_uavs, closed, seed):
    """Measured: both objectives at dp's optimum on the three maps with budgets down to 0.1 s (min-max's
    probes then get 0.011 s each); 0.3 s keeps a margin of three on a loaded machine."""
    p = tiny_problem(n_tasks, closed, seed)
    dp, solver = get_solver("dp"), get_solver("pyvrp")
    s = solver.solve(p, n_uavs, "sum", Budget(time_limit=0.3), seed=1)
    m = solver.solve(p, n_uavs, "max", Budget(time_limit=0.3), seed=1)
    for r in (s, m):
        assert r.status == "feasible" and validate(p, r.routes, n_uavs, r.f1, r.f2).valid
    # idle UAVs cost start -> end (the dummy clients): open tours reach the real min-sum optimum too
    assert s.f1 == pytest.approx(dp.solve(p, n_uavs, "sum").f1, rel=1e-9)
    assert m.f2 == pytest.approx(dp.solve(p, n_uavs, "max").f2, rel=1e-9)  # the bisection ends on it
    f2 = [h[2] for h in m.history]
    assert f2 == sorted(f2, reverse=True) and f2[-1] == pytest.approx(m.f2)


def test_seed_map_and_flight_time_limit():
    p = Problem.from_instance(read_instance(SEED), "grid")
    r = get_solver("pyvrp").solve(p, 2, "sum", Budget(time_limit=1.0))
    assert validate(p, r.routes, 2).valid and r.f1 == pytest.approx(50.6274, abs=1e-4)  # the exact f1
    inst = p.instance
    tight = Problem(replace(inst, fleet=replace(inst.fleet, max_flight_time=27.0 / 20.0)), p.costs)
    r = get_solver("pyvrp").solve(tight, 2, "sum", Budget(time_limit=1.0))
    assert r.status == "feasible" and validate(tight, r.routes, 2).valid  # every route <= 27 m
    impossible = Problem(replace(inst, fleet=replace(inst.fleet, max_flight_time=0.5)), p.costs)
    assert get_solver("pyvrp").solve(impossible, 2, "sum", Budget(time_limit=0.5)).status == "infeasible"
