"""`uavbench quality`: min-max gaps of one solver to the shipped best known values (a benchmark).

Suites: `mtsplib` (eil51, berlin52, eil76, rat99 with m = 2, 3, 5, 7) and `mils200` (the He-Hao-Xia
instances of at most 200 cities), one time-limited run each, in parallel processes, one core each; and
`seed`: the seed map under the grid model, the paper's protocol (20 seeds x 1000 iterations) against the
exact f2 optimum from `ilp-highs`, for every fleet size; `fronts`: the hypervolume ratio of the solver's
archive to the exact Pareto front (`dp`) on the seed map (grid and visibility, every fleet size) and on
generated obstacle maps of 10 to 14 waypoints (N_v = 2, 3), 10 seeds each, then on generated maps of 25 to
40 waypoints (N_v = 3) against `bnp`'s exact front where it is complete within 10 time limits, else the
certified hypervolume gap to a bound set (`solvers.bounds.front`); `exact`: on the same small maps,
one time-limited run per objective against the exact optimum (`dp`), for any solver; `bounds`: the
certified min-max lower bound (`solvers.bounds`) of each MTSPLib case within the time limit, and the gap
of the best known value above it.
"""

from __future__ import annotations

import itertools
import json
import statistics
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate

from .library.generate import generated_problem
from .library.readers import read_instance
from .library.references import INSTANCES, SEED_MAP, load_references
from .report.analysis import hv_ratio
from .runner.metadata import machine, provenance

ROWS: list[dict] = []  # what `--json-out` writes: one dict per printed row, in print order

DYNAMIC = INSTANCES / "dynamic"

SUITES = ("mtsplib", "mils200", "seed", "fronts", "exact", "bounds", "limits", "dynamic")
LIMIT_MAPS = (12, 15, 18, 21)  # waypoints of the generated open maps (10, 13, 16, 19 tasks), N_v = 3
LIMIT_FACTORS = (1.00, 1.03, 1.10)  # flight-time limit / the exact min-max optimum


def _row(suite: str, **fields) -> None:
    """Keep a printed row's numbers for `--json-out` (they are recorded as printed, not recomputed)."""
    ROWS.append({"suite": suite, **fields})


def write_json(path: str, args) -> None:
    """The rows of this invocation with the command, machine, commit and date (`--json-out FILE`)."""
    command = ["uavbench", "quality", "--solver", args.solver]
    command += [x for suite in args.suite for x in ("--suite", suite)]
    command += ["--time-limit", f"{args.time_limit:g}", "-j", str(args.jobs)]
    command += [x for k, v in (args.param or []) for x in ("--param", f"{k}={json.dumps(v)}")]
    out = {
        **provenance(command),
        "solver": args.solver,
        "params": dict(args.param or []),
        "time_limit": args.time_limit,
        "rows": ROWS,
    }
    Path(path).write_text(json.dumps(out, indent=1, allow_nan=True) + "\n")


def suite_jobs(suite: str) -> list[tuple[str, int]]:
    if suite == "mtsplib":
        return [(str(f), m) for f in sorted((INSTANCES / "mtsplib").glob("*.tsp")) for m in (2, 3, 5, 7)]
    jobs = []
    for f in sorted((INSTANCES / "mils").glob("*.txt")):
        inst = read_instance(f)
        if inst.n <= 200:
            jobs.append((str(f), inst.fleet.sizes[0]))
    return jobs


def run_job(file: str, m: int, solver: str, params: dict, seconds: float) -> dict:
    inst = read_instance(file)
    problem = Problem.from_instance(inst)
    res = get_solver(solver, **params).solve(problem, m, "max", Budget(time_limit=seconds))
    rep = validate(problem, res.routes, m, res.f1, res.f2)
    return {"instance": inst.name, "m": m, "f2": rep.f2, "valid": rep.valid, "time": res.wall_time}


