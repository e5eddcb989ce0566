"""The mission as data: waypoints, depots, obstacles, map and fleet (read from a file by `benchmark`)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np
import shapely
import shapely.affinity

from .energy import Airframe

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
    max_flight_time: float | None = None  # s, per UAV
    battery: float | None = None  # Wh per UAV, spent by `airframe`'s power model (`solvers.energy`)
    airframe: Airframe = Airframe()


@dataclass(frozen=True)
class Schedule:
    """A dynamic obstacle: `geometry` (as at offset 0) is present during its `active` windows (seconds
    from mission start; none = always) and lies translated by the offset of its piecewise-linear `track`
    [(t, dx, dy), ...] (constant before the first and after the last point; none = it stays)."""

    geometry: shapely.Geometry
    active: tuple[tuple[float, float], ...] = ()
    track: tuple[tuple[float, float, float], ...] = ()

    def offset(self, t: float) -> tuple[float, float]:
        if not self.track:
            return 0.0, 0.0
        tt = [p[0] for p in self.track]
        return float(np.interp(t, tt, [p[1] for p in self.track])), float(
            np.interp(t, tt, [p[2] for p in self.track])
        )

    def present(self, t: float) -> bool:
        return not self.active or any(a <= t <= b for a, b in self.active)

    def at(self, t: float) -> shapely.Geometry:
        """The obstacle's shape at time t (whether present or not)."""
        dx, dy = self.offset(t)
        return shapely.affinity.translate(self.geometry, dx, dy)

    def events(self) -> list[float]:
        """The times at which the obstacle appears, vanishes or turns on its track."""
        return sorted({t for w in self.active for t in w} | {p[0] for p in self.track})

    def to_dict(self) -> dict:
        return {"wkt": shapely.to_wkt(self.geometry, rounding_precision=12), "active": self.active,
                "track": self.track}  # fmt: skip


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
    obstacles: tuple[shapely.Geometry, ...] = ()  # static: present at all times
    dynamic: tuple[Schedule, ...] = ()  # obstacles with time windows or tracks (grid model only)
    description: str = ""
    source: str = ""
    references: tuple[Reference, ...] = ()
    path: str = "<memory>"  # where it was read from, for error messages
    origin: tuple[float, float, float] | None = None  # (lat, lon, alt) of the local plane's (0, 0): a
    # geographic mission's start depot (`benchmark.geo.projection`); None for a metric-only mission
    defaults: tuple[str, ...] = ()  # what the reader assumed where the file is silent ("fleet.altitude =
    # 30 m"), for `check` and the exports to show
    names: tuple[str, ...] = ()  # per waypoint, in file order ("" for none); () when no waypoint has one
    altitudes: tuple[float | None, ...] = ()  # per waypoint, metres above home flown there by the flight
    # plans (None: fleet.altitude); () when none has its own. Legs and costs stay 2-D: no cost, route or
    # content hash depends on them

    def name_of(self, k: int) -> str:
        """Waypoint k's name (index into ids), "" for none."""
        return self.names[k] if self.names else ""

    def altitude_of(self, k: int) -> float:
        """The altitude above home that the flight plans fly at waypoint k (index into ids)."""
        alt = self.altitudes[k] if self.altitudes else None
        return self.fleet.altitude if alt is None else alt

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def is_dynamic(self) -> bool:
        return bool(self.dynamic)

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
        if self.dynamic:  # absent from static instances' payloads: their hashes (and caches) stay
            payload["dynamic"] = [d.to_dict() for d in self.dynamic]
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()
