"""`make perf`: performance figures (benchmarks, not tests). Reports medians and the machine."""

from __future__ import annotations

import statistics
import time

import numpy as np
import shapely

from solvers.aco.solver import CANDIDATES_FROM
from solvers.costs.geometry import Obstacles
from solvers.costs.grid import Grid, GridCosts, astar_matrix, dijkstra_matrix
from solvers.instance import Fleet, Instance
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver

from .library.readers import read_instance
from .library.references import INSTANCES, SEED_MAP
from .runner.metadata import machine, provenance

GATES = INSTANCES / "dynamic" / "gates-n10-s1.toml"
ROWS: list[dict] = []  # what `--json-out` writes: one dict per printed row, in print order


def _row(section: str, **fields) -> None:
    """Keep a printed row's numbers for `--json-out` (recorded as measured, not recomputed)."""
    ROWS.append({"section": section, **fields})


def random_obstacle_map(n_waypoints: int, n_obstacles: int, size: float, seed: int = 0) -> Instance:
    """A square map with random wall segments and boxes, waypoints on free nodes of a 1 m grid."""
    rng = np.random.default_rng(seed)
    geoms = []
    for k in range(n_obstacles):
        x, y = rng.uniform(0.05 * size, 0.95 * size, 2)
        if k % 2:
            a = rng.uniform(0, np.pi)
            half = rng.uniform(0.02, 0.08) * size
            geoms.append(
                shapely.LineString(
                    [
                        (x - half * np.cos(a), y - half * np.sin(a)),
                        (x + half * np.cos(a), y + half * np.sin(a)),
                    ]
                )
            )
        else:
            w, h = rng.uniform(0.01, 0.05, 2) * size
            geoms.append(shapely.box(x, y, x + w, y + h))
    obstacles = Obstacles(geoms)
    grid = Grid.build((0, 0, size, size), 1.0, obstacles)
    labels = grid.components()
    main = np.bincount(labels).argmax()
    xy = []
    while len(xy) < n_waypoints:  # free nodes of the main component only: all reachable
        p = rng.integers(0, int(size) + 1, 2)
        if (
            labels[grid.nearest_node(p[None].astype(float))[0]] == main
            and not obstacles.point_blocked(p[None])[0]
        ):
            xy.append(p)
    return Instance(
        name=f"perf{n_waypoints}",
        ids=tuple(range(1, n_waypoints + 1)),
        xy=np.array(xy, float),
        start=0,
        end=0,
        fleet=Fleet((2,)),
        model="grid",
        bounds=(0, 0, size, size),
        obstacles=tuple(geoms),
    )


def _median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def random_euclidean(n_waypoints: int, seed: int = 0) -> Instance:
    xy = np.random.default_rng(seed).uniform(0, 1000, (n_waypoints, 2))
    return Instance(
        name=f"rand{n_waypoints}",
        ids=tuple(range(1, n_waypoints + 1)),
        xy=xy,
        start=0,
        end=n_waypoints - 1,
        fleet=Fleet((10,)),
        model="euclidean",
    )


def aco_figures(repeats: int) -> None:
    seed_map = Problem.from_instance(read_instance(SEED_MAP), "grid")
    big = Problem.from_instance(random_euclidean(200), cache=False)
    print("MOACS, paper parameters (N_g = 24), 1000 iterations, one core, after compilation")
    print(f"  {'solver':<8} {'instance':<26} {'N_v':>3} {'ms a run':>10} {'ms / iteration':>15}")
    budget = Budget(iterations=1000)
    for name in ("aco", "aco-ls"):
        solver = get_solver(name)
        for label, problem, m, runs in (
            ("seed map (grid)", seed_map, 4, repeats),
            ("200 random, start != end", big, 10, 1),
        ):
            solver.solve(problem, m, "max", Budget(iterations=2))  # compile / load the cache
            t, _ = _median_time(lambda s=solver, p=problem, m=m: s.solve(p, m, "max", budget), runs)
            _row("aco", solver=name, instance=label, n_uavs=m, seconds=t, runs=runs)
            print(
                f"  {name:<8} {label:<26} {m:>3} {t * 1e3:>10.1f} {t:>15.3f}"
                + ("   (1 run)" if runs == 1 else "")
            )
    print("  targets: seed map <= 15 ms a run (paper: ~100 s in MATLAB); 200 waypoints, 10 UAVs <= 2 s\n")
    kernel_ratio(seed_map)