def seed_suite(solver: str, params: dict, seeds: int = 20, iterations: int = 1000) -> None:
    inst = read_instance(SEED_MAP)
    problem = Problem.from_instance(inst, "grid")
    print(
        f"seed map (grid), {solver}, {seeds} seeds x {iterations} iterations, "
        "best f2 against the exact optimum"
    )
    print(
        f"{'N_v':>3} {'optimum':>9} {'median f2':>10} {'median gap %':>13} "
        f"{'runs at optimum':>16} {'ms a run':>9}"
    )
    for m in inst.fleet.sizes:
        opt = get_solver("ilp-highs").solve(problem, m, "max")
        assert opt.status == "optimal"
        runs = [
            get_solver(solver, **params).solve(problem, m, "max", Budget(iterations=iterations), seed=k)
            for k in range(seeds)
        ]
        f2 = [validate(problem, r.routes, m, r.f1, r.f2).f2 for r in runs]
        gaps = [max(0.0, (v - opt.f2) / opt.f2 * 100) for v in f2]  # noise below 0 is 0
        hits = sum(g < 1e-6 for g in gaps)
        _row("seed", n_uavs=m, optimum=opt.f2, median_f2=statistics.median(f2),
             median_gap=statistics.median(gaps), hits=hits, runs=seeds,
             ms=statistics.median(r.wall_time for r in runs) * 1e3)  # fmt: skip
        print(
            f"{m:>3} {opt.f2:>9.4f} {statistics.median(f2):>10.4f} {statistics.median(gaps):>13.3f} "
            f"{hits:>10} / {seeds} {statistics.median(r.wall_time for r in runs) * 1e3:>9.1f}"
        )


def front_maps() -> list[tuple[str, Problem, tuple[int, ...]]]:
    """(label, problem, fleet sizes) of the `fronts` suite."""
    seed_map = read_instance(SEED_MAP)
    maps = [
        (f"aguiar16 {m}", Problem.from_instance(seed_map, m), seed_map.fleet.sizes)
        for m in ("grid", "visibility")
    ]
    for n, seed in itertools.product((10, 12, 14), (1, 2)):
        label = f"generated {n} wp {'closed' if seed == 2 else 'open'}"
        maps.append((label, generated_problem(n, seed, seed == 2), (2, 3)))
    return maps


def dynamic_maps() -> list[tuple[str, Problem, tuple[int, ...]]]:
    """(label, problem, fleet sizes) of the `dynamic` suite: the shipped dynamic missions and generated
    ones of 10-14 waypoints with 4 dynamic obstacles (f1, f2 in seconds)."""
    maps = [(f.stem, Problem.from_instance(read_instance(f)), (2, 3)) for f in sorted(DYNAMIC.glob("*.toml"))]
    for n, seed in itertools.product((10, 12, 14), (1, 2)):
        label = f"generated {n} wp dyn {'closed' if seed == 2 else 'open'}"
        maps.append((label, generated_problem(n, seed, seed == 2, dynamic=4), (2, 3)))
    return maps


def fronts_suite(solver: str, params: dict, seconds: float, seeds: int = 10, iterations: int = 1000) -> None:
    print(
        f"fronts: {solver}, {seeds} seeds x {iterations} iterations, hypervolume ratio of the archive to the "
        "exact front (dp), normalised by its ideal and nadir points, reference (1.1, 1.1)"
    )
    print(f"{'map':<28} {'N_v':>3} {'front':>5} {'median ratio':>12} {'worst':>7} {'ms a run':>9}")
    ratios = []
    for label, problem, sizes in front_maps():
        for m in sizes:
            exact = np.array([(a, b) for a, b, _ in get_solver("dp").pareto(problem, m)[0]])
            runs = [
                get_solver(solver, **params).solve(problem, m, "max", Budget(iterations=iterations), seed=k)
                for k in range(seeds)
            ]
            got = [hv_ratio(np.array([problem.objectives(r) for r in res.archive]), exact) for res in runs]
            ratios += got
            _row("fronts", map=label, n_uavs=m, points=len(exact), median=statistics.median(got),
                 worst=min(got), ms=statistics.median(r.wall_time for r in runs) * 1e3)  # fmt: skip
            print(
                f"{label:<28} {m:>3} {len(exact):>5} {statistics.median(got):>12.3f} {min(got):>7.3f} "
                f"{statistics.median(r.wall_time for r in runs) * 1e3:>9.1f}",
                flush=True,
            )
    _row("fronts", summary=True, median=statistics.median(ratios), runs=len(ratios))
    print(f"median ratio {statistics.median(ratios):.3f} over {len(ratios)} runs (goal >= 0.95)")
    large_fronts(solver, params, seeds, iterations, seconds)


