"""A descent in time for dynamic missions (`aco-ls`): relocate one task (to any place in any route), swap
two tasks, or reverse a stretch of one route (2-opt), first improvement, every move judged by flying the
changed routes (`Problem.fly`, memoised legs). Order: (f1, f2) for `sum`, (f2, f1) for `max`; a move
whose routes break a limit is not taken."""

from __future__ import annotations

import time

from .problem import Problem, Route


def descend(
    problem: Problem, routes: list[Route], objective: str, deadline: float | None = None
) -> list[Route]:
    flown: dict[tuple, float] = {}

    def arrival(route: Route) -> float:
        key = tuple(route)
        if key not in flown:
            f = problem.fly(route)
            flown[key] = float("inf") if problem.violation(route, f) else f.arrival
        return flown[key]

    def value(rs) -> tuple[float, float]:
        a = [arrival(r) for r in rs]
        return (sum(a), max(a)) if objective == "sum" else (max(a), sum(a))

    best = [list(r) for r in routes]
    current = value(best)
    improved = True
    while improved and (deadline is None or time.perf_counter() < deadline):
        improved = False
        for candidate in _neighbours(best):
            v = value(candidate)
            if v[0] < current[0] - 1e-9 or (v[0] <= current[0] + 1e-9 and v[1] < current[1] - 1e-9):
                best, current, improved = candidate, v, True
                break
            if deadline is not None and time.perf_counter() >= deadline:
                break
    return best


def _neighbours(routes: list[Route]):
    m = len(routes)
    for a in range(m):  # relocate
        for i in range(1, len(routes[a]) - 1):
            task = routes[a][i]
            rest = routes[a][:i] + routes[a][i + 1 :]
            for b in range(m):
                target = rest if b == a else routes[b]
                for j in range(1, len(target)):
                    if b == a and j == i:
                        continue
                    out = [list(r) for r in routes]
                    out[a] = rest
                    out[b] = target[:j] + [task] + target[j:]
                    yield out
    for a in range(m):  # swap
        for b in range(a, m):
            for i in range(1, len(routes[a]) - 1):
                for j in range(1 if b > a else i + 1, len(routes[b]) - 1):
                    out = [list(r) for r in routes]
                    out[a][i], out[b][j] = routes[b][j], routes[a][i]
                    yield out
    for a in range(m):  # 2-opt: reverse routes[a][i..j]
        for i in range(1, len(routes[a]) - 2):
            for j in range(i + 1, len(routes[a]) - 1):
                out = [list(r) for r in routes]
                out[a][i : j + 1] = routes[a][i : j + 1][::-1]
                yield out
