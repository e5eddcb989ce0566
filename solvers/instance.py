"""The mission as data: waypoints, depots, obstacles, map and fleet (read from a file by `benchmark`)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np
import shapely

MODELS = ("grid", "visibility", "euclidean")
MAX_UAVS = 1000  # a larger fleet is a typo
METRICS = ("exact", "nint", "att", "geo")  # euclidean model: real, TSPLIB EUC_2D, ATT, GEO


@dataclass(frozen=True)
class Reference:
    """A best known value for one objective and fleet size."""

    objective: str  # "sum" (f1) or "max" (f2)
    n_uavs: int
    value: float
    proven: bool
    source: str
    printed: str = ""  # the value with exactly the digits its source printed (for display)
    lower_bound: float | None = None  # certified: every solution is above it (instances/bounds/)


@dataclass(frozen=True)
class Fleet:
    sizes: tuple[int, ...]
    speed: float = 20.0  # m/s
    altitude: float = 0.0  # m
    max_flight_time: float | None = None  # s, energy limit per UAV


@dataclass(frozen=True)
class Instance:
    """A validated mission. Waypoints are kept in file order; `ids` are the file's waypoint ids."""

    name: str
    ids: tuple[int, ...]
    xy: np.ndarray  # (n, 2) metres
    start: int  # index into ids
    end: int  # index into ids; start == end means closed tours
    fleet: Fleet
    model: str = "euclidean"
    bounds: tuple[float, float, float, float] | None = None  # xmin, ymin, xmax, ymax
    resolution: float = 1.0
    clearance: float = 0.0
    metric: str = "exact"
    obstacles: tuple[shapely.Geometry, ...] = ()
    description: str = ""
    source: str = ""
    references: tuple[Reference, ...] = ()
    path: str = "<memory>"  # where it was read from, for error messages
    origin: tuple[float, float, float] | None = None  # (lat, lon, alt) of the local plane's (0, 0): a
    # geographic mission's start depot (`benchmark.geo.projection`); None for a metric-only mission

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def closed(self) -> bool:
        return self.start == self.end

    def index_of(self, waypoint_id: int) -> int:
        return self.ids.index(waypoint_id)

    def content_hash(self) -> str:
        """Hash of everything that determines costs and solutions (not name, description or path)."""
        payload = {
            "ids": list(self.ids),
            "xy": np.asarray(self.xy, dtype=float).round(12).tolist(),
            "start": self.start,
            "end": self.end,
            "bounds": self.bounds,
            "resolution": self.resolution,
            "clearance": self.clearance,
            "metric": self.metric,
            "obstacles": [shapely.to_wkt(g, rounding_precision=12) for g in self.obstacles],
        }
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()
