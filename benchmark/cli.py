"""The `uavbench` command line (also `python -m benchmark`).

Bad input (a file, a field, an option) prints one line `SOURCE: FIELD: REASON` and exits 2.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from solvers.errors import InputError
from solvers.instance import MAX_UAVS, MODELS
from solvers.interface import OBJECTIVES, Budget
from solvers.problem import Problem
from solvers.registry import SOLVERS, exact_front, get_solver
from solvers.validator import validate

from . import __version__
from .library.readers import read_instance
from .runner.experiment import MAX_ITERATIONS, MAX_SECONDS


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def _number(kind, least: float, most: float, open_below: bool = False):
    """An option's value of `kind` in [least, most] ((least, most] if `open_below`): every numeric option
    is bounded on both sides, so no typo reaches arithmetic that overflows or work that never ends."""
    noun = "an integer" if kind is int else "a number"

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {noun}: {text!r}") from None
        if value != value or (value <= least if open_below else value < least) or value > most:
            side = "(" if open_below else "["
            raise argparse.ArgumentTypeError(f"must lie in {side}{least:g}, {most:g}], got {text}")
        return value

    return parse


def _positive(kind, most: float):
    return _number(kind, 0, most, open_below=True)


def _nonnegative(kind, most: float):
    return _number(kind, 0, most)


def _origin(text: str) -> tuple[float, float, float]:
    """LAT,LON[,ALT]: degrees, degrees, metres above mean sea level."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON[,ALT] in numbers") from None
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected LAT,LON[,ALT]")
    if not -90 <= values[0] <= 90 or not -180 <= values[1] <= 180:
        raise argparse.ArgumentTypeError(
            f"{text!r}: latitude within ±90°, longitude within ±180°, in that order"
        )
    return (values[0], values[1], values[2] if len(values) == 3 else 0.0)


def _folder(text: str) -> str:
    """A folder to write into: made if missing, but its parent must exist (checked before any work)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, not a folder")
    if not path.resolve().parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such folder {str(path.parent)!r}")
    return text


def _tiles(text: str) -> str:
    """A base-map tile URL (http or https, with {z}, {x} and {y}) or `none`."""
    if text == "none":
        return text
    if not text.startswith(("http://", "https://")) or not all(k in text for k in ("{z}", "{x}", "{y}")):
        raise argparse.ArgumentTypeError(f"{text!r}: an http(s) URL with {{z}}, {{x}} and {{y}}, or none")
    return text


def _scheduler(text: str) -> str:
    """A Dask scheduler address: [tcp:// or tls://]HOST:PORT."""
    import re

    match = re.fullmatch(r"(?:(?:tcp|tls)://)?([A-Za-z0-9.\-]+|\[[0-9A-Fa-f:]+\]):(\d{1,5})", text)
    if match is None or not 0 < int(match.group(2)) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r}: a scheduler address tcp://HOST:PORT is needed")
    return text


def _output_file(*suffixes: str):
    """A file to write: its folder must exist (checked before any work), its suffix one of `suffixes`."""

    def parse(text: str) -> str:
        path = Path(text)
        if suffixes and path.suffix.lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"{text}: the file name must end in {' or '.join(suffixes)}")
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: is a folder, not a file")
        if not path.resolve().parent.is_dir():
            raise argparse.ArgumentTypeError(f"{text}: no such folder {str(path.parent)!r}")
        return text

    return parse