LARGE_FRONTS = (25, 30, 35, 40)  # waypoints of the `fronts` suite's maps past dp


def large_fronts(solver: str, params: dict, seeds: int, iterations: int, seconds: float) -> None:
    """Past dp: `bnp`'s exact front within 10 `seconds` (the HV ratio to it), else a bound set within 10
    `seconds` below the pooled archives (each run's certified HV gap, as a share of the bound's HV)."""
    from solvers.bounds.front import bound_set, hypervolume_gap, top_bound

    print(f"past dp: generated open maps, N_v = 3, bnp's exact front within {10 * seconds:g} s, else a "
          f"certified bound set within {10 * seconds:g} s · {machine()}")  # fmt: skip
    print(f"{'map':<28} {'reference':>16} {'median':>8} {'worst':>8}  (HV ratio to the exact front, or "
          "certified HV gap)")  # fmt: skip
    for n in LARGE_FRONTS:
        problem, m = generated_problem(n, 1, False), 3
        runs = [get_solver(solver, **params).solve(problem, m, "max", Budget(iterations=iterations), seed=k)
                for k in range(seeds)]  # fmt: skip
        archives = [np.array([problem.objectives(r) for r in res.archive]) for res in runs]
        points, complete = get_solver("bnp").pareto(problem, m, 10 * seconds)
        if complete:
            exact = np.array([p[:2] for p in points])
            values, kind = [hv_ratio(a, exact) for a in archives], f"exact, {len(exact)} pts"
        else:
            pooled = [r for res in runs for r in res.archive]
            ladder = [problem.objectives(r)[1] * (1 - 1e-7) for r in pooled]
            bounds = bound_set(problem, m, ladder, top_bound(problem, pooled), 10 * seconds)
            values = [hypervolume_gap(a, bounds)["relative_gap"] for a in archives]
            kind = f"bound set, {len(bounds.steps)}"
        _row("fronts-large", map=f"generated {n} wp open", n_uavs=m, reference=kind, exact=complete,
             median=statistics.median(values),
             worst=max(values) if not complete else min(values))  # fmt: skip
        print(f"{f'generated {n} wp open':<28} {kind:>16} {statistics.median(values):>8.4f} "
              f"{max(values) if not complete else min(values):>8.4f}", flush=True)  # fmt: skip


def exact_suite(solver: str, params: dict, seconds: float, maps=None, name: str = "exact") -> None:
    """Gap of one seeded run to the exact optimum (`dp`) for each objective, on the `fronts` maps (or
    `maps`)."""
    print(f"{name}: {solver}, {seconds:g} s a run, gap of f1 (sum) and f2 (max) to the exact optimum (dp)")
    print(f"{'map':<28} {'N_v':>3} {'f1 gap %':>9} {'f2 gap %':>9} {'s (sum)':>8} {'s (max)':>8}")
    gaps: dict[str, list[float]] = {"sum": [], "max": []}
    for label, problem, sizes in maps or front_maps():
        for m in sizes:
            row, times = [], []
            for objective, k in (("sum", 0), ("max", 1)):
                best = get_solver("dp").solve(problem, m, objective)
                res = get_solver(solver, **params).solve(problem, m, objective, Budget(time_limit=seconds))
                rep = validate(problem, res.routes, m, res.f1, res.f2)
                optimum = (best.f1, best.f2)[k]
                gap = ((rep.f1, rep.f2)[k] - optimum) / optimum * 100 if rep.valid else float("nan")
                gaps[objective].append(gap)
                row.append(gap)
                times.append(res.wall_time)
            _row(name, map=label, n_uavs=m, f1_gap=row[0], f2_gap=row[1], s_sum=times[0], s_max=times[1])
            print(
                f"{label:<28} {m:>3} {row[0]:>9.3f} {row[1]:>9.3f} {times[0]:>8.2f} {times[1]:>8.2f}",
                flush=True,
            )
    for objective, values in gaps.items():
        hits = sum(abs(g) < 1e-6 for g in values)
        _row(name, summary=True, objective=objective, median=statistics.median(values), worst=max(values),
             hits=hits, cases=len(values))  # fmt: skip
        print(
            f"{objective}: median gap {statistics.median(values):.3f} %, worst {max(values):.3f} %, "
            f"at the optimum {hits} / {len(values)}"
        )


