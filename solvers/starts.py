"""Starting solutions for the exact solvers (`ilp-*`, `bnp`): a quick heuristic's routes, or routes given,
kept only when they keep the flight-time limit and eq. 9."""

from __future__ import annotations

import numpy as np

from .aco.solver import AcoLsSolver
from .greedy import greedy_routes
from .interface import Budget
from .problem import Problem, Route

ACO_ITERATIONS = 300  # the aco-ls start: this many iterations or 10 % of the time limit


def start_routes(
    problem: Problem, n_uavs: int, objective: str, warm, time_limit: float | None, rng: np.random.Generator
) -> list[Route] | None:
    """`warm`: "none", "greedy", "aco-ls" or routes (waypoint indices)."""
    if warm == "none":
        return None
    if warm == "greedy":
        routes = greedy_routes(problem, n_uavs, rng)
    elif warm == "aco-ls":
        share = None if time_limit is None else 0.1 * time_limit
        budget = Budget(share, ACO_ITERATIONS)
        routes = AcoLsSolver().solve(problem, n_uavs, objective, budget, int(rng.integers(2**31))).routes
    else:
        routes = warm
    if not routes:
        return None
    lengths = [problem.route_length(r) for r in routes]
    limit = problem.max_route_length
    if limit is not None and max(lengths) > limit:
        return None
    if problem.balance and sum(lengths) < n_uavs / 2 * max(lengths):
        return None
    return routes
