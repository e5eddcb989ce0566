"""Certificates of min-max lower bounds, and their check in exact arithmetic.

Claim: every solution of the mission with N_v UAVs has a longest route f2 > T.

Argument. A solution with f2 <= T flies N_v routes (an idle UAV flies start -> end) of length <= T' =
min(T, flight-time limit) that cover every task, with total length f1 <= N_v T. Take any duals pi >= 0, one
per task. For those N_v routes, f1 >= sum_r (c_r - pi a_r) + sum_i pi_i a_i(all) >= N_v min_r (c_r - pi a_r)
+ sum_i pi_i, the minimum over any set of routes that contains them. So L(pi) = sum_i pi_i + N_v min_r
(c_r - pi a_r) > N_v T is a contradiction: no such solution exists.

Exactness. Costs are floored to integers of 1/`unit` m (never above the true cost), and lengths to
integers of `delta` m (a route of length <= T' then has at most floor(T' / delta) units), so every true
route of length <= T' stays in a superset that the pricing minimises over exactly
(`solvers.bounds.pricing`). All of it is integer arithmetic, and the last inequality is checked with
Python integers and fractions. The matrix entries are trusted to a relative 1e-12 (the floors subtract
that margin), which covers the rounding of a computed Euclidean or shortest-path length.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, replace
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..problem import Problem
from .pricing import min_reduced_cost, ng_min_reduced_cost

MARGIN = 1e-12  # relative trust in the matrix entries


@dataclass(frozen=True)
class Certificate:
    n_uavs: int
    bound: str  # T as an exact fraction "p/q": every solution has f2 > T
    unit: int  # cost integers per metre
    delta: str  # resource unit in metres, an exact fraction
    pi: tuple[int, ...]  # one dual per task (problem.tasks order), in cost integers
    matrix: str  # sha256 of the cost matrix it was computed on
    instance: str = ""  # provenance: the instance file and cost model it was computed for
    model: str = ""
    ng: tuple[tuple[int, ...], ...] = ()  # ng-route neighbourhoods (task positions); () = q-routes

    @property
    def value(self) -> float:
        return float(Fraction(self.bound))

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(asdict(self)) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Certificate:
        try:
            raw = json.loads(Path(path).read_text())
            ng = tuple(tuple(int(t) for t in row) for row in raw.get("ng", ()))
            return cls(**{**raw, "pi": tuple(int(p) for p in raw["pi"]), "ng": ng})
        except (OSError, ValueError, TypeError, KeyError) as e:
            raise InputError(path, "", f"not a bound certificate: {e}") from None


def matrix_hash(problem: Problem) -> str:
    return hashlib.sha256(np.ascontiguousarray(problem.matrix, dtype=np.float64).tobytes()).hexdigest()


def route_limit(problem: Problem, bound: Fraction) -> Fraction:
    """T' = min(T, the flight-time limit as a distance)."""
    cap = problem.max_route_length
    return bound if cap is None else min(bound, Fraction(cap))


