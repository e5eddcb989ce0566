from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT, SEED, run_cli
from tiny import enumerated, tiny_problem

from benchmark.library.readers import read_instance
from solvers.aco import colony, construction, kernels, local_search, solver
from solvers.aco import hooks as solver_hooks
from solvers.costs.sipp import no_legs
from solvers.errors import InputError
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate


@pytest.fixture(scope="module")
def seed_problem():
    return Problem.from_instance(read_instance(SEED), "grid")


def _nondominated(points):
    return all(
        not (a[0] <= b[0] and a[1] <= b[1])
        for i, a in enumerate(points)
        for j, b in enumerate(points)
        if i != j
    )


@pytest.mark.parametrize("name", ["aco", "aco-ls"])
def test_deterministic_valid_nondominated_monotone(seed_problem, name):
    p, solver = seed_problem, get_solver(name)
    a = solver.solve(p, 4, "max", Budget(iterations=200), seed=11)
    b = solver.solve(p, 4, "max", Budget(iterations=200), seed=11)
    assert a.archive == b.archive and a.history[-1][1:] == b.history[-1][1:]
    assert any(
        solver.solve(p, 4, "max", Budget(iterations=30), seed=s).archive != a.archive for s in range(3)
    )
    points = [p.objectives(r) for r in a.archive]
    assert _nondominated(points) and len(set(points)) == len(points)
    for routes in a.archive:
        assert validate(p, routes, 4).valid
    assert validate(p, a.routes, 4, a.f1, a.f2).valid
    f1 = [h[1] for h in a.history]
    f2 = [h[2] for h in a.history]
    assert len(a.history) == a.info["iterations"] == 200
    assert all(y <= x for x, y in zip(f1, f1[1:])) and all(y <= x for x, y in zip(f2, f2[1:]))
    assert a.f2 == pytest.approx(min(q[1] for q in points)) == pytest.approx(f2[-1])
    s = solver.solve(p, 4, "sum", Budget(iterations=200), seed=11)
    assert s.f1 == pytest.approx(min(p.objectives(r)[0] for r in s.archive))


@pytest.mark.parametrize(
    "n_tasks, n_uavs, closed, seed",
    [
        (6, 2, False, 1),
        (6, 3, True, 2),
        (5, 2, True, 3),
        pytest.param(7, 3, False, 4, marks=pytest.mark.slow),
    ],
)
def test_finds_the_enumerated_optima_on_tiny_instances(n_tasks, n_uavs, closed, seed):
    # The paper's colony reaches the f2 optimum; its f1 optimum often needs one UAV to take (nearly) all
    # tasks, which eq. 10 (q0 = 0.9 extends the least-loaded ant) all but rules out, so only aco-ls with
    # its local search aimed at f1 is held to the f1 optimum.
    p = tiny_problem(n_tasks, closed, seed)
    f1, f2, _ = enumerated(p, n_uavs)
    for name, objective, want in (("aco", "max", f2), ("aco-ls", "max", f2), ("aco-ls", "sum", f1)):
        r = get_solver(name).solve(p, n_uavs, objective, Budget(iterations=300), seed=0)
        assert (r.f1 if objective == "sum" else r.f2) == pytest.approx(want, abs=1e-9), (name, objective)


def _line_problem():
    """Depot at x = 0 (closed tours), tasks at x = 1, 2, 3."""
    from solvers.instance import Fleet, Instance

    xy = np.array([[0.0, 0], [1, 0], [2, 0], [3, 0]])
    inst = Instance(
        name="line", ids=(1, 2, 3, 4), xy=xy, start=0, end=0, fleet=Fleet((2,)), model="euclidean"
    )
    return Problem.from_instance(inst, cache=False)


def _construct(p, m, q0, q1, p0, tau_scale=1.0, bias=None, rho=0.5, cand=None):
    c = p.matrix
    tau1 = np.full(c.shape, tau_scale)
    tau2 = np.full(c.shape, tau_scale)
    if bias is not None:
        tau1[bias] = 100.0
    eta_b = (1.0 / np.maximum(c, 1e-9)) ** 2
    tasks = np.array(p.tasks, dtype=np.int64)
    rt = np.zeros((1, m, len(tasks)), dtype=np.int64)  # one group
    cnt = np.zeros((1, m), dtype=np.int64)
    length = np.zeros((1, m))
    prm = (q0, q1, 1.0, 1.0, p0, rho, 1.0, 1.0, np.inf)
    free, values, arr = np.empty(len(tasks), np.int64), np.empty(len(tasks)), np.empty(len(tasks))
    pos, can, near, where = (
        np.empty(m, np.int64),
        np.empty(m, np.bool_),
        np.empty(1, np.int64),
        np.empty(p.n, np.int64),
    )
    cand = np.zeros((p.n, 0), dtype=np.int64) if cand is None else cand
    construction._construct.py_func(
        c, tasks, 0, 0, m, eta_b, eta_b * tau1 * tau2, tau1, tau2, prm, rt, cnt, length, np.ones(1, np.bool_),
        free, values, pos, can, arr, near, where, cand, kernels._seed_state(0), *no_legs(), 1.0, 2.0
    )  # fmt: skip
    rt, cnt, length = rt[0], cnt[0], length[0]
    return [list(rt[a, : cnt[a]]) for a in range(m)], length, tau1