@contextlib.contextmanager
def _library_output_to_stderr():
    """While solvers run, whatever a library prints (banners, logs, even from C) goes to stderr, so
    that stdout carries one JSON document."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def cmd_check(args) -> int:
    failed = 0
    for file in args.files:
        try:
            inst = read_instance(file)
            problem = Problem.from_instance(inst)  # builds the cost model: reachability of every waypoint
            _ = problem.timed  # and in time: what `solve` builds on a dynamic mission (waypoints' grid nodes)
        except InputError as e:
            print(e, file=sys.stderr)
            failed += 1
            continue
        print(
            f"{file}: ok ({inst.n} waypoints, {len(inst.obstacles)} obstacles"
            + (f" and {len(inst.dynamic)} dynamic" if inst.dynamic else "")
            + f", {inst.model} model, fleet sizes {list(inst.fleet.sizes)})"
            + "".join(f"\n  assumed: {d}" for d in inst.defaults)
        )
    return 2 if failed else 0


def cmd_costs(args) -> int:
    inst = read_instance(args.file)
    problem = Problem.from_instance(inst, args.model)
    m = problem.matrix
    if args.json:
        print(json.dumps({"ids": list(inst.ids), "matrix": np.round(m, 9).tolist()}))
    else:
        cells = [[f"{v:.4f}" for v in row] for row in m]
        width = 1 + max(len(c) for c in [*map(str, inst.ids), *(c for row in cells for c in row)])
        print(" " * width + "".join(f"{i:>{width}}" for i in inst.ids))  # at least one space between columns
        for i, row in zip(inst.ids, cells):
            print(f"{i:>{width}}" + "".join(f"{c:>{width}}" for c in row))
    return 0


def cmd_solve(args) -> int:
    with _library_output_to_stderr() if args.json else contextlib.nullcontext():
        inst = read_instance(args.file)
        solver = get_solver(args.solver, **dict(args.param or []))
        problem = Problem.from_instance(inst, args.model, balance=args.balance)
        if args.bound:
            _static_for_bounds(problem, args.file)
        budget = Budget(time_limit=args.time_limit, iterations=args.iterations)
        result = solver.solve(problem, args.uavs, args.objective, budget, args.seed)
        report = validate(problem, result.routes, args.uavs, result.f1, result.f2)
        certified = strict = None
        if args.bound:
            from solvers.bounds import lower_bound

            upper = report.f2 if report.valid else None
            bound = lower_bound(problem, args.uavs, upper, args.bound)
            certified, strict = bound.value, bound.strict
    out = {
        "instance": inst.name,
        "solver": args.solver,
        "model": problem.costs.name,
        "n_uavs": args.uavs,
        "objective": args.objective,
        "status": result.status,
        "f1": report.f1,
        "f2": report.f2,
        "t_max": report.t_max,
        "dynamic": problem.dynamic,  # f1, f2 in seconds (sum of arrivals, makespan)
        "arrivals": report.arrivals,
        "distances": report.route_lengths,
        "hovers": report.hovers,
        "energies_wh": [e / 3600 for e in report.energies],
        "bound": result.bound,
        "gap": result.info.get("gap"),
        "routes": problem.to_ids(result.routes),
        "wall_time": result.wall_time,
        "setup_time": result.setup_time,
        "valid": report.valid,
        "violations": report.violations,
        "certified_bound": certified,  # --bound: every solution has f2 above it (>= unless strict)
        "certified_strict": strict,
        "certified_gap": None
        if certified is None or not report.valid
        else (report.f2 - certified) / certified,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{inst.name} · {args.solver} · {problem.costs.name} model · N_v = {args.uavs} · "
            f"objective {args.objective} · status {result.status} · {result.wall_time * 1e3:.1f} ms "
            f"(+ {result.setup_time * 1e3:.0f} ms one-off setup)"
        )
        unit = "s" if problem.dynamic else "m"
        print(f"f1 = {report.f1:.4f} {unit}   f2 = {report.f2:.4f} {unit}   T_max = {report.t_max:.2f} s")
        if certified is not None:
            gap = (
                ""
                if out["certified_gap"] is None
                else f": at most {100 * out['certified_gap']:.2f} % above it"
            )
            print(f"certified: every solution has f2 {'>' if strict else '>='} {certified:.4f} m{gap}")
        for u, route in enumerate(out["routes"], 1):
            k = u - 1
            flown = f"{report.route_lengths[k]:.4f} m" if k < len(report.route_lengths) else ""
            if problem.dynamic and k < len(report.arrivals):
                flown = f"arrives {report.arrivals[k]:.4f} s, {flown}, hover {report.hovers[k]:.2f} s"
            if k < len(report.energies):
                flown += f", {report.energies[k] / 3600:.4f} Wh"
            print(f"  UAV {u}: {' '.join(map(str, route))}   ({flown})")
        print("valid" if report.valid else "INVALID:\n  " + "\n  ".join(report.violations))
    if args.plot:
        from .report.plot import plot_routes

        plot_routes(
            problem,
            result.routes,
            args.plot,
            f"{inst.name} · {args.solver} · N_v={args.uavs} · f1={report.f1:.2f} f2={report.f2:.2f}",
        )
    if args.export:
        _export(problem, result.routes if report.valid else [], args, quiet=args.json)
    return 0 if report.valid else 1


def _export(problem: Problem, routes, args, quiet: bool) -> None:
    """--export: the flight plans of valid routes (read back and checked by `export_plans`)."""
    from .geo.plans import export_plans

    files = export_plans(problem, routes, args.export, args.origin, args.margin)
    if not quiet:
        clear = "every segment clear" + (", on its timing too" if problem.dynamic else "")
        print(f"exported {len(files)} files to {args.export} (plans read back: {clear})")


def _static_for_bounds(problem: Problem, source) -> None:
    if problem.dynamic:
        raise InputError(source, "obstacles", "certified bounds are for static missions (f2 in metres); "
                         "this one has dynamic obstacles (f2 in seconds)")  # fmt: skip


def cmd_bound(args) -> int:
    from solvers.bounds import checker, lower_bound
    from solvers.bounds.master import _Pool

    inst = read_instance(args.file)
    problem = Problem.from_instance(inst, args.model)
    _static_for_bounds(problem, args.file)
    if args.check:
        claim = checker.read(args.check)
        verdict = checker.verify(problem, claim, args.check, args.uavs)
        if verdict.proved:
            bound = float(claim.bound)
            what = f"has f2 > {bound:.6f} m" if claim.f1 is None else (
                f"and f2 <= {bound:.6f} m has f1 > {float(claim.f1):.6f} m")  # fmt: skip
            print(f"{args.check}: valid: every solution with N_v = {args.uavs} {what} ({verdict.reason})")
            return 0
        witness = ""
        if verdict.witness:
            ids = [problem.ids[problem.tasks[k]] for k in verdict.witness]
            witness = (
                f"; route {' '.join(map(str, [problem.ids[problem.start], *ids, problem.ids[problem.end]]))}"
            )
        print(f"{args.check}: INVALID: {verdict.reason}{witness}")
        return 1
    with _library_output_to_stderr():
        upper, solver = args.upper, None
        if upper is None:
            solver = args.solver
            found = get_solver(solver).solve(problem, args.uavs, "max", Budget(time_limit=args.solver_time))
            report = validate(problem, found.routes, args.uavs)
            upper = report.f2 if report.valid else None
        if upper is not None and upper < problem.round_trip * (1 - 1e-6):  # 1e-6: a printed value's rounding
            raise InputError(  # only --upper can be below it: a solver's valid f2 never is
                "--upper",
                "upper",
                f"{upper:g} is below the round-trip bound {problem.round_trip:.6g}: no solution has so short "
                "a longest route (pass the f2 of a real solution)",
            )
        pool = _Pool(problem)  # columns, cuts and neighbourhoods: the branching starts from the bound's
        result = lower_bound(problem, args.uavs, upper, args.time_limit, args.resolution, pool=pool)
        tree = _branch_for_proof(problem, args, upper, result, pool) if args.branch else None
    if args.certificate and result.certificate:
        provenance = {"instance": str(args.file), "model": problem.costs.name}
        dataclasses.replace(result.certificate, **provenance).save(args.certificate)
    gap = None if upper is None else (upper - result.value) / result.value * 100
    out = {
        "instance": inst.name,
        "model": problem.costs.name,
        "n_uavs": args.uavs,
        "bound": result.value,
        "certified": result.certificate is not None,
        "strict": result.strict,  # f2 > bound (a certificate); else f2 >= bound (the round-trip bound)
        "round_trip": result.round_trip,
        "upper": upper,
        "upper_from": solver or "--upper",
        "certified_gap_pct": gap,
        # a proof: the certificate at upper (1 - 1e-9) and the routes of upper, both checked in this run
        "proven_optimal": solver is not None and upper is not None and result.proves(upper),
        "seconds": result.seconds,
        "check_seconds": result.check_seconds,
        "rejected": result.rejected,
        "unchecked": result.unchecked,  # higher certificates too large for the checker, not used
        "steps": len(result.steps),
        "branch": tree,  # --branch: the proof tree's search at upper (1 - 1e-9)
    }
    if args.json:
        print(json.dumps(out))
        return 0
    kind = (
        f"certificate (column generation), accepted by the checker in {result.check_seconds:.1f} s"
        if result.certificate
        else "round-trip bound max_k c(s,k)+c(k,e)"
    )
    print(f"{inst.name} · {problem.costs.name} model · N_v = {args.uavs}")
    sign = ">" if result.strict else ">="
    print(f"f2 {sign} {result.value:.4f} m  ({kind}; {len(result.steps)} steps, {result.seconds:.1f} s)")
    if result.rejected:
        print(f"warning: the checker rejected {result.rejected} higher certificate(s) of the fast pricing "
              "(a bug worth reporting)")  # fmt: skip
    if result.unchecked:
        print(f"note: {result.unchecked} higher certificate(s) were too large for the independent checker "
              "(its label limit), so the bound is the highest one it could check")  # fmt: skip
    if upper is not None:
        print(f"f2 of {out['upper_from']}: {upper:.4f} m  -> at most {gap:.2f} % above the optimum")
        if result.proves(upper):
            if solver:
                print(f"optimal: f2 = {upper:.6f} m is the optimum to 1e-9")
            else:
                print(f"f2 > {upper:.6f} m (1 - 1e-9): --upper is the optimum if a solution reaches it")
    if tree:
        print(f"branch-and-price at {tree['bound']:.6f} m: {tree['outcome']} ({tree['nodes']} nodes, "
              f"{tree['seconds']:.1f} s)")  # fmt: skip
    if args.certificate and result.certificate:
        print(f"certificate: {args.certificate} (uavbench bound FILE --uavs {args.uavs} --check it)")
    return 0


def _branch_for_proof(problem, args, upper, result, pool) -> dict | None:
    """--branch: when the bound does not prove `upper` optimal, branch-and-price at T = upper (1 - 1e-9)
    for a proof tree; accepted by the checker, it becomes the result's certificate."""
    from solvers.bounds.branch import proof_tree
    from solvers.bounds.certificate import judge
    from solvers.bounds.master import proof_bound

    if upper is None or result.proves(upper):
        return None
    bound = proof_bound(upper)  # the T at which lower_bound tries its own proof
    t0 = time.perf_counter()
    cert, routes, nodes = proof_tree(problem, args.uavs, bound, args.branch, pool)
    out = {"bound": float(bound), "nodes": nodes, "outcome": "timeout", "check_seconds": 0.0}
    if routes is not None:
        out["outcome"] = (
            f"a solution with f2 = {problem.objectives(routes)[1]:.6f} m <= T: --upper is not optimal"
        )
    elif cert is not None:
        t1 = time.perf_counter()
        kind, reason = judge(problem, cert)
        out["check_seconds"] = time.perf_counter() - t1
        out["outcome"] = {"accepted": "proof tree accepted by the checker", "wrong": f"REJECTED: {reason}",
                          "beyond": f"too large for the checker: {reason}"}[kind]  # fmt: skip
        if kind == "accepted":
            result.certificate, result.value = cert, float(bound)
            out["leaves"] = sum("arc" not in n for n in cert.tree)
    out["seconds"] = time.perf_counter() - t0
    return out