def kernel_ratio(problem: Problem, seeds: int = 7) -> None:
    """`aco` against the plain MOACS kernel (`benchmark.plain_moacs`) on the same matrix from the same
    P(0), the paper's parameters, 1000 iterations, N_v = 2, 4, 8, `seeds` seeds each, the two runs of a
    seed side by side: the medians and their ratio."""
    from solvers.aco.solver import PAPER
    from solvers.greedy import greedy_routes

    from .plain_moacs import plain_moacs

    aco, p, budget = get_solver("aco"), PAPER, Budget(iterations=1000)
    c, tasks = np.ascontiguousarray(problem.matrix, dtype=float), np.asarray(problem.tasks, dtype=np.int64)

    def plain(m: int, seed: int):
        f1, f2 = problem.objectives(greedy_routes(problem, m, np.random.default_rng(seed)))  # P(0), as aco
        args = (p["n_groups"], 1000, p["q0"], p["q1"], p["alpha1"], p["alpha2"], p["beta"], p["p0"], p["rho"])
        return plain_moacs(c, problem.start, problem.end, tasks, m, *args, f1, f2, seed)

    plain(2, 0)  # compile / load the cache
    aco.solve(problem, 2, "max", Budget(iterations=2))
    ours, theirs = [], []
    for m in (2, 4, 8):
        for seed in range(seeds):
            ours.append(_median_time(lambda m=m, s=seed: aco.solve(problem, m, "max", budget, s), 1)[0])
            theirs.append(_median_time(lambda m=m, s=seed: plain(m, s), 1)[0])
    t_aco, t_plain = statistics.median(ours), statistics.median(theirs)
    _row("kernel", aco_ms=t_aco * 1e3, plain_ms=t_plain * 1e3, ratio=t_aco / t_plain, runs=len(ours))
    print(f"aco against a plain MOACS kernel: seed map, 1000 iterations, N_v = 2, 4, 8, {seeds} seeds each")
    print(f"  aco {t_aco * 1e3:6.1f} ms   plain kernel {t_plain * 1e3:6.1f} ms   ratio {t_aco / t_plain:.2f}")
    print("  target: ratio <= 0.75\n")


FRONTIERS = (  # (solver, its parameters, objective, sizes tried in order)
    ("ilp-highs", {"lexicographic": False}, "max", (15, 20, 22, 25, 28, 30, 35)),
    ("ilp-highs", {"lexicographic": False}, "sum", (20, 30, 40, 50, 60, 80, 100)),
    ("bnp", {}, "max", (25, 30, 35, 40, 45, 50, 60)),
)


def exact_frontier(seconds: float, instances: int) -> None:
    """The largest random Euclidean instance (N_v = 3, start != end) whose objective each exact solver
    proves optimal within `seconds`, as the median over `instances` random instances per size (an
    unproven solve counts as infinitely slow): `ilp-highs` (compact model, aco-ls start, 1 thread; the
    objective alone, lexicographic = false) and the branch-and-price `bnp` (aco-ls start) for f2."""
    print(f"Exact frontier: N_v = 3, start != end, {seconds:g} s a solve, median over {instances} random "
          "instances per size, 1 thread, aco-ls start")  # fmt: skip
    head = f"  {'solver':<9} {'objective':<9} {'waypoints':>9} {'proven':>7} {'median s':>9}"
    print(f"{head} {'median gap %':>13}")
    for name, params, objective, ns in FRONTIERS:
        solver, largest, label = get_solver(name, **params), None, "f2" if objective == "max" else "f1"
        for n in ns:
            times, gaps = [], []
            for seed in range(1, instances + 1):
                problem = Problem.from_instance(random_euclidean(n, seed=seed), cache=False)
                r = solver.solve(problem, 3, objective, Budget(time_limit=seconds))
                times.append(r.wall_time if r.status == "optimal" else np.inf)
                gaps.append(100 * r.info["gap"] if r.info.get("gap") is not None else np.inf)
            median = float(np.median(times))
            _row("frontier", solver=name, objective=label, waypoints=n, proven=int(sum(np.isfinite(times))),
                 instances=instances, median_s=median, median_gap=float(np.median(gaps)))  # fmt: skip
            print(
                f"  {name:<9} {label:<9} {n:>9} {sum(np.isfinite(times)):>4}/{instances} {median:>9.1f} "
                f"{float(np.median(gaps)):>13.2f}",
                flush=True,
            )
            if not np.isfinite(median):
                break
            largest = n
        _row("frontier", summary=True, solver=name, objective=label, largest=largest, seconds=seconds)
        print(f"  -> {name} {label} proven up to {largest} waypoints (median)")
    print()


