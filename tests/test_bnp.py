"""Branch-and-price (`bnp`): the proven min-max optimum equals the exact DP's (open and closed tours,
obstacle maps, flight-time limits, an infeasible limit), from a poor start, and its input errors."""

import json
from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest
from conftest import SEED, run_cli
from tiny import tiny_problem

from benchmark.library.generate import generated_problem
from solvers.bounds.branch import _arcs, _forbidden, _keep, prove
from solvers.bounds.master import _Master, _unit, integer_data
from solvers.errors import InputError
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate

CASES = [(7, False, 1, 2), (8, True, 2, 3), (9, False, 3, 2), (6, True, 4, 1), (10, False, 5, 3),
         (11, True, 6, 3), (12, False, 7, 4), (13, True, 8, 2)]  # fmt: skip


def check_proven(problem, n_uavs, result, optimum):
    assert result.status == "optimal"
    assert validate(problem, result.routes, n_uavs).valid
    assert result.f2 == pytest.approx(optimum, rel=1e-6)  # the gap: no solution below f2 (1 - 1e-6)
    assert result.bound <= optimum + 1e-9
    # and it is the proof: f2 (1 - 1e-6) exactly, or the optimum where the round trip meets it (measured)
    assert result.bound >= optimum * (1 - 1.01e-6)


@pytest.mark.parametrize("n_tasks, closed, seed, n_uavs", CASES)
def test_the_proven_optimum_equals_the_exact_dp(n_tasks, closed, seed, n_uavs):
    p = tiny_problem(n_tasks, closed, seed)
    optimum = get_solver("dp").solve(p, n_uavs, "max").f2
    check_proven(p, n_uavs, get_solver("bnp").solve(p, n_uavs, "max", Budget(time_limit=60)), optimum)


@pytest.mark.parametrize(
    "n_waypoints, seed, closed", [(12, 1, False), pytest.param(14, 2, True, marks=pytest.mark.slow)]
)
def test_obstacle_maps_from_a_greedy_start(n_waypoints, seed, closed):
    p = generated_problem(n_waypoints, seed, closed)
    for n_uavs in (2, 3):
        optimum = get_solver("dp").solve(p, n_uavs, "max").f2
        # 180 s: it stops once proven (14-2-True: ~35 s alone since the pricing fix; 60 s ran out under load)
        r = get_solver("bnp", warm_start="greedy").solve(p, n_uavs, "max", Budget(time_limit=180))
        check_proven(p, n_uavs, r, optimum)


def test_strong_branching_judges_each_child_without_the_arcs_its_branch_removes():
    """`_strong` scores a branch on i -> j by the node's columns less those that fly an arc the child
    removes: they must be the search's own children's (the arc itself; `_keep`'s), on random routes (ng-routes
    may revisit a task) and arcs (m: the start as a tail, the end as a head)."""
    rng, m = np.random.default_rng(17), 5
    for _ in range(500):
        route = tuple(int(t) for t in rng.integers(0, m, rng.integers(1, 7)))
        i, j = (int(x) for x in rng.integers(0, m + 1, 2))
        tail, head = _arcs(route, m)
        without, with_ = _forbidden(tail, head, i, j, m)
        drop = np.zeros((m + 1, m + 1), dtype=bool)
        keep = _keep(drop, i, j, m)
        drop[i, j] = True
        assert without.tolist() == drop[tail, head].tolist()
        assert with_.tolist() == keep[tail, head].tolist()
    # and the arcs it reads off the master's columns are theirs, in the master's order
    p = tiny_problem(m, False, 3)
    data = integer_data(p, Fraction(2 * p.route_length([p.start, *p.tasks, p.end])), _unit(p), 500)
    master = _Master(data, _unit(p), 2, 1e6, partition=True)
    routes = [tuple(int(t) for t in rng.permutation(m)[: rng.integers(1, m + 1)]) for _ in range(20)]
    for route in dict.fromkeys(routes):
        master.add(route, master.alphas(route))
    column, tail, head = master.arcs()
    for k, route in enumerate(master.order):
        tails, heads = _arcs(route, m)
        assert tail[column == k].tolist() == tails.tolist() and head[column == k].tolist() == heads.tolist()


def test_the_search_improves_a_poor_start_to_the_optimum():
    p = tiny_problem(12, False, 11)
    optimum = get_solver("dp").solve(p, 3, "max").f2
    one_uav = [[p.start, *p.tasks, p.end], [p.start, p.end], [p.start, p.end]]
    proof = prove(p, 3, one_uav, time_limit=60)
    assert proof.status == "optimal" and proof.f2 == pytest.approx(optimum, rel=1e-6)


@pytest.mark.parametrize("factor", [1.0, 1.05, 0.97])
def test_flight_time_limits_cap_the_routes_or_prove_infeasibility(factor):
    p = tiny_problem(10, True, 9)
    free = get_solver("dp").solve(p, 3, "max").f2
    fleet = replace(p.instance.fleet, max_flight_time=free * factor / p.speed)
    q = Problem(replace(p.instance, fleet=fleet), p.costs)
    exact = get_solver("dp").solve(q, 3, "max")
    proof = prove(q, 3, None, time_limit=60)  # no start: the search itself looks for a solution
    if exact.status == "infeasible":
        assert factor < 1 and proof.status == "infeasible" and proof.routes is None
    else:
        assert proof.status == "optimal" and proof.f2 == pytest.approx(exact.f2, rel=1e-6)
        assert max(map(q.route_length, proof.routes)) <= q.max_route_length * (1 + 1e-9)


def test_bnp_refuses_what_it_does_not_prove():
    p = tiny_problem(6, False, 1)
    with pytest.raises(InputError, match="objective"):
        get_solver("bnp").solve(p, 2, "sum")
    with pytest.raises(InputError, match="balance"):
        get_solver("bnp").solve(replace(p, balance=True), 2, "max")
    for bad in ({"gap": 0.0}, {"resolution": 3}, {"warm_start": "lkh"}):
        with pytest.raises(InputError):
            get_solver("bnp", **bad)


def test_solve_cli_reports_the_proof():
    out = run_cli("solve", SEED, "--solver", "bnp", "--uavs", "4", "--objective", "max", "--json")
    assert out.returncode == 0, out.stderr
    row = json.loads(out.stdout)
    assert row["status"] == "optimal" and row["bound"] <= row["f2"]
