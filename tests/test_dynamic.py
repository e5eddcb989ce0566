"""Dynamic obstacles and energy (#23): SIPP against a brute-force search in (node, time), dp against
enumeration with exact leg functions, FIFO, the validator's own flight, the energy model's numbers."""

import heapq
import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import ROOT
from tiny import enumerated

from benchmark.library.generate import generated_problem
from benchmark.library.readers import read_instance
from benchmark.library.references import SEED_MAP
from solvers.energy import Airframe
from solvers.errors import InputError
from solvers.instance import Fleet, Instance, Schedule
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import dynamic_hit, validate


def test_energy_model_numbers_of_zeng_xu_zhang():
    a = Airframe()
    assert a.blade_power == pytest.approx(79.86, abs=0.005)
    assert a.induced_power == pytest.approx(88.63, abs=0.005)
    assert a.induced_velocity == pytest.approx(4.03, abs=0.005)
    assert a.power(0.0) == pytest.approx(168.48, abs=0.005)
    assert a.power(20.0) == pytest.approx(178.3, abs=0.05)
    assert a.energy(100.0, 10.0, 20.0) == pytest.approx(a.power(20) * 5 + a.power(0) * 10)
    speeds = np.linspace(0, 30, 61)  # the U shape of their Fig. 2: a minimum between hover and 30 m/s
    p = [a.power(v) for v in speeds]
    assert 5 < speeds[int(np.argmin(p))] < 15 and p[-1] > p[0] > min(p)


def _grid_instance(rng, schedules, n=5, speed=1.0, battery=None, tasks=3, closed=False):
    """An n x n node grid (1 m), waypoints on nodes clear of every obstacle at all times."""
    from solvers.costs.moving import swept

    region = shapely.union_all([swept(d).buffer(1e-6) for d in schedules]) if schedules else None
    free = [
        (x, y)
        for x in range(n)
        for y in range(n)
        if region is None or not region.contains(shapely.Point(x, y))
    ]
    free = [p for p in free if region is None or shapely.distance(shapely.Point(p), region) > 1e-3]
    if len(free) < tasks + 2:
        return None
    pick = rng.choice(len(free), tasks + (1 if closed else 2), replace=False)
    xy = np.array([free[k] for k in pick], dtype=float)
    return Instance(
        name="dyn", ids=tuple(range(1, len(xy) + 1)), xy=xy, start=0, end=0 if closed else len(xy) - 1,
        fleet=Fleet((2,), speed=speed, battery=battery), model="grid", bounds=(0, 0, n - 1, n - 1),
        dynamic=tuple(schedules),
    )  # fmt: skip


def _random_schedules(rng, n, k):
    out = []
    for _ in range(k):
        x, y, r = rng.uniform(0.5, n - 1.5), rng.uniform(0.5, n - 1.5), rng.uniform(0.2, 0.8)
        g = shapely.box(x - r, y - r, x + r, y + r)
        on = int(rng.integers(0, 4))
        active = ((on, on + int(rng.integers(1, 6))),) if rng.random() < 0.8 else ()
        track = ()
        if rng.random() < 0.5:
            t = np.sort(rng.choice(8, 3, replace=False)).astype(float)
            track = tuple((float(ti), float(rng.integers(-2, 3)), float(rng.integers(-2, 3))) for ti in t)
        out.append(Schedule(g, active, track))
    return out


def _brute_force(problem, a, b, t0):
    """Earliest arrival by Dijkstra over (node, time): from a state, fly any free move now or hover until
    the next moment anything changes (a conflict of some node or move ends, or one ends d before a move
    of duration d would land). Collisions are tested with the validator's swept shapes, not SIPP's
    intervals, each when its state is popped and not yet reached (most moves lead to a state reached
    before: their sweeps are never needed)."""
    legs, inst = problem.timed, problem.instance
    grid, v = legs.grid, problem.speed
    ends = set(legs.node_iv[:, 0][np.isfinite(legs.node_iv[:, 0])]) | set(legs.mv_iv[: legs.mv_ptr[-1], 1])
    moments = sorted({e - d for e in ends for d in (0.0, 1 / v, math.sqrt(2) / v)} | {t0})
    s, goal = int(legs.nodes[a]), int(legs.nodes[b])
    xy = lambda u: grid.node_xy(np.array([u]))[0]  # noqa: E731
    clear = lambda p, q, ta, tb: dynamic_hit(inst, np.array([[*p, ta], [*q, tb]])) is None  # noqa: E731
    heap, seen = [(t0, s, -1, t0)], set()  # (arrival, node, from node, departure); -1: the start itself
    while heap:
        t, u, p, tp = heapq.heappop(heap)
        if (u, round(t, 9)) in seen or (p >= 0 and not clear(xy(p), xy(u), tp, t)):
            continue
        seen.add((u, round(t, 9)))
        if u == goal:
            return t
        ui, uj = divmod(u, grid.ny)
        for di, dj in itertools.product((-1, 0, 1), repeat=2):
            vi, vj = ui + di, uj + dj
            if (di, dj) == (0, 0) or not (0 <= vi < grid.nx and 0 <= vj < grid.ny):
                continue
            w = vi * grid.ny + vj
            heapq.heappush(heap, (t + math.hypot(di, dj) / v, w, u, t))
        later = [m for m in moments if m > t + 1e-12]
        if later:
            heapq.heappush(heap, (later[0], u, u, t))
    return math.inf


