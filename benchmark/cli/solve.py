"""`uavbench solve` (one instance, one solver, validated) and `export-plan` (the flight plans of a stored
result)."""

from __future__ import annotations

import contextlib
import json

from solvers.errors import InputError
from solvers.instance import MAX_UAVS, MODELS
from solvers.interface import OBJECTIVES, Budget
from solvers.problem import Problem
from solvers.registry import SOLVERS, get_solver
from solvers.validator import validate

from ..library.readers import read_instance
from ..runner.experiment import MAX_ITERATIONS, MAX_SECONDS
from .args import (
    RESULTS,
    folder,
    library_output_to_stderr,
    nonnegative,
    origin,
    output_file,
    param,
    positive,
)
from .proofs import static_for_bounds


def cmd_solve(args) -> int:
    with library_output_to_stderr() if args.json else contextlib.nullcontext():
        inst = read_instance(args.file)
        solver = get_solver(args.solver, **dict(args.param or []))
        problem = Problem.from_instance(inst, args.model, balance=args.balance)
        if args.bound:
            static_for_bounds(problem, args.file)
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
        from ..report.plot import plot_routes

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
    from ..geo.plans import export_plans

    files = export_plans(problem, routes, args.export, args.origin, args.margin)
    if not quiet:
        clear = "every segment clear" + (", on its timing too" if problem.dynamic else "")
        print(f"exported {len(files)} files to {args.export} (plans read back: {clear})")


def cmd_export_plan(args) -> int:
    """The flight plans of one stored result: by --key, else the best valid one matching the filters."""
    from ..runner.run import experiment_name, experiment_store

    args.experiment = experiment_name(args.experiment)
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


def add(sub) -> None:
    """The subcommands of this module, on the `uavbench` parser's subparsers."""
    c = sub.add_parser("solve", help="solve one instance with one solver and validate the routes")
    c.add_argument("file", metavar="FILE")
    c.add_argument(
        "--solver", required=True, help=f"solver name ({', '.join(sorted(SOLVERS))}, or a plug-in's)"
    )
    c.add_argument("--uavs", type=positive(int, MAX_UAVS), required=True, help="fleet size N_v")
    c.add_argument(
        "--objective", choices=OBJECTIVES, default="sum", help="sum = f1 (eq. 2), max = f2 (eq. 3)"
    )
    c.add_argument("--model", choices=MODELS, help="cost model (default: the file's)")
    c.add_argument("--seed", type=nonnegative(int, 2**63 - 1), default=0)
    c.add_argument(
        "--time-limit", type=positive(float, MAX_SECONDS), metavar="T", help="wall-clock budget in seconds"
    )
    c.add_argument(
        "--iterations", type=positive(int, MAX_ITERATIONS), metavar="N", help="iteration budget (ACO)"
    )
    c.add_argument(
        "--param",
        type=param,
        action="append",
        metavar="KEY=VALUE",
        help="solver parameter, e.g. --param q0=0.8 (repeatable)",
    )
    c.add_argument("--balance", action="store_true", help="enforce eq. 9: f1 >= (N_v / 2) f2")
    c.add_argument(
        "--bound",
        type=positive(float, MAX_SECONDS),
        metavar="SECONDS",
        help="also certify a lower bound on f2 (uavbench bound) within SECONDS",
    )
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument(
        "--export",
        type=folder,
        metavar="DIR",
        help="write flight plans into DIR: AutoLoad<k>.plan, uav<k>.waypoints, routes.geojson, routes.kml",
    )
    c.add_argument(
        "--origin", type=origin, metavar="LAT,LON[,ALT]", help="--export: origin of a metric mission"
    )
    c.add_argument(
        "--margin",
        type=nonnegative(float, 1e5),
        default=0.0,
        metavar="M",
        help="--export: paths M m off obstacles",
    )
    c.add_argument(
        "--plot",
        type=output_file(".png", ".pdf", ".svg"),
        metavar="FILE.png",
        help="draw the map and the routes",
    )
    c.set_defaults(run=cmd_solve)
    c = sub.add_parser("export-plan", help="write the flight plans of a stored result (see solve --export)")
    c.add_argument("export", metavar="DIR", type=folder, help="folder for the plans (made if missing)")
    c.add_argument("--experiment", default="default")
    c.add_argument("--results", **RESULTS)
    c.add_argument("--key", help="the result's key (uavbench export lists them)")
    c.add_argument("--instance", help="instance name")
    c.add_argument("--solver")
    c.add_argument("--uavs", type=positive(int, MAX_UAVS))
    c.add_argument("--objective", choices=OBJECTIVES, help="also the order: the least f2 (max) or f1 (sum)")
    c.add_argument("--origin", type=origin, metavar="LAT,LON[,ALT]", help="origin of a metric mission")
    c.add_argument(
        "--margin", type=nonnegative(float, 1e5), default=0.0, metavar="M", help="paths M m off obstacles"
    )
    c.set_defaults(run=cmd_export_plan)