def dp_figures() -> None:
    """`dp` times per objective and for whole fronts, random Euclidean (start != end), after compilation."""
    dp = get_solver("dp")
    dp.solve(Problem.from_instance(random_euclidean(6), cache=False), 2, "max")  # compile / load the cache
    print("Exact DP (dp): seconds per solve, random Euclidean, start != end, after compilation")
    print(
        f"  {'tasks':>5} {'N_v':>3} {'sum s':>7} {'max s':>7} {'front s':>8} {'points':>6} {'memory MiB':>10}"
    )
    for n_tasks in (12, 14, 16, 18, 20):
        problem = Problem.from_instance(random_euclidean(n_tasks + 2, seed=n_tasks), cache=False)
        for m in (2, 3, 5):
            t_sum, _ = _median_time(lambda p=problem, m=m: dp.solve(p, m, "sum"), 1)
            t_max, _ = _median_time(lambda p=problem, m=m: dp.solve(p, m, "max"), 1)
            front, t_front, points = f"{'':>8} {'':>6}", None, None
            if n_tasks <= 16:
                t_front, (points, _) = _median_time(lambda p=problem, m=m: dp.pareto(p, m), 1)
                front = f"{t_front:>8.2f} {len(points):>6}"
            memory = dp.memory(n_tasks, m) / 2**20
            _row("dp", tasks=n_tasks, n_uavs=m, sum_s=t_sum, max_s=t_max, front_s=t_front,
                 points=None if points is None else len(points), memory_mib=memory)  # fmt: skip
            print(f"  {n_tasks:>5} {m:>3} {t_sum:>7.2f} {t_max:>7.2f} {front} {memory:>10.0f}", flush=True)
    print("  targets: 16 tasks well under 1 s per objective, 20 tasks under 1 min\n")


def dynamic_figures(repeats: int) -> None:
    """Dynamic missions: a leg query A_ij(t) (memo off) and `dp` per size, generated 60 x 40 m maps with 4
    dynamic obstacles, N_v = 3, objective max, after compilation."""
    import tempfile
    from pathlib import Path

    from .library.generate import generate

    def mission(n_tasks: int) -> Problem:
        with tempfile.TemporaryDirectory() as tmp:
            f = Path(tmp) / "m.toml"
            f.write_text(generate(n_tasks + 2, 4, n_tasks, "uniform", 60.0, 40.0, False, (3,), 4))
            return Problem.from_instance(read_instance(f))

    dp = get_solver("dp")
    dp.solve(mission(5), 3, "max")  # compile / load the cache
    print("Dynamic missions (dp, dynamic): generated 60 x 40 m maps, 4 dynamic obstacles, N_v = 3, max")
    print(f"  {'tasks':>5} {'legs built s':>12} {'query us':>9} {'dp s':>7}")
    for n_tasks in (10, 12, 14, 16, 18, 20):
        problem = mission(n_tasks)
        t_legs, legs = _median_time(lambda p=problem: p.timed, 1)
        rng = np.random.default_rng(n_tasks)
        pairs, times = rng.integers(0, problem.n, (2, 200)), rng.uniform(0, 30, 200)
        queries = [(int(a), int(b), float(t)) for a, b, t in zip(*pairs, times) if a != b]
        t0 = time.perf_counter()
        for a, b, t in queries:
            legs._timed(a, b, t)  # no memo
        per_query = (time.perf_counter() - t0) / len(queries)
        t_dp, _ = _median_time(lambda p=problem: dp.solve(p, 3, "max"), 1)
        _row("dynamic", tasks=n_tasks, legs_s=t_legs, query_us=per_query * 1e6, dp_s=t_dp)
        print(f"  {n_tasks:>5} {t_legs:>12.2f} {per_query * 1e6:>9.0f} {t_dp:>7.2f}", flush=True)
    print()