def cmd_front(args) -> int:
    """The (f1, f2) front: exact with a solver that has one (dp, bnp, ilp-*), else the solver's archive
    with a certified bound set below it (`solvers.bounds.front`)."""
    from solvers.bounds.front import bound_set, hypervolume_gap, top_bound

    from .report.analysis import nondominated

    with _library_output_to_stderr() if args.json else contextlib.nullcontext():
        inst = read_instance(args.file)
        problem = Problem.from_instance(inst, args.model)
        solver = get_solver(args.solver)
        t0 = time.perf_counter()
        if exact_front(args.solver):
            points, exact = solver.pareto(problem, args.uavs, args.time_limit)
            solutions = [routes for _, _, routes in points]
        else:
            found = solver.solve(problem, args.uavs, "max", Budget(time_limit=args.time_limit), args.seed)
            solutions, exact = found.archive or ([found.routes] if found.routes else []), False
        seconds = time.perf_counter() - t0
        reports = [validate(problem, routes, args.uavs) for routes in solutions]
        bad = [r for r in reports if not r.valid]
        if bad:  # never trust a solver's front: every point is re-measured
            raise InputError(
                args.solver, "front", f"a solution of its front is invalid: {bad[0].violations[0]}"
            )
        front = nondominated(np.array([(r.f1, r.f2) for r in reports])) if reports else np.zeros((0, 2))
        steps, gap, bounds = [], None, None
        if not exact and args.bound_time > 0 and reports and not problem.dynamic:
            ladder = [f2 * (1 - 1e-7) for _, f2 in front]  # just below each point: its corner meets it
            bounds = bound_set(problem, args.uavs, ladder, top_bound(problem, solutions), args.bound_time)
            steps, gap = bounds.steps, hypervolume_gap(front, bounds)
    out = {"instance": inst.name, "model": problem.costs.name, "n_uavs": args.uavs, "solver": args.solver,
           "front": front.tolist(), "exact": bool(exact), "bound_set": [list(s) for s in steps],
           "f2_lower": None if bounds is None else bounds.lowest, "hv_gap": gap, "seconds": seconds,
           "f1_beyond": None if bounds is None else bounds.beyond,
           "bound_seconds": None if bounds is None else bounds.seconds,
           "check_seconds": None if bounds is None else bounds.check_seconds,
           "unchecked": None if bounds is None else bounds.unchecked}  # fmt: skip
    if args.json:
        print(json.dumps(out))
        return 0
    unit = "s" if problem.dynamic else "m"
    kind = "exact front (proven)" if exact else "front (not proven)"
    print(f"{inst.name} · {args.solver} · {problem.costs.name} model · N_v = {args.uavs} · {kind}, "
          f"{len(front)} points, {seconds:.1f} s")  # fmt: skip
    print(f"  {'f1 (' + unit + ')':>14} {'f2 (' + unit + ')':>14}")
    for f1, f2 in front:
        print(f"  {f1:14.4f} {f2:14.4f}")
    if bounds is not None:
        print(f"bound set ({len(steps)} certificates accepted by the independent checker, found in "
              f"{bounds.seconds:.1f} s, checked in {bounds.check_seconds:.1f} s, {bounds.unchecked} left "
              f"out unchecked; no solution has f2 <= {bounds.lowest:.4f} m):")  # fmt: skip
        for t, f in steps:
            print(f"  f2 <= {t:.4f} m  =>  f1 > {f:.4f} m")
        past = steps[-1][0] if steps else bounds.lowest
        if bounds.beyond is not None:
            print(
                f"  f2 >  {past:.4f} m  =>  f1 > {bounds.beyond:.4f} m (the top: past it f2 changes nothing)"
            )
        else:
            print(f"  f2 >  {past:.4f} m  =>  f1 > {past:.4f} m (only f1 >= f2: the top was not certified)")
        if gap["relative_gap"] is not None:
            print(f"certified hypervolume gap: at most {100 * gap['relative_gap']:.2f} % of the bound's "
                  "hypervolume separates this front from the true one")  # fmt: skip
    return 0


