"""Exact pricing over relaxed routes: the least reduced cost c_r - sum_i pi_i a_ir over q-routes with
2-cycle elimination (Christofides, Mingozzi & Toth 1981) whose discretised length is at most L.

A q-route runs start -> tasks -> end and may visit a task more than once (a_ir counts the visits), but never
i -> j -> i. Every elementary route is a q-route, so the minimum here is at most the minimum over true
routes: the relaxation keeps the bound valid. Everything is integer (costs and duals in the same integer
unit, lengths in resource units), so the minimum is exact: no float rounding can certify a wrong bound.

Labels: for each resource value u and last task j, the two cheapest partial routes whose predecessors
differ (the second is needed when the best one's predecessor is the task to extend to). Every edge uses at
least one resource unit, so the layers u = 0, 1, ... are final when they are extended.
"""

from __future__ import annotations

import numpy as np
from numba import njit

INF = np.iinfo(np.int64).max // 4


@njit(cache=True)
def _insert(val, pred, rank, u, j, v, p, k):
    if v < val[u, j, 0]:
        if p != pred[u, j, 0]:  # the old best becomes the second (distinct predecessors)
            val[u, j, 1], pred[u, j, 1], rank[u, j, 1] = val[u, j, 0], pred[u, j, 0], rank[u, j, 0]
        val[u, j, 0], pred[u, j, 0], rank[u, j, 0] = v, p, k
    elif p != pred[u, j, 0] and v < val[u, j, 1]:
        val[u, j, 1], pred[u, j, 1], rank[u, j, 1] = v, p, k


@njit(cache=True)
def label(cost, res, cs, rs, ce, re, pi, limit):
    """cost/res (m, m): task-to-task cost and resource; cs/rs, ce/re (m): start -> task, task -> end;
    pi (m): duals in cost units. Returns the labels (value, predecessor task or -1 for the start, the
    predecessor's label rank) over (u, j, rank), and the closed value of each label (INF if it cannot
    reach the end within `limit`)."""
    m = len(pi)
    val = np.full((limit + 1, m, 2), INF, dtype=np.int64)
    pred = np.full((limit + 1, m, 2), -2, dtype=np.int64)
    rank = np.zeros((limit + 1, m, 2), dtype=np.int64)
    for j in range(m):
        if rs[j] <= limit:
            _insert(val, pred, rank, rs[j], j, cs[j] - pi[j], -1, 0)
    closed = np.full((limit + 1, m, 2), INF, dtype=np.int64)
    for u in range(limit + 1):
        for i in range(m):
            for k in range(2):
                v = val[u, i, k]
                if v >= INF:
                    continue
                if u + re[i] <= limit:
                    closed[u, i, k] = v + ce[i]
                p = pred[u, i, k]
                for j in range(m):
                    if j == i or j == p:  # 2-cycle elimination
                        continue
                    u2 = u + res[i, j]
                    if u2 <= limit:
                        _insert(val, pred, rank, u2, j, v + cost[i, j] - pi[j], i, k)
    return val, pred, rank, closed


@njit(cache=True)
def route_of(pred, rank, res, rs, u, j, k):
    """The tasks of label (u, j, k), in order from the start."""
    out = []
    while True:
        out.append(j)
        p, r = pred[u, j, k], rank[u, j, k]
        if p < 0:
            break
        u, j, k = u - res[p, j], p, r
    return out[::-1]


def min_reduced_cost(cost, res, cs, rs, ce, re, pi, limit, idle_cost, n_routes: int = 0):
    """(least reduced cost over the relaxed routes and the idle route, the `n_routes` cheapest routes as
    task lists with their reduced costs)."""
    _, pred, rank, closed = label(cost, res, cs, rs, ce, re, pi, limit)
    best = min(int(closed.min()), int(idle_cost))
    routes = []
    if n_routes:
        flat = np.argsort(closed, axis=None)[: 4 * n_routes]
        seen = set()
        for f in flat:
            u, j, k = np.unravel_index(f, closed.shape)
            if closed[u, j, k] >= INF:
                break
            r = tuple(route_of(pred, rank, res, rs, u, j, k))
            if r not in seen:
                seen.add(r)
                routes.append((r, int(closed[u, j, k])))
            if len(routes) == n_routes:
                break
    return best, routes
