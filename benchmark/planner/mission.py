"""The planner's mission: a plain dict in the TOML instance schema, to and from `Instance` and TOML text.

Every edit the page sends is this dict; it is checked by the same schema and builder as the files
(`benchmark.library.readers`), so the page and `uavbench check` agree on what is valid.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely
import tomli_w

from solvers.energy import Airframe
from solvers.errors import InputError
from solvers.instance import Instance
from solvers.problem import Problem

from ..library.schema import instance_from_dict

SOURCE = "mission"  # how errors name the edited mission


def empty() -> dict:
    return {
        "name": "new-mission",
        "map": {
            "model": "visibility",
            "bounds": [0.0, 0.0, 100.0, 100.0],
            "resolution": 1.0,
            "clearance": 0.0,
        },
        "depots": {"start": 1, "end": 1},
        "waypoints": [],
        "obstacles": [],
        "fleet": {"sizes": [2], "speed": 20.0},
    }


def to_instance(mission: dict) -> Instance:
    """The mission as a validated instance, or the `InputError` that `uavbench check` would give."""
    return instance_from_dict(mission, SOURCE)


def check(mission: dict) -> Problem:
    """Schema, then the cost model (every waypoint reachable): what `uavbench check` runs."""
    return Problem.from_instance(to_instance(mission))


def from_instance(inst: Instance) -> dict:
    """An instance read from any file as a mission dict (geographic ones in their local metres)."""
    obstacles = [o for g in inst.obstacles for o in _obstacle(g)]
    for d in inst.dynamic:  # drawn where the file puts them; windows and tracks kept as they are
        timed = {"active": [list(w) for w in d.active]} if d.active else {}
        if d.track:
            timed["track"] = [list(p) for p in d.track]
        obstacles += [o | timed for o in _obstacle(d.geometry)]
    bounds = inst.bounds or (*inst.xy.min(axis=0), *inst.xy.max(axis=0))
    fleet = {"sizes": list(inst.fleet.sizes), "speed": inst.fleet.speed, "altitude": inst.fleet.altitude}
    if inst.fleet.max_flight_time is not None:
        fleet["max_flight_time"] = inst.fleet.max_flight_time
    if inst.fleet.battery is not None:
        fleet["battery_wh"] = inst.fleet.battery
    if inst.fleet.airframe != Airframe():
        fleet["airframe"] = inst.fleet.airframe.as_dict()
    return {
        "name": inst.name,
        "description": inst.description,
        "source": inst.source,
        "map": {
            "model": inst.model,
            "bounds": [float(b) for b in bounds],
            "resolution": inst.resolution,
            "clearance": inst.clearance,
            "metric": inst.metric,
        },  # fmt: skip
        "depots": {"start": inst.ids[inst.start], "end": inst.ids[inst.end]},
        "waypoints": [_waypoint(inst, k) for k in range(inst.n)],
        "obstacles": obstacles,
        "fleet": fleet,
    }


def _waypoint(inst: Instance, k: int) -> dict:
    """Waypoint k as the file's waypoint table: id, x, y, and its name and altitude where it has them."""
    w = {"id": int(inst.ids[k]), "x": float(inst.xy[k, 0]), "y": float(inst.xy[k, 1])}
    if inst.name_of(k):
        w["name"] = inst.name_of(k)
    if inst.altitudes and inst.altitudes[k] is not None:
        w["alt"] = float(inst.altitudes[k])
    return w


def _obstacle(g) -> list[dict]:
    """A shapely obstacle as the file's obstacle tables (a polyline wall: one segment each)."""
    if isinstance(g, shapely.Polygon):
        return [{"points": np.asarray(g.exterior.coords)[:-1].tolist()}]
    if isinstance(g, shapely.Point):
        return [{"from": [g.x, g.y], "to": [g.x, g.y]}]
    pts = np.asarray(g.coords).tolist()
    return [{"from": a, "to": b} for a, b in zip(pts[:-1], pts[1:])]


def to_toml(mission: dict) -> str:
    """TOML text that `uavbench check` accepts and reads back as the same instance."""
    to_instance(mission)  # only valid missions are written
    required = ("name", "map", "depots", "waypoints", "fleet")  # empty optional fields are left out
    out = {k: v for k, v in mission.items() if k in required or v not in (None, [], "")}
    # a waypoint's name and altitude are left out when it has none (TOML has no null)
    out["waypoints"] = [{k: v for k, v in w.items() if v is not None and (k, v) != ("name", "")}
                        for w in mission["waypoints"]]  # fmt: skip
    return tomli_w.dumps(out)


def save(mission: dict, path: str | Path) -> Path:
    path = Path(path)
    if path.suffix != ".toml":
        raise InputError(path, "path", "the mission is saved as TOML: the name must end in .toml")
    if not path.resolve().parent.is_dir():
        raise InputError(path, "path", f"no such folder {str(path.parent)!r}")
    path.write_text(to_toml(mission))
    return path