@pytest.mark.parametrize(
    "seed", [*range(25), *(pytest.param(s, marks=pytest.mark.slow) for s in range(25, 200))]
)
def test_sipp_equals_brute_force_in_node_time(seed):  # 25 random maps in `make test`, 200 in `make test-slow`
    rng = np.random.default_rng(seed)
    inst = _grid_instance(rng, _random_schedules(rng, 5, int(rng.integers(1, 4))))
    if inst is None:
        pytest.skip("no room for waypoints")
    problem = Problem.from_instance(inst, cache=False)
    a, b = 0, inst.n - 1
    t0 = float(rng.integers(0, 6))
    got = problem.timed.arrive(a, b, t0)
    assert got == pytest.approx(_brute_force(problem, a, b, t0), abs=1e-9)
    path = problem.timed.path(a, b, t0)  # and the path found is flyable: the validator's own test
    assert dynamic_hit(inst, path) is None and path[-1, 2] == pytest.approx(got)


def test_waiting_for_an_obstacle_to_pass_beats_earliest_arrival_per_node():
    """A corridor node is covered for [1, 3]: arriving there at 1 is too late to stay; the UAV must wait
    outside. SIPP finds the wait; an obstacle that blocks the only way makes the arrival its end + flight."""
    wall = Schedule(shapely.box(1.6, -0.5, 2.4, 0.5), ((1.0, 3.0),))
    xy = np.array([[0.0, 0.0], [4.0, 0.0]])
    inst = Instance(name="corridor", ids=(1, 2), xy=xy, start=0, end=1, fleet=Fleet((1,), speed=1.0),
                    model="grid", bounds=(0, 0, 4, 0), dynamic=(wall,))  # fmt: skip
    p = Problem.from_instance(inst, cache=False)
    assert p.timed.arrive(0, 1, 0.0) == pytest.approx(3.0 + 3.0)  # wait at x = 1 until t = 3
    assert p.timed.arrive(0, 1, 3.5) == pytest.approx(7.5)
    path = p.timed.path(0, 1, 0.0)
    assert dynamic_hit(inst, path) is None
    assert p.timed.leg(0, 1, 0.0)[2] == pytest.approx(2.0)  # two seconds of hover


@pytest.mark.parametrize("seed", range(4))
def test_compiled_leg_memo_equals_a_fresh_search(seed):
    """`leg_time` answers a departure between two kept SIPP answers with equal arrivals from its memo
    (FIFO): over dense departure times in random order, on random schedules, every answer equals a fresh
    search, and the memo saves searches."""
    from solvers.costs.sipp import MEMO_N, leg_time

    rng = np.random.default_rng(300 + seed)
    inst = None
    while inst is None:
        inst = _grid_instance(rng, _random_schedules(rng, 7, 4), n=7, tasks=3)
    p = Problem.from_instance(inst, cache=False)
    legs, scratch = p.timed.compiled
    fl, ix, n, _, offsets = legs[0]
    empty = ix.copy()
    empty[offsets[MEMO_N] : offsets[MEMO_N] + n * n] = 0  # the reachability check's answers forgotten
    no_memo = ((fl.copy(), empty, n, 0, offsets), *legs[1:])  # and room for no answer
    own = tuple(x.copy() for x in scratch)
    queries = [(a, b, t) for a in range(p.n) for b in range(p.n) if a != b for t in np.arange(0, 12, 0.05)]
    for k in rng.permutation(len(queries)):
        a, b, t = queries[k]
        fresh = p.timed._timed(a, b, float(t))[1][0]
        assert leg_time(a, b, float(t), legs, scratch) == fresh
        assert leg_time(a, b, float(t), no_memo, own) == fresh
    assert 0 < scratch[8][0] < own[8][0]  # searches run