def test_eq10_q0_one_extends_the_least_cost_ant_and_eq12_p0_one_takes_the_argmax():
    p = _line_problem()
    routes, length, _ = _construct(p, 2, q0=1.0, q1=0.0, p0=1.0)
    # ant 0 (tie at 0) takes x=1; ant 1 (cost 0) takes x=2; ant 0 (cost 1 < 2) takes x=3
    assert routes == [[1, 3], [2]]
    assert length.tolist() == [6.0, 4.0]


def test_eq10_q1_one_extends_the_largest_cost_ant():
    routes, _, _ = _construct(_line_problem(), 2, q0=0.0, q1=1.0, p0=1.0)
    assert routes == [[1, 2, 3], []]


def test_eq12_pheromone_steers_the_argmax():
    routes, _, _ = _construct(_line_problem(), 2, q0=1.0, q1=0.0, p0=1.0, bias=(0, 3))
    assert routes[0][0] == 3  # tau1[depot, x=3] = 100 beats the nearer tasks


def test_candidate_lists_hold_each_nodes_nearest_tasks():
    """Row i of `candidate_lists`: the k tasks nearest to node i, nearest first, never i or a depot;
    against sorting every row by hand."""
    p = Problem.from_instance(read_instance(SEED), "grid")
    for k in (1, 4, 40):
        lists = solver.candidate_lists(p, k)
        assert lists.shape == (p.n, min(k, len(p.tasks) - 1))
        for i in range(p.n):
            others = sorted((p.matrix[i, j], j) for j in p.tasks if j != i)
            assert [p.matrix[i, j] for j in lists[i]] == [d for d, _ in others[: lists.shape[1]]]
            assert i not in lists[i] and p.start not in lists[i] and p.end not in lists[i]
    assert solver.candidate_lists(p, 0).shape == (p.n, 0)


def test_eq12_with_candidate_lists_chooses_among_free_candidates_first():
    """With candidate lists, eq. 12 looks only at the free candidates of the ant's node: pheromone on a
    link to a non-candidate does not steer it while a candidate is free (without lists it does)."""
    p = _line_problem()
    cand = np.array([[1], [2], [3], [2]], dtype=np.int64)  # each node's one candidate: 0->1, 1->2, 2->3
    routes, _, _ = _construct(p, 1, q0=1.0, q1=0.0, p0=1.0, bias=(0, 3), cand=cand)
    assert routes == [[1, 2, 3]]  # the candidates, in turn, despite tau1[0, 3] = 100
    routes, _, _ = _construct(p, 1, q0=1.0, q1=0.0, p0=1.0, bias=(0, 3))
    assert routes[0][0] == 3


@pytest.mark.parametrize("limit", [None, 1.05])
def test_colony_with_candidate_lists_keeps_every_task_once_and_the_limit(limit):
    """Lists forced on a small map (and a flight-time limit that makes the candidates run out): every
    route valid, every task once, the limit kept; the same seed gives the same routes."""
    p = Problem.from_instance(read_instance(ROOT / "instances/mils/kroa200_5.txt"))
    if limit is not None:
        fleet = replace(p.instance.fleet, max_flight_time=limit * p.round_trip * 3 / p.speed)
        p = Problem(replace(p.instance, fleet=fleet), p.costs)
    runs = [
        get_solver("aco", candidates=5).solve(p, 5, "max", Budget(iterations=40), seed=3) for _ in range(2)
    ]
    r = runs[0]
    assert r.status == "feasible" and runs[1].routes == r.routes
    assert validate(p, r.routes, 5, r.f1, r.f2).valid
    assert sorted(k for route in r.routes for k in route[1:-1]) == sorted(p.tasks)