def cmd_perf(args) -> int:
    from .perf import main as perf_main

    return perf_main(args)


def cmd_quality(args) -> int:
    from .quality import main as quality_main

    return quality_main(args)


def cmd_bench(args) -> int:
    from .runner.run import run
    from .runner.summary import print_summary

    if args.scheduler is not None and args.executor != "dask":
        raise InputError("--scheduler", "", "a Dask scheduler is used only with --executor dask")

    name, db = run(
        args.experiment,
        args.executor,
        args.jobs,
        args.scheduler,
        args.force,
        args.results,
        progress=not args.no_progress,
    )
    print_summary(db, name)
    return 0


def cmd_report(args) -> int:
    from .report import write_report

    index = write_report(args.experiment, args.results, args.out)
    print(f"report: {index}")
    return 0


def cmd_export(args) -> int:
    from .runner.run import experiment_store
    from .runner.store import JSON_COLUMNS

    df = experiment_store(args.experiment, args.results).frame(args.experiment)
    for col in JSON_COLUMNS:  # nested fields as JSON text: every reader can load them
        df[col] = df[col].map(json.dumps)
    out = args.out or f"{args.experiment}.{args.format}"
    if args.format == "csv":
        df.to_csv(out, index=False)
    else:
        df.to_parquet(out, index=False)
    print(f"{len(df)} rows -> {out}")
    return 0


