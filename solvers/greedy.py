"""The paper's initial assignment P(0) (Step 1): pick a UAV at random, give it the unassigned waypoint
nearest to where it is, repeat until every waypoint is assigned; then every UAV flies to the end depot.
The MOACS reuses it for tau0. It ignores the objective; it keeps to the flight-time limit while it can.
On a dynamic mission "nearest" is the earliest arrival A_ij(t) from where the UAV is at its current time.
"""

from __future__ import annotations

import numpy as np

from .interface import Budget, Solver, SolveResult
from .problem import Problem


def _nearest_task_routes(problem: Problem, n_uavs: int, pick_uav) -> list[list[int]]:
    """Repeat: `pick_uav(lengths, able)` names one of the `able` UAVs, which takes the unassigned task
    nearest to where it is. A UAV is able while some task is left that it can still fly to and then
    reach the end depot within the flight-time limit; when none is, the limit is given up for the rest
    (the routes then break it and the solver says infeasible)."""
    c, end = problem.matrix, problem.end
    limit = problem.route_cap if problem.route_cap is not None else np.inf
    routes = [[problem.start] for _ in range(n_uavs)]
    length = np.zeros(n_uavs)  # free-world distance flown so far
    clock = np.zeros(n_uavs)  # dynamic mission: the time at the last waypoint
    left = np.zeros(problem.n, dtype=bool)
    left[problem.tasks] = True
    for _ in range(int(left.sum())):
        last = [r[-1] for r in routes]
        reach = left & (length[:, None] + c[last] + c[:, end][None, :] <= limit)  # (UAV, waypoint)
        able = np.flatnonzero(reach.any(axis=1))
        if not len(able):
            reach, able = np.broadcast_to(left, reach.shape), np.arange(n_uavs)
        u = int(able[pick_uav((clock if problem.dynamic else length)[able])])
        if problem.dynamic:
            near = [
                problem.timed.arrive(last[u], k, clock[u]) if reach[u, k] else np.inf
                for k in range(problem.n)
            ]
        else:
            near = np.where(reach[u], c[last[u]], np.inf)
        nearest = int(np.argmin(near))  # first index on ties
        length[u] += c[last[u], nearest]
        clock[u] = near[nearest] if problem.dynamic else 0.0
        routes[u].append(nearest)
        left[nearest] = False
    for route in routes:
        route.append(end)
    return routes


def greedy_routes(problem: Problem, n_uavs: int, rng: np.random.Generator) -> list[list[int]]:
    """The paper's P(0): a UAV picked at random each time."""
    return _nearest_task_routes(problem, n_uavs, lambda length: int(rng.integers(len(length))))


def balanced_routes(problem: Problem, n_uavs: int) -> list[list[int]]:
    """Deterministic and load-balanced: the UAV with the shortest route so far takes its nearest task."""
    return _nearest_task_routes(problem, n_uavs, lambda length: int(np.argmin(length)))


class GreedySolver(Solver):
    name = "greedy"
    time_dependent = True

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        routes = greedy_routes(problem, n_uavs, rng)
        f1, f2 = problem.objectives(routes)
        return SolveResult(routes, "feasible", f1=f1, f2=f2)
