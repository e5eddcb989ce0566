"""`bnp`: branch-and-price for proven min-max optima (f2), from a heuristic start.

The start ("aco-ls": 300 iterations or 10 % of the time limit; "greedy"; or routes) is the incumbent U;
`solvers.bounds.branch.prove` then decides, by branch-and-price on the certified bound's master, whether a
solution with f2 <= U (1 - gap) exists, improving U until none does (status optimal, `bound` = that T) or
time runs out (status feasible, `bound` = the round-trip bound). f2 alone is optimised: f1 is whatever the
proven routes fly. The flight-time limit caps every route (with no feasible start the search looks for
one, and a complete search without one proves the instance infeasible); eq. 9 is not supported.

`pareto`: the exact (f1, f2) front by epsilon-constraint (`solvers.bounds.front.exact_front`), each point
min f1 s.t. f2 <= T by the same branch-and-price, with the start's archive as incumbents.
"""

from __future__ import annotations

import time

import numpy as np

from .aco.solver import AcoLsSolver
from .bounds.branch import GAP, NG_SIZE, RESOLUTION, prove
from .bounds.front import exact_front
from .errors import InputError
from .greedy import greedy_routes
from .interface import Budget, Solver, SolveResult, check_param, free_front
from .problem import Problem
from .starts import ACO_ITERATIONS, check_start, check_warm, start_routes

STARTS = ("aco-ls", "greedy")
DEFAULT_LIMIT = 60.0  # seconds, when the budget names none


class BnpSolver(Solver):
    proves_optimality = proves_infeasibility = True
    name = "bnp"

    def __init__(
        self, warm_start="aco-ls", gap: float = GAP, resolution: int = RESOLUTION, ng_size: int = NG_SIZE
    ):
        check_warm(self.name, warm_start, STARTS)
        check_param(self.name, "gap", gap, 1e-12, 0.5)
        check_param(self.name, "resolution", resolution, 10, 100_000, integer=True)
        check_param(self.name, "ng_size", ng_size, 1, 16, integer=True)
        self.warm, self.gap, self.resolution, self.ng_size = warm_start, gap, resolution, ng_size

    def data_params(self) -> dict[str, object]:
        return {} if isinstance(self.warm, str) else {"warm_start": self.warm}

    def _check_data(self, problem: Problem, n_uavs: int) -> None:
        check_start(self.name, problem, n_uavs, self.warm)  # what `start_routes` checks at the solve

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        if objective != "max":
            raise InputError(self.name, "objective", "bnp proves min-max optima (f2): use --objective max")
        if problem.balance:
            raise InputError(self.name, "balance", "bnp does not take eq. 9 (--balance): use ilp-highs")
        limit = budget.time_limit if budget.time_limit is not None else DEFAULT_LIMIT
        start = start_routes(self.name, problem, n_uavs, "max", self.warm, limit, rng)
        if start is None and problem.max_route_length is None:
            start = greedy_routes(problem, n_uavs, rng)  # any solution is feasible without a limit
        proof = prove(problem, n_uavs, start, max(0.01, 0.9 * limit), self.gap, self.resolution, self.ng_size)
        info = {"nodes": proof.nodes}
        if proof.routes is None:
            return SolveResult([], proof.status, bound=proof.bound, info=info)
        f1, f2 = problem.objectives(proof.routes)
        info["gap"] = (f2 - proof.bound) / f2 if f2 > 0 else 0.0
        return SolveResult(proof.routes, proof.status, f1, f2, bound=proof.bound, info=info)

    def pareto(self, problem: Problem, n_uavs: int, time_limit: float | None = None, seed: int = 0):
        """The exact front, sorted by f1, and whether it is complete (every point proven, nothing below the
        last f2): (points as (f1, f2, routes), complete)."""
        if problem.dynamic:
            raise InputError(
                self.name, "obstacles", "bnp's fronts are for static missions (f1, f2 in metres)"
            )
        if problem.balance:
            raise InputError(self.name, "balance", "bnp does not take eq. 9 (--balance): use ilp-highs")
        if (front := free_front(problem, n_uavs)) is not None:
            return front, True
        limit = time_limit if time_limit is not None else DEFAULT_LIMIT
        t0 = time.perf_counter()
        if self.warm == "aco-ls":  # its archive: an incumbent for each T
            found = AcoLsSolver().solve(problem, n_uavs, "max", Budget(0.1 * limit, ACO_ITERATIONS), seed)
            seeds = found.archive
        else:
            rng = np.random.default_rng(seed)
            seeds = [start_routes(self.name, problem, n_uavs, "max", self.warm, limit, rng)]
        cap = problem.route_cap
        seeds = [r for r in seeds if r and (cap is None or problem.objectives(r)[1] <= cap)]
        if not seeds and cap is None:
            seeds = [greedy_routes(problem, n_uavs, np.random.default_rng(seed))]
        left = max(0.01, 0.95 * limit - (time.perf_counter() - t0))
        front = exact_front(problem, n_uavs, left, seeds, self.resolution, self.ng_size)
        return front.points, front.complete
