"""The integer programs. Both give the same optima (tested); `compact` is the fast default.

Nodes: S (start depot), the tasks T, E (end depot). For closed tours (start = end) the depot is split
into S and E, so "leave the depot" and "return to it" are different arcs. Arcs: S->j, i->j, i->E for
i, j in T, and S->E, the direct flight of an idle UAV.

`paper`: the seed paper's model (1)-(9), with x[i, j, k] = 1 if UAV k flies i -> j.
  (4), (5) every task entered and left exactly once over all UAVs; (6), (7) every UAV leaves S once and
  reaches E once (S->E when idle); (8) flow conservation per UAV, so each UAV's arcs form one connected
  route; L_k = the route length of UAV k, f1 = sum L_k (eq. 2), z >= L_k (eq. 3 linearised);
  eq. 9 as f1 >= lambda L_k for every k (lambda = N_v / 2). The paper has no subtour elimination:
  written literally it admits cycles among tasks detached from the depots. Added: aggregated MTZ,
  u_j >= u_i + 1 - n (1 - sum_k x[i, j, k]) with u in [1, n]. Symmetry breaking L_1 >= L_2 >= ... (the
  UAVs are identical).
`compact`: two-index arcs x[i, j] for identical UAVs (no UAV labels, so no symmetry), an integer y for
  the number of idle UAVs, and distance labels d_i (arrival distance at task i): d_j >= d_i + c_ij when
  x[i, j] = 1 (big-M with bounds tightened from lb_j = c_sj and ub_i = U - c_it), which also eliminates
  subtours when costs are positive (MTZ counters are added when a zero-cost arc joins two tasks);
  z >= d_i + c_iE when x[i, E] = 1 bounds every route, and for every task without the big-M when the
  costs obey the triangle inequality (measured: 60 s -> 3 s to prove f2 at 15 waypoints); eq. 9 as
  f1 >= lambda (d_i + c_iE) on the last arcs. (Desrochers-Laporte lifting of the label rows was tried
  and bought nothing measurable; it is not used.)
Valid inequalities in both: z >= max_k (c_sk + c_kt), N_v z >= f1, and z >= c_st when a UAV is idle.
The flight-time limit caps every route (L_k, or d_i + c_iE) at `Problem.route_cap` (the validator's reading).
`U` is an upper bound on any route of some optimal solution (from the caller: a heuristic's objective,
the flight-time limit, or a bound valid for every route).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from ..problem import Problem
from .model import INF, MilpModel

S, E = "S", "E"


@dataclass
class Formulation:
    model: MilpModel
    kind: str
    n_uavs: int
    f1: int  # column of f1
    z: int  # column of the f2 bound
    arcs: dict = field(default_factory=dict)  # (i, j[, k]) -> column; i may be S, j may be E
    extra: dict = field(default_factory=dict)  # other columns by role


def _cost(problem: Problem, i, j) -> float:
    c = problem.matrix
    return float(c[problem.start if i == S else i, problem.end if j == E else j])


def route_upper_bound(problem: Problem) -> float:
    """A bound valid for every route: the longest way out of the start plus that out of each task."""
    c, tasks = problem.matrix, problem.tasks
    out = [max(c[problem.start, k] for k in tasks + [problem.end])]
    out += [max(c[i, k] for k in tasks + [problem.end] if k != i) for i in tasks]
    return float(sum(out))


def build(
    problem: Problem, n_uavs: int, kind: str = "compact", route_ub: float | None = None, balance: bool = False
) -> Formulation:
    ub = route_upper_bound(problem)
    if route_ub is not None:
        ub = min(ub, route_ub)
    if problem.route_cap is not None:
        ub = min(ub, problem.route_cap)
    return (_compact if kind == "compact" else _paper)(problem, n_uavs, ub, balance)


def _common(problem: Problem, n_uavs: int, model: MilpModel, ub: float):
    tasks = problem.tasks
    c_st = _cost(problem, S, E)
    z_lb = max([_cost(problem, S, k) + _cost(problem, k, E) for k in tasks] + [0.0])
    f1 = model.var("f1", 0.0, INF)
    z = model.var("z", z_lb, ub)
    model.row({z: n_uavs, f1: -1.0}, lo=0.0)  # N_v z >= f1
    return tasks, c_st, f1, z


def _compact(problem: Problem, n_uavs: int, ub: float, balance: bool) -> Formulation:
    model = MilpModel()
    tasks, c_st, f1, z = _common(problem, n_uavs, model, ub)
    lam = n_uavs / 2
    arcs = {}
    for j in tasks:
        arcs[S, j] = model.binary(f"x[S,{j}]")
    for i in tasks:
        for j in tasks:
            if i != j:
                arcs[i, j] = model.binary(f"x[{i},{j}]")
        arcs[i, E] = model.binary(f"x[{i},E]")
    y = model.var("y", 0, n_uavs, integer=True)  # idle UAVs
    w = model.binary("w")  # some UAV idle
    triangle = _triangle(problem)
    lb = {j: _cost(problem, S, j) for j in tasks}
    dub = {i: ub - _cost(problem, i, E) for i in tasks}
    d = {i: model.var(f"d[{i}]", lb[i], max(lb[i], dub[i])) for i in tasks}
    for j in tasks:  # eqs. 4, 5
        model.row({arcs[i, j]: 1.0 for i in [S, *tasks] if i != j}, 1.0, 1.0)
        model.row({arcs[j, k]: 1.0 for k in [*tasks, E] if k != j}, 1.0, 1.0)
    model.row({**{arcs[S, j]: 1.0 for j in tasks}, y: 1.0}, n_uavs, n_uavs)  # eq. 6
    model.row({**{arcs[i, E]: 1.0 for i in tasks}, y: 1.0}, n_uavs, n_uavs)  # eq. 7
    model.row({y: 1.0, w: -n_uavs}, hi=0.0)  # y > 0 -> w = 1
    model.row({z: 1.0, w: -c_st}, lo=0.0)  # an idle UAV still flies S -> E
    total = defaultdict(float, {arcs[a]: _cost(problem, *a) for a in arcs})
    total[y] += c_st
    model.row({**total, f1: -1.0}, 0.0, 0.0)  # eq. 2
    for (i, j), col in arcs.items():
        if i == S:
            continue
        cij = _cost(problem, i, j)
        if j == E:  # z >= d_i + c_iE on the last arc of a route (eq. 3); eq. 9 likewise
            big = dub[i] + cij
            if triangle:  # then z >= d_i + c_iE holds for every task (the rest of its route is >= c_iE)
                model.row({z: 1.0, d[i]: -1.0}, lo=cij)
            else:
                model.row({z: 1.0, d[i]: -1.0, col: -big}, lo=cij - big)
            if balance:
                model.row({f1: 1.0, d[i]: -lam, col: -lam * big}, lo=lam * (cij - big))
        else:  # d_j >= d_i + c_ij when x[i, j] = 1
            big = dub[i] + cij - lb[j]
            model.row({d[j]: 1.0, d[i]: -1.0, col: -big}, lo=cij - big)
    if balance:
        model.row({f1: 1.0, w: -lam * c_st}, lo=0.0)
    extra = {"y": y, "w": w, "d": d}
    if any(_cost(problem, i, j) <= 0 for i in tasks for j in tasks if i != j):
        extra["u"] = _mtz(model, tasks, lambda i, j: {arcs[i, j]: 1.0})
    return Formulation(model, "compact", n_uavs, f1, z, arcs, extra)


def _triangle(problem: Problem, tol: float = 1e-9) -> bool:
    """Do the costs obey c_ij <= c_ik + c_kj (true for shortest-path costs, not always when rounded)?"""
    c = problem.matrix
    if len(c) > 400:
        return False
    via = np.min(c[:, :, None] + c[None, :, :], axis=1)
    return bool(np.all(c <= via + tol * np.maximum(1.0, c)))


def _mtz(model: MilpModel, tasks, arc_terms) -> dict:
    """u_j >= u_i + 1 - n (1 - x_ij) for tasks i != j, u in [1, n]."""
    n = len(tasks)
    u = {i: model.var(f"u[{i}]", 1.0, max(1.0, n)) for i in tasks}
    for i in tasks:
        for j in tasks:
            if i != j:
                model.row(
                    {u[j]: 1.0, u[i]: -1.0, **{k: -n * v for k, v in arc_terms(i, j).items()}}, lo=1.0 - n
                )
    return u


def _paper(problem: Problem, n_uavs: int, ub: float, balance: bool) -> Formulation:
    model = MilpModel()
    tasks, c_st, f1, z = _common(problem, n_uavs, model, ub)
    lam = n_uavs / 2
    uavs = range(n_uavs)
    arcs = {}
    pairs = (
        [(S, j) for j in tasks] + [(i, j) for i in tasks for j in tasks if i != j] + [(i, E) for i in tasks]
    )
    pairs.append((S, E))
    for k in uavs:
        for i, j in pairs:
            arcs[i, j, k] = model.binary(f"x[{i},{j},{k}]")
    length = [model.var(f"L[{k}]", c_st, ub) for k in uavs]
    for j in tasks:  # eqs. 4, 5
        model.row({arcs[i, j, k]: 1.0 for k in uavs for i in [S, *tasks] if i != j}, 1.0, 1.0)
        model.row({arcs[j, m, k]: 1.0 for k in uavs for m in [*tasks, E] if m != j}, 1.0, 1.0)
    for k in uavs:
        model.row({arcs[S, j, k]: 1.0 for j in [*tasks, E]}, 1.0, 1.0)  # eq. 6
        model.row({arcs[i, E, k]: 1.0 for i in [S, *tasks]}, 1.0, 1.0)  # eq. 7
        for j in tasks:  # eq. 8: flow conservation per UAV
            terms = defaultdict(float)
            for i in [S, *tasks]:
                if i != j:
                    terms[arcs[i, j, k]] += 1.0
            for m in [*tasks, E]:
                if m != j:
                    terms[arcs[j, m, k]] -= 1.0
            model.row(dict(terms), 0.0, 0.0)
        model.row({**{arcs[i, j, k]: _cost(problem, i, j) for i, j in pairs}, length[k]: -1.0}, 0.0, 0.0)
        model.row({z: 1.0, length[k]: -1.0}, lo=0.0)  # eq. 3
        if balance:
            model.row({f1: 1.0, length[k]: -lam}, lo=0.0)  # eq. 9
        if k:
            model.row({length[k - 1]: 1.0, length[k]: -1.0}, lo=0.0)  # symmetry breaking
    model.row({**{length[k]: 1.0 for k in uavs}, f1: -1.0}, 0.0, 0.0)  # eq. 2
    u = _mtz(model, tasks, lambda i, j: {arcs[i, j, k]: 1.0 for k in uavs})
    return Formulation(model, "paper", n_uavs, f1, z, arcs, {"L": length, "u": u})


def decode(form: Formulation, problem: Problem, x: np.ndarray) -> list[list[int]]:
    """Routes (waypoint indices) from a solution vector; raises ValueError if it is not a set of routes."""
    on = [
        a for a, col in form.arcs.items() if x[col] > 0.5
    ]  # in column order: routes come out the same everywhere
    s, t = problem.start, problem.end
    if form.kind == "paper":
        groups = [[(i, j) for i, j, k in on if k == u] for u in range(form.n_uavs)]
    else:
        firsts = [j for (i, j) in on if i == S]
        groups = [[(S, j)] + [a for a in on if a[0] != S] for j in firsts]
        groups += [[(S, E)]] * int(round(x[form.extra["y"]]))
    routes = []
    for arcs in groups:
        succ = defaultdict(list)
        for i, j in arcs:
            succ[i].append(j)
        start = succ[S][0] if form.kind == "paper" else next(j for i, j in arcs if i == S)
        route, node, seen = [s], start, set()
        while node != E:
            if node in seen or not succ.get(node):
                raise ValueError("solution vector does not form routes")
            seen.add(node)
            route.append(node)
            node = succ[node][0]
        routes.append(route + [t])
    if len(routes) != form.n_uavs:
        raise ValueError(f"decoded {len(routes)} routes for {form.n_uavs} UAVs")
    return routes


def encode(form: Formulation, problem: Problem, routes: list[list[int]]) -> np.ndarray:
    """A full solution vector (for warm starts) from routes."""
    m = form.model
    x = np.zeros(m.n_vars)
    lengths = [problem.route_length(r) for r in routes]
    order = np.argsort(lengths)[::-1]  # paper model: L_1 >= L_2 >= ...
    x[form.f1], x[form.z] = sum(lengths), max(lengths)
    for k, r in enumerate(routes[q] for q in order):
        inner = r[1:-1]
        nodes = [S, *inner, E]
        for i, j in zip(nodes, nodes[1:]):
            if form.kind == "paper":
                x[form.arcs[i, j, k]] = 1.0
            elif (i, j) != (S, E):  # the compact model counts idle UAVs in y
                x[form.arcs[i, j]] = 1.0
        if form.kind == "paper":
            x[form.extra["L"][k]] = lengths[order[k]]
        else:
            acc = 0.0
            prev = problem.start
            for node in inner:
                acc += problem.matrix[prev, node]
                x[form.extra["d"][node]] = acc
                prev = node
    if form.kind == "compact":
        x[form.extra["y"]] = sum(len(r) == 2 for r in routes)
        x[form.extra["w"]] = float(x[form.extra["y"]] > 0)
    if "u" in form.extra:
        pos = {node: p + 1 for r in routes for p, node in enumerate(r[1:-1])}
        for node, col in form.extra["u"].items():
            x[col] = pos[node]
    return np.clip(x, m.lb, m.ub)  # summing the legs may land an ulp outside a bound
