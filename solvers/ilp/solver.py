"""`ilp-highs`, `ilp-cbc`, `ilp-cvxpy`: the exact solver, and its epsilon-constraint Pareto front.

Options: `model` (compact | paper), `gap` (relative MIP gap, default 1e-6), `threads` (1 by default, for
a fair comparison with single-core heuristics), `warm_start`: routes (waypoint indices), or the name of
a heuristic run first inside the solver's own time: "aco-ls" (the default; 300 iterations or 10 % of
the time limit), "greedy", or "none"; `lexicographic` (true): also optimise the other objective among
the optima (false: the objective alone). The start seeds HiGHS and CBC (cvxpy takes none) and gives the
route bound U of `formulations`. Measured at 15 random waypoints, 3 UAVs, f2: greedy start 3.0 s,
aco-ls start 1.7 s to the proof. The time limit comes from the budget, eq. 9 from `problem.balance`,
the flight-time limit from the problem.

Every solution vector is decoded into routes and re-scored by the harness; the backend's own objective
is kept only as the solver's claim, which the validator checks.
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import InputError
from ..interface import Budget, Solver, SolveResult, check_param, free_front
from ..problem import Problem
from ..starts import check_start, check_warm, start_routes
from . import backends
from .formulations import build, decode, encode

MODELS = ("compact", "paper")
STARTS = ("aco-ls", "greedy", "none")


class IlpSolver(Solver):
    proves_optimality = proves_infeasibility = True
    backend = "highs"

    def __init__(
        self,
        model: str = "compact",
        gap: float = 1e-6,
        threads: int = 1,
        warm_start="aco-ls",
        lexicographic: bool = True,
    ):
        if model not in MODELS:
            raise InputError(self.name, "model", f"unknown ILP model {model!r} (known: {', '.join(MODELS)})")
        check_param(self.name, "gap", gap, 0.0, 0.5)
        check_param(self.name, "threads", threads, 1, 1024, integer=True)
        check_warm(self.name, warm_start, STARTS)
        self.kind, self.gap, self.threads, self.warm, self.lexicographic = (
            model,
            gap,
            threads,
            warm_start,
            lexicographic,
        )

    def data_params(self) -> dict[str, object]:
        return {} if isinstance(self.warm, str) else {"warm_start": self.warm}

    def _check_data(self, problem: Problem, n_uavs: int) -> None:
        check_start(self.name, problem, n_uavs, self.warm)  # what `start_routes` checks at the solve

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        t0 = time.perf_counter()
        start = start_routes(self.name, problem, n_uavs, objective, self.warm, budget.time_limit, rng)
        route_ub = None
        if start is not None:  # some optimum has every route no longer than the start's objective
            f1, f2 = problem.objectives(start)
            route_ub = (f1 if objective == "sum" else f2) * (1 + 1e-9) + 1e-9
        form = build(problem, n_uavs, self.kind, route_ub, problem.balance)
        deadline = None if budget.time_limit is None else t0 + budget.time_limit
        if not self.lexicographic:  # the objective alone (the exact frontier of `make perf`)
            left = None if deadline is None else max(0.01, deadline - time.perf_counter())
            return self._optimise(problem, form, objective, left, start)
        return self._lexicographic(problem, form, objective, deadline, start)

    def _lexicographic(
        self,
        problem: Problem,
        form,
        objective: str,
        deadline: float | None,
        start,
        extra_ub: dict | None = None,
    ) -> SolveResult:
        """The Pareto extreme point: the objective's optimum, then the other objective's optimum among
        those (for `max`: min f2, then min f1 s.t. f2 <= f2*; for `sum` the reverse). `optimal` means both
        stages are proven; a second stage cut short leaves status `feasible` with its own gap."""
        left = lambda: None if deadline is None else max(0.01, deadline - time.perf_counter())  # noqa: E731
        extra_ub = dict(extra_ub or {})
        first = self._optimise(problem, form, objective, left(), start, extra_ub)
        if first.status != "optimal":
            first.info["stage"] = "first stage cut short: no second stage"
            return first
        value = first.f1 if objective == "sum" else first.f2  # recomputed from the routes
        other = "max" if objective == "sum" else "sum"
        extra_ub[form.f1 if objective == "sum" else form.z] = value * (1 + 1e-9) + 1e-9
        second = self._optimise(problem, form, other, left(), first.routes, extra_ub)
        proven = second.status == "optimal" and bool(second.routes)
        if proven:
            routes = second.routes
        else:  # the better of the two stages' routes on the other objective (cvxpy takes no warm start)
            key = 0 if other == "sum" else 1
            routes = min(
                [r for r in (second.routes, first.routes) if r], key=lambda r: problem.objectives(r)[key]
            )
        f1, f2 = problem.objectives(routes)
        info = {
            **first.info,
            "gap": first.info.get("gap") if proven else second.info.get("gap"),
            "first_stage": {"value": value, "bound": first.bound},
            "second_stage": {"status": second.status, "bound": second.bound},
            "trace": first.info.get("trace", []) + second.info.get("trace", []),
        }
        if not proven:
            info["stage"] = "second stage cut short"
        return SolveResult(
            routes, "optimal" if proven else "feasible", f1=f1, f2=f2, bound=first.bound,
            history=first.history, info=info,
        )  # fmt: skip

    def _optimise(
        self,
        problem: Problem,
        form,
        objective: str,
        time_limit: float | None,
        start: list[list[int]] | None,
        extra_ub: dict | None = None,
    ) -> SolveResult:
        if any(v < form.model.lb[k] for k, v in (extra_ub or {}).items()):  # a cap below a proven bound
            return SolveResult([], "infeasible", info={"model": self.kind, "backend": self.backend})
        cost = np.zeros(form.model.n_vars)
        cost[form.f1 if objective == "sum" else form.z] = 1.0
        saved = {k: form.model.ub[k] for k in (extra_ub or {})}
        for k, v in (extra_ub or {}).items():
            form.model.ub[k] = min(form.model.ub[k], v)
        warm = encode(form, problem, start) if start is not None and self.backend != "cvxpy" else None
        trace: list = []
        t0 = time.perf_counter()
        res = backends.solve(self.backend, form.model, cost, time_limit, self.gap, self.threads, warm, trace)
        for k, v in saved.items():
            form.model.ub[k] = v
        info = {
            "model": self.kind,
            "backend": self.backend,
            "seconds": time.perf_counter() - t0,
            "objective_reported": res.objective,
        }
        if res.x is None:
            return SolveResult([], res.status, bound=res.bound, info=info)
        try:
            routes = decode(form, problem, res.x)
        except ValueError as e:
            return SolveResult([], "error", info={**info, "reason": str(e)})
        f1, f2 = problem.objectives(routes)
        claim = res.objective
        gap = None if res.bound is None or not claim else max(0.0, (claim - res.bound) / abs(claim))
        history = [(t, v, v) for t, v, _ in trace]  # objective of each improving incumbent
        info.update({"gap": gap, "trace": trace})
        return SolveResult(routes, res.status, f1=f1, f2=f2, bound=res.bound, history=history, info=info)

    def pareto(
        self, problem: Problem, n_uavs: int, time_limit: float | None = None, rel_step: float = 1e-5
    ) -> tuple[list[tuple[float, float, list[list[int]]]], bool]:
        """The exact front by epsilon-constraint: min f1 s.t. f2 <= eps, with eps just below the last point's
        f2, each point made lexicographic (then min f2 s.t. f1 <= f1*). Returns (points, complete)."""
        if (front := free_front(problem, n_uavs)) is not None:
            return front, True
        deadline = None if time_limit is None else time.perf_counter() + time_limit
        form = build(problem, n_uavs, self.kind, None, problem.balance)
        points, eps = [], np.inf
        while True:
            res = self._lexicographic(problem, form, "sum", deadline, None, {form.z: eps})
            if res.status == "infeasible":
                return points, True
            if res.status != "optimal":
                return points, False
            f1, f2 = problem.objectives(res.routes)
            if f2 > eps * (1 + 1e-9):  # the backend's tolerances let it past the bound: stop, say so
                return points, False
            points.append((f1, f2, res.routes))
            eps = f2 - max(rel_step * abs(f2), 1e-9)


class CbcSolver(IlpSolver):
    backend = "cbc"


class CvxpySolver(IlpSolver):
    backend = "cvxpy"


IlpSolver.name, CbcSolver.name, CvxpySolver.name = "ilp-highs", "ilp-cbc", "ilp-cvxpy"
