"""Pareto fronts of (f1, f2) past `dp`'s reach: exact by branch-and-price, or bounded by certificates.

With routes capped at T, the bound's master (`solvers.bounds.master`) also states the epsilon-constraint
problem P(T) = min f1 s.t. f2 <= T: its integer optimum is P(T) (`branch.least_f1`), and any L(pi) of its
Lagrangian is a lower bound on P(T), written as a certificate with the field `f1` that the independent
checker verifies (`solvers.bounds.checker`).

`exact_front`: the epsilon-constraint method (Haimes, Lasdon & Wismer 1971), as `dp` runs it: P(T) from
T = the top (the flight limit, or the f1 of a solution: no route of a least-f1 solution is longer), then
again just below the last point's f2, until no solution is left (proven). A point whose f1 equals the
last one's (to GAP) replaces it (the same f1 with less f2), so every point kept is lexicographic: the least
f2 for its f1, to GAP.

`bound_set`: certified lower bounds F(T_k) <= P(T_k) on a ladder T_1 < ... < T_K. P does not increase with
T, so max over T' >= T of F(T') bounds P(T) too: the staircase is made monotone that way. With T_0 a
certified bound on f2 (no solution has f2 <= T_0: `lower_bound`'s, or below the round-trip bound), every
solution with T_{k-1} < f2 <= T_k has f1 >= F(T_k), and every one with f2 > T_K has f1 >= F(T_K) when T_K
is the top, else only f1 >= f2 > T_K: the corners (F(T_k), T_{k-1}) and (F(T_K) or T_K, T_K) dominate every
solution. Their hypervolume is then at least the true front's,
and an archive's certified hypervolume gap is the corners' hypervolume less the archive's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from fractions import Fraction

import moocore
import numpy as np

from ..problem import Problem, Route
from .branch import GAP, NG_SIZE, RESOLUTION, least_f1
from .certificate import Certificate, judge
from .master import _Pool, _unit, certify_at, lower_bound

BOUND_RESOLUTION = 4000  # resource units per T for the bound set's certificates (as `lower_bound`'s)
SAME = 1e-6  # relative: ladder T this close below the top are left to the top's certificate
CHECK_SHARE = 0.3  # of a bound set's time: the independent checker on its steps, after the search
CHECK_LABELS = 1_000_000  # the most labels a step's check may take (a minute of the plain-Python checker)
F2_SHARE = 0.2  # of a bound set's time: the min-max bound below its ladder (`lowest`), when none is given


@dataclass
class FrontResult:
    points: list[tuple[float, float, list[Route]]]  # (f1, f2, routes), by rising f1
    complete: bool  # every point proven and no solution below the last one's f2
    nodes: int = 0
    seconds: float = 0.0


def top_bound(problem: Problem, solutions) -> float:
    """The largest T worth a look: the flight limit, or the least f1 of `solutions` (no route of a least-f1
    solution is longer than its f1)."""
    limit = problem.route_cap
    best = min((problem.objectives(r)[0] for r in solutions), default=None)
    if best is None:
        if limit is None:
            raise ValueError("a front needs a solution or a flight limit to start from")
        return limit
    return best if limit is None else min(limit, best)


def exact_front(
    problem: Problem,
    n_uavs: int,
    time_limit: float,
    solutions: list[list[Route]] = (),
    resolution: int = RESOLUTION,
    ng_size: int = NG_SIZE,
) -> FrontResult:
    """The exact front by epsilon-constraint over `branch.least_f1`; `solutions` (feasible, e.g. a
    heuristic's archive) start each P(T) with an incumbent."""
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    pool, points, nodes = _Pool(problem), [], 0
    seeds = [(problem.objectives(r), r) for r in solutions]
    bound = Fraction(top_bound(problem, solutions) * (1 + 1e-12))
    while True:
        fits = [(f1, r) for (f1, f2), r in seeds if f2 <= float(bound)]
        incumbent = min(fits, key=lambda x: x[0])[1] if fits else None
        found = least_f1(problem, n_uavs, bound, pool, incumbent, deadline, resolution, ng_size)
        nodes += found.nodes
        if not found.complete:
            return FrontResult(points, False, nodes, time.perf_counter() - t0)
        if found.routes is None:
            return FrontResult(points, True, nodes, time.perf_counter() - t0)
        f1, f2 = problem.objectives(found.routes)
        if points and f1 <= points[-1][0] * (1 + GAP):
            points[-1] = (f1, f2, found.routes)  # the same f1 with less f2
        else:
            points.append((f1, f2, found.routes))
        bound = Fraction(f2 * (1 - GAP))


@dataclass
class BoundSet:
    steps: list[tuple[float, float]]  # (T, F): every solution with f2 <= T has f1 > F; rising T, monotone
    lowest: float  # no solution has f2 <= lowest (or < it: the round-trip bound)
    certificates: list[Certificate] = field(default_factory=list)  # the steps', checked, by rising T
    unchecked: int = 0  # certificates the checker rejected or could not take (left out)
    seconds: float = 0.0  # finding them (the f2 bound's check included)
    f2_certificate: Certificate | None = None  # the checked one of `lowest` (None: round trip, or given);
    # `lower_bound`'s, or an f1 certificate with F >= N_v T
    check_seconds: float = 0.0  # the independent checker's on the steps' certificates
    beyond: float | None = None  # every solution with f2 above the last step's T has f1 > beyond (the top's
    # F when the top is certified: P(T) is constant past it); None: only f1 >= f2 bounds them

    @classmethod
    def union(cls, sets: list[dict]) -> BoundSet | None:
        """The bound set that several hold ({"lowest", "steps", "beyond"} each, as the runner stores
        them): F(T) = the largest of their F(T') with T' >= T, each valid on its own; `beyond` the largest
        of theirs (each holds past its own last T, so past the union's); None if there is none."""
        sets = [s for s in sets if isinstance(s, dict) and s.get("steps")]
        if not sets:
            return None
        lowest = max(s["lowest"] for s in sets)
        ladder = sorted({t for s in sets for t, _ in s["steps"] if t > lowest})
        steps = [(t, max(f for s in sets for u, f in s["steps"] if u >= t)) for t in ladder]
        beyond = max((s["beyond"] for s in sets if s.get("beyond") is not None), default=None)
        return cls(steps, lowest, beyond=beyond)

    def corners(self) -> np.ndarray:
        """(f1, f2) points that dominate every solution: (F(T_k), T_{k-1}), T_0 = `lowest`, and past the
        last T_K, (max(beyond, T_K), T_K): f1 >= f2 > T_K there, whatever else is known."""
        below = [self.lowest] + [t for t, _ in self.steps]
        past = below[-1] if self.beyond is None else max(self.beyond, below[-1])
        return np.array([(f, t) for (_, f), t in zip(self.steps, below)] + [(past, below[-1])]).reshape(-1, 2)


def bound_set(
    problem: Problem,
    n_uavs: int,
    ladder: list[float],
    top: float,
    time_limit: float,
    lowest: float | None = None,
    ng_size: int = NG_SIZE,
) -> BoundSet:
    """Certified F(T) on the `ladder` and at `top` (`top_bound`: the T past which f2 changes nothing; the
    ladder's T above it are dropped), from the lowest T up, each an equal share of the time left: the
    pool of routes is shared (a lower T's routes all fit the next), and each T's column generation is
    smoothed towards the duals of the T below it, until (1 - CHECK_SHARE) of the time; the rest is the
    independent checker's (`_checked_staircase`): only the certificates it accepts are kept. `lowest`: a
    certified bound on f2; by default `lower_bound`'s below the ladder, within F2_SHARE of the time, on the
    same pool (the round-trip bound if it certifies nothing higher). Ladder T at or below it are dropped."""
    t0 = time.perf_counter()
    pool, unit, unchecked, f2_cert, start = _Pool(problem), _unit(problem), 0, None, None
    if lowest is None:
        share = F2_SHARE * time_limit  # its search and its checks split as the bound set's
        f2 = lower_bound(problem, n_uavs, min(ladder, default=top), (1 - CHECK_SHARE) * share,
                         ng_size=ng_size, pool=pool, max_labels=CHECK_LABELS,
                         check_time=CHECK_SHARE * share)  # fmt: skip
        low, f2_cert, unchecked = f2.value, f2.certificate, f2.unchecked + f2.rejected
        start = None if f2_cert is None else np.asarray(f2_cert.pi) / unit
    else:
        low = lowest
    # T within SAME of the top add no corner worth its share of the time
    ladder = sorted({t for t in ladder if low < t < top * (1 - SAME)} | {top})
    found, search_end, check_end = [], t0 + (1 - CHECK_SHARE) * time_limit, t0 + time_limit  # by rising T
    for k, t in enumerate(ladder):
        deadline = time.perf_counter() + (search_end - time.perf_counter()) / (len(ladder) - k)
        cert, _ = certify_at(problem, n_uavs, Fraction(t), pool, unit, BOUND_RESOLUTION, deadline, ng_size,
                             start, exact=True, f1=True)  # fmt: skip
        if cert is not None:
            found.append(cert)
            start = np.asarray(cert.pi) / unit
    seconds = time.perf_counter() - t0
    kept, left_out = _checked_staircase(problem, found, check_end)
    unchecked += left_out
    # f1 <= N_v f2: F >= N_v T shows that no solution has f2 <= T, a bound on f2 instead
    for cert in kept:
        if Fraction(cert.f1) >= n_uavs * Fraction(cert.bound) and cert.value > low:
            low, f2_cert = cert.value, cert
    kept = [c for c in kept if c.value > low]
    steps = [(c.value, c.f1_value) for c in kept]
    beyond = steps[-1][1] if steps and steps[-1][0] == top else None
    return BoundSet(steps, low, kept, unchecked, seconds, f2_cert, time.perf_counter() - t0 - seconds, beyond)


def _checked_staircase(problem: Problem, found: list[Certificate], check_end: float):
    """The certificates (by rising T) that raise the monotone staircase F(T) = max over T' >= T (only a rise
    adds a corner) and that the independent checker accepts, checked from the lowest T up (short routes,
    the quickest checks; the corners near the archive's knee) within CHECK_LABELS labels each until
    `check_end`; and how many were left out (refused, beyond the labels, or out of time: fewer corners,
    each still valid). A part of a monotone staircase is monotone."""
    rising, best = [], -np.inf
    for cert in reversed(found):
        if cert.f1_value > best:
            rising.append(cert)
            best = cert.f1_value
    kept = [c for c in reversed(rising) if time.perf_counter() < check_end
            and judge(problem, c, CHECK_LABELS)[0] == "accepted"]  # fmt: skip
    return kept, len(rising) - len(kept)


def hypervolume(points: np.ndarray, reference: np.ndarray) -> float:
    """The hypervolume of the (f1, f2) points below `reference` (minimisation)."""
    inside = points[(points < reference).all(axis=1)] if len(points) else points
    return float(moocore.hypervolume(inside, ref=reference)) if len(inside) else 0.0


def hypervolume_gap(archive: np.ndarray, bounds: BoundSet) -> dict:
    """How far the archive's hypervolume can be from the true front's, at most: the corners' hypervolume
    less the archive's, absolute and as a share of the corners' (reference: 1.1 times the largest f1 and
    f2 of the archive and the corners)."""
    corners = bounds.corners()
    both = np.vstack([archive, corners]) if len(corners) else archive
    reference = 1.1 * both.max(axis=0)
    upper, got = hypervolume(corners, reference), hypervolume(archive, reference)
    return {"reference": reference.tolist(), "bound_hv": upper, "archive_hv": got, "gap": upper - got,
            "relative_gap": (upper - got) / upper if upper > 0 else None}  # fmt: skip
