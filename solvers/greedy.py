"""The paper's initial assignment P(0) (Step 1): pick a UAV at random, give it the unassigned waypoint
nearest to where it is, repeat until every waypoint is assigned; then every UAV flies to the end depot.
The MOACS reuses it for tau0. It ignores the objective and the flight-time limit.
"""

from __future__ import annotations

import numpy as np

from .interface import Budget, Solver, SolveResult
from .problem import Problem


def _nearest_task_routes(problem: Problem, n_uavs: int, pick_uav) -> list[list[int]]:
    """Repeat: `pick_uav(lengths)` names a UAV, which takes the unassigned task nearest to where it is."""
    c = problem.matrix
    routes = [[problem.start] for _ in range(n_uavs)]
    length = np.zeros(n_uavs)
    left = np.zeros(problem.n, dtype=bool)
    left[problem.tasks] = True
    for _ in range(int(left.sum())):
        u = pick_uav(length)
        nearest = int(np.argmin(np.where(left, c[routes[u][-1]], np.inf)))  # first index on ties
        length[u] += c[routes[u][-1], nearest]
        routes[u].append(nearest)
        left[nearest] = False
    for route in routes:
        route.append(problem.end)
    return routes


def greedy_routes(problem: Problem, n_uavs: int, rng: np.random.Generator) -> list[list[int]]:
    """The paper's P(0): a UAV picked at random each time."""
    return _nearest_task_routes(problem, n_uavs, lambda length: int(rng.integers(n_uavs)))


def balanced_routes(problem: Problem, n_uavs: int) -> list[list[int]]:
    """Deterministic and load-balanced: the UAV with the shortest route so far takes its nearest task."""
    return _nearest_task_routes(problem, n_uavs, lambda length: int(np.argmin(length)))


class GreedySolver(Solver):
    name = "greedy"

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        routes = greedy_routes(problem, n_uavs, rng)
        f1, f2 = problem.objectives(routes)
        return SolveResult(routes, "feasible", f1=f1, f2=f2)
