"""Certificates of min-max lower bounds, as the bound writes them (`solvers.bounds.checker` judges them).

Claim: every solution of the mission with N_v UAVs has a longest route f2 > T. With the field `f1` = F (a
point of a bound set on the Pareto front): every solution with f2 <= T has a total length f1 > F.

Argument. A solution with f2 <= T flies N_v routes (an idle UAV flies start -> end) of length <= T' =
min(T, L (1 + LIMIT_TOL)), L the flight limit and L (1 + LIMIT_TOL) the longest route the validator
accepts (`solvers.problem`), that cover every task once, with total length f1 <= N_v T. Take any
duals pi, one per task. For those N_v routes, f1 = sum_r (c_r - pi a_r) + sum_i pi_i >= N_v min_r
(c_r - pi a_r) + sum_i pi_i, the minimum over any set of routes that contains them. So L(pi) = sum_i
pi_i + N_v min_r (c_r - pi a_r) > N_v T is a contradiction: no such solution exists. Subset-row cuts add
their duals sigma <= 0: L = sum pi + sum sigma + N_v min_r (c_r - pi a_r - sigma alpha_r)
(`solvers.bounds.cuts`). The same L(pi) > F shows f1 > F for every solution with f2 <= T.

Exactness. Costs are floored to integers of 1/`unit` m (never above the true cost), and lengths to
integers of `delta` m (a route of length <= T' then has at most floor(T' / delta) units), so every true
route of length <= T' stays in a superset that the pricing minimises over exactly
(`solvers.bounds.pricing`). The floors are exact (`_floor`), the matrix entries trusted to a relative
1e-12 (the floors subtract that margin), which covers the rounding of a computed Euclidean or
shortest-path length. `IntegerData` is the fast pricing's view of that; `check` hands a certificate to the
independent checker, which recomputes everything itself.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..problem import Problem
from . import checker, fast_checker
from .pricing import INF, CutTables, min_reduced_cost, ng_min_reduced_cost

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
    grain: int = 1  # resource units per layer of the checker's completion table
    cuts: tuple[tuple[tuple[int, ...], tuple[int, ...], int], ...] = ()  # subset-row (tasks, memory, dual)
    f1: str = ""  # F as an exact fraction: every solution with f2 <= T has f1 > F ("" = the f2 claim)

    @property
    def value(self) -> float:
        return float(Fraction(self.bound))

    @property
    def f1_value(self) -> float | None:
        return float(Fraction(self.f1)) if self.f1 else None

    def fields(self) -> dict:
        """The certificate as JSON fields (lists, not tuples; no `f1` for the f2 claim)."""
        cuts = [{"tasks": list(t), "memory": list(mem), "dual": s} for t, mem, s in self.cuts]
        out = {**asdict(self), "pi": list(self.pi), "ng": [list(row) for row in self.ng], "cuts": cuts}
        if not self.f1:
            del out["f1"]
        return out

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.fields()) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Certificate | TreeCertificate:
        """Read and validate (the checker's own reader: InputError naming the field); a proof tree's file
        gives a TreeCertificate."""
        c = checker.read(path)
        if isinstance(c, checker.Tree):
            raw = json.loads(Path(path).read_text())
            f1 = "" if c.f1 is None else str(c.f1)
            return TreeCertificate(c.n_uavs, str(c.bound), raw["unit"], c.matrix, tuple(raw["tree"]),
                                   raw.get("instance", ""), raw.get("model", ""), f1)  # fmt: skip
        cuts = tuple((cut.tasks, cut.memory, cut.dual) for cut in c.cuts)
        return cls(c.n_uavs, str(c.bound), c.unit, str(c.delta), c.pi, c.matrix, c.instance, c.model, c.ng,
                   c.grain, cuts, "" if c.f1 is None else str(c.f1))  # fmt: skip

    def leaf(self) -> dict:
        """Its Lagrangian fields (duals, resource, neighbourhoods, cuts) as a leaf of a proof tree."""
        return {k: v for k, v in self.fields().items() if k in checker.LEAF}


@dataclass(frozen=True)
class TreeCertificate:
    """A proof tree (branch-and-price's): every solution has f2 > T because every one follows a path of
    arc branches to a leaf that excludes it (`solvers.bounds.checker`'s `Tree`). `tree` holds the nodes as
    JSON objects: {"arc": [tail, head], "without": k, "with": k}, {"route": [...]} or a Certificate's
    `leaf()` fields."""

    n_uavs: int
    bound: str
    unit: int
    matrix: str
    tree: tuple[dict, ...]
    instance: str = ""
    model: str = ""
    f1: str = ""

    value = Certificate.value
    f1_value = Certificate.f1_value
    save = Certificate.save

    def fields(self) -> dict:
        out = {**asdict(self), "tree": list(self.tree)}
        if not self.f1:
            del out["f1"]
        return out


def matrix_hash(problem: Problem) -> str:
    """The certificate's `matrix` field: the checker's own digest of the cost matrix."""
    return checker.matrix_digest(problem.matrix)


def route_limit(problem: Problem, bound: Fraction) -> Fraction:
    """T' = min(T, the flight limit's cap): the longest route of a solution with f2 <= T, under the limit
    rule of `solvers.problem` (a route keeps the limit L iff its length is <= L (1 + LIMIT_TOL)), exactly."""
    cap = problem.route_cap_exact
    return bound if cap is None else min(bound, cap)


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
        floor_cost = lambda x: _floor(x, Fraction(unit))  # noqa: E731
        floor_res = lambda x: _floor(x, 1 / delta)  # noqa: E731
        sub = c[np.ix_(t, t)]
        return cls(
            cost=floor_cost(sub),
            res=floor_res(sub),
            cs=floor_cost(c[s, t]),
            rs=floor_res(c[s, t]),
            ce=floor_cost(c[t, e]),
            re=floor_res(c[t, e]),
            idle=int(floor_cost(c[s, e])[0]),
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
        cuts=(),
        ceiling: int | None = None,
    ):
        """(L(pi, sigma) = sum pi + sum sigma + N_v min reduced cost, in cost integers, or None when the ng
        labelling ran out of room; the cheapest routes). Over ng-routes with neighbourhoods `ng` (limited
        by their exact floored length if `exact`, else by the discretised resource) with the penalties of
        `cuts` ((tasks, memory, sigma <= 0) each), else q-routes without them (a lower minimum: still a
        valid bound). `ceiling`: the ng labelling only looks for routes of reduced cost below it, and takes
        min(minimum, ceiling) for the minimum (never above it: still a valid bound, and exact when some
        route is below the ceiling)."""
        idle = self.idle if ceiling is None or ng is None else min(self.idle, ceiling)
        args = (self.cost, self.res, self.cs, self.rs, self.ce, self.re, pi, self.limit, idle)
        sigma = np.asarray([c[2] for c in cuts], dtype=np.int64)
        if (sigma > 0).any():
            raise ValueError("a subset-row cut's dual must be <= 0")
        width = math.floor(self.delta * self.unit)  # every task-to-task edge's floored cost is >= width
        edges = max(self.limit, self.length_limit // max(width, 1)) + 2  # of any relaxed route
        costs = np.concatenate([self.cost.ravel(), self.cs, self.ce, [self.idle]])
        largest = int(np.abs(pi).max(initial=0)) + int(costs[costs < INF].max(initial=0))
        if edges * (largest + int(-sigma.sum())) >= INF // 2:
            raise ValueError("duals or costs too large for the int64 pricing")  # no route value overflows
        if ng is None or (exact and width < 1):
            best, routes = min_reduced_cost(*args, n_routes)
        else:
            per_unit = 1 / float(self.delta * self.unit) * (1 + 1e-9)
            lengths = (self.length_limit, width, per_unit) if exact else None
            tables = CutTables(len(pi), [c[:2] for c in cuts], -sigma)
            best, routes = ng_min_reduced_cost(*args, ng, lengths, n_routes, tables)
            if best is None:
                return None, []
        return int(pi.sum()) + int(sigma.sum()) + n_uavs * best, routes


def _floor(x: np.ndarray, scale: Fraction) -> np.ndarray:
    """floor(x (1 - MARGIN) scale) exactly, as int64: in floats, then in fractions wherever the float
    result lies within a relative 1e-9 of an integer (where its rounding could matter)."""
    x = np.atleast_1d(np.asarray(x, dtype=np.float64))
    y = x * float(scale) * (1 - MARGIN)
    out = np.floor(y)
    near = np.isfinite(y) & (np.abs(y - np.round(y)) <= 1e-9 * np.maximum(1.0, np.abs(y)))
    shrink = 1 - Fraction(MARGIN)
    for k in zip(*np.nonzero(near)):
        out[k] = math.floor(Fraction(float(x[k])) * shrink * scale)
    if (np.abs(out[np.isfinite(out)]) >= INF).any():
        raise ValueError("costs too large for the integer pricing (a finer unit than it can hold)")
    return np.where(np.isfinite(out), out, INF).astype(np.int64)


def judge(
    problem: Problem, cert: Certificate, max_labels: int | None = None, reference: bool = False
) -> tuple[str, str]:
    """An independent checker's word on the certificate for this problem, as (kind, reason): "accepted",
    "wrong" (it rejects it) or "beyond" (it cannot take it, e.g. more than `max_labels` labels, default
    the checker's MAX_LABELS). The compiled checker's (`solvers.bounds.fast_checker`), or the plain
    reference's (`solvers.bounds.checker`) with `reference` or where the compiled one's int64 arithmetic
    cannot hold the certificate's values."""
    try:
        claim = checker.parse(cert.fields(), "certificate")
        if not reference:
            try:
                verdict = fast_checker.verify(problem, claim, max_labels=max_labels)
            except fast_checker.OutOfRange:
                reference = True
        if reference:
            verdict = checker.verify(problem, claim, max_labels=max_labels)
    except InputError as e:
        return "beyond", str(e)
    return ("accepted", "") if verdict.proved else ("wrong", verdict.reason)


def check(problem: Problem, cert: Certificate, reference: bool = False) -> bool:
    """True when the independent checker (the compiled one; the plain one with `reference`) accepts the
    certificate on this problem; False when it rejects it or cannot take it."""
    return judge(problem, cert, reference=reference)[0] == "accepted"
