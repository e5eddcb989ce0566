"""Google OR-Tools routing (`pywrapcp`): the strong peer for instances beyond exact reach.

N_v vehicles, all starting at the start depot and ending at the end depot (the same node for closed
tours); an unused vehicle flies start -> end. OR-Tools is int64-only, so arc costs are the cost matrix
times `scale` = the power of ten that brings the largest finite cost near 1e7, rounded: each arc is off by
at most 0.5 / scale, a route by (legs · 0.5 / scale). The harness recomputes f1 and f2 from the routes.

Objectives: `sum` is the arc cost (f1, eq. 2). `max` adds a distance dimension with a global span cost:
objective = f1 + `span_coefficient` · f2, the arc term a small tie-break (the span alone only compresses
the longest route, OR-Tools #1140). `weight` w in [0, 1] mixes them instead, ~ w·f1 + (1 - w)·f2, for
points on an approximate Pareto front. The flight-time limit is the dimension's capacity.

Search: each first-solution strategy in `first_solution` (a multi-start; which one wins varies by
instance) then `metaheuristic` (guided local search by default), the budget split evenly between starts,
the best kept. Besides OR-Tools' own strategies, `BALANCED_GREEDY` starts the search from
`solvers.greedy.balanced_routes` (the least-loaded UAV takes its nearest task). For min-max it matters:
OR-Tools' first solutions ignore the span and put most tasks on one vehicle, and guided local search
did not recover in 12 s on 150-200 cities (mtsp150 m = 10: f2 13354 from PATH_CHEAPEST_ARC, 6310 from
the balanced start; best known 5590). Default starts: `STRATEGIES` for `sum`, `MINMAX_STRATEGIES` for
`max` and weighted runs. Guided local search never stops on its own (#1049), so a time limit is always set
(`default_time_limit` when the budget has none). First-solution strategies ignore the span cost (#550).
"""

from __future__ import annotations

import math
import time

import numpy as np
from ortools.constraint_solver import pywrapcp, routing_enums_pb2

from .errors import InputError
from .greedy import balanced_routes
from .interface import MAX_SECONDS, Budget, Solver, SolveResult, check_param
from .problem import Problem

STRATEGIES = (
    "PATH_CHEAPEST_ARC",
    "SAVINGS",
    "PARALLEL_CHEAPEST_INSERTION",
    "LOCAL_CHEAPEST_INSERTION",
    "CHRISTOFIDES",
)
MINMAX_STRATEGIES = ("BALANCED_GREEDY", "PARALLEL_CHEAPEST_INSERTION", "PATH_CHEAPEST_ARC")
BALANCED = "BALANCED_GREEDY"
_FIRST = routing_enums_pb2.FirstSolutionStrategy
_META = routing_enums_pb2.LocalSearchMetaheuristic
_STATUS = routing_enums_pb2.RoutingSearchStatus


def cost_scale(matrix: np.ndarray) -> float:
    """Power of ten that maps the largest finite cost to about 1e7."""
    cmax = float(np.max(matrix[np.isfinite(matrix)], initial=1.0)) or 1.0
    return 10.0 ** math.floor(math.log10(1e7 / cmax))


