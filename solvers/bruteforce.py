"""Exact answers on tiny instances by enumeration: the ground truth the other solvers are tested against.

Held-Karp gives, for every subset S of tasks, the shortest route start -> S -> end (an empty S is the
direct flight). Any optimum of f1 (eq. 2) or f2 (eq. 3) gives each UAV such a shortest route over its own
subset, so it is enough to search the ways of splitting the tasks among N_v identical UAVs:
a subset DP over 3^n (sum or max of the route costs) for the single objectives, and an enumeration of
set partitions for the exact Pareto front. Limited to `MAX_TASKS` tasks (`MAX_PARETO_TASKS` for fronts).
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .interface import Budget, Solver, SolveResult
from .problem import Problem

MAX_TASKS = 10
MAX_PARETO_TASKS = 8


def subset_routes(problem: Problem) -> tuple[np.ndarray, list[list[int]]]:
    """cost[mask] and route[mask] (waypoint indices, depot to depot) for every subset of tasks."""
    tasks, c, s, t = problem.tasks, problem.matrix, problem.start, problem.end
    n = len(tasks)
    if n > MAX_TASKS:
        raise InputError("--solver", "bruteforce", f"{n} tasks; enumeration is limited to {MAX_TASKS}")
    size = 1 << n
    dp = np.full((size, n), np.inf)  # dp[S, j]: shortest start -> S ending at task j
    parent = np.full((size, n), -1, dtype=np.int64)
    for j in range(n):
        dp[1 << j, j] = c[s, tasks[j]]
    sub = c[np.ix_(tasks, tasks)]
    for mask in range(1, size):
        row = dp[mask]
        if not np.isfinite(row).any():
            continue
        for k in range(n):
            if mask >> k & 1:
                continue
            cand = row + sub[:, k]
            j = int(np.argmin(cand))
            if cand[j] < dp[mask | 1 << k, k]:
                dp[mask | 1 << k, k], parent[mask | 1 << k, k] = cand[j], j
    to_end = c[tasks, t]
    cost = np.empty(size)
    routes: list[list[int]] = []
    for mask in range(size):
        if mask == 0:
            cost[0] = c[s, t]
            routes.append([s, t])
            continue
        total = dp[mask] + to_end
        j = int(np.argmin(total))
        cost[mask] = total[j]
        order, m = [], mask
        while j >= 0:
            order.append(tasks[j])
            j, m = int(parent[m, j]), m & ~(1 << j)
        routes.append([s, *order[::-1], t])
    return cost, routes


def optimum(problem: Problem, n_uavs: int, objective: str) -> tuple[float, list[list[int]]]:
    """Optimal f1 (objective "sum") or f2 ("max") and one optimal set of routes."""
    cost, routes = subset_routes(problem)
    full = len(cost) - 1
    combine = np.add if objective == "sum" else np.maximum
    best = cost.copy()  # best[S] with k UAVs covering exactly S
    choice = [np.arange(len(cost))]  # choice[k][S]: the subset given to the k-th UAV
    for _ in range(1, n_uavs):
        pick = np.zeros(len(cost), dtype=np.int64)
        new = combine(best, cost[0])  # the new UAV idle
        for mask in range(1, len(cost)):
            sub = mask
            while sub:  # the new UAV takes `sub`, the others cover the rest
                v = combine(best[mask ^ sub], cost[sub])
                if v < new[mask]:
                    new[mask], pick[mask] = v, sub
                sub = (sub - 1) & mask
        best = new
        choice.append(pick)
    out, mask = [], full
    for k in range(n_uavs - 1, 0, -1):
        sub = int(choice[k][mask])
        out.append(routes[sub])
        mask ^= sub
    out.append(routes[mask])
    return float(best[full]), out[::-1]


def pareto_front(problem: Problem, n_uavs: int) -> list[tuple[float, float, list[list[int]]]]:
    """Every non-dominated (f1, f2) point with one solution each, sorted by f1."""
    cost, routes = subset_routes(problem)
    n = len(problem.tasks)
    if n > MAX_PARETO_TASKS:
        raise InputError(
            "--solver", "bruteforce", f"{n} tasks; Pareto enumeration is limited to {MAX_PARETO_TASKS}"
        )
    points = {}

    def blocks(items, k):  # set partitions of items into at most k blocks (as masks)
        if not items:
            yield []
            return
        first, rest = items[0], items[1:]
        for part in blocks(rest, k):
            for i in range(len(part)):
                yield part[:i] + [part[i] | 1 << first] + part[i + 1 :]
            if len(part) < k:
                yield part + [1 << first]

    for part in blocks(list(range(n)), n_uavs):
        lengths = [cost[b] for b in part] + [cost[0]] * (n_uavs - len(part))
        key = (round(float(sum(lengths)), 9), round(float(max(lengths)), 9))
        if key not in points:
            points[key] = [routes[b] for b in part] + [routes[0]] * (n_uavs - len(part))
    front, best_f2 = [], np.inf
    for f1, f2 in sorted(points):
        if f2 < best_f2 - 1e-9:
            front.append((f1, f2, points[(f1, f2)]))
            best_f2 = f2
    return front


class BruteForceSolver(Solver):
    """Registry name `bruteforce`: proven optimum of the chosen objective on instances of <= 10 tasks."""

    name = "bruteforce"

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        value, routes = optimum(problem, n_uavs, objective)
        f1, f2 = problem.objectives(routes)
        return SolveResult(routes, "optimal", f1=f1, f2=f2, bound=value)
