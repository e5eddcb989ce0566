"""The optimisation problem of the seed paper: an instance with its cost model, and the objectives.

Routes are lists of waypoint *indices* (0-based, file order); every route runs from the start depot to
the end depot, and an idle UAV's route is [start, end]. `Problem.ids` maps indices back to file ids.

Flight limits, one reading for every solver, the validator and the bound's producer: a route keeps a
limit L (max_flight_time x speed as a distance, the battery's range, or on a dynamic mission the flight
time and the energy themselves) iff its value is <= L (1 + LIMIT_TOL), LIMIT_TOL = 1e-6 relative
(`Problem.route_cap`, `time_cap`, `energy_cap`). Why a tolerance and not the exact limit: distances are
floats computed by different means (A* paths, sums in different orders, a MIP's feasibility tolerance,
OR-Tools' and PyVRP's integer scalings), so an exact limit would make a route's validity depend on
rounding; 1e-6 (1 mm per km) is far above that rounding and far below any physical meaning. Every solver
searches, and every exact one proves its optimum or infeasibility over, the same set the validator
accepts, and the certificate checker (`solvers.bounds.checker`) prices every route within the same cap,
which it re-states in exact rationals. The cap is computed once, exactly (`LIMIT_TOL_EXACT`), and
rounded to the nearest float.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np

from .costs import CostModel, load_costs
from .instance import Instance

Route = list[int]

LIMIT_TOL_EXACT = Fraction(1, 10**6)  # a route keeps a limit L iff its value <= L (1 + LIMIT_TOL)
LIMIT_TOL = float(LIMIT_TOL_EXACT)


def exact_cap(limit: float) -> Fraction:
    """L (1 + LIMIT_TOL) exactly: the largest value that keeps the limit `limit`."""
    return Fraction(limit) * (1 + LIMIT_TOL_EXACT)


def cap(limit: float | None) -> float | None:
    """L (1 + LIMIT_TOL) as the nearest float (None: no limit); a value keeps the limit iff <= it."""
    return None if limit is None else float(exact_cap(limit))


@dataclass
class Flight:
    """One UAV's route flown: arrival at the end depot (s), distance (m), hover (s), energy (J), and the
    (depart, arrive) times of every leg."""

    arrival: float
    distance: float
    hover: float
    energy: float
    legs: list[tuple[float, float]] = field(default_factory=list)


@dataclass
class Problem:
    instance: Instance
    costs: CostModel
    balance: bool = False  # eq. 9: f1 >= lambda * f2 with lambda = N_v / 2

    @classmethod
    def from_instance(
        cls, instance: Instance, model: str | None = None, balance: bool = False, **params
    ) -> Problem:
        problem = cls(instance, load_costs(instance, model, **params), balance)
        if problem.dynamic:  # the legs in time belong to the cost model: built (or loaded) with it
            _ = problem.timed
        return problem

    @property
    def matrix(self) -> np.ndarray:
        return self.costs.matrix

    @property
    def n(self) -> int:
        return self.instance.n

    @property
    def start(self) -> int:
        return self.instance.start

    @property
    def end(self) -> int:
        return self.instance.end

    @property
    def ids(self) -> tuple[int, ...]:
        return self.instance.ids

    @property
    def tasks(self) -> list[int]:
        """Waypoints other than the depots: each is visited by exactly one UAV (eqs. 4, 5, 8)."""
        return [k for k in range(self.n) if k not in (self.start, self.end)]

    @property
    def speed(self) -> float:
        return self.instance.fleet.speed

    @property
    def dynamic(self) -> bool:
        """Obstacles move or blink: legs are functions of time and f1, f2 are in seconds (README)."""
        return self.instance.is_dynamic

    @cached_property
    def timed(self):
        """The time-dependent legs A_ij(t) (`solvers.costs.sipp.TimedLegs`); None on a static mission."""
        if not self.dynamic:
            return None
        from .costs.sipp import TimedLegs

        return TimedLegs(self.instance, self.costs)

    @property
    def max_route_length(self) -> float | None:
        """The flight-time and battery limits as one distance, or None. Exact on a static mission (no
        hovering: a battery of E Wh flies E 3600 V / P(V) metres); a necessary condition on the free-world
        distances of a dynamic one (flying takes at least distance / V and P(V) distance / V joules)."""
        f = self.instance.fleet
        limits = [f.max_flight_time * self.speed] if f.max_flight_time is not None else []
        if f.battery is not None:
            limits.append(f.airframe.range(f.battery, self.speed))
        return min(limits) if limits else None

    @property
    def limit_names(self) -> str:
        """The limits that make `max_route_length`, for messages: "max_flight_time 5 s or the battery
        (20 Wh)"."""
        f = self.instance.fleet
        names = [f"max_flight_time {f.max_flight_time:g} s"] if f.max_flight_time is not None else []
        return " or ".join(names + ([f"the battery ({f.battery:g} Wh)"] if f.battery is not None else []))

    @property
    def route_cap(self) -> float | None:
        """The longest route (m) that keeps the flight-time and battery limits: max_route_length (1 +
        LIMIT_TOL), the module docstring's rule; None without a limit."""
        return cap(self.max_route_length)

    @property
    def route_cap_exact(self) -> Fraction | None:
        """`route_cap` as an exact fraction (the bound's producer prices every route within it)."""
        limit = self.max_route_length
        return None if limit is None else exact_cap(limit)

    @property
    def time_cap(self) -> float | None:
        """The latest arrival (s) that keeps max_flight_time: max_flight_time (1 + LIMIT_TOL), or None."""
        return cap(self.instance.fleet.max_flight_time)

    @property
    def energy_cap(self) -> float | None:
        """The most energy (J) that keeps the battery: battery 3600 (1 + LIMIT_TOL), or None."""
        battery = self.instance.fleet.battery
        return None if battery is None else cap(battery * 3600)

    def fly(self, route: Route) -> Flight:
        """The route flown from t = 0, leaving each waypoint on arrival (optimal under FIFO legs)."""
        v, power = self.speed, self.instance.fleet.airframe.power
        if not self.dynamic:
            dist = self.route_length(route)
            t, legs = 0.0, []
            for a, b in zip(route, route[1:]):
                legs.append((t, t + self.matrix[a, b] / v))
                t = legs[-1][1]
            return Flight(dist / v, dist, 0.0, power(v) * dist / v, legs)
        t, dist, hover, legs = 0.0, 0.0, 0.0, []
        for a, b in zip(route, route[1:]):
            arrival, d, h = self.timed.leg(a, b, t)
            legs.append((t, arrival))
            t, dist, hover = arrival, dist + d, hover + h
        return Flight(t, dist, hover, power(v) * dist / v + power(0.0) * hover, legs)

    def timed_path(self, route: Route) -> np.ndarray:
        """A dynamic mission's route flown from t = 0 as (m, 3) rows (x, y, t), leaving each waypoint on
        arrival (`TimedLegs.path` leg after leg: every grid move a row, a hover a repeated point)."""
        t, rows = 0.0, [np.array([[*self.instance.xy[route[0]], 0.0]])]
        for a, b in zip(route, route[1:]):
            leg = self.timed.path(a, b, t)
            rows.append(leg[1:])
            t = float(leg[-1, 2])
        return np.vstack(rows)

    def route_value(self, route: Route) -> float:
        """A route's share of the objectives: its length (static) or its arrival time (dynamic)."""
        return self.fly(route).arrival if self.dynamic else self.route_length(route)

    def violation(self, route: Route, flight: Flight | None = None) -> str | None:
        """Why the route breaks the flight-time limit or the battery, or None (the module docstring's rule:
        on a static mission its length against `route_cap`, on a dynamic one its flight time and energy
        against `time_cap` and `energy_cap`)."""
        f = self.instance.fleet
        if not self.dynamic:
            length, limit = self.route_length(route), self.route_cap
            if limit is not None and length > limit:
                return (f"flight time {length / self.speed:.6g} s ({length:.6g} m) exceeds "
                        f"{self.limit_names}: at most {self.max_route_length:.6g} m")  # fmt: skip
            return None
        flight = flight or self.fly(route)
        if self.time_cap is not None and flight.arrival > self.time_cap:
            return f"flight time {flight.arrival:.6g} s exceeds max_flight_time {f.max_flight_time:g} s"
        if self.energy_cap is not None and flight.energy > self.energy_cap:
            return f"energy {flight.energy / 3600:.6g} Wh exceeds the battery ({f.battery:g} Wh)"
        return None

    @property
    def round_trip(self) -> float:
        """max_k c(start, k) + c(k, end) (c(start, end) with no task): some route flies through each task
        k, so no solution has f2 below it."""
        c, s, e = self.matrix, self.start, self.end
        return float(max((c[s, k] + c[k, e] for k in self.tasks), default=c[s, e]))

    def route_length(self, route: Route) -> float:
        return float(self.matrix[route[:-1], route[1:]].sum()) if len(route) > 1 else 0.0

    def objectives(self, routes: list[Route]) -> tuple[float, float]:
        """(f1, f2): total distance (eq. 2) and longest route (eq. 3); on a dynamic mission the sum of the
        arrival times and the makespan."""
        lengths = [self.route_value(r) for r in routes]
        return float(sum(lengths)), float(max(lengths))

    def to_ids(self, routes: list[Route]) -> list[list[int]]:
        return [[self.ids[k] for k in r] for r in routes]

    def from_ids(self, routes: list[list[int]]) -> list[Route]:
        """Routes of waypoint ids as index routes; KeyError names an id the instance does not have."""
        index = {w: k for k, w in enumerate(self.ids)}
        return [[index[w] for w in r] for r in routes]