def test_a_static_mission_passes_legs_of_the_dynamic_type_so_each_kernel_compiles_once():
    """`no_legs()` has the numba type of a dynamic mission's compiled legs, and the kernels that take
    legs hold one signature after a static and a dynamic solve (two would mean two compiles)."""
    import numba

    from solvers import dp
    from solvers.aco import colony
    from solvers.costs.sipp import has_legs, no_legs

    rng = np.random.default_rng(5)
    inst = None
    while inst is None:
        inst = _grid_instance(rng, _random_schedules(rng, 7, 4), n=7, tasks=3)
    dynamic = Problem.from_instance(inst, cache=False)
    assert numba.typeof(no_legs()) == numba.typeof(dynamic.timed.compiled)
    assert not has_legs(no_legs()[0]) and has_legs(dynamic.timed.compiled[0])
    static = Problem.from_instance(replace(inst, dynamic=()), cache=False)
    for p in (static, dynamic):
        for name in ("dp", "aco"):
            get_solver(name).solve(p, 2, "max", Budget(iterations=3))
    assert len(colony._colony.signatures) == len(dp._held_karp.signatures) == 1


@pytest.mark.parametrize("seed", range(4))
def test_known_leg_tables_are_conservative_at_the_ends_of_blocked_departures(seed):
    """`known_leg` answers a clear free path from its duration alone when the departure lies outside
    every widened blocked interval, and goes to the memo only well inside a narrowed one. Try to fool it
    where it could err: departures a few ulps either side of every exact end (lo - end[q], hi - end[q-1])
    of every leg. Each answer it gives equals the exact conflict test's (`free_flight`), and a departure
    the exact test finds blocked is never answered as clear."""
    from solvers.costs.sipp import free_flight, known_leg

    rng = np.random.default_rng(500 + seed)
    inst = None
    while inst is None:
        inst = _grid_instance(rng, _random_schedules(rng, 7, 4), n=7, tasks=4)
    p = Problem.from_instance(inst, cache=False)
    legs, _ = p.timed.compiled  # a fresh memo: nothing is answered from it
    timed, tried = p.timed, 0
    for a in range(p.n):
        for b in range(p.n):
            if a == b or timed.nodes[a] == timed.nodes[b]:
                continue
            cm, end = timed.free_moves(a, b)
            ends = []
            for q in range(len(cm)):
                for k in range(timed.mv_ptr[cm[q]], timed.mv_ptr[cm[q] + 1]):
                    lo, hi = timed.mv_iv[k]
                    ends += [lo - end[q], hi - (end[q - 1] if q else 0.0)]
            lead = timed.connector[a] / timed.speed
            for x in ends:
                if not np.isfinite(x):
                    continue
                for t1 in x + np.array([-3, -2, -1, 0, 1, 2, 3]) * np.spacing(max(abs(x), 1.0)):
                    t = t1 - lead
                    exact = free_flight(cm, end, 0, len(cm), t + lead, timed.mv_ptr, timed.mv_iv)
                    got = known_leg(a, b, float(t), legs[0])
                    if got >= 0:  # the memo is empty: an answer is a clear free path's
                        assert exact < np.inf and got == exact + timed.connector[b] / timed.speed
                    tried += 1
    assert tried > 50


@pytest.mark.parametrize("name", ["aco", "aco-ls"])
def test_the_colony_flies_its_routes_as_the_problem_does(name):
    """On a dynamic mission the colony scores its routes by the compiled legs (`known_leg`, `leg_time`):
    its own best f1 and f2 (the history's last row) equal those of its archive flown in Python (aco-ls's
    final descents in time can only improve on them), and the archive is valid. A second solve (the legs'
    memo kept) gives the same archive."""
    p = Problem.from_instance(read_instance(ROOT / "instances/dynamic/gates-n10-s1.toml"))
    runs = [get_solver(name).solve(p, 3, "max", Budget(iterations=60), seed=2) for _ in range(2)]
    r = runs[0]
    values = [p.objectives(routes) for routes in r.archive]
    for routes, (f1, f2) in zip(r.archive, values):
        assert validate(p, routes, 3, f1, f2).valid
    for k, best in ((0, r.history[-1][1]), (1, r.history[-1][2])):
        flown = min(v[k] for v in values)
        if name == "aco":
            assert flown == pytest.approx(best, rel=1e-12)
        assert flown <= best * (1 + 1e-12)
    assert runs[1].archive == r.archive


def test_the_first_dynamic_solve_pays_its_compile_in_setup_time_not_wall_time():
    """numba compiles a time-dependent solver's code in time apart from its static code: the first
    dynamic solve of a process reports that one-off cost as setup_time (the harness keeps it out of the
    run's time), later ones report none; a static-only process never pays it."""
    from solvers.greedy import GreedySolver

    p = Problem.from_instance(read_instance(ROOT / "instances/dynamic/gates-n10-s1.toml"))
    solver = get_solver("greedy")
    saved = GreedySolver.__dict__.get("_set_up", ())
    try:
        GreedySolver._set_up = ("static",)  # as in a process that solved static missions only
        first = solver.solve(p, 2, "max")
        assert GreedySolver._set_up == ("static", "dynamic") and first.setup_time > 0
        assert solver.solve(p, 2, "max").setup_time == 0.0
        GreedySolver._set_up = ()
        solver.solve(Problem.from_instance(read_instance(SEED_MAP)), 2, "max")
        assert GreedySolver._set_up == ("static",)
    finally:
        GreedySolver._set_up = saved


