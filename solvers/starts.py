"""Starting solutions for the exact solvers (`ilp-*`, `bnp`): a quick heuristic's routes, or routes given,
kept only when they keep the flight-time limit and eq. 9."""

from __future__ import annotations

import numpy as np

from .aco.solver import AcoLsSolver
from .errors import InputError
from .greedy import greedy_routes
from .interface import Budget
from .problem import Problem, Route
from .validator import validate

ACO_ITERATIONS = 300  # the aco-ls start: this many iterations or 10 % of the time limit


def check_warm(solver: str, warm, names: tuple[str, ...]) -> None:
    """A `warm_start` parameter: one of `names`, or routes: a non-empty list of non-empty lists of waypoint
    indices (each UAV's route, depots included); whether they solve the mission is checked at the solve."""
    if isinstance(warm, str):
        if warm not in names:
            raise InputError(solver, "warm_start", f"routes or one of {', '.join(names)}, got {warm!r}")
        return
    if not (isinstance(warm, list) and warm and all(map(_route, warm))):
        why = f"routes are lists of waypoint indices, one per UAV, got {warm!r}"
        raise InputError(solver, "warm_start", why)


def check_start(solver: str, problem: Problem, n_uavs: int, routes) -> None:
    """Routes given as a start (a `warm_start` that `check_warm` passed): a solution of `problem` for
    `n_uavs` UAVs by the validator (N_v routes from depot to depot, every task once, no depot inside a
    route, the flight-time limit, eq. 9), else one `InputError` naming the first violation. The one check
    of such routes: at the solve (`start_routes`) and when an experiment loads (`Solver.check_data`)."""
    if max(map(max, routes)) >= problem.n:
        why = f"an index beyond the {problem.n} waypoints (0 to {problem.n - 1})"
    else:
        report = validate(problem, routes, n_uavs, check_paths=False)
        why = None if report.valid else report.violations[0]
    if why is not None:
        raise InputError(solver, "warm_start", f"not a solution of this mission: {why}")


def _route(r) -> bool:
    """A route as given: a non-empty list of waypoint indices (ints >= 0, not bools)."""
    return (
        isinstance(r, list)
        and bool(r)
        and all(isinstance(x, int | np.integer) and not isinstance(x, bool) and x >= 0 for x in r)
    )


def start_routes(
    solver: str,
    problem: Problem,
    n_uavs: int,
    objective: str,
    warm,
    time_limit: float | None,
    rng: np.random.Generator,
) -> list[Route] | None:
    """`solver`'s start, `warm`: "none", "greedy", "aco-ls" or routes (waypoint indices)."""
    if warm == "none":
        return None
    if warm == "greedy":
        routes = greedy_routes(problem, n_uavs, rng)
    elif warm == "aco-ls":
        share = None if time_limit is None else 0.1 * time_limit
        budget = Budget(share, ACO_ITERATIONS)
        routes = AcoLsSolver().solve(problem, n_uavs, objective, budget, int(rng.integers(2**31))).routes
    else:  # routes given: a solution of this mission, or one line saying why not
        check_start(solver, problem, n_uavs, warm)
        routes = warm
    if not routes:
        return None
    lengths = [problem.route_length(r) for r in routes]
    limit = problem.route_cap
    if limit is not None and max(lengths) > limit:
        return None
    if problem.balance and sum(lengths) < n_uavs / 2 * max(lengths):
        return None
    return routes
