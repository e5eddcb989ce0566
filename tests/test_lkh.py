"""LKH-3 behind the solver interface: its transformation, its sharp edges, and the exact optimum (dp on
the seed map, the ILP on generated obstacle maps, enumeration on an asymmetric matrix; both objectives,
N_v = 1..5)."""

import copy
from dataclasses import replace

import numpy as np
import pytest
from conftest import SEED
from test_dp import MAPS
from tiny import enumerated, tiny_problem

from benchmark.library.generate import generated_problem
from benchmark.library.readers import read_instance
from solvers.errors import InputError
from solvers.interface import Budget
from solvers.lkh_routing import decode, encode, run_lkh
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate


def _with_matrix(p, matrix):
    costs = copy.copy(p.costs)
    costs.matrix = matrix
    return Problem(p.instance, costs)


def _tour_cost(weights, tour):
    loop = [*tour, tour[0]]
    return int(sum(weights[a, b] for a, b in zip(loop, loop[1:])))


@pytest.mark.parametrize("closed", [False, True])
def test_the_transformed_tour_costs_f1_minus_a_constant(closed):
    """Any routing, written as an LKH tour over the encoded nodes, costs (f1 - N_v c(s, e)) * unit."""
    p = tiny_problem(7, closed, 5)
    if closed:  # asymmetric, so that even the closed instance needs the k-/k+ pairs
        p = _with_matrix(p, p.matrix * (1 + np.triu(np.ones_like(p.matrix))))
    weights, fixed, nodes = encode(p, 1000.0)
    assert len(nodes) == 1 + 2 * len(p.tasks) and len(fixed) == len(p.tasks)
    where = {(int(k), int(sign)): i for i, (k, sign) in enumerate(nodes)}
    rng = np.random.default_rng(0)
    costs, values = [], []
    for _ in range(20):
        order = rng.permutation(p.tasks)
        cuts = np.sort(rng.integers(0, len(order) + 1, 2))
        parts = [order[: cuts[0]], order[cuts[0] : cuts[1]], order[cuts[1] :]]
        tour = [0]
        for part in parts:
            tour += [where[(int(k), sign)] for k in part for sign in (1, -1)] + [0]
        routes = [[p.start, *map(int, part), p.end] for part in parts]
        costs.append(_tour_cost(weights, tour[:-1]))
        values.append(p.objectives(routes)[0] - 3 * p.matrix[p.start, p.end])
        assert sorted(decode(tour[:-1], nodes, p, 3)) == sorted(routes)  # it reads back
        assert sorted(decode(tour[:-1][::-1], nodes, p, 3)) == sorted(routes)  # in either direction
    costs, values = np.array(costs), np.array(values)
    unit = costs.sum() / values.sum()
    assert unit > 100 and np.abs(costs - unit * values).max() <= 2 * len(nodes)  # rounding only


def test_decode_rejects_a_broken_pair():
    p = tiny_problem(3, False, 1)
    _, _, nodes = encode(p, 1000.0)
    assert decode([1, 2, 3, 4, 5, 6], nodes, p, 2) is not None
    assert decode([1, 3, 2, 4, 5, 6], nodes, p, 2) is None  # k- of one task, then k- of another
    assert decode([1, 2, 0, 3, 4], nodes, p, 2) is None  # a task missing


@pytest.mark.parametrize("model", ["grid", "visibility"])
def test_seed_map_optima_for_both_objectives(model):
    p = Problem.from_instance(read_instance(SEED), model)
    lkh, dp = get_solver("lkh"), get_solver("dp")
    for n_uavs in (2, 3, 4, 5):
        for objective, k in (("sum", 0), ("max", 1)):
            r = lkh.solve(p, n_uavs, objective, Budget(time_limit=5.0), seed=1)
            rep = validate(p, r.routes, n_uavs, r.f1, r.f2)
            assert r.status == "feasible" and rep.valid
            best = dp.solve(p, n_uavs, objective)
            assert (rep.f1, rep.f2)[k] == pytest.approx((best.f1, best.f2)[k], abs=1e-6), (n_uavs, objective)


