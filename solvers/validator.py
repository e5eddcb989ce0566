"""The independent checker: given a problem and routes, recompute everything and name each violation.

Trusts nothing a solver says. Checks: N_v routes; each from the start to the end depot (eqs. 6, 7);
every other waypoint visited exactly once (eqs. 4, 5, 8); every leg finite and its path clear of the
obstacles under the cost model's reading (`solvers.costs.geometry`) and as long as its cost (in a TSPLIB
metric: costing the metric's formula on its two waypoints, `solvers.costs.metrics`), an idle UAV's stay
costing 0; f1 (eq. 2), f2 (eq. 3), T_max = f2 / speed; eq. 9 when the problem switches it on; the
flight-time limit; and the solver's claimed f1, f2 against the recomputed ones. A route keeps a flight
limit iff its length (its flight time, its energy) is <= limit (1 + LIMIT_TOL): the one reading of
`solvers.problem`, which every solver and the certificate checker share.

On a dynamic mission it flies every UAV instead: each leg's timed path (`Problem.timed.path`, leaving on
arrival) must join its waypoints, take distance / speed on every move (a hover: no distance), keep clear
of the static obstacles and of every dynamic obstacle as it is during each move (its own test: the
obstacle's shape swept with shapely over the move's time, not the SIPP's intervals); arrival times,
distances, hovers and energies (`solvers.energy`) come from those paths, f1 = the sum of the arrival
times, f2 = the makespan, and the flight-time limit and the battery are checked on them.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import shapely

from .costs.geometry import Obstacles, polyline_segments
from .costs.metrics import METRICS
from .costs.moving import sweep
from .problem import Problem

REL_TOL = 1e-6


@dataclass
class Report:
    violations: list[str] = field(default_factory=list)
    f1: float = float("nan")
    f2: float = float("nan")
    t_max: float = float("nan")
    route_lengths: list[float] = field(default_factory=list)  # dynamic: distances flown
    arrivals: list[float] = field(default_factory=list)  # s, at the end depot
    hovers: list[float] = field(default_factory=list)  # s
    energies: list[float] = field(default_factory=list)  # J

    @property
    def valid(self) -> bool:
        return not self.violations


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= REL_TOL * max(1.0, abs(a), abs(b))


def validate(
    problem: Problem,
    routes,
    n_uavs: int,
    claimed_f1: float | None = None,
    claimed_f2: float | None = None,
    check_paths: bool = True,
) -> Report:
    rep, ids, n = Report(), problem.ids, problem.n
    name = lambda k: ids[k] if 0 <= k < n else f"#{k}"  # noqa: E731
    routes = [[int(k) for k in r] for r in routes]
    if len(routes) != n_uavs:
        rep.violations.append(f"{len(routes)} routes for {n_uavs} UAVs")
    for u, r in enumerate(routes, 1):
        if len(r) < 2 or r[0] != problem.start or r[-1] != problem.end:
            rep.violations.append(
                f"UAV {u}: route must run from depot {ids[problem.start]} to depot "
                f"{ids[problem.end]}, got {[name(k) for k in r]}"
            )
        bad = [k for k in r if not 0 <= k < n]
        if bad:
            rep.violations.append(f"UAV {u}: no such waypoint index {bad[0]}")
    if rep.violations:
        return rep
    visits = Counter(k for r in routes for k in r[1:-1])
    for k in problem.tasks:
        if visits[k] != 1:
            rep.violations.append(f"waypoint {ids[k]} visited {visits[k]} times")
    for k in (problem.start, problem.end):
        if visits[k]:
            rep.violations.append(f"depot {ids[k]} visited inside a route")
    if problem.dynamic:
        _fly(problem, routes, rep, check_paths)
        _claims(rep, claimed_f1, claimed_f2)
        return rep
    c = problem.matrix
    rep.route_lengths = [float(sum(c[a, b] for a, b in zip(r, r[1:]))) for r in routes]
    rep.f1, rep.f2 = float(sum(rep.route_lengths)), float(max(rep.route_lengths))  # eqs. 2, 3
    rep.t_max = rep.f2 / problem.speed
    v, airframe = problem.speed, problem.instance.fleet.airframe
    rep.arrivals = [length / v for length in rep.route_lengths]
    rep.hovers = [0.0] * len(routes)
    rep.energies = [airframe.energy(length, 0.0, v) for length in rep.route_lengths]
    legs = {(a, b) for r in routes for a, b in zip(r, r[1:]) if a != b}
    for a, b in sorted(legs):
        if not np.isfinite(c[a, b]):
            rep.violations.append(f"leg {ids[a]}->{ids[b]}: unreachable")
    for a in sorted({a for r in routes for a, b in zip(r, r[1:]) if a == b}):  # an idle UAV's [s, s]
        if c[a, a] != 0:
            rep.violations.append(f"leg {ids[a]}->{ids[a]}: staying at a waypoint costs {c[a, a]:.9g}, not 0")
    if check_paths:
        _check_paths(problem, sorted(legs), rep)
    if problem.balance and rep.f1 < n_uavs / 2 * rep.f2 * (1 - REL_TOL):  # eq. 9
        rep.violations.append(f"eq. 9: f1 = {rep.f1:.6g} < lambda f2 = {n_uavs / 2 * rep.f2:.6g}")
    cap = problem.route_cap  # the limit rule of `solvers.problem`: length <= limit (1 + LIMIT_TOL)
    if cap is not None:
        for u, length in enumerate(rep.route_lengths, 1):
            if length > cap:
                rep.violations.append(
                    f"UAV {u}: flight time {length / problem.speed:.6g} s ({length:.6g} m) exceeds "
                    f"{problem.limit_names}: at most {problem.max_route_length:.6g} m"
                )
    _claims(rep, claimed_f1, claimed_f2)
    return rep


def _claims(rep: Report, claimed_f1, claimed_f2) -> None:
    for label, claim, true in (("f1", claimed_f1, rep.f1), ("f2", claimed_f2, rep.f2)):
        if claim is not None and not _close(claim, true):
            rep.violations.append(f"misreported {label}: solver says {claim:.9g}, routes give {true:.9g}")


def _fly(problem: Problem, routes, rep: Report, check_paths: bool = True) -> None:
    """The dynamic-mission checks of the module docstring (without the collision tests when not
    `check_paths`)."""
    inst, v = problem.instance, problem.speed
    fleet = inst.fleet
    static = Obstacles(inst.obstacles, inst.clearance) if inst.obstacles else None
    for u, route in enumerate(routes, 1):
        t, dist, hover = 0.0, 0.0, 0.0
        for a, b in zip(route, route[1:]):
            where = f"UAV {u}, leg {inst.ids[a]}->{inst.ids[b]}"
            path = problem.timed.path(a, b, t)
            if not len(path) or not np.isfinite(path[:, 2]).all():
                rep.violations.append(f"{where}: unreachable")
                return
            if not (np.allclose(path[0, :2], inst.xy[a]) and np.allclose(path[-1, :2], inst.xy[b])
                    and _close(path[0, 2], t)):  # fmt: skip
                rep.violations.append(f"{where}: path does not join its waypoints in time")
            step = np.hypot(*np.diff(path[:, :2], axis=0).T)
            dt = np.diff(path[:, 2])
            if (dt < -1e-9).any() or not np.allclose(
                step / v, np.where(step > 0, dt, 0.0), rtol=1e-6, atol=1e-9
            ):
                rep.violations.append(f"{where}: a move does not take distance / speed")
            seg = np.stack([path[:-1, :2], path[1:, :2]], axis=1)
            if check_paths and static is not None and static.segments_blocked(seg[step > 0]).any():
                rep.violations.append(f"{where}: path collides with an obstacle")
            k = dynamic_hit(inst, path) if check_paths else None
            if k is not None:
                rep.violations.append(
                    f"{where}: collides with dynamic obstacle {k} at t = {path[0, 2]:.6g}.. s"
                )
            dist += float(step.sum())
            hover += float(dt[step == 0].sum())
            t = float(path[-1, 2])
        rep.arrivals.append(t)
        rep.route_lengths.append(dist)
        rep.hovers.append(hover)
        rep.energies.append(fleet.airframe.energy(dist, hover, v))
        if problem.time_cap is not None and t > problem.time_cap:
            rep.violations.append(
                f"UAV {u}: flight time {t:.6g} s exceeds max_flight_time {fleet.max_flight_time:g} s"
            )
        if problem.energy_cap is not None and rep.energies[-1] > problem.energy_cap:
            rep.violations.append(f"UAV {u}: energy {rep.energies[-1] / 3600:.6g} Wh exceeds the battery "
                                  f"({fleet.battery:g} Wh)")  # fmt: skip
    rep.f1, rep.f2 = float(sum(rep.arrivals)), float(max(rep.arrivals))
    rep.t_max = rep.f2


def dynamic_hit(inst, path: np.ndarray) -> int | None:
    """The index of a dynamic obstacle some piece of the timed path meets, or None. Each piece is tested
    against the obstacle swept over the piece's time (shrunk by 1e-7 s at both ends: contact at the
    instant a window opens or closes is allowed, README) inside each of its windows. Only the pieces
    whose box comes within the clearance of everything the obstacle ever covers (its shape's box widened
    by its track's offsets), and only the windows and track times that overlap a piece's time (binary
    searches on the sorted times), are tested: the work follows the path, not the obstacles' windows."""
    c = inst.clearance
    lo_xy = np.minimum(path[:-1, :2], path[1:, :2]) - c
    hi_xy = np.maximum(path[:-1, :2], path[1:, :2]) + c
    for k, d in enumerate(inst.dynamic):
        offsets = np.array([(dx, dy) for _, dx, dy in d.track] or [(0.0, 0.0)])
        gx0, gy0, gx1, gy1 = d.geometry.bounds
        box_lo = np.array([gx0, gy0]) + offsets.min(axis=0) - 1e-6
        box_hi = np.array([gx1, gy1]) + offsets.max(axis=0) + 1e-6
        near = np.flatnonzero(((lo_xy <= box_hi) & (hi_xy >= box_lo)).all(axis=1))
        if not len(near):
            continue
        wins = np.array(d.active or [(-np.inf, np.inf)], dtype=float).reshape(-1, 2)
        wins = wins[np.argsort(wins[:, 0], kind="stable")]
        ends = np.maximum.accumulate(wins[:, 1])  # sorted even if windows were to overlap
        marks = np.sort([tt for tt, _, _ in d.track])
        for i in near:
            (x0, y0, t0), (x1, y1, t1) = path[i], path[i + 1]
            first = int(np.searchsorted(ends, t0, side="right"))  # windows still open after t0
            last = int(np.searchsorted(wins[:, 0], t1, side="left"))  # windows opened before t1
            if first >= last:
                continue
            piece = (
                shapely.LineString([(x0, y0), (x1, y1)]) if (x0, y0) != (x1, y1) else shapely.Point(x0, y0)
            )
            for on, off in wins[first:last]:
                lo, hi = max(t0, on) + 1e-7, min(t1, off) - 1e-7
                if hi <= lo:
                    continue
                a, b = np.searchsorted(marks, lo, side="right"), np.searchsorted(marks, hi, side="left")
                times = [lo, *marks[a:b].tolist(), hi]
                region = shapely.union_all(
                    [sweep(d.geometry, d.offset(a), d.offset(b)) for a, b in zip(times, times[1:])]
                )
                gap = shapely.distance(piece, region)
                if (gap < c - 1e-6) if c > 0 else gap == 0.0:
                    return k
    return None


def _check_paths(problem: Problem, legs, rep: Report) -> None:
    """Each leg's path joins its waypoints and keeps clear of the obstacles; its cost is its path's length
    (metric `exact`), or the metric's formula on its two waypoints (`solvers.costs.metrics`: TSPLIB's
    rounded and spherical metrics, whose legs are straight lines that cost what the formula says)."""
    inst, costs = problem.instance, problem.costs
    obstacles = Obstacles(inst.obstacles, inst.clearance) if inst.obstacles else None
    if inst.metric != "exact" and legs:
        a, b = np.array(legs).T
        expected = METRICS[inst.metric](inst.xy[a], inst.xy[b])
        for i, j, want in zip(a, b, expected):
            if not _close(want, problem.matrix[i, j]):
                rep.violations.append(
                    f"leg {inst.ids[i]}->{inst.ids[j]}: cost {problem.matrix[i, j]:.9g} differs from "
                    f"{want:.9g}, its {inst.metric} distance"
                )
    for a, b in legs:
        p = costs.path(a, b)
        if len(p) == 1:  # two waypoints at one place: a path of one point
            p = np.vstack([p, p])
        if len(p) < 2 or not (np.allclose(p[0], inst.xy[a]) and np.allclose(p[-1], inst.xy[b])):
            rep.violations.append(f"leg {inst.ids[a]}->{inst.ids[b]}: path does not join its waypoints")
            continue
        seg = polyline_segments(p)
        if inst.metric == "exact":
            length = float(np.hypot(*(seg[:, 1] - seg[:, 0]).T).sum())
            if not _close(length, problem.matrix[a, b]):
                rep.violations.append(
                    f"leg {inst.ids[a]}->{inst.ids[b]}: path length {length:.9g} "
                    f"differs from its cost {problem.matrix[a, b]:.9g}"
                )
        if obstacles is not None and obstacles.segments_blocked(seg, grazing=costs.grazing).any():
            rep.violations.append(f"leg {inst.ids[a]}->{inst.ids[b]}: path collides with an obstacle")
