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

Once the bisection's interval is within WINDOW, a stall of column generation (converged, or at most
N_v T) tightens the relaxation: first the ng neighbourhoods grow where the solution's routes cycle
(Roberti & Mingozzi 2014: the master is then rebuilt without the routes that cycle in them), else subset-row
cuts (`solvers.bounds.cuts`: triples, limited memory) are separated on the restricted master's solution;
a master holding MAX_CUTS first drops the cuts without a dual. Both hold for every T, so the pool keeps
them, and the cuts' duals sigma <= 0 enter the pricing and the certificate (L = sum pi + sum sigma + N_v
min reduced cost).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction

import highspy
import numpy as np

from ..highs import new_highs
from ..problem import Problem
from .certificate import Certificate, IntegerData, judge, matrix_hash, route_limit
from .cuts import coefficients, flat, masks, separate
from .pricing import INF, grow, hood_array, ng_neighbourhoods, ng_routes

BIG_M = 10.0  # slack cost per covering row, as a multiple of T
ALPHA = 0.5  # Wentges smoothing weight of the best duals
COLUMNS_PER_PRICING = 30
# a bisection step converges from the pool's columns, not from a parent node's duals: steadier duals and
# more columns a pricing (one rat99 m = 5 step: 85 rounds, 63 s at the defaults; 20 rounds, 18 s). In
# branch-and-price's nodes, which stop as soon as they must branch, they cost more than they save
STEP_ALPHA, STEP_COLUMNS = 0.8, 300
SPARSE, SPARSE_ROUNDS = 10, 5  # heuristic pricing on each task's 10 nearest arcs, up to 5 rounds a time
NG_SIZE = 8  # ng-route neighbourhood: a task and its 7 nearest
NG_LARGEST = 12  # dynamic neighbourhoods grow up to this size
NG_PAUSE = 4  # pricing rounds on q-routes after the ng labels ran out of room
MAX_CUTS = 128  # subset-row cuts in a master
CUTS_PER_ROUND = 16
WINDOW = 0.02  # cuts and growth only once the bisection's interval is within 2 % (before: time lost)
PROOF_GAP = 1e-9  # a certificate at T = U (1 - PROOF_GAP), U a solution's f2, proves U optimal
DIGITS = 12  # significant digits of a tested T (a short number for the certificate, at any scale)


@dataclass
class BoundResult:
    value: float  # certified: every solution has f2 > value (>= for the round-trip bound)
    certificate: Certificate | None  # None: only the round-trip bound was certified
    round_trip: float  # max_k c(s, k) + c(k, e), the cheap bound
    upper: float | None  # the value the bisection started below
    steps: list[dict] = field(default_factory=list)  # per tested T: certified?, pricing rounds, seconds
    seconds: float = 0.0  # the bisection's
    check_seconds: float = 0.0  # the independent checker's, on the certificates it judged
    rejected: int = 0  # certificates of the fast pricing that the checker rejected (0 unless a bug)
    unchecked: int = 0  # certificates too large for the checker (its label limit), so not used

    def proves(self, f2: float) -> bool:
        """Is a solution of longest route `f2` optimal (to PROOF_GAP by this bound's certificate, or exactly
        where it reaches the round-trip bound)?"""
        if f2 <= self.round_trip:  # no solution is shorter than the round trip: a proof anyone can check
            return True
        return self.certificate is not None and f2 - self.value <= PROOF_GAP * f2 * (1 + 1e-3)

    @property
    def strict(self) -> bool:
        """f2 > value (a certificate); else f2 >= value (the round-trip bound)."""
        return self.certificate is not None


