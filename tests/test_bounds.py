"""Certified min-max lower bounds: never above the exact optimum (open and closed tours, obstacle maps,
flight-time limits), certificates re-checked exactly and rejected when tampered with, and the pricing DP
equal to a brute-force enumeration of its relaxed routes."""

import dataclasses
import itertools
import json
from fractions import Fraction

import numpy as np
import pytest
from conftest import SEED, run_cli
from tiny import tiny_problem

from benchmark.library.generate import generated_problem
from benchmark.library.readers import read_instance
from solvers.bounds import check, lower_bound
from solvers.bounds.certificate import IntegerData, judge
from solvers.bounds.pricing import INF, min_reduced_cost
from solvers.instance import Fleet
from solvers.problem import Problem
from solvers.registry import get_solver

_OPTIMA = {}


def optimum_f2(problem, n_uavs):
    """dp's min-max optimum, solved once per mission in this process (a dozen tests share the 16-task
    maps)."""
    inst = problem.instance
    key = (problem.matrix.tobytes(), problem.start, problem.end, inst.fleet, problem.balance, n_uavs)
    if key not in _OPTIMA:
        r = get_solver("dp").solve(problem, n_uavs, "max")
        _OPTIMA[key] = r.f2 if r.status == "optimal" else None
    return _OPTIMA[key]


CASES = [(7, False, 1, 2), (7, True, 2, 3), (8, False, 3, 2), (6, True, 4, 1), (9, False, 5, 3)]


@pytest.mark.parametrize("n_tasks, closed, seed, n_uavs", CASES)
def test_the_bound_never_exceeds_the_exact_optimum_and_its_certificate_checks(n_tasks, closed, seed, n_uavs):
    p = tiny_problem(n_tasks, closed, seed)
    opt = optimum_f2(p, n_uavs)
    b = lower_bound(p, n_uavs, upper=opt, time_limit=30)
    assert p.round_trip <= b.value <= opt + 1e-9
    assert b.certificate is not None or p.round_trip >= opt * (1 - 1e-3)  # certified, or no room
    # strength, not only soundness: on these small cases the bound reaches T = opt (1 - 1e-9) and proves
    # the optimum (measured on all five; a bound stuck at the round trip, 0.59-0.9999 x opt, fails here)
    assert b.proves(opt) and b.value > p.round_trip
    if b.certificate is not None:
        assert check(p, b.certificate) and b.certificate.value == b.value
        # no certificate can claim the optimum itself: f2 > OPT is false
        claim = dataclasses.replace(
            b.certificate, bound=str(Fraction(opt).limit_denominator(10**9) + Fraction(1, 10**9))
        )
        assert not check(p, claim)


@pytest.mark.parametrize("n_tasks, closed, seed", [(8, False, 1), (9, True, 2)])
def test_the_fine_phase_searches_past_one_percent_above_the_coarse_failure(n_tasks, closed, seed):
    """A coarse resource (20 units per T) fails far below what exact lengths certify; the fine phase starts
    within 1 % above that failure and moves 1 % further each time it certifies its whole interval (before
    the fix it stopped at 148.5162 and 181.4851, 1 % above the coarse failures)."""
    p = tiny_problem(n_tasks, closed, seed)
    opt = optimum_f2(p, 2)
    r = lower_bound(p, 2, upper=opt, time_limit=30, resolution=20, refine=400)
    coarse = min(s["bound"] for s in r.steps if not s["exact"] and not s["certified"])
    assert r.value > coarse * 1.02 and r.value <= opt and check(p, r.certificate)
    assert r.proves(opt)  # both reach T = opt (1 - 1e-9); the first was refused while that T was rounded down


@pytest.mark.parametrize("n_waypoints, seed, closed", [(10, 1, False), (12, 2, True), (14, 3, False)])
def test_obstacle_maps_within_dp_reach(n_waypoints, seed, closed):
    p = generated_problem(n_waypoints, seed, closed)
    for n_uavs in (2, 3):
        opt = optimum_f2(p, n_uavs)
        b = lower_bound(p, n_uavs, upper=opt, time_limit=30)
        assert b.value <= opt + 1e-9
        assert b.certificate is None or check(p, b.certificate)
        # strength: it proves the optimum (measured on all six, gap 1e-9), so it is above the round trip
        # wherever the round trip leaves room (0.80-0.96 x opt on three of them; equal to opt on three)
        assert b.proves(opt), (n_waypoints, n_uavs, b.value, opt)
        assert b.value > p.round_trip or p.round_trip >= opt * (1 - 1e-9)


def test_a_flight_time_limit_caps_the_routes_and_the_bound_stays_below_the_constrained_optimum():
    p = tiny_problem(8, False, 7)
    free = optimum_f2(p, 3)
    limit = 1.02 * free  # a tight limit: the constrained min-max optimum is still `free`
    inst = dataclasses.replace(p.instance, fleet=Fleet((3,), speed=1.0, max_flight_time=limit))
    capped = Problem(inst, p.costs)
    opt = optimum_f2(capped, 3)
    b = lower_bound(capped, 3, upper=opt, time_limit=30)
    assert b.value <= opt + 1e-9 and (b.certificate is None or check(capped, b.certificate))
    assert b.proves(opt) and b.value > capped.round_trip  # round trip 0.85 x opt; proven (measured)
    if b.certificate:  # the same certificate on the free problem: its routes may be longer, so recheck
        assert check(capped, b.certificate)


def test_tampered_certificates_are_rejected():
    p = Problem.from_instance(read_instance(SEED), "grid")
    b = lower_bound(p, 2, upper=optimum_f2(p, 2), time_limit=30)
    cert = b.certificate
    assert cert is not None and check(p, cert)
    pi = list(cert.pi)
    k = int(np.argmax(pi))
    for bad in (
        dataclasses.replace(cert, pi=tuple(pi[:k] + [pi[k] * 3] + pi[k + 1 :])),  # one dual raised
        dataclasses.replace(cert, pi=tuple(pi[:k] + [-1] + pi[k + 1 :])),  # a negative dual
        dataclasses.replace(cert, pi=tuple(pi[:-1])),  # one dual short
        dataclasses.replace(cert, bound=str(Fraction(cert.bound) * Fraction(101, 100))),  # a higher claim
        dataclasses.replace(cert, n_uavs=3),  # another fleet
        # q-routes on a coarse resource (40 units per route), without the cuts
        dataclasses.replace(cert, ng=(), delta=str(Fraction(cert.bound) / 40), grain=1, cuts=()),
        dataclasses.replace(cert, grain=cert.grain * 10**6),  # a grain coarser than a step
    ):
        assert not check(p, bad)
    other = Problem.from_instance(read_instance(SEED), "visibility")
    assert not check(other, cert)  # computed on another matrix