def cmd_export_plan(args) -> int:
    """The flight plans of one stored result: by --key, else the best valid one matching the filters."""
    from .runner.run import experiment_store

    df = experiment_store(args.experiment, args.results).frame(args.experiment)
    df = df[df["valid"].astype(bool) & df["routes"].map(bool)]
    for column, value in (("key", args.key), ("instance_name", args.instance), ("solver", args.solver),
                          ("n_uavs", args.uavs), ("objective", args.objective)):  # fmt: skip
        if value is not None:
            df = df[df[column] == value]
    if df.empty:
        raise InputError(args.experiment, "results", "no valid stored result matches the filters")
    row = df.sort_values(["f1" if args.objective == "sum" else "f2", "wall_time"]).iloc[0]
    inst = read_instance(row["instance"])
    problem = Problem.from_instance(inst, row["model"])
    try:
        routes = problem.from_ids(row["routes"])
    except KeyError:
        raise InputError(
            row["instance"], "waypoints", "the file no longer has the stored routes' ids"
        ) from None
    print(f"{row['key']}: {row['instance_name']} · {row['solver']} · N_v = {row['n_uavs']} · "
          f"f1 = {row['f1']:.4f} m · f2 = {row['f2']:.4f} m")  # fmt: skip
    _export(problem, routes, args, quiet=False)
    return 0


def cmd_plan(args) -> int:
    import threading
    import webbrowser

    import uvicorn

    from .planner.app import OSM_TILES, Planner, create_app
    from .planner.mission import from_instance

    mission, origin = None, None
    if args.file:
        inst = read_instance(args.file)
        Problem.from_instance(inst)  # the same checks as `uavbench check`, before the page opens
        mission, origin = from_instance(inst), inst.origin
    folder = Path(args.workdir or (Path(args.file).resolve().parent if args.file else Path.cwd()))
    folder.mkdir(exist_ok=True)
    tiles = OSM_TILES if args.tiles is None else None if args.tiles == "none" else args.tiles
    planner = Planner(mission, origin, folder, tiles)
    planner.warm()
    url = f"http://127.0.0.1:{args.port}/"
    print(f"uavbench planner on {url} (writes only inside {folder}; Ctrl-C stops it)", flush=True)
    if not args.no_browser:
        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    uvicorn.run(create_app(planner, args.port), host="127.0.0.1", port=args.port, log_level="warning")
    return 0


def cmd_gppc(args) -> int:
    from .gppc import main

    return main(args)