class _Pool:
    """Columns found so far (task tuples), shared by every T and node; also kept flat, so a master can
    take its share of them at once."""

    def __init__(self, problem: Problem):
        self.m, self.routes, self.known = len(problem.tasks), [], set()
        self._tasks, self._flat, self._ends = [], None, None
        self.cuts: list[tuple[tuple[int, ...], tuple[int, ...]]] = []  # (tasks, memory), valid at any T
        self.hoods: list[list[int]] | None = None  # the ng neighbourhoods, grown where cycles appeared
        self.grown = False  # have they grown? (then pooled routes that cycle in them stay out of masters)
        for k in range(self.m):  # the single-task routes start the pool
            self.add((k,))

    def add(self, route: tuple[int, ...]) -> None:
        if route not in self.known:
            self.known.add(route)
            self.routes.append(route)
            self._tasks.extend(route)
            self._flat = self._ends = None

    def ends(self) -> tuple[np.ndarray, np.ndarray]:
        """The routes' tasks end to end and where each route starts (`cuts.flat`), kept until a route
        is added."""
        if self._ends is None:
            sizes = np.fromiter(map(len, self.routes), np.int64, len(self.routes))
            self._ends = np.asarray(self._tasks, dtype=np.int64), np.r_[0, np.cumsum(sizes)]
        return self._ends

    def flat(self):
        """(arcs from, arcs to: m is the start and the end; each route's first arc; the route, row and
        visit count of each covering entry, by route then row)."""
        if self._flat is None:
            m, (tasks, starts) = self.m, self.ends()
            sizes, first = np.diff(starts), starts[:-1]
            which = np.repeat(np.arange(len(sizes)), sizes)
            keys, visits = np.unique(which * m + tasks, return_counts=True)
            tails, heads = _arcs_of(tasks, starts, m)
            self._flat = (tails, heads, first + np.arange(len(sizes)), keys // m, keys % m, visits)
        return self._flat


def _arcs_of(tasks: np.ndarray, starts: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(tails, heads) of the arcs of routes given end to end (`cuts.flat`), route by route: m is the start
    as a tail and the end as a head."""
    return np.insert(tasks, starts[:-1], m), np.insert(tasks, starts[1:], m)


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
        self._tasks, self._starts = [], [0]  # `order` flat (`cuts.flat`)
        self.cuts: list[tuple[tuple[int, ...], tuple[int, ...]]] = []  # rows m + 1 + c: sum alpha lambda <= 1
        self.masks = masks([], m)

    def cost(self, route) -> int:
        d = self.data
        return int(d.cs[route[0]] + d.cost[route[:-1], route[1:]].sum() + d.ce[route[-1]])

    def _extend(self, routes) -> None:
        self.order.extend(routes)
        self.columns.update(routes)
        for r in routes:
            self._tasks.extend(r)
            self._starts.append(len(self._tasks))

    def arcs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(the route in `order`, tail, head) of every arc of the routes: m is the start as a tail and the
        end as a head."""
        tasks, starts = np.asarray(self._tasks, np.int64), np.asarray(self._starts, np.int64)
        return np.repeat(np.arange(len(starts) - 1), np.diff(starts) + 1), *_arcs_of(tasks, starts, self.m)

    def add(self, route: tuple[int, ...], alpha: np.ndarray) -> None:
        """A column for `route`, whose cut coefficients are `alpha` (`alphas`)."""
        self._extend([route])
        rows, counts = np.unique(np.asarray(route), return_counts=True)
        on = np.flatnonzero(alpha)
        index = np.r_[rows, self.m, self.m + 1 + on].astype(np.int32)
        self.h.addCol(self.cost(np.asarray(route)) / self.unit, 0.0, highspy.kHighsInf, len(index), index,
                      np.r_[counts, 1, alpha[on]].astype(float))  # fmt: skip

    def alphas(self, route) -> np.ndarray:
        """The route's coefficient in each cut row."""
        return coefficients(*flat([route]), *self.masks)[0]

    def add_cuts(self, cuts) -> None:
        """Subset-row cuts' rows over every column so far."""
        if not cuts:
            return
        self.cuts.extend(cuts)
        self.masks = masks(self.cuts, self.m)
        alpha = coefficients(np.asarray(self._tasks, np.int64), np.asarray(self._starts, np.int64),
                             *masks(cuts, self.m)).T  # fmt: skip
        row, col = np.nonzero(alpha)  # by row
        starts = np.searchsorted(row, np.arange(len(cuts))).astype(np.int32)
        n = len(cuts)
        self.h.addRows(n, np.full(n, -highspy.kHighsInf), np.ones(n), len(row), starts,
                       (self.m + 1 + col).astype(np.int32), alpha[row, col].astype(float))  # fmt: skip

    def drop_idle_cuts(self) -> None:
        """Delete the cut rows whose dual is 0 in the last solve: they bind nothing, so the LP's value
        stays, and the room goes to cuts that the current solution violates."""
        y = np.asarray(self.h.getSolution().row_dual)[self.m + 1 :]
        idle = np.flatnonzero(y > -1e-9)
        if len(idle):
            self.h.deleteRows(len(idle), (self.m + 1 + idle).astype(np.int32))
            self.cuts = [c for c, dual in zip(self.cuts, y) if dual <= -1e-9]
            self.masks = masks(self.cuts, self.m)

    def separate(self, pool: _Pool) -> bool:
        """Add the most violated subset-row cuts of the last solution (and pool them), first dropping the
        idle ones if the master holds MAX_CUTS; False if none."""
        _, values = self.values()
        if len(self.cuts) >= MAX_CUTS:
            self.drop_idle_cuts()
        room = min(CUTS_PER_ROUND, MAX_CUTS - len(self.cuts))
        if room <= 0:
            return False
        have = {tasks for tasks, _ in self.cuts}
        found = [c for c in separate(self.order, values, self.m, room + len(have)) if c[0] not in have][:room]
        self.add_cuts(found)
        pooled = {tasks for tasks, _ in pool.cuts}
        pool.cuts.extend(c for c in found if c[0] not in pooled)
        return bool(found)

    def add_pool(self, pool: _Pool, exact: bool = False, ng: np.ndarray | None = None) -> None:
        """Every pooled route inside this (new) master's relaxed set: its discretised length (`exact`:
        its floored length) within the limit (an arc the branching removed has a length beyond it), and
        an ng-route for the neighbourhoods `ng` if given."""
        d, m = self.data, self.m
        res, cost = np.zeros((m + 1, m + 1), np.int64), np.zeros((m + 1, m + 1), np.int64)
        res[:m, :m], res[m, :m], res[:m, m] = d.res, d.rs, d.re
        cost[:m, :m], cost[m, :m], cost[:m, m] = d.cost, d.cs, d.ce
        fr, to, first, route, row, visits = pool.flat()
        if exact:
            keep = np.add.reduceat(cost[fr, to], first) <= d.length_limit
        else:
            keep = np.add.reduceat(res[fr, to], first) <= d.limit
        if ng is not None:
            keep &= ng_routes(*pool.ends(), ng)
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
        self._extend([pool.routes[k] for k in chosen])
        self.add_cuts(pool.cuts[:MAX_CUTS])

    def duals(self) -> tuple[np.ndarray, float, np.ndarray, float]:
        """(covering or partitioning duals, convexity dual, cut duals <= 0, the restricted master's
        value)."""
        self.h.run()
        y = np.asarray(self.h.getSolution().row_dual)
        pi = y[: self.m] if self.partition else np.maximum(y[: self.m], 0.0)
        sigma = np.minimum(y[self.m + 1 :], 0.0)
        return pi, float(y[self.m]), sigma, float(self.h.getInfo().objective_function_value)

    def values(self) -> tuple[np.ndarray, list[float]]:
        """The last solve's (slack values, route values in `order`; the idle route's is implied)."""
        x = np.asarray(self.h.getSolution().col_value)
        return x[: self.m], list(x[self.m + 1 :])

    def reduced_cost(self, route, alpha, pi, mu, sigma) -> float:
        r = np.asarray(route)
        return self.cost(r) / self.unit - float(pi[r].sum()) - mu - float(sigma @ alpha)


@dataclass
class Priced:
    """How column generation ended: `certified` (L(pi) > the target, by default N_v T: no solution has
    f2 <= T in this master's route set), `converged` (exact pricing at the LP duals found no column, nor
    the separation a cut), `stalled` (the same, but the last pricing was on q-routes without the cuts'
    penalties, as the ng labels ran out of room: the LP may be lower), `cannot` (the restricted master is
    at most the target with every cut found, asked to stop there), `grown` (the neighbourhoods grew: a new
    master is needed) or `timeout`; with the duals (certified: integer pi, and the cuts with their integer
    sigma < 0; else the LP's pi), the neighbourhoods of the last pricing, the number of pricing rounds and
    the highest L(pi) found."""

    outcome: str
    pi: np.ndarray | None = None
    ng: np.ndarray | None = None
    rounds: int = 0
    cuts: list | None = None  # (tasks, memory, sigma)
    best: Priced | None = None  # the pricing of the highest L(pi) so far: `certified`, its L in `value`
    value: int | None = None  # L(pi) in cost integers (`best`'s)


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
    cuts: bool = True,
    hoods: list[list[int]] | None = None,
    target: Fraction | float | None = None,
    columns: int = COLUMNS_PER_PRICING,
    weight: float = ALPHA,
    sparse: int = 0,
) -> Priced:
    """Price the master at T = `bound` until one of `Priced`'s outcomes; `center`: covering duals to
    smooth towards first (a neighbouring T's or the parent node's); `exact`: ng-routes by exact lengths.
    A stall (converged, or restricted master at most the target) first grows the neighbourhoods `hoods`
    (those of `ng`) where the solution's routes have cycles ("grown": the master must be built anew for
    them), else separates subset-row cuts (`cuts`). `target`: the f1 in metres that L(pi) must exceed to
    certify (None: N_v T; math.inf: never, for the highest L(pi) until convergence); `columns`: the
    most columns one pricing adds; `weight`: Wentges' weight of `center` (then of the best duals so far)."""
    data, unit = master.data, master.unit
    goal = n_uavs * bound if target is None else target
    target = goal * unit
    best, rounds, ng_retry, top = None, 0, 0, None

    def end(outcome, pi=None, hood=None, priced=None) -> Priced:
        return Priced(outcome, pi, hood, rounds, priced, top, best)

    def grown() -> bool:
        support = [r for r, x in zip(master.order, master.values()[1]) if x > 1e-9]
        if hoods is None or not grow(hoods, support, NG_LARGEST):
            return False
        pool.grown = True
        return True

    def add(routes, pi, mu, sigma) -> bool:
        """Pool and add those of `routes` that are new and of negative reduced cost at the LP's duals."""
        new = [(r, master.alphas(r)) for r, _ in routes if r not in master.columns]
        new = [(r, a) for r, a in new if master.reduced_cost(r, a, pi, mu, sigma) < -1e-9]
        for r, alpha in new:
            pool.add(r)
            master.add(r, alpha)
        return bool(new)

    def integer(pi, sigma):
        """Duals floored to cost integers (cut duals ceiled, kept <= 0), and the cuts with a dual."""
        pi_int = np.floor(pi * unit).astype(np.int64)
        sigma_int = np.minimum(np.ceil(sigma * unit), 0).astype(np.int64)
        return pi_int, sigma_int, [(*cut, int(s)) for cut, s in zip(master.cuts, sigma_int) if s < 0]

    # the stability center: covering duals, and cut duals by cut (separation adds cut rows and a full
    # master deletes its idle ones, so a cut's row moves; a cut new since the center has dual 0)
    center = None if center is None else (np.asarray(center[: master.m], dtype=float), {})
    near = _near(data, sparse) if sparse and ng is not None else None
    quick = 0  # heuristic pricings since the last exact one
    while time.perf_counter() < deadline:
        pi_lp, mu, sigma_lp, restricted = master.duals()
        if stop_below and restricted <= float(goal) * (1 - 1e-9):
            # the restricted master is an upper bound on LP(T), and so on every L(pi) its duals can give:
            # LP(T) <= the target already, so it cannot be certified without more cuts
            if grown():
                return end("grown")
            if cuts and master.separate(pool):
                continue
            return end("cannot", pi_lp)
        if near is not None and quick < SPARSE_ROUNDS:
            # heuristic pricing at the LP's duals on the near arcs alone: columns, no bound
            pi_int, _, priced = integer(pi_lp, sigma_lp)
            _, routes = near.lagrangian(
                pi_int, n_uavs, columns, ng, exact, priced, math.ceil(mu * unit) + master.m + 1
            )
            quick += 1
            if add(routes, pi_lp, mu, sigma_lp):
                continue
        quick = 0
        y_lp = np.r_[pi_lp, sigma_lp]
        if center is not None:
            y_center = np.r_[center[0], [center[1].get(cut, 0.0) for cut in master.cuts]]
        for smoothing in ((weight,) if center is not None else ()) + (0.0,):
            y = y_lp if smoothing == 0.0 else smoothing * y_center + (1 - smoothing) * y_lp
            pi_int, sigma_int, priced = integer(y[: master.m], y[master.m :])
            hood = ng if rounds >= ng_retry else None
            # routes at or above both the least reduced cost that certifies T and the convexity dual (less
            # a route's rounding of pi) matter neither for the bound nor as columns: the labelling skips them
            fixed = int(pi_int.sum()) + int(sigma_int.sum())
            ceiling = math.ceil(mu * unit) + master.m + 1
            if goal != math.inf:
                ceiling = max(ceiling, math.floor((target - fixed) / n_uavs) + 1)
            value, routes = data.lagrangian(pi_int, n_uavs, columns, hood, exact, priced, ceiling)
            if value is None:  # the ng labels ran out of room (early duals): q-routes for a few rounds
                hood, ng_retry = None, rounds + NG_PAUSE
                value, routes = data.lagrangian(pi_int, n_uavs, columns, cuts=priced)
            # q-routes are priced without the cuts' penalties: their cheapest routes may all be cut off,
            # so finding no column there proves nothing while a cut has a dual
            settled = hood is not None or not priced
            rounds += 1
            if value > target:
                return Priced("certified", pi_int, hood, rounds, priced, value=value)
            if best is None or value > best:
                best, center = value, (y[: master.m], dict(zip(master.cuts, y[master.m :])))
                top = Priced("certified", pi_int, hood, rounds, priced, value=value)
            if add(routes, pi_lp, mu, sigma_lp):
                break  # re-solve the master
        else:
            if grown():
                return end("grown")
            if cuts and master.separate(pool):
                continue
            # exact pricing at the LP duals found nothing; or only q-routes without the cuts' penalties did
            return end("converged" if settled else "stalled", pi_lp)
    return end("timeout")


def _near(data: IntegerData, k: int) -> IntegerData:
    """`data` on the arcs between each task and its k nearest tasks (either way) and the depots' arcs."""
    m = len(data.cs)
    order = np.argsort(data.cost + np.diag(np.full(m, INF)), axis=1, kind="stable")[:, :k]
    keep = np.zeros((m, m), dtype=bool)
    keep[np.repeat(np.arange(m), order.shape[1]), order.ravel()] = True
    far = np.zeros((m + 1, m + 1), dtype=bool)
    far[:m, :m] = ~(keep | keep.T)
    return data.without(far)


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
    exact: bool = False,
    tighten: bool = True,
    f1: bool = False,
):
    """A certificate that f2 > bound, or None (the LP converged without one, or time ran out), and the
    number of pricing rounds. With `exact`, ng-routes are limited by their floored lengths (exact to
    1/unit m; the certificate's delta is then 1/unit, and its grain the resource unit's worth in cost
    integers, which every task-to-task step exceeds); else, and q-routes always, by the discretised
    resource (a route's length relaxed by up to one unit per leg; faster to price). `tighten`: separate
    cuts and grow the neighbourhoods on a stall. `f1`: instead, a certificate of the highest F found
    until convergence or the deadline such that every solution with f2 <= bound has f1 > F."""
    data = integer_data(problem, bound, unit, resolution)
    if data is None:
        return None, 0
    grain = math.floor(data.delta * unit)
    exact = exact and ng_size > 1 and grain >= 1
    if ng_size > 1 and pool.hoods is None:
        pool.hoods = [list(row) for row in ng_neighbourhoods(data.cost, ng_size)]
    rounds, top = 0, None
    while True:
        ng = hood_array(pool.hoods) if ng_size > 1 else None
        master = _Master(data, unit, n_uavs, BIG_M * float(bound))
        master.add_pool(pool, exact, ng if pool.grown else None)  # q-route columns stay until then
        growing = pool.hoods if ng_size > 1 and tighten else None
        out = column_generation(master, pool, n_uavs, bound, deadline, ng, start, not f1, exact, tighten,
                                growing, math.inf if f1 else None, STEP_COLUMNS, STEP_ALPHA,
                                SPARSE)  # fmt: skip
        rounds += out.rounds
        if out.best is not None and (top is None or out.value > top.value):
            top = out.best
        if out.outcome != "grown":
            break
    if f1:
        out = top if top is not None and top.value > 0 else None
    if out is None or out.outcome != "certified":
        return None, rounds
    claim = str(Fraction(out.value - 1, unit)) if f1 else ""  # L(pi) > F unit
    return certificate_of(problem, n_uavs, bound, out, data, exact, claim), rounds


