"""Brute force over the relaxed route sets of a certificate, for tests: every ng-route (or q-route)
within the resource limit, by depth-first enumeration with no pruning at all. Floors computed here too,
from the matrix, in exact fractions (the definitions of `solvers.bounds.checker`'s docstring)."""

import math
from fractions import Fraction
from functools import cache

SHRINK = 1 - Fraction(1, 10**12)


class TooMany(Exception):
    """More relaxed walks than the brute force was asked to enumerate."""


def floored(problem, unit: int, delta: Fraction, bound: Fraction):
    """(cost, res) as functions of waypoint indices, and the resource limit R."""
    cap = problem.route_cap_exact  # the validator's longest route: limit (1 + LIMIT_TOL)
    limit = bound if cap is None else min(bound, cap)
    c = problem.matrix.tolist()

    @cache
    def cost(a, b):
        return math.floor(Fraction(c[a][b]) * SHRINK * unit)

    @cache
    def res(a, b):
        return math.floor(Fraction(c[a][b]) * SHRINK / delta)

    return cost, res, math.floor(limit / delta)


def cut_coefficient(walk, tasks, memory) -> int:
    """alpha of a limited-memory subset-row cut on a walk (task positions), scanned whole: the visits
    of `tasks` counted in pairs, a pair broken by any visit outside `memory`."""
    alpha, count = 0, 0
    for k in walk:
        if k not in memory:
            count = 0
        elif k in tasks:
            count += 1
            if count == 2:
                alpha, count = alpha + 1, 0
    return alpha


def least_reduced_cost(
    problem, unit, delta, bound, pi, ng=(), by_length=False, max_routes=20_000, cuts=(), removed=frozenset()
) -> int | float:
    """min over relaxed routes and the idle route of c_r - sum pi a_r - sum sigma alpha_r (pi in
    problem.tasks order; ng as in a certificate, () = q-routes; cuts as (tasks, memory, sigma)), within R
    resource units, or (`by_length`) within floor(T' unit) of floored cost (the branch-and-price's exact
    lengths), flying no arc in `removed` (pairs of task positions, -1 as the start or the end; inf when no
    route is left). Raises TooMany past `max_routes` walks."""
    cost, res, R = floored(problem, unit, Fraction(delta), Fraction(bound))
    if by_length:
        cap = problem.route_cap_exact
        limit = Fraction(bound) if cap is None else min(Fraction(bound), cap)
        res, R = cost, math.floor(limit * unit)
    tasks, s, e = problem.tasks, problem.start, problem.end
    m = len(tasks)
    hoods = [set(row) for row in ng] if ng else [{j} for j in range(m)]
    best = cost(s, e) if (-1, -1) not in removed else math.inf
    count = 0
    cut_sets = [(set(c), set(mem), sigma) for c, mem, sigma in cuts]
    stack = [
        (j, res(s, tasks[j]), cost(s, tasks[j]) - pi[j], frozenset({j}), -1, (j, None))
        for j in range(m)
        if (-1, j) not in removed
    ]
    while stack:
        j, u, v, memory, pred, walk = stack.pop()
        if u > R:
            continue
        count += 1
        if count > max_routes:
            raise TooMany
        closes = (j, -1) not in removed and u + res(tasks[j], e) <= R
        if closes and v + cost(tasks[j], e) < best:  # penalties are >= 0
            visits, link = [], walk  # the walk, from its linked list (last task first)
            while link is not None:
                visits.append(link[0])
                link = link[1]
            visits.reverse()
            penalty = sum(-sigma * cut_coefficient(visits, c, mem) for c, mem, sigma in cut_sets)
            best = min(best, v + cost(tasks[j], e) + penalty)
        for k in range(m):
            if k == j or k == pred or k in memory or u + res(tasks[j], tasks[k]) > R or (j, k) in removed:
                continue
            stack.append(
                (
                    k,
                    u + res(tasks[j], tasks[k]),
                    v + cost(tasks[j], tasks[k]) - pi[k],
                    frozenset((memory & hoods[k]) | {k}),
                    j,
                    (k, walk),
                )
            )
    return best