def test_validator_catches_a_path_through_a_moving_obstacle():
    box = Schedule(shapely.box(0, 0, 1, 1), ((0.0, 10.0),), ((0.0, 0.0, 0.0), (10.0, 10.0, 0.0)))
    inst = Instance(name="m", ids=(1, 2), xy=np.array([[5.0, 5.0], [6.0, 6.0]]), start=0, end=1,
                    fleet=Fleet((1,)), model="grid", bounds=(0, 0, 10, 10), dynamic=(box,))  # fmt: skip
    through = np.array([[3.5, -1.0, 3.0], [3.5, 2.0, 3.1]])  # the box covers x in [3, 4] at t = 3
    assert dynamic_hit(inst, through) == 0
    assert dynamic_hit(inst, through + [0, 0, 2.0]) is None  # it has gone by t = 5
    assert dynamic_hit(inst, np.array([[3.5, 0.5, 0.0], [3.5, 0.5, 2.4]])) is None  # hover before it comes


@pytest.mark.parametrize("seed, closed", [(1, False), (2, True), (3, False), (4, True), (5, False)])
def test_dp_equals_enumeration_with_exact_leg_functions(seed, closed):
    rng = np.random.default_rng(100 + seed)
    inst = None
    while inst is None:
        inst = _grid_instance(rng, _random_schedules(rng, 6, 3), n=6, tasks=4, closed=closed)
    p = Problem.from_instance(inst, cache=False)
    best_sum, best_max, front = enumerated(p, 2)
    dp = get_solver("dp")
    for objective, want in (("sum", best_sum), ("max", best_max)):
        r = dp.solve(p, 2, objective)
        assert r.status == "optimal" and validate(p, r.routes, 2, r.f1, r.f2).valid
        assert (r.f1 if objective == "sum" else r.f2) == pytest.approx(want, abs=1e-9)
    points, complete = dp.pareto(p, 2)
    assert complete and np.allclose([(a, b) for a, b, _ in points], front, atol=1e-9)


def test_dp_with_a_battery_on_a_dynamic_mission_equals_enumeration():
    rng = np.random.default_rng(7)
    inst = None
    while inst is None:
        inst = _grid_instance(rng, _random_schedules(rng, 6, 3), n=6, tasks=4)
    p0 = Problem.from_instance(inst, cache=False)
    flights = [p0.fly(r) for r in _all_routes(p0)]
    battery = float(np.median([f.energy for f in flights])) / 3600  # binding: half the routes break it
    p = Problem.from_instance(replace(inst, fleet=replace(inst.fleet, battery=battery)), cache=False)
    fits = [sol for sol in _solutions(p, 2) if all(p.violation(r) is None for r in sol)]
    want = min(p.objectives(sol)[0] for sol in fits)
    r = get_solver("dp").solve(p, 2, "sum")
    assert r.status == "optimal" and r.f1 == pytest.approx(want, abs=1e-9)
    assert validate(p, r.routes, 2, r.f1, r.f2).valid


def _all_routes(p):
    for k in range(len(p.tasks) + 1):
        for perm in itertools.permutations(p.tasks, k):
            yield [p.start, *perm, p.end]


def _solutions(p, n_uavs):
    from tiny import all_solutions

    return all_solutions(p, n_uavs)


@pytest.mark.parametrize("seed", range(4))
def test_generated_dynamic_missions_are_fifo_and_every_solver_flies_them(seed):
    p = generated_problem(8, seed, seed % 2 == 1, dynamic=3)
    assert p.dynamic and len(p.instance.dynamic) >= 1
    rng = np.random.default_rng(seed)
    events = sorted({t for d in p.instance.dynamic for t in d.events()})
    for a, b in rng.choice(p.n, (15, 2)):  # FIFO: leaving later never arrives earlier
        if a == b:
            continue
        times = np.sort(np.r_[rng.uniform(0, events[-1] + 2, 8), events])
        arrivals = [p.timed.arrive(int(a), int(b), float(t)) for t in times]
        assert np.all(np.diff(arrivals) >= -1e-9)
        assert all(x >= t + p.matrix[a, b] / p.speed - 1e-9 for x, t in zip(arrivals, times))
    exact = get_solver("dp").solve(p, 2, "sum")
    assert exact.status == "optimal"
    # f1 gaps to dp's optimum in time, at most (measured over the four seeds, with margin): the static
    # solvers fly their static plans in time (ortools 0, ilp-highs up to 1.7 %), aco-ls 3.7 %, aco 35 %,
    # greedy (a baseline) 51 %
    worst = {"aco": 0.5, "aco-ls": 0.1, "greedy": 0.75, "ortools": 0.05, "ilp-highs": 0.05}
    for name in ("aco", "aco-ls", "greedy", "ortools", "ilp-highs"):
        r = get_solver(name).solve(p, 2, "sum", Budget(time_limit=0.5, iterations=30), seed=seed)
        rep = validate(p, r.routes, 2, r.f1, r.f2)
        assert r.status == "feasible" and rep.valid, (name, rep.violations)
        assert exact.f1 - 1e-9 <= rep.f1 <= exact.f1 * (1 + worst[name]), (name, rep.f1, exact.f1)
        if name in ("ortools", "ilp-highs"):
            assert set(r.info["static_variants"]) <= {"absent", "present"} and r.info["static_variant"]


