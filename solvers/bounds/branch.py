"""Branch-and-price on the bound's master: proven min-max optima (f2).

Decision at T: do N_v routes of length <= T cover every task exactly once? Each node of the search is the
master of `solvers.bounds.master` with partitioning rows (= 1, free duals: every solution visits each
task once, eqs. 4, 5) over the relaxed routes that avoid the node's removed arcs, priced by the same
exact integer DP. A node is pruned only when one exact pricing shows L(pi) > N_v T (then no solution with
f2 <= T uses its arcs); otherwise column generation runs to convergence and the node branches on the arc
flow x_ij = sum_r (visits of i -> j in r) lambda_r farthest from integer (x_ij = 0: the arc is removed;
x_ij = 1: every other arc out of i and into j is removed; proof trees take the strongest of the 8 farthest,
`_strong`). With integer arc flows every route in the solution is an elementary chain (each task has one
arc in and one out), so the solution is integer. Its routes are re-measured on the true matrix: the
discretised resource may let a route a little longer than T in, and such a route is cut off by branching
on its path (child k keeps its first k arcs and removes arc k + 1), which excludes exactly that route.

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

import highspy
import numpy as np

from ..highs import new_highs
from ..problem import Problem, Route
from .certificate import TreeCertificate, matrix_hash, route_limit
from .master import NG_SIZE, _Master, _Pool, _unit, certificate_of, column_generation, integer_data
from .pricing import hood_array, ng_neighbourhoods

GAP = 1e-6  # relative: proven when no solution has f2 <= U (1 - GAP); the ILP solvers' default gap
RESOLUTION = 500  # resource units per T: ng lengths are exact, the resource only shapes pruning bounds
# (measured on 30 random waypoints, N_v = 3: 500 proves in 12 s, 4000 in 30 s, with the same tree)
POOL_MIP_SHARE = 0.1  # of the time left, for the min-max MIP over the pooled routes at each root
FRONT_COLUMNS = 100  # columns a pricing adds in least_f1 (random 30 waypoints, N_v = 3, 80 s: 7 front
# points with 100, 5 with 30 or 300)
EPS = 1e-6  # an arc flow within EPS of an integer counts as that integer
STRONG = 8  # candidate arcs of strong branching in proof trees (`prove`, which mostly finds solutions, does
# better on the arc farthest from integer: README, "Proof trees")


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
    tree: list[dict] | None = None  # complete without routes: the proof tree (TreeCertificate's nodes)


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
    pool, unit, cap = _Pool(problem), _unit(problem), problem.route_cap_exact
    f2 = None if routes is None else problem.objectives(routes)[1]
    if f2 is None and cap is None:
        raise ValueError("prove needs a starting solution when routes have no length limit")
    nodes, lower, near = 0, problem.round_trip, True  # no solution has f2 < lower
    while True:
        if f2 is not None and lower >= f2 * (1 - gap):
            return Proof("optimal", routes, f2, lower, nodes, time.perf_counter() - t0)
        if f2 is None:
            bound = cap  # every route within the limit's cap
        elif near:  # the incumbent looks optimal (the start often is): test just below it
            bound = Fraction(f2 * (1 - gap))
        else:  # bisect between the proven `lower` and the incumbent
            bound = Fraction((lower + f2) / 2)
        found = _search(problem, n_uavs, bound, f2, pool, unit, resolution, ng_size, deadline)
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


def proof_tree(
    problem: Problem,
    n_uavs: int,
    bound: Fraction,
    time_limit: float,
    pool: _Pool | None = None,
    resolution: int = RESOLUTION,
    ng_size: int = NG_SIZE,
    cuts: bool = True,
) -> tuple[TreeCertificate | None, list[Route] | None, int]:
    """Branch-and-price at T = `bound` for a proof that no solution has f2 <= T: (its proof tree, None)
    when the search completed without one, (None, routes with f2 <= T) when it found one, (None, None)
    when time ran out; and the nodes searched. The tree is not checked here. `pool`: columns, cuts and
    grown neighbourhoods to start from (a bound's); `cuts`: separate subset-row cuts at every node."""
    pool = pool if pool is not None else _Pool(problem)
    unit, deadline = _unit(problem), time.perf_counter() + time_limit
    found = _search(problem, n_uavs, bound, None, pool, unit, resolution, ng_size, deadline, cuts=cuts,
                    hoods=pool.hoods, strong=STRONG)  # fmt: skip
    if found.tree is None:
        return None, found.routes, found.nodes
    return (
        TreeCertificate(n_uavs, str(bound), unit, matrix_hash(problem), tuple(found.tree)),
        None,
        found.nodes,
    )


def least_f1(
    problem: Problem,
    n_uavs: int,
    bound: Fraction,
    pool: _Pool,
    incumbent: list[Route] | None,
    deadline: float,
    resolution: int = RESOLUTION,
    ng_size: int = NG_SIZE,
) -> _Search:
    """The least f1 among solutions with f2 <= bound (an epsilon-constraint point of the Pareto front) to
    a relative GAP, by branch-and-price from `incumbent` (routes with f2 <= bound, or None): `routes` is the
    best solution found (None: none exists when `complete`), proven within GAP when `complete`."""
    return _search(problem, n_uavs, bound, None, pool, _unit(problem), resolution, ng_size, deadline,
                   minimise_f1=True, incumbent=incumbent)  # fmt: skip


def _search(
    problem, n_uavs, bound: Fraction, upper, pool, unit, resolution, ng_size, deadline, minimise_f1=False,
    incumbent=None, cuts=False, hoods=None, strong=1,
) -> _Search:  # fmt: skip
    """Depth-first branch-and-price for a solution with f2 <= bound; it may instead return one that is
    only better than `upper` (the incumbent's f2, None if there is none), found by the pool MIP.
    `minimise_f1`: the least f1 among those instead, from `incumbent`: every node is priced to convergence,
    with subset-row cuts separated on its LP (on 12 closed tasks, N_v = 3, the hardest T took 1 node with
    them and 509 without), and pruned once L(pi) > the incumbent's f1 (1 - GAP), or N_v T while there is
    none (f1 <= N_v T). `cuts`: separate subset-row cuts in the decision too; `hoods`: the ng
    neighbourhoods (lists of task positions) instead of each task's `ng_size` nearest; `strong`: the
    candidate arcs of strong branching (`_strong`; 1: the arc farthest from integer)."""
    root = integer_data(problem, bound, unit, resolution)
    if root is None:
        return _Search(None, False, 0)
    m = len(root.cs)
    if hoods is not None:
        ng = hood_array(hoods)
    else:
        ng = ng_neighbourhoods(root.cost, ng_size) if ng_size > 1 else None
    stack = [(np.zeros((m + 1, m + 1), dtype=bool), None, 0)]  # (removed arcs, the parent's duals, node)
    nodes, complete, best = 0, True, incumbent
    tree: list[dict | None] = [None]  # the proof tree's nodes (decision only), children after parents

    def new() -> int:
        tree.append(None)
        return len(tree) - 1

    def arc(i, j) -> list:
        return ["start" if i == m else int(i), "end" if j == m else int(j)]

    sum_of = lambda routes: problem.objectives(routes)[0]  # noqa: E731
    while stack:
        if time.perf_counter() >= deadline:
            return _Search(best if minimise_f1 else None, False, nodes)
        removed, center, at = stack.pop()
        master = _Master(root.without(removed), unit, n_uavs, (n_uavs + 1) * float(bound), partition=True)
        master.add_pool(pool, exact=True)
        if minimise_f1:  # the node's least f1 needs its LP optimum: converge unless L(pi) prunes it
            goal = None if best is None else Fraction(sum_of(best) * (1 - GAP))
            out = column_generation(master, pool, n_uavs, bound, deadline, ng, center, False, True, True,
                                    target=goal, columns=FRONT_COLUMNS)  # fmt: skip
        else:
            # LP(T) <= the restricted master's value: once that is <= N_v T the node cannot be pruned, so it
            # branches on the restricted solution at once (converging first only when it still needs slack)
            out = column_generation(master, pool, n_uavs, bound, deadline, ng, center, exact=True, cuts=cuts)
            if out.outcome == "cannot" and master.values()[0].max() > EPS:
                out = column_generation(master, pool, n_uavs, bound, deadline, ng, out.pi, False, True, False)
        nodes += 1
        if out.outcome == "certified":  # pruned: L(pi) > N_v T (or the incumbent's f1), exactly
            if not minimise_f1:  # a leaf of the decision's proof tree
                tree[at] = certificate_of(problem, n_uavs, bound, out, root, True).leaf()
            continue
        if out.outcome == "timeout":
            return _Search(best if minimise_f1 else None, False, nodes)
        slack, values = master.values()
        if nodes == 1:  # the root: the best partition from the pooled routes
            better = _pool_mip(problem, n_uavs, pool, deadline, float(bound) if minimise_f1 else None)
            if better is not None and minimise_f1:
                if best is None or sum_of(better) < sum_of(best) * (1 - GAP):
                    best = better
            elif better is not None:
                f2 = problem.objectives(better)[1]
                if f2 <= float(bound) or (upper is not None and f2 < upper * (1 - GAP)):
                    return _Search(better, True, nodes)
        flow = np.zeros((m + 1, m + 1))
        for route, v in zip(master.order, values):
            if v > EPS:
                np.add.at(flow, _arcs(route, m), v)  # an arc flown twice counts twice
        fractional = np.abs(flow - np.round(flow))
        if fractional.max() > EPS:  # branch on the strongest of the arcs farthest from integer
            goal = n_uavs * float(bound) if not minimise_f1 or best is None else sum_of(best) * (1 - GAP)
            i, j = _strong(master, fractional, goal, strong)
            drop, keep = removed.copy(), _keep(removed, i, j, m)
            drop[i, j] = True
            without, with_ = new(), new()
            tree[at] = {"arc": arc(i, j), "without": without, "with": with_}
            children = [(drop, out.pi, without), (keep, out.pi, with_)]
            stack += children if flow[i, j] >= 0.5 else children[::-1]
            continue
        if slack.max() > EPS:  # an uncovered task at converged duals that did not certify: leave it open
            complete = False
            continue
        chosen = [list(r) for r, v in zip(master.order, values) if v > 0.5]
        tasks = problem.tasks
        solution = [[problem.start, *(tasks[k] for k in r), problem.end] for r in chosen]
        solution += [[problem.start, problem.end]] * (n_uavs - len(solution))
        lengths = [problem.route_length(r) for r in solution]
        longest = float(route_limit(problem, bound))  # T': a route longer is in no solution with f2 <= T
        too_long = [r for r, length in zip(chosen, lengths) if length > longest]
        if not too_long and not minimise_f1:
            return _Search(solution, True, nodes)
        if not too_long:  # the node's optimum (its LP is integer), unless pricing stalled before the LP's
            if best is None or sum_of(solution) < sum_of(best):
                best = solution
            complete &= out.outcome != "stalled"
            continue
        path = _arcs(tuple(too_long[0]), m)  # exclude this route: keep arcs 0..k-1, remove arc k
        for k in range(len(path[0])):
            child = removed.copy()
            for a, b in zip(path[0][:k], path[1][:k]):
                child = _keep(child, a, b, m)
            child[path[0][k], path[1][k]] = True
            without, with_ = new(), new()
            tree[at] = {"arc": arc(path[0][k], path[1][k]), "without": without, "with": with_}
            stack.append((child, out.pi, without))
            at = with_
        tree[at] = {"route": [int(t) for t in too_long[0]]}  # flown whole on this branch: longer than T
    proof = tree if complete and not minimise_f1 else None
    return _Search(best if minimise_f1 else None, complete, nodes, proof)


def _strong(master: _Master, fractional: np.ndarray, goal: float, candidates: int) -> tuple[int, int]:
    """Strong branching: of the `candidates` arcs farthest from integer, the one whose two children rise
    most towards `goal` (the value that prunes a node), each child judged by the node's restricted master
    without the columns it forbids (no pricing: an upper bound on the child's LP, as in Pecin, Pessoa,
    Poggi & Uchoa 2017's first phase); the score is the product of the two rises, each capped at the goal
    (Achterberg, Koch & Martin 2005)."""
    order = np.argsort(-fractional, axis=None, kind="stable")[:candidates]
    order = order[fractional.flat[order] > EPS]
    shape = fractional.shape
    if len(order) == 1:
        return np.unravel_index(order[0], shape)
    h, m = master.h, master.m
    column, tail, head = master.arcs()
    base = h.getInfo().objective_function_value
    floor = 1e-6 * max(goal - base, 1e-9)

    def value(forbidden: np.ndarray) -> float:  # the restricted master without the `forbidden` arcs' columns
        index = (m + 1 + np.unique(column[forbidden])).astype(np.int32)
        zero = np.zeros(len(index))
        h.changeColsBounds(len(index), index, zero, zero)
        h.run()
        out = h.getInfo().objective_function_value
        h.changeColsBounds(len(index), index, zero, np.full(len(index), highspy.kHighsInf))
        return min(out, goal)

    scores = []
    for flat_index in order:
        without, with_ = _forbidden(tail, head, *np.unravel_index(flat_index, shape), m)
        rises = [value(without) - base, value(with_) - base]
        scores.append(max(rises[0], floor) * max(rises[1], floor))
    return np.unravel_index(order[int(np.argmax(scores))], shape)


def _forbidden(tail: np.ndarray, head: np.ndarray, i: int, j: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Which of the arcs `tail` -> `head` each child of a branch on i -> j removes: (without: i -> j;
    with: every other arc out of task i and into task j, as `_keep`)."""
    flown = (tail == i) & (head == j)
    return flown, (((tail == i) & (i < m)) | ((head == j) & (j < m))) & ~flown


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


def _pool_mip(problem: Problem, n_uavs: int, pool, deadline: float, cap: float | None = None):
    """Min f2 (with `cap`: min f1 over routes of length <= cap) over partitions of the tasks into at most
    N_v elementary pooled routes (HiGHS MIP, a share of the time left): a primal heuristic, so its routes
    are re-measured and nothing is trusted. None if it finds none."""
    tasks = problem.tasks
    limits = [x for x in (problem.route_cap, cap) if x is not None]
    limit = min(limits) if limits else None
    routes, full, lengths = [], [], []
    for r in pool.routes:
        route = [problem.start, *(tasks[k] for k in r), problem.end]
        length = problem.route_length(route)
        if len(set(r)) == len(r) and (limit is None or length <= limit):
            routes.append(r)
            full.append(route)
            lengths.append(length)
    n, m = len(routes), len(tasks)
    h = new_highs(threads=1)
    h.setOptionValue("time_limit", max(0.01, POOL_MIP_SHARE * (deadline - time.perf_counter())))
    inf = highspy.kHighsInf
    # columns: lambda_r (binary; for min f1 cost len_r less the idle route's, which the others fly), then
    # z = f2 (cost 1 for min f2); rows: each task once, at most N_v routes, z >= len_r lambda_r
    idle = problem.route_length([problem.start, problem.end])
    costs = np.zeros(n) if cap is None else np.asarray(lengths, dtype=float) - idle
    h.addCols(n, costs, np.zeros(n), np.ones(n), 0, [], [], [])
    h.addCol(1.0 if cap is None else 0.0, 0.0, inf, 0, [], [])
    h.changeColsIntegrality(n, np.arange(n, dtype=np.int32), np.full(n, highspy.HighsVarType.kInteger))
    for covering in _incidence(routes, m):
        h.addRow(1.0, 1.0, len(covering), np.asarray(covering, dtype=np.int32), np.ones(len(covering)))
    h.addRow(0.0, n_uavs, n, np.arange(n, dtype=np.int32), np.ones(n))
    for k in range(n if cap is None else 0):
        h.addRow(0.0, inf, 2, np.array([k, n], dtype=np.int32), np.array([-lengths[k], 1.0]))
    h.run()
    if h.getInfo().primal_solution_status != 2:  # no feasible point
        return None
    x = np.asarray(h.getSolution().col_value)[:n]
    chosen = [full[k] for k in np.flatnonzero(x > 0.5)]
    covered = sorted(w for r in chosen for w in r[1:-1])
    if covered != sorted(tasks) or len(chosen) > n_uavs:
        return None
    return chosen + [[problem.start, problem.end]] * (n_uavs - len(chosen))


def _incidence(routes, m: int) -> list[list[int]]:
    """For each task, the routes that visit it."""
    out = [[] for _ in range(m)]
    for k, r in enumerate(routes):
        for t in r:
            out[t].append(k)
    return out