def limits_suite(solver: str, params: dict, seconds: float, seeds: int = 10) -> None:
    """Constrained search: generated obstacle maps (10-19 tasks, N_v = 3, open routes), a flight-time
    limit of LIMIT_FACTORS x the exact min-max optimum, `seeds` runs each for f1 (sum): the share of runs
    that find a solution within the limit and their f1 gap to the exact constrained optimum (`dp`)."""
    from dataclasses import replace

    print(f"limits: {solver} {params or ''}, {seconds:g} s a run, {seeds} seeds, N_v = 3 · {machine()}")
    print(f"{'map':<26} {'limit':>6} {'feasible':>9} {'median f1 gap %':>16} {'worst %':>8} {'median s':>9}")
    dp, found, gaps = get_solver("dp"), [], []
    for n in LIMIT_MAPS:
        base = generated_problem(n, n, False)
        free = dp.solve(base, 3, "max").f2
        for factor in LIMIT_FACTORS:
            fleet = replace(base.instance.fleet, max_flight_time=factor * free * (1 + 1e-9) / base.speed)
            problem = Problem(replace(base.instance, fleet=fleet), base.costs)
            optimum = dp.solve(problem, 3, "sum").f1
            row, times = [], []
            for seed in range(seeds):
                res = get_solver(solver, **params).solve(problem, 3, "sum", Budget(time_limit=seconds), seed)
                ok = bool(res.routes) and validate(problem, res.routes, 3).valid
                found.append(ok)
                times.append(res.wall_time)
                if ok:
                    row.append((problem.objectives(res.routes)[0] - optimum) / optimum * 100)
            gaps += row
            median = statistics.median(row) if row else float("nan")
            worst = max(row) if row else float("nan")
            label = f"generated {n - 2} tasks (seed {n})"
            _row("limits", map=label, factor=factor, feasible=len(row), runs=seeds, median=median,
                 worst=worst, median_s=statistics.median(times))  # fmt: skip
            print(f"{label:<26} {factor:>6.2f} {len(row):>5} / {seeds} {median:>16.3f} {worst:>8.3f} "
                  f"{statistics.median(times):>9.2f}", flush=True)  # fmt: skip
    median, worst = (statistics.median(gaps), max(gaps)) if gaps else (float("nan"), float("nan"))
    share = 100 * sum(found) / len(found)
    _row("limits", summary=True, feasible_share=share, runs=len(found), median=median, worst=worst)
    print(f"feasible in {share:.1f} % of {len(found)} runs; median f1 gap {median:.3f} % "
          f"(worst {worst:.3f} %) to the exact constrained optimum")  # fmt: skip


def bound_job(file: str, m: int, upper: float, seconds: float) -> dict:
    from solvers.bounds import lower_bound

    inst = read_instance(file)
    problem = Problem.from_instance(inst)
    b = lower_bound(problem, m, upper, seconds)  # its certificate is the independent checker's choice
    return {"instance": inst.name, "m": m, "bound": b.value, "rejected": b.rejected, "unchecked": b.unchecked,
            "time": b.seconds, "check": b.check_seconds}  # fmt: skip