def test_static_battery_is_a_distance_limit():
    p = generated_problem(7, 3, False)
    a = Airframe()
    f1 = get_solver("dp").solve(p, 2, "max").f2
    battery = a.power(p.speed) * (1.05 * f1 / p.speed) / 3600  # room for 5 % above the min-max optimum
    with_battery = Problem(replace(p.instance, fleet=replace(p.instance.fleet, battery=battery)), p.costs)
    assert with_battery.max_route_length == pytest.approx(1.05 * f1)
    as_time = Problem(
        replace(p.instance, fleet=replace(p.instance.fleet, max_flight_time=1.05 * f1 / p.speed)), p.costs
    )
    for objective in ("sum", "max"):
        r1 = get_solver("dp").solve(with_battery, 2, objective)
        r2 = get_solver("dp").solve(as_time, 2, objective)
        assert (r1.f1, r1.f2) == pytest.approx((r2.f1, r2.f2))
        assert validate(with_battery, r1.routes, 2).valid


def _three_waypoints(obstacles: str) -> str:
    """A 12 x 10 m grid mission of three waypoints with these obstacles (TOML inline tables)."""
    return f"""name = "three"
waypoints = [{{ id = 1, x = 1, y = 1 }}, {{ id = 2, x = 9, y = 9 }}, {{ id = 3, x = 9, y = 1 }}]
obstacles = [{obstacles}]
[map]
model = "grid"
bounds = [0, 0, 12, 10]
[depots]
start = 1
end = 2
[fleet]
sizes = [2]
"""


@pytest.mark.parametrize(
    "text, field, reason",
    [
        ("active = [[5, 2]]", "obstacles[0].active", "t_on < t_off"),
        ("active = [[0, 2], [1, 3]]", "obstacles[0].active", "overlap"),
        ("track = [[0, 0, 0], [0, 1, 1]]", "obstacles[0].track[1]", "increase strictly"),
        ("active = []", "obstacles[0].active", "empty"),
        ("active = [5, 2]", "obstacles[0].active", "t_on < t_off"),
        ("active = [1, 2, 3]", "obstacles[0].active[0]", "at most 2"),
        ("active = [[1, 2], 3]", "obstacles[0].active[1]", "valid list"),
        ("track = [[0, 0, 0], [5, -9, -4]]", "waypoints[id=1]", "dynamic obstacles[0]"),
    ],
)
def test_bad_dynamic_obstacles_are_named(tmp_path, text, field, reason):
    from solvers.errors import InputError

    f = tmp_path / "bad.toml"
    f.write_text(_three_waypoints(f"{{ points = [[9, 4], [11, 4], [11, 6], [9, 6]], {text} }}"))
    with pytest.raises(InputError) as e:
        read_instance(f)
    assert e.value.field == field and reason in str(e.value)


@pytest.mark.parametrize("seed", range(6))
def test_gates_are_the_only_ways_and_no_static_plan_beats_dp(seed, tmp_path):
    """`generate --gates`: every waypoint is reachable, a door shut for good cuts waypoints off, and no
    static plan flown in time beats the exact optimum."""
    from benchmark.library.generate import generate
    from solvers.errors import InputError

    path = tmp_path / "gates.toml"
    path.write_text(generate(8, 2, seed, "uniform", 40.0, 30.0, seed % 2 == 1, (2,), 0, 2))
    p = Problem.from_instance(read_instance(path), cache=False)
    doors = [d for d in p.instance.dynamic if len(d.active) == 2]
    assert len(doors) == 2 and np.isfinite(p.matrix).all()
    shut = replace(p.instance, obstacles=(*p.instance.obstacles, *(d.geometry for d in doors)), dynamic=())
    with pytest.raises(InputError, match="unreachable"):
        Problem.from_instance(shut, cache=False).matrix  # noqa: B018
    best = get_solver("dp").solve(p, 2, "max")
    static = get_solver("ortools").solve(p, 2, "max", Budget(time_limit=0.5))
    assert validate(p, best.routes, 2).valid and validate(p, static.routes, 2).valid
    assert best.status == "optimal" and static.f2 >= best.f2 - 1e-9


