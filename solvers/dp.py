"""`dp`: exact dynamic programming over task subsets, compiled with numba.

1. Held-Karp over paths, not tours: path[S, j] = the shortest start -> (all of S) -> j, and best[S] =
   min_j path[S, j] + c[j, end], the shortest route of one UAV that visits exactly S (best[{}] = c[start,
   end], an idle UAV; start and end may coincide). Any optimum of f1 (eq. 2) or f2 (eq. 3) flies each
   UAV along such a shortest route over its own subset.
2. The split among N_v identical UAVs, a subset DP over k = 1..N_v UAVs: g_k[S] = the best way for k
   UAVs to cover S, choosing the part T of the k-th UAV among the subsets of S that hold S's lowest task
   (the UAVs are interchangeable), or leaving it idle. Parts longer than a cap are excluded: the
   flight-time limit, and the epsilon of the front. Two orders:
   - `sum`: (f1, f2) lexicographically. Exact: with T fixed, the rest with the least sum, then the
     least max, gives the least (sum, max) overall.
   - `max`: f2 alone (the (f2, f1) order does not compose: a rest with a larger max but a smaller sum can
     win once T is the longest part). The lexicographic answer for `max` is then the `sum` DP with every
     part capped at f2*: min f2, then min f1 among those.
3. The exact Pareto front by epsilon-constraint: the `sum` point with no cap, then again with every part
   strictly shorter than the last point's f2, until nothing is feasible. Every point is a lexicographic
   minimum, so the front has no dominated points and misses none.

Dynamic missions (moving or blinking obstacles): step 1 runs on earliest-arrival labels instead,
path[S, j] = the earliest time at j having visited S from t = 0, extended by the leg functions A_jk(t)
(`solvers.costs.sipp.leg_time`, compiled: the static shortest path when it is clear when flown, else the
leg's kept SIPP answers when two around t agree (FIFO), else SIPP). Under FIFO legs the earliest label
dominates every later one, so this is exact; best[S] (the earliest arrival at the end depot) is in
seconds and steps 2 and 3 are unchanged: f1 = the sum of arrival times, f2 = the makespan. With a battery
the energy of a label depends on the times at which its legs are flown, so no label dominates another at
a different time: every label with a distinct arrival time is kept (the lower energy at equal times) and
those over the battery dropped, which stays exact for flights that leave each waypoint on arrival along
the leg's earliest-arrival path; beyond `MAX_LABELS` labels dp refuses. Those labelled tables are built
in Python (one memoised leg query per new label). Dynamic missions are refused above `max_tasks_dynamic`
(default 20, as on static ones; 12 with a battery): each of the n^2 2^n steps is a leg query in time, not
a matrix lookup (measured: README).

Costs: Held-Karp n^2 2^n steps and n 2^n floats (8 MiB at 16 tasks, 160 MiB at 20); each split level
about 3^n / 2 steps. Measured (`make perf`): see the README. The memory needed is checked against what is
available before anything starts, and instances above `max_tasks` (default 20) are refused. Eq. 9 (f1 >=
N_v / 2 f2) is not decomposable over parts: `dp` refuses `--balance`; the ILP solvers take it.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from .costs.memory import check_memory
from .costs.sipp import has_legs, known_leg, leg_time, no_legs
from .errors import InputError
from .interface import Budget, Solver, SolveResult, check_param, free_front
from .problem import Problem

# numba caches each kernel here with the sipp kernels it calls, keyed on this file: change it with them

MAX_TASKS = 20
MAX_TASKS_DYNAMIC = 20
MAX_TASKS_BATTERY = 12  # dynamic mission with a battery: the labels are kept in Python
MAX_LABELS = 2_000_000
REL_TIE = 1e-9  # sums within this relative distance count as equal in the lexicographic order


@njit(cache=True, inline="always")
def _leg(c, a, b, t, legs, scratch):
    """Where a route that reached a at t (or after length t) is at b: t + c[a, b] on a static mission,
    A_ab(t) on a dynamic one (`has_legs(legs)`: `solvers.costs.sipp.leg_time`)."""
    if not has_legs(legs):
        return t + c[a, b]
    arrival = known_leg(a, b, t, legs[0])  # most queries: no call (`leg_time`) with all of legs
    return arrival if arrival >= 0.0 else leg_time(a, b, t, legs, scratch)


@njit(cache=True)
def _held_karp(c, start, end, tasks, legs, scratch):
    """path[S, j] (shortest start -> S ending at task j; dynamic: the earliest arrival) and best[S]
    (-> then to the end depot)."""
    n = len(tasks)
    size = 1 << n
    path = np.full((size, n), np.inf)
    for j in range(n):
        path[1 << j, j] = _leg(c, start, tasks[j], 0.0, legs, scratch)
    for s in range(1, size):
        for j in range(n):
            v = path[s, j]
            if (s >> j) & 1 == 0 or v == np.inf:
                continue
            for k in range(n):
                if (s >> k) & 1 == 0:
                    w = _leg(c, tasks[j], tasks[k], v, legs, scratch)
                    t = s | (1 << k)
                    if w < path[t, k]:
                        path[t, k] = w
    best = np.empty(size)
    best[0] = _leg(c, start, end, 0.0, legs, scratch)
    for s in range(1, size):
        b = np.inf
        for j in range(n):
            if (s >> j) & 1 and path[s, j] < np.inf:
                b = min(b, _leg(c, tasks[j], end, path[s, j], legs, scratch))
        best[s] = b
    return path, best


@njit(cache=True)
def _better(a1, a2, b1, b2, lexicographic):
    """(a1, a2) < (b1, b2): by the first value, ties within REL_TIE broken by the second."""
    if b1 == np.inf:
        return a1 < np.inf
    tie = REL_TIE * max(1.0, abs(b1))
    if a1 < b1 - tie:
        return True
    return lexicographic and a1 <= b1 + tie and a2 < b2


@njit(cache=True)
def _split(best, n_uavs, cap, minmax):
    """g_k over k = 1..n_uavs with every part's cost <= cap. Returns (f1, f2, choice): the value pair of
    the full set and choice[k, S], the part of the (k+1)-th UAV (0 = idle) at level k (level 0 takes S).
    `minmax`: minimise the longest part; else (sum, max) lexicographically."""
    size = len(best)
    full = size - 1
    gs = np.where(best <= cap, best, np.inf)  # level 1: one UAV covers S
    gm = gs.copy()
    choice = np.zeros((n_uavs, size), dtype=np.int64)
    idle = best[0] if best[0] <= cap else np.inf
    for k in range(1, n_uavs):
        ns = np.full(size, np.inf)
        nm = np.full(size, np.inf)
        first = full if k == n_uavs - 1 else 0  # the last level needs the full set only
        for s in range(first, size):
            b1, b2, pick = np.inf, np.inf, 0
            if idle < np.inf and gs[s] < np.inf:  # the new UAV idle
                b1, b2 = (max(gm[s], idle), gs[s] + idle) if minmax else (gs[s] + idle, max(gm[s], idle))
            if s:
                low = s & -s
                others = s ^ low
                t = others
                while True:
                    part = t | low
                    cost = best[part]
                    rest = s ^ part
                    if cost <= cap and gs[rest] < np.inf:
                        a_sum, a_max = cost + gs[rest], max(cost, gm[rest])
                        a1, a2 = (a_max, a_sum) if minmax else (a_sum, a_max)
                        if _better(a1, a2, b1, b2, not minmax):
                            b1, b2, pick = a1, a2, part
                    if t == 0:
                        break
                    t = (t - 1) & others
            if b1 < np.inf:
                ns[s], nm[s] = (b2, b1) if minmax else (b1, b2)
                choice[k, s] = pick
        gs, gm = ns, nm
    return gs[full], gm[full], choice


@njit(cache=True)
def _route(path, c, start, end, tasks, s, legs, scratch):
    """The shortest (dynamic: earliest) route over subset s, read back from the Held-Karp table."""
    n = len(tasks)
    order = np.empty(n, dtype=np.int64)
    count = 0
    j, b = -1, np.inf
    for i in range(n):
        if (s >> i) & 1 and path[s, i] < np.inf:
            x = _leg(c, tasks[i], end, path[s, i], legs, scratch)
            if x < b:
                j, b = i, x
    while s:
        order[count] = tasks[j]
        count += 1
        prev = s ^ (1 << j)
        if prev == 0:
            break
        target, nxt = path[s, j], -1
        for i in range(n):  # the predecessor whose label plus the leg gives this one exactly
            if (prev >> i) & 1 and path[prev, i] < np.inf:
                if _leg(c, tasks[i], tasks[j], path[prev, i], legs, scratch) == target:
                    nxt = i
                    break
        s, j = prev, nxt
    out = np.empty(count + 2, dtype=np.int64)
    out[0], out[-1] = start, end
    out[1:-1] = order[:count][::-1]
    return out


def _timed_tables(problem: Problem, tasks: np.ndarray):
    """Step 1 on a dynamic mission: best[S] (earliest arrival at the end depot over subset S, within
    the battery) and a function giving that route (module docstring)."""
    legs, fleet, v = problem.timed, problem.instance.fleet, problem.speed
    power_v, power_0 = fleet.airframe.power(v), fleet.airframe.power(0.0)
    battery = np.inf if fleet.battery is None else problem.energy_cap  # the limit rule of `solvers.problem`
    keep_all = fleet.battery is not None
    n, start, end = len(tasks), problem.start, problem.end
    size = 1 << n
    # labels[S][j]: {time: (energy, previous task index, previous time)}
    labels: list[list[dict]] = [[{} for _ in range(n)] for _ in range(size)]
    count = 0

    def add(s, j, t, e, prev, prev_t):
        nonlocal count
        if e > battery:
            return
        bucket = labels[s][j]
        if not keep_all:
            if bucket and next(iter(bucket)) <= t:
                return
            bucket.clear()
        elif t in bucket and bucket[t][0] <= e:
            return
        count += t not in bucket
        bucket[t] = (e, prev, prev_t)
        if count > MAX_LABELS:
            raise InputError("dp", "tasks", f"more than {MAX_LABELS:,} time labels (battery on a dynamic "
                             "mission): fewer tasks or no battery")  # fmt: skip

    def energy(dist, hover):
        return power_v * dist / v + power_0 * hover

    for j in range(n):
        arr, dist, hover = legs.leg(start, int(tasks[j]), 0.0)
        if arr < np.inf:
            add(1 << j, j, arr, energy(dist, hover), -1, 0.0)
    for s in range(1, size):
        for j in range(n):
            if not (s >> j) & 1:
                continue
            for t, (e, _, _) in list(labels[s][j].items()):
                for k in range(n):
                    if (s >> k) & 1:
                        continue
                    arr, dist, hover = legs.leg(int(tasks[j]), int(tasks[k]), t)
                    if arr < np.inf:
                        add(s | 1 << k, k, arr, e + energy(dist, hover), j, t)
    best = np.full(size, np.inf)
    last = [None] * size  # (j, t) of the label that gives best[S]
    arr, dist, hover = legs.leg(start, end, 0.0)
    best[0] = arr if energy(dist, hover) <= battery else np.inf
    for s in range(1, size):
        for j in range(n):
            for t, (e, _, _) in labels[s][j].items():
                arr, dist, hover = legs.leg(int(tasks[j]), end, t)
                if e + energy(dist, hover) <= battery and arr < best[s]:
                    best[s], last[s] = arr, (j, t)

    def route_of(s: int) -> list[int]:
        if s == 0:
            return [start, end]
        order, (j, t) = [], last[s]
        while j >= 0:
            order.append(int(tasks[j]))
            _, prev, prev_t = labels[s][j][t]
            s, j, t = s ^ (1 << j), prev, prev_t
        return [start, *order[::-1], end]

    return best, route_of


class DpSolver(Solver):
    proves_optimality = proves_infeasibility = True
    """Registry name `dp`: proven lexicographic optima and whole exact Pareto fronts, up to `max_tasks`."""

    name = "dp"

    time_dependent = True

    def __init__(self, max_tasks: int = MAX_TASKS, max_tasks_dynamic: int = MAX_TASKS_DYNAMIC):
        check_param(self.name, "max_tasks", max_tasks, 1, 30, integer=True)
        check_param(self.name, "max_tasks_dynamic", max_tasks_dynamic, 1, 20, integer=True)
        self.max_tasks, self.max_tasks_dynamic = max_tasks, max_tasks_dynamic

    @staticmethod
    def memory(n_tasks: int, n_uavs: int) -> int:
        """Bytes: the Held-Karp table (n 2^n floats), best and two levels of (sum, max), the choices."""
        return (1 << n_tasks) * 8 * (n_tasks + 5 + n_uavs)

    def _tables(self, problem: Problem, n_uavs: int):
        if problem.balance:
            raise InputError(
                self.name, "balance", "eq. 9 does not decompose over the UAVs' subsets: use an ilp-* solver"
            )
        n = len(problem.tasks)
        if n > self.max_tasks:
            raise InputError(self.name, "tasks", f"{n} tasks; dp is limited to {self.max_tasks} (max_tasks)")
        if problem.dynamic:
            cap = self.max_tasks_dynamic
            if problem.instance.fleet.battery is not None:
                cap = min(cap, MAX_TASKS_BATTERY)
            if n > cap:
                why = f"{n} tasks on a dynamic mission; dp is limited to {cap} there"
                raise InputError(self.name, "tasks", why + " (max_tasks_dynamic; 12 with a battery)")
        check_memory(self.memory(n, n_uavs), self.name, "tasks", f"{n} tasks")
        tasks = np.asarray(problem.tasks, dtype=np.int64)
        if problem.dynamic and problem.instance.fleet.battery is not None:
            return _timed_tables(problem, tasks)
        c = np.ascontiguousarray(problem.matrix, dtype=np.float64)
        legs, scratch = problem.timed.compiled if problem.dynamic else no_legs()
        path, best = _held_karp(c, problem.start, problem.end, tasks, legs, scratch)
        return best, lambda s: _route(path, c, problem.start, problem.end, tasks, s, legs, scratch).tolist()

    def _cap(self, problem: Problem) -> float:
        """The longest part that keeps the limits (`solvers.problem`'s rule, the validator's reading)."""
        # dynamic: parts are arrival times; the battery is kept inside the tables
        limit = problem.time_cap if problem.dynamic else problem.route_cap
        return np.inf if limit is None else limit

    def _routes(self, route_of, n_tasks, choice, n_uavs) -> list[list[int]]:
        routes, s = [], (1 << n_tasks) - 1
        for k in range(n_uavs - 1, 0, -1):
            part = int(choice[k, s])
            routes.append(route_of(part))
            s ^= part
        routes.append(route_of(s))
        return routes[::-1]

    def _lexicographic(self, problem, tables, n_uavs, objective, cap):
        best, route_of = tables
        if objective == "max":
            _, f2, _ = _split(best, n_uavs, cap, True)
            if f2 == np.inf:
                return None
            cap = min(cap, f2 * (1 + REL_TIE))
        f1, _, choice = _split(best, n_uavs, cap, False)
        return None if f1 == np.inf else self._routes(route_of, len(problem.tasks), choice, n_uavs)

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        tables = self._tables(problem, n_uavs)
        routes = self._lexicographic(problem, tables, n_uavs, objective, self._cap(problem))
        if routes is None:
            return SolveResult(
                [], "infeasible", info={"reason": "no split keeps every route within the limit"}
            )
        f1, f2 = problem.objectives(routes)
        return SolveResult(routes, "optimal", f1=f1, f2=f2, bound=f1 if objective == "sum" else f2)

    def pareto(
        self, problem: Problem, n_uavs: int, time_limit: float | None = None
    ) -> tuple[list[tuple[float, float, list[list[int]]]], bool]:
        """The exact front by epsilon-constraint over the DP, sorted by f1. Returns (points, complete)."""
        deadline = None if time_limit is None else time.perf_counter() + time_limit
        if (front := free_front(problem, n_uavs)) is not None:
            return front, True
        tables = self._tables(problem, n_uavs)
        points, cap = [], self._cap(problem)
        while True:
            routes = self._lexicographic(problem, tables, n_uavs, "sum", cap)
            if routes is None:
                return points, True
            f1, f2 = problem.objectives(routes)
            points.append((f1, f2, routes))
            if deadline is not None and time.perf_counter() > deadline:
                return points, False
            cap = f2 - max(REL_TIE * abs(f2), 1e-12)  # strictly shorter routes from now on