def _walks(data: IntegerData, pi):
    """Brute force: every q-route (no i -> j -> i) within the resource limit, its reduced cost."""
    m, best = len(pi), data.idle
    stack = [((j,), int(data.rs[j]), int(data.cs[j] - pi[j])) for j in range(m) if data.rs[j] <= data.limit]
    while stack:
        route, used, value = stack.pop()
        j = route[-1]
        if used + data.re[j] <= data.limit:
            best = min(best, value + int(data.ce[j]))
        for k in range(m):
            if k == j or (len(route) > 1 and k == route[-2]):
                continue
            u = used + int(data.res[j, k])
            if u <= data.limit:
                stack.append(((*route, k), u, value + int(data.cost[j, k] - pi[k])))
    return best


@pytest.mark.parametrize("seed", range(6))
def test_pricing_equals_brute_force_over_q_routes_and_is_below_every_elementary_route(seed):
    rng = np.random.default_rng(seed)
    p = tiny_problem(5, bool(seed % 2), seed)
    t = np.asarray(p.tasks)
    shortest = p.matrix[np.ix_(t, t)][~np.eye(len(t), dtype=bool)].min()
    delta = Fraction(max(1, int(shortest)))  # every task-to-task edge takes a unit, walks stay few
    data = IntegerData.build(p, 1000, delta, Fraction(int(rng.integers(80, 200))))
    assert data.well_formed()
    pi = rng.integers(0, 60_000, len(p.tasks)).astype(np.int64)
    got, routes = min_reduced_cost(data.cost, data.res, data.cs, data.rs, data.ce, data.re, pi, data.limit,
                                   data.idle, 5)  # fmt: skip
    assert got == _walks(data, pi)
    for route, value in routes:  # the routes it returns cost what it says
        r = np.asarray(route)
        assert value == data.cs[r[0]] + data.cost[r[:-1], r[1:]].sum() + data.ce[r[-1]] - pi[r].sum()
    elementary = [
        data.cs[r[0]] + data.cost[list(r[:-1]), list(r[1:])].sum() + data.ce[r[-1]] - pi[list(r)].sum()
        for size in range(1, 6)
        for r in itertools.permutations(range(5), size)
        if data.rs[r[0]] + data.res[list(r[:-1]), list(r[1:])].sum() + data.re[r[-1]] <= data.limit
    ]
    assert got <= min([data.idle, *elementary]) < INF


def _ng_walks(data: IntegerData, pi, ng, exact, cuts=()):
    """Brute force: every ng-route without 2-cycles within the limit of its floored length (`exact`) or
    of its discretised resource (memory at k = (memory at j) & N_k + {k}), with the penalties of the
    limited-memory subset-row `cuts` ((tasks, memory, pay >= 0) each): a visit outside a cut's memory
    forgets its count, and every second visit of its tasks counted pays."""
    m, best = len(pi), data.idle
    key, ks, ke, limit = (
        (data.cost, data.cs, data.ce, data.length_limit)
        if exact
        else (data.res, data.rs, data.re, data.limit)
    )
    hood = [set(row) for row in ng.tolist()]

    def visit(counts, k):  # (counts after visiting k, the pay on the way)
        counts = [c if k in memory else 0 for c, (_, memory, _) in zip(counts, cuts)]
        paid = sum(pay for c, (tasks, _, pay) in zip(counts, cuts) if k in tasks and c == 1)
        return tuple((c + (k in tasks)) % 2 for c, (tasks, _, _) in zip(counts, cuts)), paid

    start = [(j, visit((0,) * len(cuts), j)[0]) for j in range(m)]
    stack = [(j, -1, {j}, int(ks[j]), int(data.cs[j] - pi[j]), c) for j, c in start if ks[j] <= limit]
    while stack:
        j, before, memory, used, value, counts = stack.pop()
        if used + ke[j] <= limit:
            best = min(best, value + int(data.ce[j]))
        for k in range(m):
            u = used + int(key[j, k])
            if k not in memory and k != before and u <= limit:
                after, paid = visit(counts, k)
                value2 = value + int(data.cost[j, k] - pi[k]) + paid
                stack.append((k, j, (memory & hood[k]) | {k}, u, value2, after))
    return best