def bounds_suite(refs, seconds: float, n_jobs: int) -> None:
    print(f"certified min-max lower bounds · {seconds:g} s a case · {n_jobs} parallel · {machine()}")
    head = ("instance", "m", "best known", "bound", "gap %", "time s", "check s")
    print(f"{head[0]:<12} {head[1]:>3} {head[2]:>12} {head[3]:>12}" + "".join(f" {h:>7}" for h in head[4:]))
    gaps = []
    with ProcessPoolExecutor(n_jobs) as pool:
        futures = [
            pool.submit(bound_job, f, m, refs[(Path(f).stem, m)].value, seconds)
            for f, m in suite_jobs("mtsplib")
        ]
        for fut in as_completed(futures):
            r = fut.result()
            ref = refs[(r["instance"], r["m"])]
            gap = (ref.value - r["bound"]) / r["bound"] * 100
            gaps.append(gap)
            _row("bounds", instance=r["instance"], m=r["m"], best_known=ref.value, bound=r["bound"],
                 gap=gap, time=r["time"], check=r["check"], rejected=r["rejected"],
                 unchecked=r["unchecked"])  # fmt: skip
            print(
                f"{r['instance']:<12} {r['m']:>3} {ref.value:>12.4f} {r['bound']:>12.4f} {gap:>7.2f} "
                f"{r['time']:>7.1f} {r['check']:>7.1f}"
                + (f"  {r['rejected']} CERTIFICATE(S) REJECTED" if r["rejected"] else "")
                + (f"  ({r['unchecked']} higher too large for the checker)" if r["unchecked"] else ""),
                flush=True,
            )
    _row("bounds", summary=True, median=statistics.median(gaps), worst=max(gaps), cases=len(gaps))
    print(f"median gap {statistics.median(gaps):.2f} %, worst {max(gaps):.2f} % over {len(gaps)} cases")


def main(args) -> int:
    ROWS.clear()
    code = _main(args)
    if getattr(args, "json_out", None):
        write_json(args.json_out, args)
    return code


def _main(args) -> int:
    refs = load_references()
    if "bounds" in args.suite:
        bounds_suite(refs, args.time_limit, args.jobs)
    params = dict(args.param or [])
    if "seed" in args.suite:
        seed_suite(args.solver, params)
    if "fronts" in args.suite:
        fronts_suite(args.solver, params, args.time_limit)
    if "exact" in args.suite:
        exact_suite(args.solver, params, args.time_limit)
    if "limits" in args.suite:
        limits_suite(args.solver, params, args.time_limit)
    if "dynamic" in args.suite:
        exact_suite(args.solver, params, args.time_limit, dynamic_maps(), "dynamic")
    jobs = [job for suite in args.suite if suite in ("mtsplib", "mils200") for job in suite_jobs(suite)]
    if not jobs:
        return 0
    print(
        f"uavbench quality · {args.solver} {params or ''} · {args.time_limit:g} s a run · {args.jobs} "
        f"parallel · {machine()}"
    )
    print(f"{'instance':<12} {'m':>3} {'reference':>12} {'f2':>12} {'gap %':>8} {'time s':>7}")
    gaps = []
    with ProcessPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_job, f, m, args.solver, params, args.time_limit) for f, m in jobs]
        for fut in as_completed(futures):
            r = fut.result()
            ref = refs.get((r["instance"], r["m"]))
            gap = (r["f2"] - ref.value) / ref.value * 100 if ref and r["valid"] else float("nan")
            if ref and r["valid"]:
                gaps.append(gap)
            mark = "*" if ref and ref.proven else " "
            _row("gaps", instance=r["instance"], m=r["m"], reference=ref.value if ref else None,
                 proven=bool(ref and ref.proven), f2=r["f2"], gap=gap, time=r["time"],
                 valid=r["valid"])  # fmt: skip
            print(
                f"{r['instance']:<12} {r['m']:>3} {ref.value if ref else float('nan'):>11.4f}{mark} "
                f"{r['f2']:>12.4f} {gap:>8.2f} {r['time']:>7.1f}" + ("" if r["valid"] else "  INVALID"),
                flush=True,
            )
    if gaps:
        _row("gaps", summary=True, median=statistics.median(gaps), worst=max(gaps), runs=len(gaps))
        print(
            f"median gap {statistics.median(gaps):.2f} %, worst {max(gaps):.2f} % over {len(gaps)} runs "
            "(* = proven optimal reference)"
        )
    return 0