def test_one_window_may_be_written_flat(tmp_path):
    """`active = [t_on, t_off]` (the issue's spelling) is the window list [[t_on, t_off]], on any obstacle."""
    body = "{ points = [[4, 4], [6, 4], [6, 6], [4, 6]], active = %s }, "
    body += "{ from = [2, 7], to = [5, 7], active = %s }"
    flat, nested = tmp_path / "flat.toml", tmp_path / "nested.toml"
    flat.write_text(_three_waypoints(body % ("[2, 7.5]", "[0, 3]")))
    nested.write_text(_three_waypoints(body % ("[[2, 7.5]]", "[[0, 3]]")))
    a, b = read_instance(flat), read_instance(nested)
    assert a.dynamic == b.dynamic and [d.active for d in a.dynamic] == [((2.0, 7.5),), ((0.0, 3.0),)]


def test_dynamic_obstacles_need_the_grid_model(tmp_path):
    from solvers.errors import InputError

    f = tmp_path / "vis.toml"
    f.write_text("""name = "v"
waypoints = [{ id = 1, x = 1, y = 1 }, { id = 2, x = 9, y = 9 }]
obstacles = [{ points = [[4, 4], [6, 4], [6, 6], [4, 6]], active = [[0, 1]] }]
[map]
model = "visibility"
[depots]
start = 1
end = 2
[fleet]
sizes = [1]
""")
    with pytest.raises(InputError, match="grid model"):
        read_instance(f)


def test_report_figures_of_a_dynamic_mission(tmp_path):
    import xml.dom.minidom

    from benchmark.report.timeline import animate_svg, plot_timeline

    p = Problem.from_instance(read_instance("instances/dynamic/dyn-n9-s1.toml"))
    r = get_solver("dp").solve(p, 2, "max")
    plot_timeline(p, r.routes, str(tmp_path / "t.png"), "dp")
    animate_svg(p, r.routes, str(tmp_path / "a.svg"), "dp")
    assert (tmp_path / "t.png").stat().st_size > 1000
    svg = xml.dom.minidom.parse(str(tmp_path / "a.svg"))
    moving = [d for d in p.instance.dynamic if d.track]
    assert len(svg.getElementsByTagName("animateTransform")) == len(moving)
    assert len(svg.getElementsByTagName("animate")) >= 2 * len(r.routes)


def test_shipped_dynamic_suite_is_the_generators_output():
    from benchmark.library.generate import generate

    for path, (n, seed, k, gates) in (
        ("dyn-n9-s1", (9, 1, 3, 0)),
        ("dyn-n10-s2", (10, 2, 4, 0)),
        ("dyn-n11-s3", (11, 3, 4, 0)),
        ("gates-n10-s1", (10, 1, 0, 2)),
    ):
        text = generate(n, 4, seed, "uniform", 60.0, 40.0, seed == 3, (2, 3), k, gates)
        assert (Path("instances/dynamic") / f"{path}.toml").read_text() == text


@pytest.mark.parametrize("objective", ["sum", "max"])
def test_descent_in_time_never_worsens_and_stays_flyable(objective):
    from solvers.greedy import greedy_routes
    from solvers.timed_search import descend

    p = Problem.from_instance(read_instance("instances/dynamic/dyn-n10-s2.toml"))
    key = (lambda f: f) if objective == "sum" else (lambda f: f[::-1])
    for seed in range(3):
        start = greedy_routes(p, 3, np.random.default_rng(seed))
        found = descend(p, start, objective)
        assert key(p.objectives(found)) <= key(p.objectives(start))
        assert validate(p, found, 3).valid
    exact = get_solver("dp").solve(p, 3, objective)
    assert key(p.objectives(found)) >= key((exact.f1, exact.f2)) or np.allclose(
        p.objectives(found), (exact.f1, exact.f2)
    )


def test_cli_solves_a_dynamic_mission_and_names_bad_input(tmp_path):
    import json

    from conftest import run_cli

    mission = "instances/dynamic/dyn-n9-s1.toml"
    out = {}
    for solver in ("dp", "lkh", "aco-ls"):
        args = ("--solver", solver, "--uavs", "2", "--objective", "max", "--time-limit", "1", "--json")
        r = run_cli("solve", mission, *args)
        assert r.returncode == 0, r.stderr
        out[solver] = json.loads(r.stdout)
        o = out[solver]
        assert (
            o["valid"]
            and o["dynamic"]
            and len(o["arrivals"]) == 2
            and o["f2"] == pytest.approx(max(o["arrivals"]))
        )
        assert all(e > 0 for e in o["energies_wh"]) and all(h >= 0 for h in o["hovers"])
    # both reach dp's optimum in time (23.0368 s; aco-ls at its first iteration, lkh in 0.2 s, measured)
    assert out["lkh"]["f2"] == pytest.approx(out["dp"]["f2"], rel=1e-9)
    assert out["aco-ls"]["f2"] == pytest.approx(out["dp"]["f2"], rel=1e-9)
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(mission).read_text().replace("active = [[", "active = [[99, 1], [", 1))
    r = run_cli("check", bad)
    assert r.returncode == 2 and r.stderr.count("\n") <= 1 and "obstacles[" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr


def test_planner_keeps_dynamic_obstacles_battery_and_airframe(tmp_path):
    from benchmark.planner import mission

    inst = read_instance("instances/dynamic/dyn-n10-s2.toml")
    inst = replace(inst, fleet=replace(inst.fleet, battery=3.0, airframe=Airframe(W=25.0)))
    saved = mission.save(mission.from_instance(inst), tmp_path / "m.toml")
    back = read_instance(saved)
    assert back.content_hash() == inst.content_hash() and len(back.dynamic) == len(inst.dynamic)
    assert back.fleet.battery == 3.0 and back.fleet.airframe == Airframe(W=25.0)


@pytest.mark.parametrize("text, field", [("track = [[0, 0, 0], [5, 1, 0]]", "obstacles[0].track"),
                                         ("active = [[0, 5]]", "obstacles[0].active")])  # fmt: skip
def test_a_dynamic_obstacle_off_the_grid_model_is_named_by_what_makes_it_dynamic(tmp_path, text, field):
    from solvers.errors import InputError

    f = tmp_path / "bad.toml"
    body = _three_waypoints(f"{{ points = [[9, 4], [11, 4], [11, 6], [9, 6]], {text} }}")
    f.write_text(body.replace('model = "grid"', 'model = "visibility"'))
    with pytest.raises(InputError) as e:
        read_instance(f)
    assert e.value.field == field and "need the grid model" in str(e.value)


PLUG = """\
name = "plug"
waypoints = [{id = 1, x = 0, y = 0}, {id = 2, x = 10, y = 0}, {id = 3, x = 0, y = 2}]
obstacles = [
  {from = [5, -3], to = [5, -1]}, {from = [5, 1], to = [5, 5]},
  {points = [[4.5, -1.5], [5.5, -1.5], [5.5, 1.5], [4.5, 1.5]], OBSTACLE},
]
[map]
model = "grid"
bounds = [-1, -3, 11, 5]
resolution = 1.0
[depots]
start = 1
end = 3
[fleet]
sizes = [1, 2]
speed = 1.0
"""
REFUSED = {  # a dynamic mission that `check` must refuse as `solve` does -> (obstacle, what the message says)
    # a track-only obstacle that slides into the only gap of a wall before any UAV can pass, and stays
    "plugged for good": ("track = [[0, 0, 6], [2, 0, 0]]", "waypoints[id=2]: unreachable from start depot 1"),
    # away until t = 14 (time to get there), in the gap from t = 16 on: no way back to the end
    "closed behind": (
        "track = [[0, 0, 6], [14, 0, 6], [16, 0, 0]]",
        "waypoints[id=2]: end depot 3 unreachable",
    ),
}