def _ragged(rng, m):
    """Neighbourhoods of random sizes (as dynamic ng grows them): N_j = j and a random set of others."""
    from solvers.bounds.pricing import hood_array

    return hood_array([[j, *(int(k) for k in rng.permutation(m) if k != j and rng.random() < 0.4)]
                       for j in range(m)])  # fmt: skip


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("seed, size", [(0, 2), (1, 3), (2, 3), (3, 4), (4, 5), (5, 6), (6, 0), (7, 0)])
def test_ng_pricing_equals_brute_force_over_ng_routes(seed, size, exact):
    """size 0: neighbourhoods of random sizes."""
    from solvers.bounds.pricing import ng_min_reduced_cost, ng_neighbourhoods

    rng = np.random.default_rng(seed)
    p = tiny_problem(6, bool(seed % 2), seed)
    t = np.asarray(p.tasks)
    shortest = p.matrix[np.ix_(t, t)][~np.eye(len(t), dtype=bool)].min()
    data = IntegerData.build(p, 1000, Fraction(max(1, int(shortest))), Fraction(int(rng.integers(80, 200))))
    ng = ng_neighbourhoods(data.cost, size) if size else _ragged(rng, len(t))
    pi = rng.integers(0, 60_000, len(t)).astype(np.int64)
    args = (data.cost, data.res, data.cs, data.rs, data.ce, data.re, pi, data.limit, data.idle)
    width, per_unit = int(data.delta * data.unit), 1 / float(data.delta * data.unit) * (1 + 1e-9)
    got, routes = ng_min_reduced_cost(*args, ng, (data.length_limit, width, per_unit) if exact else None, 5)
    assert got == _ng_walks(data, pi, ng, exact)
    key, ks, ke, limit = (
        (data.cost, data.cs, data.ce, data.length_limit)
        if exact
        else (data.res, data.rs, data.re, data.limit)
    )
    if size != 1:  # every ng-route with N_j holding j's nearest task ... is no better than elementary
        elementary = min(
            [data.idle]
            + [
                int(
                    data.cs[r[0]]
                    + data.cost[list(r[:-1]), list(r[1:])].sum()
                    + data.ce[r[-1]]
                    - pi[list(r)].sum()
                )
                for n in range(1, 7)
                for r in itertools.permutations(range(6), n)
                if ks[r[0]] + key[list(r[:-1]), list(r[1:])].sum() + ke[r[-1]] <= limit
            ]
        )
        assert got <= elementary
    if size == 6:  # N_j = every task: ng-routes are the elementary routes
        assert got == elementary
    for route, value in routes:
        r = np.asarray(route)
        assert value == data.cs[r[0]] + data.cost[r[:-1], r[1:]].sum() + data.ce[r[-1]] - pi[r].sum()
    if not exact:  # ng-routes without 2-cycles are q-routes on the same resource: never cheaper
        assert min_reduced_cost(*args)[0] <= got


def _penalty(route, cuts) -> int:
    """What limited-memory subset-row cuts charge a route: a count per cut, forgotten at a visit outside
    its memory, paying at every second visit of its tasks."""
    total = 0
    for tasks, memory, pay in cuts:
        count = 0
        for k in route:
            count = count if k in memory else 0
            if k in tasks:
                total += pay * count
                count ^= 1
    return total


def _one_way_dearer(rng, n_tasks: int, seed: int, limits: tuple[int, int]):
    """A tiny mission's integer data at a random T in `limits`, its costs raised one way (so the reversed
    graph differs), and its task indices."""
    p = tiny_problem(n_tasks, bool(seed % 2), seed)
    t = np.asarray(p.tasks)
    shortest = p.matrix[np.ix_(t, t)][~np.eye(len(t), dtype=bool)].min()
    data = IntegerData.build(p, 1000, Fraction(max(1, int(shortest))), Fraction(int(rng.integers(*limits))))
    raised = data.cost + np.triu(rng.integers(0, 20_000, data.cost.shape), 1)
    return dataclasses.replace(data, cost=raised), t


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("seed", range(8))
def test_bidirectional_ng_pricing_equals_the_one_way_labelling_on_asymmetric_maps_with_cuts(seed, exact):
    """The join of labels from both ends finds the one-way minimum (and brute force's without cuts) on
    maps whose reversed graph differs (costs raised one way), ragged neighbourhoods, subset-row cuts, and
    a ceiling; every route it returns costs what it says, penalties included."""
    from solvers.bounds.pricing import CutTables, ng_min_reduced_cost

    rng = np.random.default_rng(100 + seed)
    m = 7
    data, t = _one_way_dearer(rng, m, seed, (80, 200))
    ng = _ragged(rng, len(t))
    pi = rng.integers(0, 60_000, len(t)).astype(np.int64)
    cuts = _limited_memory_cuts(rng, m, 6, 30_000)
    width, per_unit = int(data.delta * data.unit), 1 / float(data.delta * data.unit) * (1 + 1e-9)
    exact_args = (data.length_limit, width, per_unit) if exact else None
    for ceiling in (data.idle, 0):
        for priced in ((), cuts):
            tables = CutTables(m, [c[:2] for c in priced], [c[2] for c in priced]) if priced else None
            args = (data.cost, data.res, data.cs, data.rs, data.ce, data.re, pi, data.limit, ceiling, ng,
                    exact_args, 5, tables)  # fmt: skip
            both, routes = ng_min_reduced_cost(*args)
            assert both == ng_min_reduced_cost(*args, bidirectional=False)[0]
            assert both == min(_ng_walks(data, pi, ng, exact, priced), ceiling)
            for route, value in routes:
                r = np.asarray(route)
                cost = data.cs[r[0]] + data.cost[r[:-1], r[1:]].sum() + data.ce[r[-1]] - pi[r].sum()
                assert value == cost + _penalty(route, priced)


def _limited_memory_cuts(rng, m: int, most: int, pay: int) -> list:
    """Up to `most` random triples, each with a memory of its tasks and about half the others."""
    cuts = []
    for _ in range(int(rng.integers(1, most + 1))):
        tasks = tuple(int(x) for x in rng.permutation(m)[:3])
        memory = tuple(sorted(set(tasks) | {int(x) for x in range(m) if rng.random() < 0.5}))
        cuts.append((tasks, memory, int(rng.integers(1, pay))))
    return cuts


SLOW_CUT_MAPS = (4, *range(8, 30))  # 30 maps in test-slow, 7 here; map 4 and map 24 take ~10 s each


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize(
    "seed", [pytest.param(k, marks=pytest.mark.slow) if k in SLOW_CUT_MAPS else k for k in range(30)]
)
def test_ng_pricing_with_limited_memory_cuts_equals_brute_force(seed, exact):
    """With cuts, a label dominates another only by what the cuts at 1 in it and 0 in the other may still
    charge; the labelling's minimum must be brute force's over every ng-route with its penalties. Long
    routes, heavy cut duals: dominance that ignores the cuts' charge misses the minimum on 5 of these 60."""
    from solvers.bounds.pricing import CutTables, ng_min_reduced_cost

    rng = np.random.default_rng(100 + seed)
    m = 7
    data, t = _one_way_dearer(rng, m, seed, (150, 260))
    ng, pi = _ragged(rng, m), rng.integers(0, 60_000, m).astype(np.int64)
    cuts = _limited_memory_cuts(rng, m, 7, 60_000)
    tables = CutTables(m, [c[:2] for c in cuts], [c[2] for c in cuts])
    width, per_unit = int(data.delta * data.unit), 1 / float(data.delta * data.unit) * (1 + 1e-9)
    args = (data.cost, data.res, data.cs, data.rs, data.ce, data.re, pi, data.limit, data.idle, ng,
            (data.length_limit, width, per_unit) if exact else None, 5, tables)  # fmt: skip
    want = _ng_walks(data, pi, ng, exact, cuts)
    assert ng_min_reduced_cost(*args, bidirectional=False)[0] == want
    assert ng_min_reduced_cost(*args)[0] == want