@pytest.mark.parametrize("n_waypoints, seed, closed", MAPS)
def test_obstacle_map_optima_for_both_objectives(n_waypoints, seed, closed):
    p = generated_problem(n_waypoints, seed, closed)
    for n_uavs in (2, 3, 4, 5):
        exact = "ilp-highs" if n_uavs <= 3 else "dp"  # dp equals the ILP on these maps (test_dp)
        for objective, k in (("sum", 0), ("max", 1)):
            r = get_solver("lkh").solve(p, n_uavs, objective, Budget(time_limit=5.0), seed=2)
            assert validate(p, r.routes, n_uavs, r.f1, r.f2).valid
            best = get_solver(exact).solve(p, n_uavs, objective, Budget(time_limit=120.0))
            assert best.status == "optimal"
            assert (r.f1, r.f2)[k] == pytest.approx((best.f1, best.f2)[k], abs=1e-6), (n_uavs, objective)


def test_asymmetric_matrix_single_uav_and_idle_uavs_match_enumeration():
    p = tiny_problem(5, True, 2)
    p = _with_matrix(p, p.matrix + np.tril(np.full_like(p.matrix, 30.0), -1))
    for n_uavs in (1, 2, 3):
        f1, f2, _ = enumerated(p, n_uavs)
        s = get_solver("lkh").solve(p, n_uavs, "sum", Budget(time_limit=2.0))
        m = get_solver("lkh").solve(p, n_uavs, "max", Budget(time_limit=2.0))
        assert s.f1 == pytest.approx(f1, abs=1e-6) and m.f2 == pytest.approx(f2, abs=1e-6)
    # open: idle UAVs fly start -> end, and min-sum counts them
    q = tiny_problem(2, False, 3)
    r = get_solver("lkh").solve(q, 4, "sum", Budget(time_limit=2.0))
    assert len(r.routes) == 4 and r.f1 == pytest.approx(enumerated(q, 4)[0], abs=1e-6)


def test_unsupported_options_and_lkh_failures_are_one_line_answers():
    p = Problem.from_instance(read_instance(SEED), "grid")
    limited = Problem(replace(p.instance, fleet=replace(p.instance.fleet, max_flight_time=2.0)), p.costs)
    with pytest.raises(InputError, match="lkh: max_flight_time: LKH-3's mTSP has no route-length limit"):
        get_solver("lkh").solve(limited, 2, "max")
    with pytest.raises(InputError, match="lkh: balance"):
        get_solver("lkh").solve(Problem(p.instance, p.costs, balance=True), 2, "max")
    with pytest.raises(InputError, match=r"runs: must be an integer in \[1, "):
        get_solver("lkh", runs=0)
    # LKH's exit() on input it rejects ends the child, not the caller
    tour, why = run_lkh(np.zeros((2, 2), dtype=np.int64), [], {"RUNS": 1}, hard_limit=10.0)
    assert tour is None and why.startswith("LKH-3 stopped (exit code 1)")
    weights, fixed, _ = encode(Problem.from_instance(read_instance(SEED), "grid"), 1000.0)
    tour, why = run_lkh(weights, fixed, {"SALESMEN": 3, "RUNS": 100, "MAX_TRIALS": 10**6}, hard_limit=0.2)
    assert tour is None and why.startswith("killed after the hard limit of 0.2 s")


def test_without_lkhpy_the_solver_says_how_to_install_it(monkeypatch):
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name: None if name == "LKHpy" else find_spec(name)
    )
    p = tiny_problem(4, False, 1)
    with pytest.raises(InputError, match=r"lkh: LKHpy is not installed: pip install 'uavbench\[lkh\]'"):
        get_solver("lkh").solve(p, 2, "max")