def certificate_of(problem, n_uavs, bound: Fraction, out: Priced, data: IntegerData, exact: bool, f1=""):
    """The certificate of a certified pricing `out` at T = `bound` on `data`: q-routes by the discretised
    resource; ng-routes by it too, or (`exact`) by their floored lengths, with delta = 1/unit and the grain
    of one resource unit in cost integers."""
    unit = data.unit
    duals, matrix = tuple(int(p) for p in out.pi), matrix_hash(problem)
    if out.ng is None:  # certified on q-routes
        return Certificate(n_uavs, str(bound), unit, str(data.delta), duals, matrix, f1=f1)
    hoods = tuple(tuple(int(t) for t in row if t >= 0) for row in out.ng)
    cuts = tuple((tuple(t), tuple(mem), int(s)) for t, mem, s in out.cuts)
    grain = max(1, math.floor(data.delta * unit)) if exact else 1
    delta = Fraction(1, unit) if exact else data.delta
    return Certificate(n_uavs, str(bound), unit, str(delta), duals, matrix, ng=hoods, grain=grain, cuts=cuts,
                       f1=f1)  # fmt: skip


def _fraction(x: float) -> Fraction:
    """x to DIGITS significant digits, exactly."""
    return Fraction(f"{x:.{DIGITS}g}")


