"""`uavbench bound` (a certified lower bound on f2, its certificate, its check, a proof tree) and `front`
(the (f1, f2) Pareto front, exact or under a certified bound set)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import time

import numpy as np

from solvers.errors import InputError
from solvers.instance import MAX_UAVS, MODELS
from solvers.interface import Budget, free_front
from solvers.problem import Problem
from solvers.registry import exact_front, get_solver
from solvers.validator import validate

from ..library.readers import read_instance
from ..runner.experiment import MAX_ITERATIONS, MAX_SECONDS
from .args import (
    library_output_to_stderr,
    nonnegative,
    output_file,
    positive,
)


def static_for_bounds(problem: Problem, source) -> None:
    if problem.dynamic:
        raise InputError(source, "obstacles", "certified bounds are for static missions (f2 in metres); "
                         "this one has dynamic obstacles (f2 in seconds)")  # fmt: skip


def _judged(problem, args):
    """(claim, verdict, which checker): the compiled checker's, or with --reference (or where its int64
    arithmetic cannot hold the certificate's values) the plain reference checker's."""
    from solvers.bounds import checker, claims, fast_checker

    claim = claims.read(args.check)
    if not args.reference:
        with contextlib.suppress(fast_checker.OutOfRange):
            return claim, fast_checker.verify(problem, claim, args.check, args.uavs), "the fast checker"
        note = "the reference checker: values beyond the fast checker's int64 arithmetic"
        return claim, checker.verify(problem, claim, args.check, args.uavs), note
    return claim, checker.verify(problem, claim, args.check, args.uavs), "the reference checker"


def cmd_bound(args) -> int:
    from solvers.bounds import lower_bound
    from solvers.bounds.master import _Pool

    inst = read_instance(args.file)
    problem = Problem.from_instance(inst, args.model)
    static_for_bounds(problem, args.file)
    if args.reference and not args.check:
        raise InputError("--reference", "reference", "goes with --check FILE (the checker to judge it with)")
    if args.check:
        claim, verdict, which = _judged(problem, args)
        if verdict.proved:
            bound = float(claim.bound)
            what = f"has f2 > {bound:.6f} m" if claim.f1 is None else (
                f"and f2 <= {bound:.6f} m has f1 > {float(claim.f1):.6f} m")  # fmt: skip
            print(f"{args.check}: valid: every solution with N_v = {args.uavs} {what} ({verdict.reason}; "
                  f"{which})")  # fmt: skip
            return 0
        witness = ""
        if verdict.witness:
            ids = [problem.ids[problem.tasks[k]] for k in verdict.witness]
            witness = (
                f"; route {' '.join(map(str, [problem.ids[problem.start], *ids, problem.ids[problem.end]]))}"
            )
        print(f"{args.check}: INVALID: {verdict.reason}{witness} ({which})")
        return 1
    with library_output_to_stderr():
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
    if upper is None or (upper > result.value and result.value <= 0):
        gap = None  # no upper value, or nothing to measure it against
    else:
        gap = 0.0 if upper <= result.value else (upper - result.value) / result.value * 100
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

    from ..report.analysis import nondominated

    with library_output_to_stderr() if args.json else contextlib.nullcontext():
        inst = read_instance(args.file)
        problem = Problem.from_instance(inst, args.model)
        solver = get_solver(args.solver)
        t0 = time.perf_counter()
        if (free := free_front(problem, args.uavs)) is not None:  # nothing to search: exact, any solver
            solutions, exact = [routes for _, _, routes in free], True
        elif exact_front(args.solver):
            points, exact = solver.pareto(problem, args.uavs, args.time_limit)
            solutions = [routes for _, _, routes in points]
        else:
            budget = Budget(time_limit=args.time_limit, iterations=args.iterations)
            found = solver.solve(problem, args.uavs, "max", budget, args.seed)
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


def add(sub) -> None:
    """The subcommands of this module, on the `uavbench` parser's subparsers."""
    c = sub.add_parser("bound", help="a certified lower bound on the min-max objective f2 (with certificate)")
    c.add_argument("file", metavar="FILE")
    c.add_argument("--uavs", type=positive(int, MAX_UAVS), required=True, help="fleet size N_v")
    c.add_argument("--model", choices=MODELS, help="cost model (default: the file's)")
    c.add_argument(
        "--time-limit", type=positive(float, MAX_SECONDS), default=120.0, metavar="T", help="seconds (120)"
    )
    c.add_argument(
        "--upper", type=positive(float, 1e12), metavar="F2", help="a known solution's f2 (else --solver's)"
    )
    c.add_argument("--solver", default="aco-ls", help="heuristic for the upper value (default: aco-ls)")
    c.add_argument("--solver-time", type=positive(float, MAX_SECONDS), default=5.0, metavar="T")
    c.add_argument(
        "--resolution",
        type=positive(int, 10**6),
        default=4000,
        help="resource units per T (4000; x4 to refine)",
    )
    c.add_argument("--certificate", type=output_file(".json"), metavar="FILE.json", help="write it here")
    c.add_argument(
        "--branch",
        type=positive(float, MAX_SECONDS),
        metavar="T",
        help="then, unless proven, T seconds of branch-and-price at --upper (1 - 1e-9) for a proof tree",
    )
    c.add_argument(
        "--check", metavar="FILE.json", help="judge a certificate (the compiled checker; exit 0 / 1 / 2)"
    )
    c.add_argument(
        "--reference", action="store_true", help="with --check: judge it with the plain reference checker"
    )
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(run=cmd_bound)
    c = sub.add_parser(
        "front", help="the (f1, f2) Pareto front: exact (dp, bnp, ilp-*) or bounded (certified)"
    )
    c.add_argument("file", metavar="FILE")
    c.add_argument("--uavs", type=positive(int, MAX_UAVS), required=True, help="fleet size N_v")
    c.add_argument("--model", choices=MODELS, help="cost model (default: the file's)")
    c.add_argument("--solver", default="bnp", help="dp, bnp, ilp-*: the exact front; any other: its archive")
    c.add_argument(
        "--time-limit", type=positive(float, MAX_SECONDS), default=120.0, metavar="T", help="seconds (120)"
    )
    c.add_argument("--iterations", type=positive(int, MAX_ITERATIONS), metavar="N",
                   help="iterations of a heuristic (ACO), within --time-limit")  # fmt: skip
    c.add_argument("--bound-time", type=nonnegative(float, MAX_SECONDS), default=120.0, metavar="T",
                   help="seconds for the bound set under a front not proven (120; 0: none)")  # fmt: skip
    c.add_argument("--seed", type=nonnegative(int, 2**63 - 1), default=0, help="the heuristic's seed")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(run=cmd_front)