def test_bound_cli_writes_and_checks_a_certificate(tmp_path):
    cert = tmp_path / "c.json"
    r = run_cli("bound", SEED, "--uavs", "2", "--certificate", cert, "--json", "--solver-time", "0.5")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["certified"] and out["bound"] <= 26.4853 + 1e-6 and out["certified_gap_pct"] >= 0
    # strength: within 0.02 % of the optimum 26.4853 whatever upper the 0.5 s solver gives (26.48528, the
    # optimum proven, from aco-ls's optimum; 26.4840 from greedy's 32.14, measured), far above the round trip
    assert out["bound"] >= 26.48 and out["round_trip"] == pytest.approx(20.2426, abs=5e-5)
    r = run_cli("bound", SEED, "--uavs", "2", "--check", cert)
    assert r.returncode == 0 and "valid" in r.stdout
    raw = json.loads(cert.read_text())
    raw["pi"][0] += 1000 * raw["unit"]  # 1 km more on one task: every route through it is cheap
    cert.write_text(json.dumps(raw))
    r = run_cli("bound", SEED, "--uavs", "2", "--check", cert)
    assert r.returncode == 1 and "INVALID" in r.stdout
    r = run_cli("bound", SEED, "--uavs", "2", "--upper", "20")  # below the round-trip bound 20.2426
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "below the round-trip bound" in r.stderr
    cert.write_text("{not json")
    r = run_cli("bound", SEED, "--uavs", "2", "--check", cert)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not a bound certificate" in r.stderr