def colony_in_time(repeats: int) -> None:
    """The paper's colony on a dynamic mission against the same map without its dynamic obstacles:
    `gates-n10-s1`, aco, N_v = 3, 200 iterations, after compilation. First: the first solve of a freshly
    loaded mission (its legs built with it, their memo read from the cache); later: later solves of the
    same loaded mission (what this process's solves added kept too)."""
    from dataclasses import replace

    inst = read_instance(GATES)
    aco, budget = get_solver("aco"), Budget(iterations=200)
    static = Problem.from_instance(replace(inst, dynamic=()))
    aco.solve(static, 3, "max", Budget(iterations=2))  # compile / load the cache
    aco.solve(Problem.from_instance(inst), 3, "max", Budget(iterations=2))
    t_static, _ = _median_time(lambda: aco.solve(static, 3, "max", budget), repeats)
    cold = []
    for _ in range(repeats):
        dynamic = Problem.from_instance(inst)
        cold.append(_median_time(lambda p=dynamic: aco.solve(p, 3, "max", budget), 1)[0])
    t_warm, _ = _median_time(lambda: aco.solve(dynamic, 3, "max", budget), repeats)
    t_cold = statistics.median(cold)
    _row("colony", instance=GATES.stem, static_ms=t_static * 1e3, cold_ms=t_cold * 1e3, warm_ms=t_warm * 1e3)
    print(f"Colony in time: {GATES.stem}, aco, N_v = 3, 200 iterations, one core, after compilation")
    print(f"  static map (no dynamic obstacles) {t_static * 1e3:8.1f} ms")
    print(f"  dynamic, first solve after loading {t_cold * 1e3:7.1f} ms   {t_cold / t_static:5.1f} x static")
    print(f"  dynamic, later solves             {t_warm * 1e3:8.1f} ms   {t_warm / t_static:5.1f} x static")
    print("  target: <= 3 x static")
    fresh_processes(repeats)


def fresh_processes(repeats: int) -> None:
    """The same comparison as users and the runner make it, one process per run (`uavbench solve --json`,
    its wall time; the process's setup is reported apart): gates-n10-s1 against the same file without its
    dynamic obstacles, aco, N_v = 2, 200 iterations, seeds 1..repeats. A first run of each (seed 0, not
    timed) fills the cache as any earlier process would: the static matrix, the dynamic legs' memo."""
    import json
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        static = Path(tmp) / "gates-static.toml"  # the obstacles with windows (`active`, `track`) left out
        lines = GATES.read_text().splitlines()
        static.write_text("\n".join(x for x in lines if "active =" not in x and "track =" not in x) + "\n")
        times = {}
        for label, file in (("static", static), ("dynamic", GATES)):
            runs = []
            for seed in range(repeats + 1):
                cmd = [
                    sys.executable,
                    "-m",
                    "benchmark",
                    "solve",
                    str(file),
                    "--solver",
                    "aco",
                    "--uavs",
                    "2",
                ]
                cmd += ["--iterations", "200", "--seed", str(seed), "--json"]
                out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
                runs.append(json.loads(out)["wall_time"])
            times[label] = statistics.median(runs[1:])
    ratio = times["dynamic"] / times["static"]
    static_ms, dynamic_ms = times["static"] * 1e3, times["dynamic"] * 1e3
    _row("colony", figure="fresh processes", static_ms=static_ms, dynamic_ms=dynamic_ms, ratio=ratio)
    print(f"  a process per run (uavbench solve, N_v = 2, {repeats} seeds): static {static_ms:.1f} ms,"
          f" dynamic {dynamic_ms:.1f} ms   {ratio:4.1f} x static   target: <= 3 x\n")  # fmt: skip


def candidate_figures() -> None:
    """aco with and without candidate lists (`candidates` 15 / 0), 1000 iterations, N_v = 10, objective
    max, seed 1, one core, after compilation: seconds and f2's gap to the reference (instances/mils)."""
    import csv

    with (INSTANCES / "references.csv").open() as f:
        refs = {r["instance"]: float(r["value"]) for r in csv.DictReader(f)}
    print("Candidate lists: aco, 1000 iterations, N_v = 10, max, seed 1, one core, after compilation")
    print(f"  {'instance':<12} {'cities':>6} {'lists':>5} {'s':>7} {'f2':>10} {'gap %':>6}")
    for name in ("kroa200_10", "att532_10", "pcb1173_10"):
        problem = Problem.from_instance(read_instance(INSTANCES / "mils" / f"{name}.txt"))
        for k in (0, 15):
            solver = get_solver("aco", candidates=k)
            solver.solve(problem, 10, "max", Budget(iterations=2))
            t, r = _median_time(lambda s=solver, p=problem: s.solve(p, 10, "max", Budget(iterations=1000)), 1)
            gap = 100 * (r.f2 / refs[name] - 1)
            _row("candidates", instance=name, cities=problem.n, lists=k, seconds=t, f2=r.f2, gap=gap)
            print(f"  {name:<12} {problem.n:>6} {k:>5} {t:>7.2f} {r.f2:>10.1f} {gap:>6.1f}", flush=True)
    print(f"  lists are on by default from {CANDIDATES_FROM} tasks; target: 1000 cities <= 10 s\n")