@pytest.mark.parametrize("case", REFUSED)
def test_check_refuses_what_solve_refuses_on_dynamic_missions(write_toml, capsys, case):
    """`check` builds what `solve` builds (the legs in time, each waypoint's grid node), so a mission that
    no fleet can fly is refused by both, on one line, instead of `check` saying ok and `solve` then
    reporting f1 = nan."""
    from benchmark.cli import main

    obstacle, says = REFUSED[case]
    path = write_toml(PLUG.replace("OBSTACLE", obstacle))
    said = []
    for argv in (["check", str(path)], ["solve", str(path), "--solver", "aco", "--uavs", "1"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert says in err and "\n" not in err, err
        said.append(err)
    assert said[0] == said[1]


def test_a_waypoints_grid_node_under_a_dynamic_obstacle_is_refused_by_check_too(write_toml, capsys):
    from benchmark.cli import main

    # waypoint 2 at (9.6, 0) is clear, but its grid node (10, 0) lies inside a blinking box
    box = "{points = [[9.8, -0.5], [10.5, -0.5], [10.5, 0.5], [9.8, 0.5]], active = [[1, 2]]},"
    text = PLUG.replace("OBSTACLE", "active = [[100, 200]]").replace("{from = [5, 1], to = [5, 5]},", box)
    text = text.replace("x = 10, y = 0", "x = 9.6, y = 0")
    path = write_toml(text)
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "waypoints[id=2]: its grid node or the way to it lies in the path of a dynamic obstacle" in err


def test_a_mission_that_waits_for_its_gap_is_accepted(write_toml):
    """The refusal is no stricter than the truth: a gap closed only for a while is waited out."""
    path = write_toml(PLUG.replace("OBSTACLE", "active = [[0, 50]]"))
    problem = Problem.from_instance(read_instance(path), cache=False)
    assert problem.timed.leg(0, 1, 0.0)[0] >= 50


def _box_mission(bounds, resolution, windows):
    active = ", ".join(f"[{10 * i + 1}, {10 * i + 5}]" for i in range(windows))
    x1, y1 = bounds
    return f"""\
name = "box"
waypoints = [{{id = 1, x = 0, y = 0}}, {{id = 2, x = {x1 / 2}, y = {y1 / 2}}}, {{id = 3, x = {x1}, y = {y1}}}]
obstacles = [{{points = [[10, 20], [20, 20], [20, 30], [10, 30]], active = [{active}]}}]
[map]
model = "grid"
bounds = [0, 0, {x1}, {y1}]
resolution = {resolution}
[depots]
start = 1
end = 3
[fleet]
sizes = [1]
speed = 10.0
"""


def test_a_sipp_state_space_too_large_to_build_is_refused_before_any_work(write_toml, monkeypatch):
    """Windows by the ten thousand over an obstacle: its passes over nearby nodes are counted from the
    file (no grid built) and refused on one line naming what to change. "Before any work" is checked as
    such, not by the clock: building the grid or SIPP's intervals fails the test."""
    from solvers.costs import grid, sipp
    from solvers.costs.sipp import MAX_PASSES, state_estimate

    path = write_toml(_box_mission((100, 100), 0.5, 40_000))
    inst = read_instance(path)
    nodes, passes = state_estimate(inst)
    assert nodes == 201 * 201 and passes > MAX_PASSES

    def built(*args, **kwargs):
        raise AssertionError("the grid or its intervals were built before the refusal")

    with monkeypatch.context() as m:
        m.setattr(grid.Grid, "build", classmethod(built))
        m.setattr(grid.Grid, "_free_moves", built)
        m.setattr(sipp, "intervals", built)
        with pytest.raises(InputError, match=r"obstacles: the time-dependent grid .* fewer windows") as err:
            Problem.from_instance(inst, cache=False)
    assert "\n" not in str(err.value)
    # the estimate bounds what `intervals` builds: states of a mission small enough to build
    small = read_instance(write_toml(_box_mission((60, 60), 1.0, 30)))
    problem = Problem.from_instance(small, cache=False)
    built = int(problem.timed.node_ptr[-1])
    assert built <= sum(state_estimate(small))


def test_the_memory_check_honours_the_process_limit(write_toml):
    """`ulimit -v` (RLIMIT_AS) is a limit too: a grid that fits the machine but not the process is refused
    on one line, in a child process limited to 6 GiB of address space."""
    import subprocess
    import sys

    path = write_toml(_box_mission((1700, 1700), 0.5, 1))  # the grid fits in 3 GiB, its states do not
    code = (
        "import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30)); "
        "from benchmark.cli import main; sys.exit(main(['check', sys.argv[1]]))"
    )
    r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert (
        "obstacles: the time-dependent grid of 11,566,801 nodes" in r.stderr and "Traceback" not in r.stderr
    )
    assert "GiB available" in r.stderr


GATES = ROOT / "instances/dynamic/gates-n10-s1.toml"


def _runs(problem):
    out = []
    for name, seed in (("greedy", 1), ("aco", 2), ("aco-ls", 3), ("dp", 0)):
        r = get_solver(name).solve(problem, 2, "max", Budget(iterations=40), seed)
        out.append((name, r.status, r.routes, r.archive, [h[1:] for h in r.history]))
    return out


def test_the_legs_memo_is_kept_with_the_cost_matrix_and_changes_no_result(tmp_path, monkeypatch):
    """A loaded dynamic mission has its legs built; the SIPP answers and flights its solves found are
    written beside the cost matrix (the same key), and the next load starts with them: every solver's
    result is the same from an empty cache and from a full one, and a damaged file is ignored."""
    monkeypatch.setenv("UAVBENCH_CACHE", str(tmp_path))
    inst = read_instance(GATES)
    cold = Problem.from_instance(inst)
    assert "compiled" in cold.timed.__dict__  # built with the mission, not by the first solve
    before = _runs(cold)
    (matrix,) = (tmp_path / "costs").glob("*[0-9a-f].npz")
    memo = matrix.with_name(matrix.stem + ".legs.npz")
    with np.load(memo) as data:
        kept, flights = len(data["leg"]), len(data["flights"])
    assert kept > 0 and flights > 0
    warm = Problem.from_instance(inst)
    known = warm.timed.compiled[0][0]
    assert warm.timed._memo_size(known) == kept and len(warm.timed._cache) >= flights
    assert _runs(warm) == before
    memo.write_bytes(b"not a zip file")
    assert _runs(Problem.from_instance(inst)) == before
    assert Problem.from_instance(inst, cache=False).timed._memo_file is None  # nothing kept uncached