def test_solve_with_bound_reports_the_certified_interval():
    r = run_cli(
        "solve", SEED, "--solver", "greedy", "--uavs", "2", "--objective", "max", "--bound", "20", "--json"
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["certified_bound"] <= 26.4853 + 1e-6 <= out["f2"] + 1e-6  # bound <= optimum <= found
    assert out["certified_bound"] >= 26.48  # 26.4840 from greedy's 32.14 (measured); round trip 20.24
    assert out["certified_gap"] == pytest.approx(
        (out["f2"] - out["certified_bound"]) / out["certified_bound"]
    )


def test_bounds_and_ilp_share_highs_in_one_process_whatever_their_thread_counts():
    """HiGHS's thread pool is global: the bounds' LPs and ILP solves with 1 or 2 threads, in any order."""
    from solvers.interface import Budget

    p = tiny_problem(5, False, 1)
    opt = optimum_f2(p, 2)
    for threads in (1, 2, 1):
        lower_bound(p, 2, upper=opt, time_limit=5)
        r = get_solver("ilp-highs", threads=threads).solve(p, 2, "max", Budget(time_limit=60))
        assert r.status == "optimal" and r.f2 == pytest.approx(opt)


def test_an_experiment_job_certifies_its_own_bound_and_the_report_uses_it(tmp_path):
    import sqlite3

    import pandas as pd

    exp = tmp_path / "boundcheck.toml"
    exp.write_text(
        f'name = "boundcheck"\n[[group]]\ninstances = ["{SEED}"]\nfleet = [2]\n'
        'objectives = ["max", "sum"]\nsolvers = [{ name = "greedy", repetitions = 2, bound = 10.0 }]\n'
    )
    r = run_cli("bench", exp, "--results", tmp_path / "results", "--no-progress")
    assert r.returncode == 0, r.stderr
    with sqlite3.connect(tmp_path / "results" / "boundcheck.sqlite") as db:
        rows = pd.read_sql_query("SELECT objective, f2, certified_bound FROM results", db)
    mx, sm = rows[rows.objective == "max"], rows[rows.objective == "sum"]
    assert len(mx) == 2 and (mx.certified_bound <= 26.4853 + 1e-6).all()
    assert (mx.certified_bound >= 26.48).all()  # within 0.02 % of the optimum (26.4840 from greedy's 32.14)
    assert (
        mx.certified_bound <= mx.f2 + 1e-9
    ).all() and sm.certified_bound.isna().all()  # f2 bounds, max only
    r = run_cli("report", "boundcheck", "--results", tmp_path / "results", "--out", tmp_path / "site")
    assert r.returncode == 0, r.stderr
    summary = pd.read_csv(tmp_path / "site" / "tables" / "summary.csv")
    row = summary[(summary.solver == "greedy") & (summary.objective == "max")].iloc[0]
    worst = ((mx.f2 - mx.certified_bound) / mx.certified_bound * 100).max()
    assert row["worst certified gap %"] == pytest.approx(worst, abs=1e-3)  # no exact run here: its own bound


@pytest.mark.parametrize("scale", [1e-5, 1.0, 1e4])
def test_the_bisection_works_at_any_scale_of_the_map(scale):
    """T is rounded to 12 significant digits, not to 1e-6 m: on a map a hundred thousand times smaller
    (T ~ 2 mm) the bisection still halves its interval each step and stops when nothing is left to test,
    instead of certifying the same rounded T until its time runs out; the bound keeps its relative gap."""
    base = tiny_problem(6, True, 0)
    inst = dataclasses.replace(
        base.instance, xy=base.instance.xy * scale, bounds=(0, 0, 100 * scale, 100 * scale)
    )
    p = Problem.from_instance(inst, cache=False)
    optimum = get_solver("dp").solve(p, 2, "max").f2
    r = lower_bound(p, 2, upper=optimum, time_limit=20, tolerance=1e-9)
    assert r.certificate is not None and r.value < optimum
    # steps, not seconds (those are load): 30 at 1e-5, 9 at 1 and 1e4 (measured); the bug certified the
    # same rounded T until the time limit, hundreds of steps
    assert len(r.steps) <= 40, len(r.steps)
    assert (optimum - r.value) / optimum < 1e-6  # 1.1e-7 at 1e-5, 1e-9 at 1 and 1e4 (measured)


@pytest.mark.parametrize(
    "n_tasks, closed, seed, n_uavs", [(6, False, 0, 2), (8, True, 1, 2), (10, False, 2, 3)]
)
def test_a_bound_at_the_optimum_proves_it(n_tasks, closed, seed, n_uavs):
    """Exact lengths and 11-digit costs: the certificate at T = optimum (1 - 1e-9) checks, so the
    optimum is proven; the same bound never proves a value 1e-6 below it (no certificate reaches it)."""
    p = tiny_problem(n_tasks, closed, seed)
    optimum = optimum_f2(p, n_uavs)
    r = lower_bound(p, n_uavs, upper=optimum, time_limit=30)
    assert r.proves(optimum) and check(p, r.certificate) and r.value < optimum
    assert not r.proves(optimum * (1 + 1e-6))


def test_subset_row_cuts_close_a_gap_that_the_relaxation_leaves(monkeypatch):
    """16 tasks, N_v = 3: without cuts the bound stops 2.1e-3 below dp's optimum (measured); with them
    it proves the optimum, and its certificate carries the cuts that the checker re-derives."""
    import solvers.bounds.master as master

    p = tiny_problem(16, False, 100)
    optimum = optimum_f2(p, 3)
    with_cuts = lower_bound(p, 3, upper=optimum, time_limit=60)
    assert with_cuts.proves(optimum) and with_cuts.certificate.cuts and check(p, with_cuts.certificate)
    monkeypatch.setattr(master, "MAX_CUTS", 0)
    without = lower_bound(p, 3, upper=optimum, time_limit=60)
    assert not without.proves(optimum) and (optimum - without.value) / optimum > 1e-3


def test_forged_cuts_are_refused_or_rejected():
    """A cut with a positive dual, on two tasks, or whose memory lacks its tasks is refused by the
    reader; duals and cuts of any size on a claim above the optimum never prove it."""
    from solvers.bounds import checker

    p = tiny_problem(8, False, 5)
    optimum = optimum_f2(p, 2)
    r = lower_bound(p, 2, upper=optimum, time_limit=30)
    fields = r.certificate.fields()
    for cut in ({"tasks": [0, 1, 2], "memory": [0, 1, 2], "dual": 5},
                {"tasks": [0, 1], "memory": [0, 1], "dual": -5},
                {"tasks": [0, 1, 2], "memory": [0, 1], "dual": -5},
                {"tasks": [0, 1, 1], "memory": [0, 1], "dual": -5}):  # fmt: skip
        with pytest.raises(checker.InputError):
            checker.parse({**fields, "cuts": [cut]}, "forged")
    rng = np.random.default_rng(SEED_FORGERY)
    above = Fraction(optimum) * (1 + Fraction(1, 10**7))
    for _ in range(40):
        cuts = []
        for _ in range(rng.integers(1, 12)):
            tasks = [int(t) for t in rng.choice(8, 3, replace=False)]
            memory = sorted(set(tasks) | {int(t) for t in rng.choice(8, rng.integers(0, 8))})
            cuts.append({"tasks": tasks, "memory": memory, "dual": -int(rng.integers(0, 10**12))})
        pi = [int(x * rng.uniform(0.5, 3)) for x in fields["pi"]]
        forged = {**fields, "bound": str(above), "pi": pi, "cuts": cuts}
        assert not checker.verify(p, checker.parse(forged, "forged")).proved


SEED_FORGERY = 31


def test_the_proof_bound_is_one_that_proves_the_upper_value_at_every_scale():
    """T = upper (1 - 1e-9) rounded up to 12 digits: at least that, below upper, and `proves` holds at it
    (rounded to nearest, eil76 N_v = 3's best known 195.72224898519588 gave a T that `proves` refused)."""
    from fractions import Fraction

    from solvers.bounds.master import BoundResult, proof_bound

    rng = np.random.default_rng(7)
    uppers = [195.72224898519588, 1.0, 10.0, 999.9999999999, *(10 ** rng.uniform(-3, 9, 2000))]
    for upper in uppers:
        t = proof_bound(upper)
        assert Fraction(upper) * (1 - Fraction(1, 10**9)) <= t < Fraction(upper), upper
        assert len(str(t.numerator).rstrip("0")) <= 12, (upper, t)
        assert BoundResult(float(t), object(), 0.0, upper).proves(upper), upper
    nearest = Fraction(f"{195.72224898519588 * (1 - 1e-9):.12g}")
    assert not BoundResult(float(nearest), object(), 0.0, 195.72224898519588).proves(195.72224898519588)


def test_the_bound_command_proves_an_optimum_only_from_routes_it_measured(tmp_path):
    """With `--solver dp` the routes are the optimum and the certificate reaches it: proven. The same f2
    given as `--upper` is a number, not routes: never called proven."""
    r = run_cli("bound", SEED, "--uavs", "2", "--solver", "dp", "--json", "--time-limit", "60")
    out = json.loads(r.stdout)
    assert r.returncode == 0 and out["proven_optimal"], out
    r = run_cli("bound", SEED, "--uavs", "2", "--upper", str(out["upper"]), "--json", "--time-limit", "60")
    assert not json.loads(r.stdout)["proven_optimal"]


def _column_generation_on_16_tasks(seed: int, ratio: float, center=None, **options):
    """(master, pool, outcome) of column generation at T = `ratio` times dp's optimum on a 16-task map,
    N_v = 3, exact lengths, from a pool of the single-task routes (`center`, `options`: column
    generation's)."""
    import time

    import solvers.bounds.master as master
    from solvers.bounds.pricing import ng_neighbourhoods

    p = tiny_problem(16, False, seed)
    bound = master._fraction(optimum_f2(p, 3) * ratio)
    pool, unit = master._Pool(p), master._unit(p)
    data = master.integer_data(p, bound, unit, 16000)
    lp = master._Master(data, unit, 3, master.BIG_M * float(bound))
    lp.add_pool(pool, exact=True)
    ng = ng_neighbourhoods(data.cost, master.NG_SIZE)
    deadline = time.perf_counter() + 60
    return lp, pool, master.column_generation(lp, pool, 3, bound, deadline, ng, center, exact=True, **options)


@pytest.mark.parametrize("ratio", [1 - 1e-6, 1 + 1e-3])
def test_column_generation_never_stalls_with_a_violated_cut_left(ratio):
    """Whatever T, a master that column generation gives up on ("cannot" or "converged") has no violated
    subset-row triple left (unless it holds MAX_CUTS), even when its pool held no cut and no column but the
    single-task routes when it began: separation is tried after pricing rounds too, not only before the
    first. Just below the optimum that is what certifies T (16 tasks, N_v = 3: the relaxation alone stops
    2.1e-3 below it)."""

    import solvers.bounds.master as master
    from solvers.bounds.cuts import separate

    lp, _, out = _column_generation_on_16_tasks(100, ratio)
    assert out.outcome != "timeout"
    if ratio < 1:
        assert out.outcome == "certified" and out.cuts and lp.cuts
    else:
        assert out.outcome in ("cannot", "converged")
        assert len(lp.cuts) == master.MAX_CUTS or not separate(lp.order, lp.values()[1], lp.m, 1)


@pytest.mark.parametrize("seed, room", [(100, 2), (101, 2), (101, 4)])
def test_a_full_master_drops_its_idle_cuts_for_violated_ones(seed, room, monkeypatch):
    """With room for a few cuts, a master that needs more drops those without a dual (each drop keeps the
    LP's value; dropping the binding ones instead lowers it here), so over the run it separates more cuts
    than it holds, never holds more than its room, and gives up only with no violated triple left or
    every cut it holds binding. (Before, the first cuts stayed for good: eil51 m = 5's steps ended in
    0.3 s on a master full of the pool's oldest cuts.)"""

    import solvers.bounds.master as master
    from solvers.bounds.cuts import separate

    monkeypatch.setattr(master, "MAX_CUTS", room)
    drop, values = master._Master.drop_idle_cuts, []

    def measured(lp):
        lp.h.run()
        before = lp.h.getInfo().objective_function_value
        drop(lp)
        lp.h.run()
        values.append((before, lp.h.getInfo().objective_function_value))

    monkeypatch.setattr(master._Master, "drop_idle_cuts", measured)
    lp, pool, out = _column_generation_on_16_tasks(seed, 1 + 1e-3)
    assert out.outcome in ("cannot", "converged") and len(lp.cuts) <= room < len(pool.cuts)
    assert values and all(after == pytest.approx(before, rel=1e-9) for before, after in values)
    sigma = lp.duals()[2]
    assert not separate(lp.order, lp.values()[1], lp.m, 1) or (sigma < -1e-9).all()


@pytest.mark.parametrize(
    "room, per_round, ratio", [(3, 1, 1.02), (3, 16, 1.02), (5, 1, 1.02), (5, 16, 1 + 1e-3)]
)
def test_the_stability_center_keeps_each_cut_dual_on_its_cut_when_cuts_are_dropped(
    room, per_round, ratio, monkeypatch
):
    """A full master deletes its idle cut rows and then adds new ones, so a cut's row moves. Wentges'
    center must follow the cuts, not the rows: with weight 1 the smoothed pricing is at the center itself,
    so every (cut, dual) it prices was priced before, by the round that set the center (a cut new since
    has dual 0 there). Before, the center was a vector by row: after a drop a new cut took a dropped
    cut's dual, and where more rows went than came it raised a broadcast error (eil76 m = 3's and rat99
    m = 7's proof trees crashed at the root)."""
    import math

    import solvers.bounds.certificate as certificate
    import solvers.bounds.master as master

    monkeypatch.setattr(master, "MAX_CUTS", room)
    monkeypatch.setattr(master, "CUTS_PER_ROUND", per_round)
    calls, seen, drops = [], set(), []
    duals, lagrangian, drop = (
        master._Master.duals,
        certificate.IntegerData.lagrangian,
        master._Master.drop_idle_cuts,
    )

    def new_duals(lp):
        calls.append("duals")
        return duals(lp)

    def priced(data, pi, n_uavs, n_routes=0, ng=None, exact=False, cuts=(), ceiling=None):
        calls.append({(tuple(c[0]), tuple(c[1])): c[2] for c in cuts})
        return lagrangian(data, pi, n_uavs, n_routes, ng, exact, cuts, ceiling)

    def dropped(lp):
        before = len(lp.cuts)
        drop(lp)
        drops.append(before - len(lp.cuts))

    monkeypatch.setattr(master._Master, "duals", new_duals)
    monkeypatch.setattr(certificate.IntegerData, "lagrangian", priced)
    monkeypatch.setattr(master._Master, "drop_idle_cuts", dropped)
    # map 102 (of 100-105, the one where the center by row went wrong); to convergence, with no target
    _, _, out = _column_generation_on_16_tasks(102, ratio, np.zeros(16), stop_below=False, target=math.inf,
                                               weight=1.0)  # fmt: skip
    assert out.outcome == "converged" and any(drops)
    smoothed = [c for before, c in zip(calls, calls[1:]) if before == "duals" and c != "duals"]
    assert smoothed
    for call in calls:
        if call == "duals":
            continue
        if any(call is s for s in smoothed):
            assert all((cut, s) in seen for cut, s in call.items()), (
                "a smoothed cut dual that no round priced"
            )
        seen.update(call.items())


@pytest.mark.parametrize("seed", [100, 102, 103])
def test_column_generation_calls_converged_only_what_exact_pricing_confirms(seed, monkeypatch):
    """When the ng labels run out of room, a round prices q-routes without the cuts' penalties; finding no
    column there proves nothing while a cut has a dual, so column generation says "stalled", not
    "converged" (`least_f1` then takes no integer LP for a node's optimum). Forced here with a store of 40
    labels; every "converged" is checked by an exact pricing with the full store at its duals (before
    the fix, each of these three ended "converged" with 30 columns pricing out)."""
    import time

    import solvers.bounds.master as master
    import solvers.bounds.pricing as pricing
    from solvers.bounds.pricing import ng_neighbourhoods

    p = tiny_problem(16, False, seed)
    bound = master._fraction(optimum_f2(p, 3) * 1.02)
    pool, unit = master._Pool(p), master._unit(p)
    data = master.integer_data(p, bound, unit, 16000)
    lp = master._Master(data, unit, 3, master.BIG_M * float(bound))
    lp.add_pool(pool, exact=True)
    ng = ng_neighbourhoods(data.cost, master.NG_SIZE)
    monkeypatch.setattr(pricing, "CAPACITY", 40)
    out = master.column_generation(
        lp, pool, 3, bound, time.perf_counter() + 60, ng, stop_below=False, exact=True
    )
    monkeypatch.undo()
    pi, mu, sigma, _ = lp.duals()
    pi_int = np.floor(pi * unit).astype(np.int64)
    priced = [(*c, int(s)) for c, s in zip(lp.cuts, np.minimum(np.ceil(sigma * unit), 0)) if s < 0]
    _, routes = data.lagrangian(pi_int, 3, 30, ng, True, priced)
    out_priced = [r for r, _ in routes if lp.reduced_cost(r, lp.alphas(r), pi, mu, sigma) < -1e-6]
    assert out.outcome in ("converged", "stalled")
    assert out.outcome == "stalled" or not out_priced, (out.outcome, len(out_priced))
    assert priced, "no cut has a dual: the case tests nothing"


def test_heuristic_pricing_on_near_arcs_adds_columns_but_the_lp_converges_to_the_same_value(monkeypatch):
    """Pricing on each task's k nearest arcs (`_near`: those arcs either way, and every depot arc) finds
    columns cheaply between exact pricings but decides nothing: with it, column generation converges to
    the LP value it reaches without it, and only an exact pricing that finds no column ends it."""
    import time

    import solvers.bounds.master as master
    from solvers.bounds.pricing import ng_neighbourhoods

    p = tiny_problem(16, False, 101)
    bound = master._fraction(optimum_f2(p, 3) * 1.02)
    unit = master._unit(p)
    data = master.integer_data(p, bound, unit, 16000)
    near = master._near(data, 4)
    m, cost = len(data.cs), data.cost.astype(float) + np.diag(np.full(len(data.cs), np.inf))
    for i, j in itertools.permutations(range(m), 2):
        kept = (near.cost[i, j], near.res[i, j]) == (data.cost[i, j], data.res[i, j])
        assert kept == (cost[i, j] <= np.sort(cost[i])[3] or cost[j, i] <= np.sort(cost[j])[3])
    assert (near.cs == data.cs).all() and (near.ce == data.ce).all()
    calls = []
    honest = IntegerData.lagrangian

    def counted(self, *args, **kwargs):
        out = honest(self, *args, **kwargs)
        calls.append(self is not data and bool(out[1]))  # a heuristic pricing that found routes
        return out

    monkeypatch.setattr(IntegerData, "lagrangian", counted)
    values = []
    for sparse in (0, 4):
        lp = master._Master(data, unit, 3, master.BIG_M * float(bound))
        lp.add_pool(master._Pool(p), exact=True)
        ng = ng_neighbourhoods(data.cost, master.NG_SIZE)
        out = master.column_generation(lp, master._Pool(p), 3, bound, time.perf_counter() + 60, ng,
                                       stop_below=False, exact=True, cuts=False, sparse=sparse)  # fmt: skip
        assert out.outcome == "converged"
        values.append(lp.duals()[3])
    assert any(calls)
    assert values[1] == pytest.approx(values[0], rel=1e-7)


def test_neighbourhoods_grow_where_cycles_are_and_those_cycles_stop_being_ng_routes():
    """Dynamic ng (Roberti & Mingozzi 2014): after `grow`, a route that cycles k -> ... -> k is no longer
    an ng-route (by `ng_routes`, and by the brute force's memory rule); routes without cycles stay; a
    neighbourhood never passes its cap."""
    from solvers.bounds.cuts import flat
    from solvers.bounds.pricing import grow, hood_array, ng_routes

    rng = np.random.default_rng(3)
    m = 9
    hoods = [[j] for j in range(m)]
    cyclic = [(0, 1, 2, 0, 3), (4, 5, 6, 7, 4, 8, 5)]
    plain = [(0, 1, 2, 3), (8, 7, 6)]
    assert ng_routes(*flat(cyclic + plain), hood_array(hoods)).all()  # q-routes without 2-cycles
    assert grow(hoods, cyclic, 12) and not grow(hoods, plain, 12)
    assert list(ng_routes(*flat(cyclic + plain), hood_array(hoods))) == [False, False, True, True]
    assert not ng_routes(*flat([(0, 1, 0)]), hood_array(hoods))[0]  # a 2-cycle never is
    for _ in range(20):  # random walks: the test agrees with the memory rule walked by hand
        walk = tuple(int(x) for x in rng.integers(0, m, 7))
        memory, ok = {walk[0]}, True
        for q in range(1, len(walk)):
            k = walk[q]
            if k in memory or (q >= 2 and walk[q - 2] == k):
                ok = False
                break
            memory = (memory & set(hoods[k])) | {k}
        assert ng_routes(*flat([walk]), hood_array(hoods))[0] == ok, walk
    capped = [[j] for j in range(m)]
    grow(capped, [tuple(range(m)) + (0,)], 3)
    assert max(map(len, capped)) <= 3 and max(map(len, capped)) == 2


def test_certificates_too_large_for_the_checker_are_counted_apart_from_rejected_ones(monkeypatch):
    """A certificate the checker cannot take (more labels than it may create) is not used, and is counted
    as unchecked, not as rejected (which would mean a bug in the fast pricing)."""
    from solvers.bounds import checker, fast_checker

    p = tiny_problem(8, False, 5)
    optimum = optimum_f2(p, 2)
    for module in (checker, fast_checker):  # a first step from any one-task label is past it, in both
        monkeypatch.setattr(module, "MAX_LABELS", 0)
    r = lower_bound(p, 2, upper=optimum, time_limit=20)
    assert r.unchecked > 0 and r.rejected == 0
    highest = max(s["bound"] for s in r.steps if s["certified"])
    assert r.value < highest  # the highest certificate found was not used
    if r.certificate is not None:  # a low T's duals can prune every one-task label: no label created
        assert judge(p, r.certificate, 0)[0] == "accepted" and r.value == float(Fraction(r.certificate.bound))
    else:
        assert r.value == p.round_trip


@pytest.mark.parametrize("seed", range(6))
def test_the_bidirectional_join_keeps_every_join_that_a_double_loop_over_the_labels_finds(seed):
    """`ng_join` visits only the backward labels short and cheap enough (a tree over them); a plain double
    loop over every pair of labels, with the join's rules written out on task sets, must find the same
    least value and the same best values."""
    from solvers.bounds.pricing import CAPACITY, CutTables, ng_join, ng_label

    rng = np.random.default_rng(300 + seed)
    data, t = _one_way_dearer(rng, 8, seed, (150, 260))
    cost, ng, m = data.cost, _ragged(rng, len(t)), len(t)
    pi = rng.integers(0, 60_000, m).astype(np.int64)
    cuts = [(tuple(int(x) for x in rng.permutation(m)[:3]), tuple(int(x) for x in rng.permutation(m)[:6]),
             int(rng.integers(1, 30_000))) for _ in range(int(rng.integers(0, 5)))]  # fmt: skip
    tables = CutTables(m, [c[:2] for c in cuts], [c[2] for c in cuts]).args()
    pay, limit, half, cap, n = tables[3], data.limit, (data.limit + 1) // 2, data.idle, 7
    T = np.ascontiguousarray
    ends = (data.res, data.rs, data.re, limit, 1, 0.0)
    forward = ng_label(cost, data.res, data.cs, data.rs, data.ce, data.re, pi, limit, ng, n, CAPACITY, cap,
                       *ends, *tables, half)  # fmt: skip
    reverse = (T(cost.T), T(data.res.T), data.ce, data.re, data.cs, data.rs)
    backward = ng_label(*reverse, pi, limit, ng, n, CAPACITY, cap, T(data.res.T), data.re, data.rs, limit, 1,
                        0.0, *tables, limit - half)  # fmt: skip
    best, _, _, values = ng_join(data.res, cost, ng, pay, limit, cap, cap, n, forward[4:], backward[4:])

    def labels(out):
        node, parent, value, length, mask, counters, alive, count = out[4:]
        for a in range(count):
            if alive[a]:
                memory = {int(ng[node[a], b]) for b in range(ng.shape[1]) if (int(mask[a]) >> b) & 1}
                before = int(node[parent[a]]) if parent[a] >= 0 else -1
                bits = {c for c in range(len(pay)) if (int(counters[a][c // 64]) >> (c % 64)) & 1}
                yield int(node[a]), before, int(value[a]), int(length[a]), memory, bits

    hood = [{int(k) for k in row if k >= 0} for row in ng]
    joins = []
    for i, before, va, la, memory, bits in labels(forward):
        for j, after, vb, lb, back, back_bits in labels(backward):
            if j == i or j == before or j in memory or after == i:
                continue
            if la + data.res[i, j] + lb > limit or ((memory & hood[j]) | {j}) & back != {j}:
                continue
            joins.append(va + cost[i, j] + vb + sum(int(pay[c]) for c in bits & back_bits))
    assert joins, "the case must have joins to compare"
    assert min(best, cap) == min([cap, *joins])
    assert [int(v) for v in values if v < INF] == sorted(v for v in joins if v < cap)[:n]


@pytest.mark.parametrize("n_cuts", [0, 5])
@pytest.mark.parametrize("seed", range(4))
def test_the_dominance_table_answers_as_the_rule_over_the_labels_themselves(seed, n_cuts):
    """`_dominated` (then `_dominated_by_cuts`), looking over a table of the two least values of distinct
    codes per exact memory, must say what the rule says over the labels themselves: some label of no
    greater value, memory a subset and code FREE or the same, or two of distinct codes. With cuts, a
    label's value for the rule counts what the cuts at 1 in it and 0 in the label tested may charge: the
    table keeps two labels a memory, so it may miss a dominator the rule sees, but must never claim one
    the rule does not, and must see every one whose value with all its counters' charge dominates."""
    from solvers.bounds.pricing import FREE, _dominated, _dominated_by_cuts, _insert

    rng = np.random.default_rng(400 + seed)
    size, n_codes = 6, 4
    full = 1 << size
    pay = rng.integers(1, 30, n_cuts).astype(np.int64)

    def draw():  # a memory (bit 0: the task itself), a value, a code (FREE or a predecessor), counters
        memory = int(rng.integers(0, full // 2)) * 2 + 1
        bits = [c for c in range(n_cuts) if rng.random() < 0.4]
        counters = np.asarray([sum(1 << c for c in bits)] if n_cuts else [], dtype=np.uint64)
        return memory, int(rng.integers(0, 50)), int(rng.integers(-1, n_codes)), set(bits), counters

    def charge(bits):
        return sum(int(pay[c]) for c in bits)

    assert FREE == -1
    labels = [draw() for _ in range(40)]
    best = np.full((1, full, 2), INF, dtype=np.int64)
    code = np.full((1, full, 2), -2, dtype=np.int32)
    who = np.full((1, full, 2), -1, dtype=np.int64)
    value = np.asarray([lab[1] for lab in labels], dtype=np.int64)
    counters = np.asarray([lab[4] for lab in labels], dtype=np.uint64).reshape(len(labels), -1)
    for a, (mask, v, cd, bits, _) in enumerate(labels):
        _insert(best, code, who, 0, mask, v + charge(bits), cd, a)

    def rule(under, cd):
        return any(c in (FREE, cd) for c in under) or len(set(under)) >= 2

    for _ in range(400):
        mask, v, cd, mine, own = draw()
        got = _dominated(best, code, 0, mask, v, cd) or (
            n_cuts > 0 and _dominated_by_cuts(best, code, who, value, counters, pay, 0, mask, v, cd, own)
        )
        precise = [c for m, w, c, bits, _ in labels if m & mask == m and w + charge(bits - mine) <= v]
        whole = [c for m, w, c, bits, _ in labels if m & mask == m and w + charge(bits) <= v]
        if n_cuts == 0:
            assert got == rule(precise, cd)
        else:
            assert rule(whole, cd) <= got <= rule(precise, cd)