def test_eq13_local_update_on_used_links_only():
    p = _line_problem()
    routes, _, tau1 = _construct(p, 2, q0=1.0, q1=0.0, p0=1.0, tau_scale=5.0, rho=0.5)
    used = {(0, 1), (1, 3), (3, 0), (0, 2), (2, 0)}
    for i in range(4):
        for j in range(4):
            want = 0.5 * 5.0 + 0.5 * 1.0 if (i, j) in used else 5.0
            assert tau1[i, j] == pytest.approx(want), (i, j)


@pytest.mark.parametrize("depot_links", [True, False])
def test_eq14_15_global_update_deposits_on_archive_links(depot_links):
    n, m, rho = 4, 2, 0.5
    tau1, tau2 = np.full((n, n), 0.1), np.full((n, n), 0.1)
    arch_f = np.array([[10.0, 6.0]])
    arch_rt = np.array([[[1, 3], [2, 0]]], dtype=np.int64)
    arch_cnt = np.array([[2, 1]], dtype=np.int64)
    eta_b = np.ones((n, n))
    w = eta_b * tau1 * tau2
    colony._global_update.py_func(
        eta_b,
        w,
        tau1,
        tau2,
        1.0,
        1.0,
        np.zeros((n, n)),
        np.zeros((n, n)),
        0,
        0,
        m,
        rho,
        1.0,
        depot_links,
        arch_f,
        arch_rt,
        arch_cnt,
        1,
        kernels._seed_state(0),
    )
    assert np.allclose(w, eta_b * tau1 * tau2)  # the weights of eq. 12 follow the pheromones
    inner, depot = {(1, 3)}, {(0, 1), (3, 0), (0, 2), (2, 0)}
    for i in range(n):
        for j in range(n):
            hit = (i, j) in inner or (depot_links and (i, j) in depot)
            assert tau1[i, j] == pytest.approx((1 - rho) * 0.1 + rho / 10.0 if hit else 0.1)
            assert tau2[i, j] == pytest.approx((1 - rho) * 0.1 + rho / (m * 6.0) if hit else 0.1)


def test_archive_rejects_duplicates_and_drops_dominated():
    f = np.empty((5, 2))
    rt = np.zeros((5, 1, 1), dtype=np.int64)
    cnt = np.zeros((5, 1), dtype=np.int64)
    one = np.zeros((1, 1), dtype=np.int64)
    c1 = np.zeros(1, dtype=np.int64)
    size = 0
    for f1, f2 in [(10, 5), (8, 7), (10, 5), (12, 6), (9, 4)]:
        size = local_search._archive_insert.py_func(f1, f2, one, c1, f, rt, cnt, size)
    assert sorted(map(tuple, f[:size].tolist())) == [(8.0, 7.0), (9.0, 4.0)]


def _split(p, rng, m=3):
    tasks = rng.permutation(p.tasks)
    parts = np.split(tasks, np.sort(rng.choice(len(tasks), m - 1, replace=False)))
    rt = np.zeros((m, len(tasks)), dtype=np.int64)
    cnt = np.array([len(x) for x in parts], dtype=np.int64)
    for a, x in enumerate(parts):
        rt[a, : len(x)] = x
    length = np.array([p.route_length([p.start, *x, p.end]) for x in parts])
    return rt, cnt, length


def _routes(p, rt, cnt):
    return [[p.start, *rt[a, : cnt[a]], p.end] for a in range(len(cnt))]


def _scratch(rt):
    return np.zeros_like(rt), np.zeros(len(rt), dtype=np.int64), np.zeros(len(rt))


@pytest.mark.parametrize("closed", [False, True])
def test_local_search_never_worsens_its_objective_and_keeps_its_epsilon(seed_problem, closed):
    p = seed_problem
    if closed:  # the same map with start = end: idle UAVs are free, so emptying routes pays
        from dataclasses import replace

        p = Problem.from_instance(replace(p.instance, end=p.instance.start), "grid")
    rng = np.random.default_rng(5)
    for max_mode in (False, True):
        for _ in range(8):
            rt, cnt, length = _split(p, rng)
            before = p.objectives(_routes(p, rt, cnt))
            cap = np.inf if max_mode else before[1]  # f1 descent under the f2 it started with
            f1cap = before[0] * 1.05 if max_mode else np.inf  # f2 descent that may cost 5 % of f1
            local_search._local_search(
                p.matrix, p.start, p.end, 3, rt, cnt, length, max_mode, cap, f1cap, *_scratch(rt)
            )
            after = p.objectives(_routes(p, rt, cnt))
            assert validate(p, _routes(p, rt, cnt), 3).valid  # every waypoint exactly once
            assert after[1 if max_mode else 0] <= before[1 if max_mode else 0] + 1e-9
            assert after[1] <= cap + 1e-9 and after[0] <= f1cap + 1e-9
            assert np.allclose(length, [p.route_length(r) for r in _routes(p, rt, cnt)])