class OrToolsSolver(Solver):
    name = "ortools"

    def __init__(
        self,
        first_solution=None,
        metaheuristic: str = "GUIDED_LOCAL_SEARCH",
        solution_limit: int | None = None,
        weight: float | None = None,
        span_coefficient: int = 100,
        default_time_limit: float = 10.0,
    ):
        self.strategies = (
            [first_solution]
            if isinstance(first_solution, str)
            else (None if first_solution is None else list(first_solution))
        )
        for s in self.strategies or []:
            if s != BALANCED and s not in _FIRST.Value.keys():
                raise InputError(
                    "ortools", "first_solution", f"unknown strategy {s!r} (e.g. {', '.join(STRATEGIES)})"
                )
        if metaheuristic not in _META.Value.keys():
            raise InputError("ortools", "metaheuristic", f"unknown metaheuristic {metaheuristic!r}")
        if weight is not None:
            check_param(self.name, "weight", weight, 0.0, 1.0)
        if solution_limit is not None:
            check_param(self.name, "solution_limit", solution_limit, 1, 10**9, integer=True)
        check_param(self.name, "span_coefficient", span_coefficient, 0, 10**6, integer=True)
        check_param(self.name, "default_time_limit", default_time_limit, 1e-3, MAX_SECONDS)
        if self.strategies == []:
            raise InputError("ortools", "first_solution", "needs at least one strategy")
        self.metaheuristic, self.solution_limit, self.weight = metaheuristic, solution_limit, weight
        self.span_coefficient, self.default_time_limit = int(span_coefficient), float(default_time_limit)

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        t0 = time.perf_counter()
        total = budget.time_limit or self.default_time_limit
        strategies = self.strategies or list(
            STRATEGIES if objective == "sum" and self.weight is None else MINMAX_STRATEGIES
        )
        scale = cost_scale(problem.matrix)
        arc = np.rint(np.where(np.isfinite(problem.matrix), problem.matrix, 0) * scale).astype(np.int64)
        best, history, statuses = None, [], []
        key = lambda f: self._score(objective, f)  # noqa: E731
        for k, strategy in enumerate(strategies):
            remaining = total - (time.perf_counter() - t0)
            share = remaining / (len(strategies) - k)
            if share <= 0.01:
                break
            routes, status = self._one_start(
                problem, n_uavs, objective, strategy, share, t0, history, key, best, arc, scale
            )
            statuses.append(status)
            if routes is not None:
                f = problem.objectives(routes)
                if best is None or key(f) < key(problem.objectives(best)):
                    best = routes
        info = {"scale": scale, "strategies": strategies, "statuses": statuses}
        if best is None:  # OR-Tools' own "infeasible" is a search that ended without one, not a proof
            info["reason"] = "OR-Tools found no solution within max_flight_time and the time limit"
            return SolveResult([], "no_solution", history=history, info=info)
        f1, f2 = problem.objectives(best)
        # OR-Tools' ROUTING_OPTIMAL ends a local search, on integer costs: no proof of the optimum
        return SolveResult(best, "feasible", f1=f1, f2=f2, history=history, info=info)

    def _score(self, objective: str, f: tuple[float, float]) -> tuple[float, ...]:
        """What "better" means: the objective, then the other one as a tie-break."""
        if self.weight is not None:
            return (self.weight * f[0] + (1 - self.weight) * f[1],)
        return (f[0], f[1]) if objective == "sum" else (f[1], f[0])

    def _one_start(self, problem, n_uavs, objective, strategy, seconds, t0, history, key, best, arc, scale):
        """One first-solution strategy then the metaheuristic; `arc` = the matrix in units of 1/scale."""
        manager = pywrapcp.RoutingIndexManager(
            problem.n, n_uavs, [problem.start] * n_uavs, [problem.end] * n_uavs
        )
        routing = pywrapcp.RoutingModel(manager)
        to_node = manager.IndexToNode
        transit = routing.RegisterTransitCallback(lambda i, j: int(arc[to_node(i), to_node(j)]))
        if self.weight is None:
            arc_weight, span = 1, (self.span_coefficient if objective == "max" else 0)
        else:
            arc_weight, span = max(1, round(100 * self.weight)), round(100 * (1 - self.weight))
        if arc_weight == 1:
            routing.SetArcCostEvaluatorOfAllVehicles(transit)
        else:
            weighted = routing.RegisterTransitCallback(
                lambda i, j: arc_weight * int(arc[to_node(i), to_node(j)])
            )
            routing.SetArcCostEvaluatorOfAllVehicles(weighted)
        for v in range(n_uavs):  # an idle UAV still flies start -> end (OR-Tools counts empty routes as free)
            routing.SetVehicleUsedWhenEmpty(True, v)
        limit = problem.route_cap
        if span or limit is not None:
            capacity = int(limit * scale) if limit is not None else int(arc.sum()) + 1
            routing.AddDimension(transit, 0, capacity, True, "distance")
            if span:
                routing.GetDimensionOrDie("distance").SetGlobalSpanCostCoefficient(span)

        best_key = [(math.inf,) if best is None else key(problem.objectives(best))]
        improved = []  # the best solution of this start by the harness's numbers, if it beat `best`

        def record():  # anytime trace: every improving solution, in the harness's own numbers
            routes = _routes(routing, manager, n_uavs)
            f = problem.objectives(routes)
            if key(f) < best_key[0]:
                best_key[0] = key(f)
                history.append((time.perf_counter() - t0, f[0], f[1]))
                improved[:] = [routes]

        routing.AddAtSolutionCallback(record)
        params = pywrapcp.DefaultRoutingSearchParameters()
        if strategy != BALANCED:
            params.first_solution_strategy = _FIRST.Value.Value(strategy)
        params.local_search_metaheuristic = _META.Value.Value(self.metaheuristic)
        params.time_limit.FromMilliseconds(max(1, int(seconds * 1000)))
        if self.solution_limit:
            params.solution_limit = int(self.solution_limit)
        start = None
        if strategy == BALANCED:
            inner = [r[1:-1] for r in balanced_routes(problem, n_uavs)]
            start = routing.ReadAssignmentFromRoutes(inner, True)  # None if it breaks the flight-time limit
        if start is not None:
            solution = routing.SolveFromAssignmentWithParameters(start, params)
        else:
            solution = routing.SolveWithParameters(params)  # None when nothing was found
        status = _STATUS.Value.Name(routing.status())
        if solution is None and not improved:
            return None, status
        # OR-Tools' final assignment is its best in its integer costs, not always in the real ones
        return (improved[0] if improved else _routes(routing, manager, n_uavs, solution)), status


def _routes(routing, manager, n_uavs, solution=None) -> list[list[int]]:
    value = (lambda var: var.Value()) if solution is None else solution.Value
    out = []
    for v in range(n_uavs):
        index, route = routing.Start(v), []
        while not routing.IsEnd(index):
            route.append(manager.IndexToNode(index))
            index = value(routing.NextVar(index))
        route.append(manager.IndexToNode(index))
        out.append(route)
    return out
