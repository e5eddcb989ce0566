"""The optimisation problem of the seed paper: an instance with its cost model, and the objectives.

Routes are lists of waypoint *indices* (0-based, file order); every route runs from the start depot to
the end depot, and an idle UAV's route is [start, end]. `Problem.ids` maps indices back to file ids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .costs import CostModel, load_costs
from .instance import Instance

Route = list[int]


@dataclass
class Problem:
    instance: Instance
    costs: CostModel
    balance: bool = False  # eq. 9: f1 >= lambda * f2 with lambda = N_v / 2

    @classmethod
    def from_instance(
        cls, instance: Instance, model: str | None = None, balance: bool = False, **params
    ) -> Problem:
        return cls(instance, load_costs(instance, model, **params), balance)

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
    def max_route_length(self) -> float | None:
        """The flight-time limit as a distance, or None."""
        t = self.instance.fleet.max_flight_time
        return None if t is None else t * self.speed

    @property
    def round_trip(self) -> float:
        """max_k c(start, k) + c(k, end) (c(start, end) with no task): some route flies through each task
        k, so no solution has f2 below it."""
        c, s, e = self.matrix, self.start, self.end
        return float(max((c[s, k] + c[k, e] for k in self.tasks), default=c[s, e]))

    def route_length(self, route: Route) -> float:
        return float(self.matrix[route[:-1], route[1:]].sum()) if len(route) > 1 else 0.0

    def objectives(self, routes: list[Route]) -> tuple[float, float]:
        """(f1, f2): total distance (eq. 2) and longest route (eq. 3)."""
        lengths = [self.route_length(r) for r in routes]
        return float(sum(lengths)), float(max(lengths))

    def to_ids(self, routes: list[Route]) -> list[list[int]]:
        return [[self.ids[k] for k in r] for r in routes]

    def from_ids(self, routes: list[list[int]]) -> list[Route]:
        """Routes of waypoint ids as index routes; KeyError names an id the instance does not have."""
        index = {w: k for k, w in enumerate(self.ids)}
        return [[index[w] for w in r] for r in routes]