def test_emptying_a_route_idles_a_uav_when_that_is_cheaper():
    p = _line_problem()  # closed tours from x = 0, tasks at 1, 2, 3: one UAV for all is optimal
    rt = np.array([[1, 0, 0], [2, 0, 0], [3, 0, 0]], dtype=np.int64)
    cnt = np.array([1, 1, 1], dtype=np.int64)
    length = np.array([2.0, 4.0, 6.0])
    local_search._local_search(p.matrix, 0, 0, 3, rt, cnt, length, False, np.inf, np.inf, *_scratch(rt))
    assert sorted(cnt.tolist()) == [0, 0, 3] and length.sum() == pytest.approx(6.0)


def test_kick_keeps_every_task_once(seed_problem):
    rng = np.random.default_rng(1)
    state = kernels._seed_state(3)
    for _ in range(20):
        rt, cnt, _ = _split(seed_problem, rng, m=4)
        local_search._kick(4, rt, cnt, state)
        assert validate(seed_problem, _routes(seed_problem, rt, cnt), 4).valid


def test_flight_time_limit_respected_by_construction(seed_problem):
    from dataclasses import replace

    inst = seed_problem.instance
    limited = Problem(
        replace(inst, fleet=replace(inst.fleet, max_flight_time=24.0 / 20.0)), seed_problem.costs
    )
    r = get_solver("aco").solve(limited, 4, "sum", Budget(iterations=100), seed=2)
    assert r.status == "feasible"
    for routes in r.archive:
        assert validate(limited, routes, 4).valid
    impossible = Problem(replace(inst, fleet=replace(inst.fleet, max_flight_time=0.1)), seed_problem.costs)
    assert get_solver("aco").solve(impossible, 4, "sum", Budget(iterations=10)).status == "infeasible"


def test_time_budget_stops_the_loop(seed_problem):
    """What stops the loop is the limit, on any load: the first iteration whose clock reaches it is the
    last one (every earlier timestamp below it, the iteration cap of 10^9 far away), and the run lasted at
    least that long. How soon after the limit it returns is load, left to `make perf`."""
    solver = get_solver("aco")
    solver.setup()  # this process's one-off compile or cache load, timed apart as the harness does
    r = solver.solve(seed_problem, 4, "max", Budget(time_limit=0.05), seed=0)
    t = [h[0] for h in r.history]
    assert r.status == "feasible" and len(t) == r.info["iterations"] < 10**9
    assert t == sorted(t) and all(x < 0.05 for x in t[:-1]) and t[-1] >= 0.05
    assert r.wall_time >= t[-1]


@pytest.mark.parametrize(
    "params, field",
    [
        ({"q0": 0.9, "q1": 0.2}, "q0"),
        ({"rho": 1.5}, "rho"),
        ({"n_groups": 0}, "n_groups"),
        ({"p0": -0.1}, "p0"),
    ],
)
def test_bad_parameters(params, field):
    with pytest.raises(InputError) as err:
        get_solver("aco", **params)
    assert err.value.field == field


def test_cli_parameter_error_is_one_line():
    r = run_cli("solve", SEED, "--solver", "aco", "--uavs", "2", "--param", "q1=0.5")
    assert r.returncode == 2 and r.stderr.startswith("aco: q0: q0 + q1 must not exceed 1")
    assert r.stderr.count("\n") == 1