def proof_bound(upper: float) -> Fraction:
    """The T whose certificate proves a solution of f2 = `upper` optimal: upper (1 - PROOF_GAP) rounded up
    to DIGITS significant digits, so that `BoundResult.proves` holds at it (rounded to nearest, eil76
    N_v = 3's T fell 2.6e-12 relative below, past that test's 1e-12 of slack)."""
    t = Fraction(upper) * (1 - Fraction(str(PROOF_GAP)))
    scale = Fraction(10) ** (DIGITS - 1 - math.floor(math.log10(t)))
    return Fraction(math.ceil(t * scale)) / scale


def _unit(problem: Problem) -> int:
    """Cost integers per metre: about 11 significant digits for the longest leg. Each floored leg loses
    less than one integer, so a route of n legs loses less than n of them: a proof at T = optimum (1 -
    1e-9) needs the total over the solution's legs below N_v T 1e-9 integers (measured on 6 to 10 tasks:
    7 digits left the bound 1e-6 below the optimum, 11 digits 1e-10)."""
    longest = float(np.max(problem.matrix[np.isfinite(problem.matrix)], initial=1.0))
    return 10 ** max(0, 11 - len(str(int(max(longest, 1.0)))))


def lower_bound(
    problem: Problem,
    n_uavs: int,
    upper: float | None = None,
    time_limit: float = 120.0,
    resolution: int = 4000,
    refine: int = 4,
    tolerance: float = 1e-4,
    ng_size: int = NG_SIZE,
    pool: _Pool | None = None,
    max_labels: int | None = None,
    check_time: float | None = None,
) -> BoundResult:
    """The largest T that this relaxation certifies (f2 > T for every solution) within `time_limit`,
    by bisection between the round-trip bound and `upper` (a solution's f2: nothing above it can be
    certified): first with `resolution` resource units per T to within 0.1 %, then with exact lengths
    and `refine` times as many units near the T found (they relax the route length less, so they
    certify more). Within 0.2 % of `upper` after either, T = upper (1 - PROOF_GAP) is tried: certified, it
    proves `upper` optimal (`BoundResult.proves`). `pool`: the columns and cuts to start from and add to
    (valid at every T; a fresh one by default); `max_labels`, `check_time`: the checker's label limit per
    certificate and the seconds after which no further certificate is checked (None: its own, none)."""
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    rt = problem.round_trip
    result = BoundResult(rt, None, rt, upper)
    if not problem.tasks or rt <= 0 or (upper is not None and upper <= rt):
        return result  # nothing to visit, every solution at f2 = 0, or the round trip reaches `upper`
    cap = problem.route_cap
    top = upper if upper is not None else (cap if cap is not None else _one_route(problem))
    pool, unit = pool if pool is not None else _Pool(problem), _unit(problem)
    found: list[Certificate] = []  # by rising T

    def attempt(t: Fraction, units: int, exact: bool, tighten: bool) -> bool | None:
        """Certified at t? None when time ran out."""
        start = time.perf_counter()
        start_pi = None if not found else np.asarray(found[-1].pi) / unit
        cert, rounds = certify_at(problem, n_uavs, t, pool, unit, units, deadline, ng_size, start_pi, exact,
                                  tighten)  # fmt: skip
        result.steps.append(dict(bound=float(t), resolution=units, exact=exact, certified=cert is not None,
                                 rounds=rounds, seconds=time.perf_counter() - start))  # fmt: skip
        if cert is not None:
            found.append(cert)
            return True
        return None if time.perf_counter() >= deadline else False

    def bisect(lo: float, hi: float, units: int, tol: float, exact: bool) -> float:
        while hi - lo > tol * lo and time.perf_counter() < deadline:
            mid = _fraction((lo + hi) / 2)
            if not lo < mid < hi:  # the interval is below the numbers' precision: nothing left to test
                break
            certified = attempt(mid, units, exact, hi - lo <= WINDOW * lo)
            if certified:
                lo = float(mid)
            elif certified is False:
                hi = float(mid)
        return hi

    proof = None if upper is None else proof_bound(upper)

    def prove() -> bool:
        """Within 0.2 % of `upper`: is T = upper (1 - PROOF_GAP) certified?"""
        low = found[-1].value if found else rt
        if proof is None or upper - low > 2e-3 * upper or time.perf_counter() >= deadline:
            return False
        return bool(attempt(proof, resolution * refine, True, True))

    hi = bisect(rt, top, resolution, max(tolerance, 1e-3), False)
    if not prove() and refine > 1:
        # the finer relaxation certifies more: up to 1 % above the coarse phase's failure, and 1 % further
        # each time it certifies its whole interval (no T failed: the interval's top was only a guess)
        while time.perf_counter() < deadline:
            low = found[-1].value if found else rt
            cap = min(top, hi + 0.01 * low)
            hi = bisect(low, cap, resolution * refine, tolerance, True)
            if hi < cap or cap >= top:
                break
        prove()
    result.seconds = time.perf_counter() - t0
    _keep_checked(problem, found, result, max_labels, check_time)
    return result


def _keep_checked(problem, found: list[Certificate], result: BoundResult, max_labels, check_time) -> None:
    """The highest certificate that the independent checker accepts becomes the result; none is trusted
    on the fast pricing's word alone. Past `check_time` seconds the rest count as unchecked."""
    t0 = time.perf_counter()
    for cert in sorted(found, key=lambda c: Fraction(c.bound), reverse=True):
        if check_time is not None and time.perf_counter() - t0 >= check_time:
            result.unchecked += 1
            continue
        kind, _ = judge(problem, cert, max_labels)
        if kind == "accepted":
            result.certificate, result.value = cert, cert.value
            break
        if kind == "beyond":
            result.unchecked += 1
        else:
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
