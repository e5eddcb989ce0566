"""Running one job (inside a worker process): load, solve, validate, and return plain data to store."""

from __future__ import annotations

import time
from pathlib import Path

from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate

from .. import ROOT
from ..library.readers import read_instance


def improvements(history) -> list[list[float]]:
    """[step, seconds, f1, f2] where the best values changed, and the last step: a per-iteration history
    (the ACO's) shrinks a thousandfold and expands back exactly (`expand`)."""
    out = []
    for k, h in enumerate(history):
        if not out or list(h[1:]) != out[-1][2:] or k == len(history) - 1:
            out.append([k + 1, *h])
    return out


def expand(history: list[list[float]], column: int = 3) -> list[float]:
    """The per-step values of `column` (3 = f2) from `improvements`."""
    values: list[float] = []
    for (k, *row), nxt in zip(history, history[1:] + [None]):
        stop = nxt[0] if nxt is not None else k + 1
        values += [row[column - 1]] * int(stop - k)
    return values


def execute(job: dict) -> dict:
    path = Path(job["instance"])
    problem = Problem.from_instance(read_instance(path if path.is_absolute() else ROOT / path), job["model"])
    solver = get_solver(job["solver"], **job["params"])
    m = job["n_uavs"]
    setup_time = solver.setup(problem.dynamic and solver.time_dependent)  # timed apart, not the job's
    cpu0 = time.process_time()
    if job["objective"] == "pareto":
        t0 = time.perf_counter()
        points, complete = solver.pareto(problem, m, job["time_limit"])
        wall = time.perf_counter() - t0
        archive = [routes for _, _, routes in points]
        routes = archive[-1] if archive else []  # the min-f2 end of the front
        status = "optimal" if complete else ("timeout" if not archive else "feasible")
        claim_f1 = claim_f2 = bound = None
        history, info = [], {"complete": complete}
    else:
        res = solver.solve(
            problem, m, job["objective"], Budget(job["time_limit"], job["iterations"]), job["seed"]
        )
        routes, archive, status, wall = res.routes, res.archive, res.status, res.wall_time
        claim_f1, claim_f2, bound, history = res.f1, res.f2, res.bound, res.history
        info = {
            k: v
            for k, v in res.info.items()
            if k in ("iterations", "gap", "reason", "model", "backend", "status_note")
        }
    cpu = time.process_time() - cpu0
    out = {
        "status": status,
        "wall_time": wall,
        "setup_time": setup_time,
        "cpu_time": cpu,
        "bound": bound,
        "gap": info.get("gap"),
        "certified_bound": None,
        "bound_set": [],
        "history": improvements(history),
        "message": "; ".join(filter(None, [info.get("reason"), info.get("status_note")])),
        "info": info,
        "f1": None,
        "f2": None,
        "t_max": None,
        "distance": None,  # m flown by all UAVs
        "hover": None,  # s hovered by all UAVs
        "energy": None,  # Wh spent by all UAVs (solvers.energy)
        "routes": [],
        "archive": [],
        "valid": None,
        "violations": [],
    }
    if routes:
        rep = validate(problem, routes, m, claim_f1, claim_f2)
        out.update(
            f1=rep.f1,
            f2=rep.f2,
            t_max=rep.t_max,
            distance=sum(rep.route_lengths),
            hover=sum(rep.hovers),
            energy=sum(rep.energies) / 3600,
            routes=problem.to_ids(routes),
            valid=rep.valid,
            violations=rep.violations,
        )
    for member in archive:
        rep = validate(problem, member, m, check_paths=False)
        out["archive"].append({"f1": rep.f1, "f2": rep.f2, "routes": problem.to_ids(member)})
        if not rep.valid:
            out["valid"] = False
            out["violations"].append(f"archive member invalid: {rep.violations[0]}")
    if job.get("bound_time") and job["objective"] == "max" and out["valid"]:
        certify(problem, m, out, job["bound_time"])
    if job.get("bound_set_time") and job["objective"] == "max" and out["valid"] and archive:
        certify_front(problem, m, archive, out, job["bound_set_time"])
    return out


def certify_front(problem: Problem, n_uavs: int, archive, out: dict, seconds: float) -> None:
    """The solver spec's `bound_set`: certified lower bounds on min f1 s.t. f2 <= T just below each f2 of
    this run's archive (`solvers.bounds.front`), as {"lowest": no solution has f2 <= it, "steps": [[T, F],
    ...] (f2 <= T => f1 > F), "beyond": f2 above the last T => f1 > it (null: unknown)}."""
    from solvers.bounds.front import bound_set, top_bound

    if not problem.dynamic:
        ladder = [problem.objectives(r)[1] * (1 - 1e-7) for r in archive]
        bounds = bound_set(problem, n_uavs, ladder, top_bound(problem, archive), seconds)
        out["bound_set"] = {"lowest": bounds.lowest, "steps": [list(s) for s in bounds.steps],
                            "beyond": bounds.beyond}  # fmt: skip


def certify(problem: Problem, n_uavs: int, out: dict, seconds: float) -> None:
    """The solver spec's `bound`: a lower bound on f2 that the harness certifies itself (`solvers.bounds`,
    below this run's f2), stored apart from the solver's own claimed `bound`."""
    from solvers.bounds import lower_bound

    if not problem.dynamic:  # f2 in seconds there: no bound in metres applies
        out["certified_bound"] = lower_bound(problem, n_uavs, out["f2"], seconds).value