def test_setup_is_paid_once_per_process_and_reported_apart():
    import subprocess
    import sys

    code = (
        "from benchmark.library.readers import read_instance; from solvers.problem import Problem;"
        "from solvers.registry import get_solver; from solvers.interface import Budget;"
        f"p = Problem.from_instance(read_instance({str(SEED)!r}), 'grid');"
        "r = [get_solver(n).solve(p, 4, 'max', Budget(iterations=50)) for n in ('aco', 'aco', 'aco-ls')];"
        "print([x.setup_time for x in r])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    first, second, other = eval(out)
    assert first > 0 and second == 0.0 and other > 0  # per solver class, once per process


def test_a_stuck_construction_is_finished_then_repaired_never_worse(seed_problem):
    """Under a limit the construction may get stuck: `_finish` places every remaining task (each once,
    lengths measured to the end depot), and the repair (min-max descent) never lengthens the longest
    route, so it never worsens the violation."""
    p, rng = seed_problem, np.random.default_rng(3)
    c, m = p.matrix, 3
    for _ in range(10):
        tasks = np.asarray(rng.permutation(p.tasks), dtype=np.int64)
        k = int(rng.integers(0, len(tasks)))  # the first k tasks placed by a stuck construction
        rt, cnt = np.zeros((m, len(tasks)), dtype=np.int64), np.zeros(m, dtype=np.int64)
        length, pos = np.zeros(m), np.full(m, p.start, dtype=np.int64)
        for j in tasks[:k]:
            a = int(rng.integers(0, m))
            rt[a, cnt[a]], length[a], pos[a] = j, length[a] + c[pos[a], j], j
            cnt[a] += 1
        free = np.r_[tasks[k:], np.zeros(k, dtype=np.int64)]
        construction._finish(c, p.end, m, free, len(tasks) - k, rt, cnt, length, pos)
        routes = _routes(p, rt, cnt)
        assert validate(p, routes, m).valid and np.allclose(length, [p.route_length(r) for r in routes])
        worst = length.max()
        local_search._local_search(c, p.start, p.end, m, rt, cnt, length, True, np.inf, np.inf, *_scratch(rt))
        assert validate(p, _routes(p, rt, cnt), m).valid and length.max() <= worst + 1e-9


def test_the_colony_finds_solutions_at_a_limit_equal_to_the_min_max_optimum():
    """The class of the reported failure: a limit at the exact min-max optimum, where constructions get
    stuck; measured before the repair: aco-ls feasible in 2 of 10 runs on this map, now 10 of 10. An
    iteration budget, the same on any load: every seed is feasible from 5 iterations on (measured)."""
    from dataclasses import replace

    from benchmark.library.generate import generated_problem

    base = generated_problem(15, 15, False)  # 13 tasks, open routes, grid model
    optimum = get_solver("dp").solve(base, 3, "max").f2
    fleet = replace(base.instance.fleet, max_flight_time=optimum * (1 + 1e-9) / base.speed)
    p = Problem(replace(base.instance, fleet=fleet), base.costs)
    for name in ("aco-ls", "aco"):
        for seed in range(10):
            r = get_solver(name).solve(p, 3, "sum", Budget(iterations=20), seed)
            assert r.status == "feasible" and validate(p, r.routes, 3).valid, (name, seed)


@pytest.mark.parametrize("name", ["aco", "aco-ls"])
def test_the_clock_and_a_listener_decide_nothing_but_when_the_loop_stops(seed_problem, name):
    """The clock is read in compiled code every iteration, progress reported at its period: with a time
    limit far away and a listener attached, the archive and every value of the history but its times
    equal those of the iteration budget alone; the times are per iteration, rising, within the run."""
    solver = get_solver(name)
    a = solver.solve(seed_problem, 4, "max", Budget(iterations=300), seed=5)
    heard = []
    solver_hooks.progress = lambda *sample: heard.append(sample)
    try:
        b = solver.solve(seed_problem, 4, "max", Budget(iterations=300, time_limit=3600.0), seed=5)
    finally:
        solver_hooks.progress = None
    assert a.archive == b.archive and [h[1:] for h in a.history] == [h[1:] for h in b.history]
    assert len(b.history) == b.info["iterations"] == 300
    t = [h[0] for h in b.history]
    assert 0 < t[0] and t == sorted(t) and t[-1] <= b.wall_time
    assert all(1 <= it <= 300 and (f1, f2) == b.history[it - 1][1:] for it, f1, f2 in heard)


def test_the_plain_kernel_of_make_perf_returns_valid_nondominated_routes(seed_problem):
    """`make perf`'s yardstick (benchmark.plain_moacs) solves the problem it is timed on: every archived
    solution is valid, visits every task once, its (f1, f2) are the validator's, none dominates another."""
    from benchmark.plain_moacs import plain_moacs
    from solvers.greedy import greedy_routes

    p, m, prm = seed_problem, 4, solver.PAPER
    f1_0, f2_0 = p.objectives(greedy_routes(p, m, np.random.default_rng(0)))
    args = [prm[k] for k in ("n_groups", "q0", "q1", "alpha1", "alpha2", "beta", "p0", "rho")]
    tasks = np.asarray(p.tasks, dtype=np.int64)
    f, rt = plain_moacs(p.matrix, p.start, p.end, tasks, m, args[0], 200, *args[1:], f1_0, f2_0, 3)
    assert len(f) >= 1 and _nondominated(f.tolist())
    for k in range(len(f)):
        routes = [[p.start, *[int(x) for x in rt[k, a] if x >= 0], p.end] for a in range(m)]
        rep = validate(p, routes, m)
        assert rep.valid and sorted(x for r in routes for x in r[1:-1]) == sorted(p.tasks)
        assert (rep.f1, rep.f2) == pytest.approx(tuple(f[k]), rel=1e-12)