SECTIONS = ("aco", "dp", "dynamic", "colony", "candidates", "frontier", "grid")  # `--only` names these


def main(args) -> int:
    repeats, only = args.repeats, set(getattr(args, "only", None) or SECTIONS)
    print(f"uavbench perf · {machine()} · medians of {repeats} runs\n")
    ROWS.clear()
    figures = {
        "aco": lambda: aco_figures(repeats),
        "dp": dp_figures,
        "dynamic": lambda: dynamic_figures(repeats),
        "colony": lambda: colony_in_time(repeats),
        "candidates": candidate_figures,
        "frontier": lambda: exact_frontier(args.exact_limit, args.exact_instances),
        "grid": lambda: grid_figures(repeats),
    }
    agree = all(figures[name]() is not False for name in SECTIONS if name in only)
    if getattr(args, "json_out", None):
        write_json(args.json_out, args, [name for name in SECTIONS if name in only])
    return 0 if agree else 1


def write_json(path: str, args, sections: list[str]) -> None:
    """The rows of this invocation with the command, machine, commit and date (`--json-out FILE`)."""
    import json
    from pathlib import Path

    command = ["uavbench", "perf", "--repeats", str(args.repeats)]
    command += ["--exact-limit", f"{args.exact_limit:g}", "--exact-instances", str(args.exact_instances)]
    if sections != list(SECTIONS):
        command += [x for name in sections for x in ("--only", name)]
    out = {
        **provenance(command),
        "repeats": args.repeats,
        "sections": sections,
        "rows": ROWS,
    }
    Path(path).write_text(json.dumps(out, indent=1) + "\n")


def grid_figures(repeats: int) -> bool:
    """Grid cost matrices: A* pairwise and Dijkstra per source on a 501 x 501 grid (they must agree),
    and Dijkstra on a 1001 x 1001 grid with 800 waypoints on every core. True if the methods agree."""
    import numba

    threads = numba.get_num_threads()
    inst = random_obstacle_map(100, 50, 500.0)
    obstacles = Obstacles(inst.obstacles)
    t_grid, grid = _median_time(lambda: Grid.build(inst.bounds, 1.0, obstacles), repeats)
    nodes = grid.nearest_node(inst.xy)
    astar_matrix(grid, nodes[:3])  # compile (cached on disk after the first run)
    dijkstra_matrix(grid, nodes[:3])
    t_astar, a = _median_time(lambda: astar_matrix(grid, nodes), 1)  # ~20 s: one run is enough to compare
    t_dijk, d = _median_time(lambda: dijkstra_matrix(grid, nodes), repeats)
    t_total, _ = _median_time(lambda: GridCosts.compute(inst), repeats)
    agree = np.allclose(a, d, rtol=1e-12, atol=1e-9)
    _row("grid", figure="501", threads=threads, build_s=t_grid, astar_s=t_astar, dijkstra_s=t_dijk,
         model_s=t_total, agree=bool(agree), max_diff=float(np.abs(a - d).max()))  # fmt: skip
    print("Cost matrix: 100 waypoints, 501 x 501 grid (1 m), 50 random obstacles (25 walls, 25 boxes)")
    print(f"  obstacle test of all moves          {t_grid:8.3f} s")
    print(f"  A* pairwise (numba, {threads} threads)      {t_astar:8.3f} s   (1 run)")
    print(f"  Dijkstra per source ({threads} threads)     {t_dijk:8.3f} s")
    print(f"  whole cost model (Dijkstra)         {t_total:8.3f} s   target <= 5 s")
    print(f"  A* and Dijkstra agree: {agree} (max diff {np.abs(a - d).max():.2e})")
    big = random_obstacle_map(800, 200, 1000.0, seed=1)
    grid = Grid.build(big.bounds, 1.0, Obstacles(big.obstacles))
    t_big, _ = _median_time(lambda: dijkstra_matrix(grid, grid.nearest_node(big.xy)), 1)
    _row("grid", figure="1001", threads=threads, dijkstra_s=t_big)
    print("Cost matrix: 800 waypoints, 1001 x 1001 grid (1 m), 200 random obstacles")
    print(f"  Dijkstra per source ({threads} threads)     {t_big:8.1f} s   (1 run) target <= 60 s, 2 cores\n")
    return agree