@dataclass
class IntegerData:
    """The problem floored to integers for one (unit, delta): costs and resources in task space."""

    cost: np.ndarray
    res: np.ndarray
    cs: np.ndarray
    rs: np.ndarray
    ce: np.ndarray
    re: np.ndarray
    idle: int
    limit: int
    delta: Fraction
    unit: int
    length_limit: int  # T' in floored cost integers: the ng-routes' exact length limit

    @classmethod
    def build(cls, problem: Problem, unit: int, delta: Fraction, limit_length: Fraction) -> IntegerData:
        c = np.asarray(problem.matrix, dtype=np.float64)
        t, s, e = np.asarray(problem.tasks), problem.start, problem.end
        floor_cost = lambda x: np.floor(x * unit * (1 - MARGIN)).astype(np.int64)  # noqa: E731
        floor_res = lambda x: np.floor(x / float(delta) * (1 - MARGIN)).astype(np.int64)  # noqa: E731
        sub = c[np.ix_(t, t)]
        return cls(
            cost=floor_cost(sub),
            res=floor_res(sub),
            cs=floor_cost(c[s, t]),
            rs=floor_res(c[s, t]),
            ce=floor_cost(c[t, e]),
            re=floor_res(c[t, e]),
            idle=int(floor_cost(np.array(c[s, e]))),
            limit=math.floor(limit_length / delta),
            delta=delta,
            unit=unit,
            length_limit=math.floor(limit_length * unit),
        )

    def without(self, arcs: np.ndarray) -> IntegerData:
        """A copy without the arcs where `arcs` (m + 1, m + 1) is True: row m is the start, column m the
        end (their resource goes beyond the limit, so no relaxed route takes them)."""
        m, far, farther = len(self.cs), self.limit + 1, self.length_limit + 1
        res, rs, re = self.res.copy(), self.rs.copy(), self.re.copy()
        cost, cs, ce = self.cost.copy(), self.cs.copy(), self.ce.copy()
        res[arcs[:m, :m]], cost[arcs[:m, :m]] = far, farther
        rs[arcs[m, :m]], cs[arcs[m, :m]] = far, farther
        re[arcs[:m, m]], ce[arcs[:m, m]] = far, farther
        return replace(self, res=res, rs=rs, re=re, cost=cost, cs=cs, ce=ce)

    def well_formed(self) -> bool:
        """Every task-to-task edge takes a resource unit (the labelling's layers are final in order)."""
        off = ~np.eye(len(self.cost), dtype=bool)
        return bool((self.res[off] >= 1).all())

    def lagrangian(
        self,
        pi: np.ndarray,
        n_uavs: int,
        n_routes: int = 0,
        ng: np.ndarray | None = None,
        exact: bool = False,
    ):
        """(L(pi) = sum pi + N_v min reduced cost, in cost integers, or None when the ng labelling ran out
        of room; the cheapest routes). Over ng-routes with neighbourhoods `ng` (limited by their exact
        floored length if `exact`, else by the discretised resource), else q-routes."""
        args = (self.cost, self.res, self.cs, self.rs, self.ce, self.re, pi, self.limit, self.idle)
        width = math.floor(self.delta * self.unit)  # every task-to-task edge's floored cost is >= width
        if ng is None or (exact and width < 1):
            best, routes = min_reduced_cost(*args, n_routes)
        else:
            per_unit = 1 / float(self.delta * self.unit) * (1 + 1e-9)
            lengths = (self.length_limit, width, per_unit) if exact else None
            best, routes = ng_min_reduced_cost(*args, ng, lengths, n_routes)
            if best is None:
                return None, []
        return int(pi.sum()) + n_uavs * best, routes


def check(problem: Problem, cert: Certificate) -> bool:
    """True when the certificate proves f2 > T for this problem (recomputed from the matrix, exactly)."""
    bound, delta = Fraction(cert.bound), Fraction(cert.delta)
    pi = np.asarray(cert.pi, dtype=np.int64)
    if cert.matrix != matrix_hash(problem) or len(pi) != len(problem.tasks) or (pi < 0).any():
        return False
    if cert.unit < 1 or delta <= 0 or cert.n_uavs < 1:
        return False
    data = IntegerData.build(problem, cert.unit, delta, route_limit(problem, bound))
    if not data.well_formed():
        return False
    ng = None
    if cert.ng:
        ng = np.asarray(cert.ng, dtype=np.int64)
        m = len(pi)
        if ng.ndim != 2 or len(ng) != m or ng.shape[1] > 16 or (ng < 0).any() or (ng >= m).any():
            return False
        if (ng[:, 0] != np.arange(m)).any() or any(len(set(row)) != len(row) for row in cert.ng):
            return False  # N_j starts with j and names each task once
    value, _ = data.lagrangian(pi, cert.n_uavs, ng=ng)
    return value is not None and Fraction(value) > cert.n_uavs * bound * cert.unit