def cmd_generate(args) -> int:
    from .library.generate import generate

    w, h = args.map
    text = generate(
        args.waypoints,
        args.obstacles,
        args.seed,
        args.layout,
        w,
        h,
        args.closed,
        tuple(args.fleet),
        args.dynamic,
        args.gates,
    )
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
        inst = read_instance(args.out)  # check what was written, reachability included
        problem = Problem.from_instance(inst)
        if problem.dynamic:
            problem.timed  # noqa: B018 -- builds the legs: every waypoint's node clear at all times
        print(f"{args.out}: {inst.n} waypoints, {len(inst.obstacles)} obstacles, {len(inst.dynamic)} dynamic")
    else:
        sys.stdout.write(text)
    return 0


def _map_size(text: str) -> tuple[float, float]:
    parts = text.lower().replace("×", "x").split("x")
    try:
        w, h = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH in metres, e.g. 100x80, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"map sides must be positive, got {text!r}")
    return w, h


def cmd_worker(args) -> int:
    from .runner.worker import worker_main

    return worker_main()


def _param(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="uavbench", description="Exact-vs-heuristic benchmark harness for multi-UAV routing.")
    p.add_argument("--version", action="version", version=f"uavbench {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    c = sub.add_parser("check", help="validate instance files (exit 2 on the first bad field of each)")
    c.add_argument("files", nargs="+", metavar="FILE")
    c.set_defaults(run=cmd_check)

    c = sub.add_parser("costs", help="print the waypoint-to-waypoint cost matrix")
    c.add_argument("file", metavar="FILE")
    c.add_argument("--model", choices=MODELS, help="cost model (default: the file's)")
    c.add_argument("--json", action="store_true", help='print {"ids": [...], "matrix": [[...]]}')
    c.set_defaults(run=cmd_costs)

    c = sub.add_parser("solve", help="solve one instance with one solver and validate the routes")
    c.add_argument("file", metavar="FILE")
    c.add_argument(
        "--solver", required=True, help=f"solver name ({', '.join(sorted(SOLVERS))}, or a plug-in's)"
    )
    c.add_argument("--uavs", type=_positive(int, MAX_UAVS), required=True, help="fleet size N_v")
    c.add_argument(
        "--objective", choices=OBJECTIVES, default="sum", help="sum = f1 (eq. 2), max = f2 (eq. 3)"
    )
    c.add_argument("--model", choices=MODELS, help="cost model (default: the file's)")
    c.add_argument("--seed", type=_nonnegative(int, 2**63 - 1), default=0)
    c.add_argument(
        "--time-limit", type=_positive(float, MAX_SECONDS), metavar="T", help="wall-clock budget in seconds"
    )
    c.add_argument(
        "--iterations", type=_positive(int, MAX_ITERATIONS), metavar="N", help="iteration budget (ACO)"
    )
    c.add_argument(
        "--param",
        type=_param,
        action="append",
        metavar="KEY=VALUE",
        help="solver parameter, e.g. --param q0=0.8 (repeatable)",
    )
    c.add_argument("--balance", action="store_true", help="enforce eq. 9: f1 >= (N_v / 2) f2")
    c.add_argument(
        "--bound",
        type=_positive(float, MAX_SECONDS),
        metavar="SECONDS",
        help="also certify a lower bound on f2 (uavbench bound) within SECONDS",
    )
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument(
        "--export",
        type=_folder,
        metavar="DIR",
        help="write flight plans into DIR: AutoLoad<k>.plan, uav<k>.waypoints, routes.geojson, routes.kml",
    )
    c.add_argument(
        "--origin", type=_origin, metavar="LAT,LON[,ALT]", help="--export: origin of a metric mission"
    )
    c.add_argument(
        "--margin",
        type=_nonnegative(float, 1e5),
        default=0.0,
        metavar="M",
        help="--export: paths M m off obstacles",
    )
    c.add_argument(
        "--plot",
        type=_output_file(".png", ".pdf", ".svg"),
        metavar="FILE.png",
        help="draw the map and the routes",
    )
    c.set_defaults(run=cmd_solve)

    c = sub.add_parser("bound", help="a certified lower bound on the min-max objective f2 (with certificate)")
    c.add_argument("file", metavar="FILE")
    c.add_argument("--uavs", type=_positive(int, MAX_UAVS), required=True, help="fleet size N_v")
    c.add_argument("--model", choices=MODELS, help="cost model (default: the file's)")
    c.add_argument(
        "--time-limit", type=_positive(float, MAX_SECONDS), default=120.0, metavar="T", help="seconds (120)"
    )
    c.add_argument(
        "--upper", type=_positive(float, 1e12), metavar="F2", help="a known solution's f2 (else --solver's)"
    )
    c.add_argument("--solver", default="aco-ls", help="heuristic for the upper value (default: aco-ls)")
    c.add_argument("--solver-time", type=_positive(float, MAX_SECONDS), default=5.0, metavar="T")
    c.add_argument(
        "--resolution",
        type=_positive(int, 10**6),
        default=4000,
        help="resource units per T (4000; x4 to refine)",
    )
    c.add_argument("--certificate", type=_output_file(".json"), metavar="FILE.json", help="write it here")
    c.add_argument(
        "--branch",
        type=_positive(float, MAX_SECONDS),
        metavar="T",
        help="then, unless proven, T seconds of branch-and-price at --upper (1 - 1e-9) for a proof tree",
    )
    c.add_argument(
        "--check", metavar="FILE.json", help="judge a certificate (the independent checker; exit 0 / 1 / 2)"
    )
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(run=cmd_bound)

    c = sub.add_parser(
        "front", help="the (f1, f2) Pareto front: exact (dp, bnp, ilp-*) or bounded (certified)"
    )
    c.add_argument("file", metavar="FILE")
    c.add_argument("--uavs", type=_positive(int, MAX_UAVS), required=True, help="fleet size N_v")
    c.add_argument("--model", choices=MODELS, help="cost model (default: the file's)")
    c.add_argument("--solver", default="bnp", help="dp, bnp, ilp-*: the exact front; any other: its archive")
    c.add_argument(
        "--time-limit", type=_positive(float, MAX_SECONDS), default=120.0, metavar="T", help="seconds (120)"
    )
    c.add_argument("--bound-time", type=_nonnegative(float, MAX_SECONDS), default=120.0, metavar="T",
                   help="seconds for the bound set under a front not proven (120; 0: none)")  # fmt: skip
    c.add_argument("--seed", type=_nonnegative(int, 2**63 - 1), default=0, help="the heuristic's seed")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(run=cmd_front)

    c = sub.add_parser("perf", help="performance benchmarks (what `make perf` runs)")
    c.add_argument(
        "--repeats", type=_positive(int, 1000), default=5, help="runs per figure; medians are reported"
    )
    c.add_argument(
        "--exact-limit",
        type=_positive(float, MAX_SECONDS),
        default=60.0,
        metavar="T",
        help="seconds per solve in the exact-frontier table (default 60)",
    )
    c.add_argument(
        "--exact-instances",
        type=_positive(int, 1000),
        default=5,
        metavar="K",
        help="random instances per size in the exact-frontier table; medians are reported (default 5)",
    )
    c.add_argument(
        "--only",
        action="append",
        choices=("aco", "dp", "dynamic", "colony", "candidates", "frontier", "grid"),
        help="run only these tables (repeatable; default: all)",
    )
    c.add_argument(
        "--json-out",
        type=_output_file(".json"),
        metavar="FILE.json",
        help="also write the tables' numbers, command, machine, commit and date as JSON",
    )
    c.set_defaults(run=cmd_perf)

    c = sub.add_parser("quality", help="min-max gaps of a solver to the best known values (a benchmark)")
    c.add_argument("--solver", default="ortools", help="solver name (default: ortools)")
    c.add_argument(
        "--suite",
        action="append",
        choices=("mtsplib", "mils200", "seed", "fronts", "exact", "bounds", "limits", "dynamic"),
        required=True,
    )
    c.add_argument(
        "--time-limit", type=_positive(float, MAX_SECONDS), default=10.0, metavar="T", help="seconds a run"
    )
    c.add_argument(
        "-j", "--jobs", type=_positive(int, 1024), default=2, help="parallel processes (default 2)"
    )
    c.add_argument("--param", type=_param, action="append", metavar="KEY=VALUE", help="solver parameter")
    c.add_argument(
        "--json-out",
        type=_output_file(".json"),
        metavar="FILE.json",
        help="also write the printed rows, command, machine, commit and date as JSON",
    )
    c.set_defaults(run=cmd_quality)

    c = sub.add_parser("bench", help="run an experiment into the results store (what `make bench` runs)")
    c.add_argument(
        "experiment",
        nargs="?",
        default="default",
        help="experiment name in benchmark/experiments/ or a TOML file (default: default)",
    )
    c.add_argument("-j", "--jobs", type=_positive(int, 1024), help="jobs at a time (default: all cores)")
    c.add_argument("--executor", choices=("local", "dask"), default="local")
    c.add_argument(
        "--scheduler",
        type=_scheduler,
        metavar="tcp://HOST:PORT",
        help="an existing Dask scheduler (with --executor dask)",
    )
    c.add_argument("--force", action="store_true", help="rerun jobs already stored")
    c.add_argument("--results", metavar="DIR", help="results folder (default: results/ or $UAVBENCH_RESULTS)")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(run=cmd_bench)

    c = sub.add_parser("report", help="write the HTML report of an experiment from the results store")
    c.add_argument("experiment", nargs="?", default="default")
    c.add_argument("--results", metavar="DIR", help="results folder (default: results/ or $UAVBENCH_RESULTS)")
    c.add_argument("--out", metavar="DIR", help="output folder (default: reports/EXPERIMENT)")
    c.set_defaults(run=cmd_report)

    c = sub.add_parser("export", help="write an experiment's results as CSV or Parquet")
    c.add_argument("--experiment", default="default")
    c.add_argument("--format", choices=("csv", "parquet"), default="csv")
    c.add_argument("--out", type=_output_file(".csv", ".parquet"), metavar="FILE")
    c.add_argument("--results", metavar="DIR")
    c.set_defaults(run=cmd_export)

    c = sub.add_parser("export-plan", help="write the flight plans of a stored result (see solve --export)")
    c.add_argument("export", metavar="DIR", type=_folder, help="folder for the plans (made if missing)")
    c.add_argument("--experiment", default="default")
    c.add_argument("--results", metavar="DIR")
    c.add_argument("--key", help="the result's key (uavbench export lists them)")
    c.add_argument("--instance", help="instance name")
    c.add_argument("--solver")
    c.add_argument("--uavs", type=_positive(int, MAX_UAVS))
    c.add_argument("--objective", choices=OBJECTIVES, help="also the order: the least f2 (max) or f1 (sum)")
    c.add_argument("--origin", type=_origin, metavar="LAT,LON[,ALT]", help="origin of a metric mission")
    c.add_argument(
        "--margin", type=_nonnegative(float, 1e5), default=0.0, metavar="M", help="paths M m off obstacles"
    )
    c.set_defaults(run=cmd_export_plan)

    c = sub.add_parser("plan", help="the mission planner in the browser (a local server on 127.0.0.1)")
    c.add_argument("file", metavar="FILE", nargs="?", help="a mission to start from (any instance format)")
    c.add_argument("--port", type=_positive(int, 65535), default=8765)
    c.add_argument("--no-browser", action="store_true", help="do not open the page")
    c.add_argument(
        "--tiles",
        type=_tiles,
        metavar="URL|none",
        help="base-map tiles of a geographic mission, {z}/{x}/{y} in the URL (default: OpenStreetMap); "
        "none: a blank grid",
    )
    c.add_argument(
        "--workdir",
        type=_folder,
        metavar="DIR",
        help="the one folder the page may write into (default: the mission's folder, or here)",
    )
    c.set_defaults(run=cmd_plan)

    c = sub.add_parser("generate", help="write a seeded random mission (TOML) with every waypoint reachable")
    c.add_argument("--waypoints", type=_positive(int, 20_000), required=True, metavar="N")
    c.add_argument(
        "--obstacles",
        type=_nonnegative(int, 1000),
        default=0,
        metavar="K",
        help="walls and polygons, alternating",
    )
    c.add_argument("--seed", type=_nonnegative(int, 2**63 - 1), default=0)
    c.add_argument("--layout", choices=("uniform", "clustered"), default="uniform")
    c.add_argument("--map", type=_map_size, default=(100.0, 100.0), metavar="WxH", help="map size in metres")
    c.add_argument("--closed", action="store_true", help="end depot = start depot")
    c.add_argument("--fleet", type=_positive(int, MAX_UAVS), nargs="+", default=[2, 4], metavar="N_V")
    c.add_argument(
        "--dynamic",
        type=_nonnegative(int, 1000),
        default=0,
        metavar="K",
        help="dynamic obstacles: blinking, moving",
    )
    c.add_argument(
        "--gates",
        type=_nonnegative(int, 1000),
        default=0,
        metavar="G",
        help="walls across the map, each with a door a dynamic obstacle shuts twice",
    )
    c.add_argument(
        "--out",
        type=_output_file(".toml"),
        metavar="FILE",
        help="write here (and check it) instead of stdout",
    )
    c.set_defaults(run=cmd_generate)

    c = sub.add_parser(
        "gppc", help="check the leg planner against the GPPC dynamic start kit's optimal costs"
    )
    c.add_argument("scenario", help="the kit's scenario (.scen, its patch file beside it)")
    c.add_argument(
        "--queries", type=_positive(int, 10**9), default=None, metavar="N", help="only the first N queries"
    )
    c.set_defaults(run=cmd_gppc)

    c = sub.add_parser("worker")  # the runner's isolated job process: no help, so not listed
    c.set_defaults(run=cmd_worker)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except InputError as e:
        print(e, file=sys.stderr)
        return 2
    except OSError as e:  # a file or folder that cannot be read or written
        print(f"{e.filename or 'uavbench'}: {e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
