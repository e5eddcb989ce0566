"""Branch-and-price on the bound's master: proven min-max optima (f2).

Decision at T: do N_v routes of length <= T cover every task exactly once? Each node of the search is the
master of `solvers.bounds.master` with partitioning rows (= 1, free duals: every solution visits each
task once, eqs. 4, 5) over the relaxed routes that avoid the node's removed arcs, priced by the same
exact integer DP. A node is pruned only when one exact pricing shows L(pi) > N_v T (then no solution with
f2 <= T uses its arcs); otherwise column generation runs to convergence and the node branches on the arc
flow x_ij = sum_r (visits of i -> j in r) lambda_r farthest from integer (x_ij = 0: the arc is removed;
x_ij = 1: every other arc out of i and into j is removed). With integer arc flows every route in the
solution is an elementary chain (each task has one arc in and one out), so the solution is integer. Its
routes are re-measured on the true matrix: the discretised resource may let a route a little longer than
T in, and such a route is cut off by branching on its path (child k keeps its first k arcs and removes
arc k + 1), which excludes exactly that route.

`prove` runs the decision at T = U (1 - gap), U the incumbent's f2 (the heuristic start is often
optimal). A solution found at T becomes the incumbent, and a complete search without one proves that no
solution has f2 <= T (the new lower bound); after an improvement T bisects between the two, back to
U (1 - gap) as soon as a search needed branching (the optimum is then likely close). Optimal when the
lower bound reaches U (1 - gap). Search is depth-first; the column pool is shared by every node and T.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..problem import Problem, Route
from .master import NG_SIZE, _Master, _Pool, _unit, column_generation, integer_data
from .pricing import ng_neighbourhoods

GAP = 1e-6  # relative: proven when no solution has f2 <= U (1 - GAP); the ILP solvers' default gap
RESOLUTION = 4000
EPS = 1e-6  # an arc flow within EPS of an integer counts as that integer


@dataclass
class Proof:
    status: str  # optimal (f2 proven within `gap`), feasible (time ran out), infeasible (proven), timeout
    routes: list[Route] | None  # the incumbent, None if no solution is known
    f2: float | None
    bound: float  # every solution has f2 > bound (>= when it is the round-trip bound)
    nodes: int = 0
    seconds: float = 0.0


@dataclass
class _Search:
    routes: list[Route] | None  # a solution with f2 <= T, if one was found
    complete: bool  # every node was resolved: without routes, no solution has f2 <= T
    nodes: int


def prove(
    problem: Problem,
    n_uavs: int,
    routes: list[Route] | None = None,
    time_limit: float = 60.0,
    gap: float = GAP,
    resolution: int = RESOLUTION,
    ng_size: int = NG_SIZE,
) -> Proof:
    """Prove the min-max optimum from a starting solution `routes` (None: search for one within the
    flight-time limit, which then must exist)."""
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    pool, unit, cap = _Pool(problem), _unit(problem), problem.max_route_length
    f2 = None if routes is None else problem.objectives(routes)[1]
    if f2 is None and cap is None:
        raise ValueError("prove needs a starting solution when routes have no length limit")
    nodes, lower, near = 0, problem.round_trip, True  # no solution has f2 < lower
    while True:
        if f2 is not None and lower >= f2 * (1 - gap):
            return Proof("optimal", routes, f2, lower, nodes, time.perf_counter() - t0)
        if f2 is None:
            bound = Fraction(cap)
        elif near:  # the incumbent looks optimal (the start often is): test just below it
            bound = Fraction(f2 * (1 - gap))
        else:  # bisect between the proven `lower` and the incumbent
            bound = Fraction((lower + f2) / 2)
        found = _search(problem, n_uavs, bound, pool, unit, resolution, ng_size, deadline)
        nodes += found.nodes
        if found.routes is not None:
            routes, f2, near = found.routes, problem.objectives(found.routes)[1], False
        elif found.complete:
            if f2 is None:
                return Proof("infeasible", None, None, float(bound), nodes, time.perf_counter() - t0)
            lower = float(bound)
            near = found.nodes > 1  # it took branching: the optimum is likely close above
        else:
            status = "feasible" if f2 is not None else "timeout"
            return Proof(status, routes, f2, lower, nodes, time.perf_counter() - t0)


def _search(problem, n_uavs, bound: Fraction, pool, unit, resolution, ng_size, deadline) -> _Search:
    """Depth-first branch-and-price for a solution with f2 <= bound."""
    root = integer_data(problem, bound, unit, resolution)
    if root is None:
        return _Search(None, False, 0)
    m = len(root.cs)
    ng = ng_neighbourhoods(root.cost, ng_size) if ng_size > 1 else None
    stack = [(np.zeros((m + 1, m + 1), dtype=bool), None)]  # (removed arcs, the parent's duals)
    nodes, complete = 0, True
    while stack:
        if time.perf_counter() >= deadline:
            return _Search(None, False, nodes)
        removed, center = stack.pop()
        master = _Master(root.without(removed), unit, n_uavs, (n_uavs + 1) * float(bound), partition=True)
        master.add_pool(pool)
        out = column_generation(master, pool, n_uavs, bound, deadline, ng, center, stop_below=False)
        nodes += 1
        if out.outcome == "certified":
            continue  # pruned: L(pi) > N_v T, exactly
        if out.outcome == "timeout":
            return _Search(None, False, nodes)
        slack, idle, values = master.values()
        flow = np.zeros((m + 1, m + 1))
        for route, v in zip(master.order, values):
            if v > EPS:
                np.add.at(flow, _arcs(route, m), v)  # an arc flown twice counts twice
        fractional = np.abs(flow - np.round(flow))
        if fractional.max() > EPS:  # branch on the arc farthest from integer
            i, j = np.unravel_index(np.argmax(fractional), flow.shape)
            drop, keep = removed.copy(), _keep(removed, i, j, m)
            drop[i, j] = True
            stack += [(drop, out.pi), (keep, out.pi)] if flow[i, j] >= 0.5 else [(keep, out.pi), (drop, out.pi)]
            continue
        if slack.max() > EPS:  # an uncovered task at converged duals that did not certify: leave it open
            complete = False
            continue
        chosen = [list(r) for r, v in zip(master.order, values) if v > 0.5]
        tasks = problem.tasks
        solution = [[problem.start, *(tasks[k] for k in r), problem.end] for r in chosen]
        solution += [[problem.start, problem.end]] * (n_uavs - len(solution))
        lengths = [problem.route_length(r) for r in solution]
        too_long = [r for r, length in zip(chosen, lengths) if length > float(bound)]
        if not too_long:
            return _Search(solution, True, nodes)
        path = _arcs(tuple(too_long[0]), m)  # exclude this route: keep arcs 0..k-1, remove arc k
        for k in range(len(path[0])):
            child = removed.copy()
            for a, b in zip(path[0][:k], path[1][:k]):
                child = _keep(child, a, b, m)
            child[path[0][k], path[1][k]] = True
            stack.append((child, out.pi))
    return _Search(None, complete, nodes)


def _arcs(route: tuple[int, ...], m: int) -> tuple[np.ndarray, np.ndarray]:
    """The arcs of a task route as (from, to) index arrays: m is the start (from) and the end (to)."""
    r = np.asarray(route)
    return np.r_[m, r], np.r_[r, m]


def _keep(removed: np.ndarray, i: int, j: int, m: int) -> np.ndarray:
    """Removed arcs when arc i -> j must be flown: every other arc out of task i and into task j goes."""
    out = removed.copy()
    if i < m:
        out[i, :] = True
    if j < m:
        out[:, j] = True
    out[i, j] = removed[i, j]
    return out
