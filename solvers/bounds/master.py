"""The certified min-max lower bound: bisection on T, column generation on HiGHS at each T.

LP(T) = min sum_r c_r lambda_r  s.t.  sum_r a_ir lambda_r >= 1 (every task i),  sum_r lambda_r = N_v,
lambda >= 0, over relaxed routes of length <= T (ng-routes, or q-routes where those overflow:
`solvers.bounds.pricing`; the idle route start -> end included). If LP(T) > N_v T, no solution has
f2 <= T (`solvers.bounds.certificate`).

The master is solved by HiGHS (highspy; a slack of cost BIG_M per covering row keeps it feasible from the
first column on); its duals, smoothed towards the best duals so far (Wentges 1997: pi = alpha pi_best +
(1 - alpha) pi_LP), are floored to integers and priced exactly. Any duals give a valid bound, so T is
certified as soon as one pricing shows L(pi) > N_v T, long before the LP converges; as soon as the
restricted master's value (an upper bound on LP(T)) is at most N_v T, or the LP converges, this relaxation
cannot certify T, and the bisection goes lower. The column pool is kept across the bisection's steps (a
column longer than the T at hand is left out of that master).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

import highspy
import numpy as np

from ..highs import new_highs
from ..problem import Problem
from .certificate import Certificate, IntegerData, check, matrix_hash, route_limit
from .pricing import ng_neighbourhoods

BIG_M = 10.0  # slack cost per covering row, as a multiple of T
ALPHA = 0.5  # Wentges smoothing weight of the best duals
COLUMNS_PER_PRICING = 30
NG_SIZE = 8  # ng-route neighbourhood: a task and its 7 nearest
NG_PAUSE = 4  # pricing rounds on q-routes after the ng labels ran out of room


@dataclass
class BoundResult:
    value: float  # certified: every solution has f2 > value (>= for the round-trip bound)
    certificate: Certificate | None  # None: only the round-trip bound was certified
    round_trip: float  # max_k c(s, k) + c(k, e), the cheap bound
    upper: float | None  # the value the bisection started below
    steps: list[dict] = field(default_factory=list)  # per tested T: certified?, pricing rounds, seconds
    seconds: float = 0.0  # the bisection's
    check_seconds: float = 0.0  # the independent checker's, on the certificates it judged
    rejected: int = 0  # certificates of the fast pricing that the checker did not accept (0 unless a bug)

    @property
    def strict(self) -> bool:
        """f2 > value (a certificate); else f2 >= value (the round-trip bound)."""
        return self.certificate is not None


class _Pool:
    """Columns found so far (task tuples), shared by every T and node; also kept flat, so a master can
    take its share of them at once."""

    def __init__(self, problem: Problem):
        self.m, self.routes, self.known = len(problem.tasks), [], set()
        self._tasks, self._flat = [], None
        for k in range(self.m):  # the single-task routes start the pool
            self.add((k,))

    def add(self, route: tuple[int, ...]) -> None:
        if route not in self.known:
            self.known.add(route)
            self.routes.append(route)
            self._tasks.extend(route)
            self._flat = None

    def flat(self):
        """(arcs from, arcs to: m is the start and the end; each route's first arc; the route, row and
        visit count of each covering entry, by route then row)."""
        if self._flat is None:
            m, tasks = self.m, np.asarray(self._tasks, dtype=np.int64)
            sizes = np.fromiter(map(len, self.routes), np.int64, len(self.routes))
            first = np.r_[0, np.cumsum(sizes)[:-1]]
            which = np.repeat(np.arange(len(sizes)), sizes)
            keys, visits = np.unique(which * m + tasks, return_counts=True)
            arcs = (np.insert(tasks, first, m), np.insert(tasks, first + sizes, m))
            self._flat = (*arcs, first + np.arange(len(sizes)), keys // m, keys % m, visits)
        return self._flat


class _Master:
    """The restricted master LP at one T, on HiGHS: covering rows (sum_r a_ir lambda_r >= 1, duals >= 0)
    for the bound, partitioning rows (= 1, free duals) inside the branch-and-price; a slack column of
    cost `slack` per row keeps it feasible from the first column on."""

    def __init__(self, data: IntegerData, unit: int, n_uavs: int, slack: float, partition: bool = False):
        m = len(data.cs)
        self.data, self.unit, self.m, self.partition = data, unit, m, partition
        self.h = new_highs(threads=1)
        upper = np.ones(m) if partition else np.full(m, highspy.kHighsInf)
        self.h.addRows(m + 1, np.r_[np.ones(m), n_uavs], np.r_[upper, n_uavs], 0, [], [], [])
        for i in range(m):  # slacks
            self.h.addCol(slack, 0.0, highspy.kHighsInf, 1, np.array([i], dtype=np.int32), np.array([1.0]))
        self.h.addCol(
            data.idle / unit, 0.0, highspy.kHighsInf, 1, np.array([m], dtype=np.int32), np.array([1.0])
        )
        self.columns: set[tuple[int, ...]] = set()
        self.order: list[tuple[int, ...]] = []  # the routes by column, after the slacks and the idle route

    def cost(self, route) -> int:
        d = self.data
        return int(d.cs[route[0]] + d.cost[route[:-1], route[1:]].sum() + d.ce[route[-1]])

    def add(self, route: tuple[int, ...]) -> None:
        self.columns.add(route)
        self.order.append(route)
        rows, counts = np.unique(np.asarray(route), return_counts=True)
        index = np.r_[rows, self.m].astype(np.int32)
        self.h.addCol(self.cost(np.asarray(route)) / self.unit, 0.0, highspy.kHighsInf, len(index), index,
                      np.r_[counts, 1].astype(float))  # fmt: skip

    def add_pool(self, pool: _Pool) -> None:
        """Every pooled route inside this (new) master's relaxed set: its discretised length within the
        limit (an arc the branching removed has a length beyond it)."""
        d, m = self.data, self.m
        res, cost = np.zeros((m + 1, m + 1), np.int64), np.zeros((m + 1, m + 1), np.int64)
        res[:m, :m], res[m, :m], res[:m, m] = d.res, d.rs, d.re
        cost[:m, :m], cost[m, :m], cost[:m, m] = d.cost, d.cs, d.ce
        fr, to, first, route, row, visits = pool.flat()
        keep = np.add.reduceat(res[fr, to], first) <= d.limit
        keep_entry = keep[route]
        chosen = np.flatnonzero(keep)
        renumber = np.cumsum(keep) - 1
        col = np.r_[renumber[route[keep_entry]], np.arange(len(chosen))]  # covering rows, then convexity
        rows = np.r_[row[keep_entry], np.full(len(chosen), m)]
        vals = np.r_[visits[keep_entry], np.ones(len(chosen))].astype(float)
        order = np.lexsort((rows, col))
        starts = np.searchsorted(col[order], np.arange(len(chosen)))
        costs = np.add.reduceat(cost[fr, to], first)[chosen] / self.unit
        n = len(chosen)
        index = rows[order].astype(np.int32)
        self.h.addCols(n, costs, np.zeros(n), np.full(n, highspy.kHighsInf), len(order),
                       starts.astype(np.int32), index, vals[order])  # fmt: skip
        routes = [pool.routes[k] for k in chosen]
        self.order.extend(routes)
        self.columns.update(routes)

    def duals(self) -> tuple[np.ndarray, float, float]:
        """(covering or partitioning duals, convexity dual, the restricted master's value)."""
        self.h.run()
        y = np.asarray(self.h.getSolution().row_dual)
        pi = y[: self.m] if self.partition else np.maximum(y[: self.m], 0.0)
        return pi, float(y[self.m]), float(self.h.getInfo().objective_function_value)

    def values(self) -> tuple[np.ndarray, list[float]]:
        """The last solve's (slack values, route values in `order`; the idle route's is implied)."""
        x = np.asarray(self.h.getSolution().col_value)
        return x[: self.m], list(x[self.m + 1 :])

    def reduced_cost(self, route, pi, mu) -> float:
        r = np.asarray(route)
        return self.cost(r) / self.unit - float(pi[r].sum()) - mu


@dataclass
class Priced:
    """How column generation ended: `certified` (L(pi) > N_v T: no solution has f2 <= T in this master's
    route set), `converged` (exact pricing at the LP duals found no column), `cannot` (the restricted
    master is at most N_v T, asked to stop there) or `timeout`; with the duals and neighbourhoods of the
    last pricing and the number of pricing rounds."""

    outcome: str
    pi: np.ndarray | None = None
    ng: np.ndarray | None = None
    rounds: int = 0


def column_generation(
    master: _Master,
    pool: _Pool,
    n_uavs: int,
    bound: Fraction,
    deadline: float,
    ng: np.ndarray | None,
    center: np.ndarray | None = None,
    stop_below: bool = True,
    exact: bool = False,
) -> Priced:
    """Price the master at T = `bound` until one of `Priced`'s outcomes; `center`: duals to smooth
    towards first (a neighbouring T's or the parent node's); `exact`: ng-routes by exact lengths."""
    data, unit = master.data, master.unit
    target = n_uavs * bound * unit
    best, rounds, ng_retry = None, 0, 0
    while time.perf_counter() < deadline:
        pi_lp, mu, restricted = master.duals()
        if stop_below and restricted <= n_uavs * float(bound) * (1 - 1e-9):
            # the restricted master is an upper bound on LP(T), and so on every L(pi) its duals can give:
            # LP(T) <= N_v T already, so this T cannot be certified
            return Priced("cannot", pi_lp, rounds=rounds)
        for smoothing in ((ALPHA,) if center is not None else ()) + (0.0,):
            pi = pi_lp if smoothing == 0.0 else smoothing * center + (1 - smoothing) * pi_lp
            pi_int = np.floor(pi * unit).astype(np.int64)
            hood = ng if rounds >= ng_retry else None
            value, routes = data.lagrangian(pi_int, n_uavs, COLUMNS_PER_PRICING, hood, exact)
            if value is None:  # the ng labels ran out of room (early duals): q-routes for a few rounds
                hood, ng_retry = None, rounds + NG_PAUSE
                value, routes = data.lagrangian(pi_int, n_uavs, COLUMNS_PER_PRICING)
            rounds += 1
            if value > target:
                return Priced("certified", pi_int, hood, rounds)
            if best is None or value > best:
                best, center = value, pi
            new = [
                r for r, _ in routes if r not in master.columns and master.reduced_cost(r, pi_lp, mu) < -1e-9
            ]
            for r in new:
                pool.add(r)
                master.add(r)
            if new:
                break  # re-solve the master
        else:
            return Priced("converged", pi_lp, rounds=rounds)  # exact pricing at the LP duals found nothing
    return Priced("timeout", rounds=rounds)


def integer_data(problem: Problem, bound: Fraction, unit: int, resolution: int) -> IntegerData | None:
    """The problem floored for T = `bound`: `resolution` resource units per T' (finer until every edge
    takes a unit), or None if no resolution up to 64 times finer does."""
    limit_length = route_limit(problem, bound)
    for scale in (1, 2, 4, 8, 16, 32, 64):
        delta = Fraction(limit_length) / (resolution * scale)
        data = IntegerData.build(problem, unit, delta, limit_length)
        if data.well_formed():
            return data
    return None


def certify_at(
    problem,
    n_uavs,
    bound: Fraction,
    pool: _Pool,
    unit: int,
    resolution: int,
    deadline: float,
    ng_size: int,
    start: np.ndarray | None = None,
):
    """A certificate that f2 > bound, or None (the LP converged without one, or time ran out), and the
    number of pricing rounds."""
    data = integer_data(problem, bound, unit, resolution)
    if data is None:
        return None, 0
    ng = ng_neighbourhoods(data.cost, ng_size) if ng_size > 1 else None
    master = _Master(data, unit, n_uavs, BIG_M * float(bound))
    master.add_pool(pool)
    out = column_generation(master, pool, n_uavs, bound, deadline, ng, start)
    if out.outcome != "certified":
        return None, out.rounds
    hoods = () if out.ng is None else tuple(tuple(int(t) for t in row) for row in out.ng)
    duals = tuple(int(p) for p in out.pi)
    cert = Certificate(n_uavs, str(bound), unit, str(data.delta), duals, matrix_hash(problem), ng=hoods)
    return cert, out.rounds


def _fraction(x: float) -> Fraction:
    """x to 12 significant digits, exactly (a short number for the certificate, at any scale of T)."""
    return Fraction(f"{x:.12g}")


def _unit(problem: Problem) -> int:
    """Cost integers per metre: about 7 significant digits for the longest leg."""
    longest = float(np.max(problem.matrix[np.isfinite(problem.matrix)], initial=1.0))
    return 10 ** max(0, 7 - len(str(int(max(longest, 1.0)))))


def lower_bound(
    problem: Problem,
    n_uavs: int,
    upper: float | None = None,
    time_limit: float = 120.0,
    resolution: int = 4000,
    refine: int = 4,
    tolerance: float = 1e-4,
    ng_size: int = NG_SIZE,
) -> BoundResult:
    """The largest T that this relaxation certifies (f2 > T for every solution) within `time_limit`,
    by bisection between the round-trip bound and `upper` (a solution's f2: nothing above it can be
    certified): first with `resolution` resource units per T to within 0.1 %, then with `refine` times as
    many near the T found (a finer resource relaxes the route length less, so it certifies more)."""
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    rt = problem.round_trip
    result = BoundResult(rt, None, rt, upper)
    if not problem.tasks:
        return result
    cap = problem.max_route_length
    top = upper if upper is not None else (cap if cap is not None else _one_route(problem))
    pool, unit = _Pool(problem), _unit(problem)
    found: list[Certificate] = []  # by rising T

    def bisect(lo: float, hi: float, units: int, tol: float) -> float:
        while hi - lo > tol * lo and time.perf_counter() < deadline:
            mid = _fraction((lo + hi) / 2)
            if not lo < mid < hi:  # the interval is below the numbers' precision: nothing left to test
                break
            start = time.perf_counter()
            start_pi = None if not found else np.asarray(found[-1].pi) / unit
            cert, rounds = certify_at(problem, n_uavs, mid, pool, unit, units, deadline, ng_size, start_pi)
            out_of_time = cert is None and time.perf_counter() >= deadline
            result.steps.append(dict(bound=float(mid), resolution=units, certified=cert is not None,
                                     rounds=rounds, seconds=time.perf_counter() - start))  # fmt: skip
            if cert is not None:
                lo = float(mid)
                found.append(cert)
            elif not out_of_time:
                hi = float(mid)
        return hi

    hi = bisect(rt, top, resolution, max(tolerance, 1e-3))
    if refine > 1:
        low = found[-1].value if found else rt
        bisect(low, min(top, hi + 0.01 * low), resolution * refine, tolerance)
    result.seconds = time.perf_counter() - t0
    _keep_checked(problem, found, result)
    return result


def _keep_checked(problem: Problem, found: list[Certificate], result: BoundResult) -> None:
    """The highest certificate that the independent checker accepts becomes the result; none is trusted
    on the fast pricing's word alone."""
    t0 = time.perf_counter()
    for cert in sorted(found, key=lambda c: Fraction(c.bound), reverse=True):
        if check(problem, cert):
            result.certificate, result.value = cert, cert.value
            break
        result.rejected += 1
    result.check_seconds = time.perf_counter() - t0


def _one_route(problem: Problem) -> float:
    """f2 of one UAV visiting every task by nearest neighbour: no optimum is longer."""
    c, left, at, length = problem.matrix, set(problem.tasks), problem.start, 0.0
    while left:
        nxt = min(left, key=lambda k: c[at, k])
        length, at = length + c[at, nxt], nxt
        left.remove(nxt)
    return float(length + c[at, problem.end])
