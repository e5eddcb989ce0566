"""Geographic missions: GeoJSON (RFC 7946) and KML 2.2 files in WGS84 longitude/latitude.

Both carry the same things (README, "Geographic missions"):
- Point features / Placemarks: waypoints, with properties `id` (an integer, unique), an optional `role`:
  `start`, `end` or `depot` (both); one start is required, no end means closed tours; an optional `name`
  (a KML Placemark's name when it is not the id) and `alt` (metres above home flown there by the flight
  plans; fleet.altitude without it).
- Polygon features: no-fly zones (one outer ring, closed); LineString features: walls. Either may carry
  the properties `active` (time windows, seconds from mission start: a temporary restriction) and `track`
  ([t, dx, dy] offsets in metres east and north), as a TOML obstacle does (grid model only).
- The mission block: `name`, `description`, `source`, `fleet` {sizes, speed, altitude, max_flight_time},
  `map` {model (visibility by default), resolution, clearance}. In GeoJSON the FeatureCollection's
  `properties` or the properties of one Feature without geometry; in KML the Document's ExtendedData,
  with dotted names (`fleet.sizes` = `[2, 3]`, values read as JSON where they parse).

A QGroundControl `.plan` (`read_plan`) becomes the same features: its planned home position is the start
depot (and the end, unless the mission lands elsewhere), every mission item with a position a waypoint
with its altitude above home, the exclusion fences no-fly zones, the cruise speed the fleet's speed.

Everything is projected to the local plane of `benchmark.geo.projection` centred on the start depot,
then checked and built exactly like a TOML instance (`benchmark.library.readers`); the instance keeps
its origin, so plans map back to the same coordinates.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Literal

import numpy as np
import shapely
from pydantic import ValidationError

from solvers.errors import InputError
from solvers.instance import Instance

from ..library.schema import Strict, instance_from_dict, schema_error
from .projection import Projection

ROLES = ("start", "end", "depot")
WGS84 = {
    "urn:ogc:def:crs:OGC:1.3:CRS84",
    "urn:ogc:def:crs:OGC::CRS84",
    "EPSG:4326",
    "urn:ogc:def:crs:EPSG::4326",
}
GRID_NODES = 400  # a grid model without a resolution gets about this many nodes along the longer side
MAX_REACH = 1000e3  # metres from home: farther points are a typo (and the local plane is no longer true)
# a mission block without a fleet (as GIS tools write it), or a fleet without an altitude: what is flown,
# said by `check` and the exports; sizes are what --uavs overrides
FLEET_DEFAULTS = {"sizes": [1, 2, 3], "speed": 10.0, "altitude": 30.0}


class _GeoMap(Strict):
    model: Literal["grid", "visibility", "euclidean"] = "visibility"
    resolution: float | None = None
    clearance: float = 0.0


class _Mission(Strict):
    name: str | None = None
    description: str = ""
    source: str = ""
    fleet: dict | None = None  # checked as a TOML fleet once the defaults are filled in
    map: _GeoMap = _GeoMap()


@dataclasses.dataclass
class _Feature:
    where: str  # how an error names it: features[3], Placemark 'pylon 7'
    geometry: dict  # GeoJSON-style {"type", "coordinates"}
    properties: dict


def read_geojson(path: Path) -> Instance:
    src = str(path)
    raw = _json(path)
    if not isinstance(raw, dict) or raw.get("type") != "FeatureCollection":
        raise InputError(src, "type", "a geographic mission is a GeoJSON FeatureCollection")
    features, block, crs = [], dict(raw.get("properties") or {}), {_crs(src, "crs", raw)}
    items = raw.get("features")
    if not isinstance(items, list):
        raise InputError(src, "features", "missing or not a list")
    for i, f in enumerate(items):
        where = f"features[{i}]"
        if not isinstance(f, dict) or f.get("type") != "Feature":
            raise InputError(src, f"{where}.type", "expected a Feature")
        crs.add(_crs(src, f"{where}.crs", f))
        props = f.get("properties") or {}
        if not isinstance(props, dict):
            raise InputError(src, f"{where}.properties", "must be an object")
        if f.get("geometry") is None:  # the mission block as a feature, for tools that drop foreign members
            block.update(props)
            continue
        features.append(_Feature(where, f["geometry"], props))
    if len(crs - {None}) > 1:
        raise InputError(src, "crs", f"mixed coordinate reference systems: {sorted(crs - {None})}")
    return _mission(src, path.stem, features, block)


def read_kml(path: Path) -> Instance:
    from fastkml import kml

    src = str(path)
    try:
        doc = kml.KML.from_string(path.read_bytes())
    except Exception as e:  # lxml and fastkml raise many kinds on malformed XML
        raise InputError(src, "", f"not a readable KML file: {str(e).splitlines()[0]}") from None
    block, features = {}, []
    linked = next((f for f in _all_features(doc) if type(f).__name__ == "NetworkLink"), None)
    if linked is not None:
        where = f"NetworkLink {linked.name!r}" if linked.name else "NetworkLink"
        raise InputError(src, where, "linked KML is not followed: save the linked file and read it instead")
    for container in doc.features:
        block.update(_extended(getattr(container, "extended_data", None)))
    for k, placemark in enumerate(_placemarks(doc)):
        label = placemark.name or str(k)
        props = _extended(placemark.extended_data)
        if "id" not in props and placemark.name and re.fullmatch(r"-?[0-9]+", placemark.name.strip()):
            props["id"] = int(placemark.name)  # ASCII digits: what int() reads (not "²", not "--3")
        elif placemark.name and "name" not in props:
            props["name"] = placemark.name.strip()  # "pylon 7": the waypoint's name
        if placemark.geometry is None:
            raise InputError(src, f"Placemark {label!r}", "has no geometry")
        geometry = placemark.geometry.__geo_interface__
        features.append(_Feature(f"Placemark {label!r}", _plain(geometry), props))
    return _mission(src, path.stem, features, _nested(block))


PLAN_POSITIONS = {
    16,
    17,
    18,
    19,
    21,
    22,
    31,
}  # MAV_CMD items with a position: waypoint, loiters, land, takeoff
PLAN_FRAMES = {0: "AMSL", 3: "relative", 6: "AMSL", 5: "relative"}  # MAV_FRAME: global (int), relative (int)
AT_HOME = 0.5  # metres: a takeoff or land this close to home is the depot itself, not a waypoint


def read_plan(path: Path) -> Instance:
    """A QGroundControl plan (the JSON `.plan` of its Plan View) as a geographic mission."""
    src = str(path)
    raw = _json(path)
    if not isinstance(raw, dict) or raw.get("fileType") != "Plan" or not isinstance(raw.get("mission"), dict):
        raise InputError(src, "fileType", 'a QGroundControl plan is a JSON object with "fileType": "Plan"')
    mission = raw["mission"]
    home = mission.get("plannedHomePosition")
    if not (isinstance(home, list) and len(home) == 3 and all(_finite(v) for v in home)):
        raise InputError(src, "mission.plannedHomePosition", "expected [latitude, longitude, altitude AMSL]")
    lat0, lon0, alt0 = (float(v) for v in home)
    items = mission.get("items")
    if not isinstance(items, list):
        raise InputError(src, "mission.items", "missing or not a list")
    proj, points, land = Projection(lat0, lon0, alt0), [], None
    for k, it in enumerate(items):
        where = f"mission.items[{k}]"
        if not isinstance(it, dict):
            raise InputError(src, where, "expected an object")
        if it.get("type") == "ComplexItem":
            kind = it.get("complexItemType", "complex item")
            raise InputError(src, where, f"a {kind} is not read: plan its waypoints as simple items")
        params, command, frame = it.get("params"), it.get("command"), it.get("frame")
        if command not in PLAN_POSITIONS:
            continue  # speed changes, camera triggers, return to launch: no place to visit
        if not (isinstance(params, list) and len(params) == 7 and all(_finite(v) for v in params[4:])):
            raise InputError(src, f"{where}.params", "expected 7 params with latitude, longitude, altitude")
        if frame not in PLAN_FRAMES:
            raise InputError(src, f"{where}.frame", f"frame {frame!r} is not read (relative to home or AMSL)")
        lat, lon, alt = (float(v) for v in params[4:])
        alt = alt - alt0 if PLAN_FRAMES[frame] == "AMSL" else alt
        at_home = float(np.hypot(*proj.to_local([[lon, lat]])[0])) <= AT_HOME
        if command == 21:  # land: the end depot (home itself when it lands there)
            land = None if at_home else (lon, lat)
            continue
        if at_home:  # a takeoff (or a waypoint) over home: the depot
            continue
        points.append((lon, lat, alt, f"item {it.get('doJumpId', k + 1)}"))
    feats = [_Feature("mission.plannedHomePosition", {"type": "Point", "coordinates": [lon0, lat0, alt0]},
                      {"id": 1, "role": "start" if land else "depot"})]  # fmt: skip
    for n, (lon, lat, alt, name) in enumerate(points, 2):
        feats.append(_Feature(f"mission.{name}", {"type": "Point", "coordinates": [lon, lat]},
                              {"id": n, "alt": alt, "name": name}))  # fmt: skip
    if land:
        feats.append(_Feature("mission.land", {"type": "Point", "coordinates": list(land)},
                              {"id": len(points) + 2, "role": "end", "name": "land"}))  # fmt: skip
    fence = raw.get("geoFence") or {}
    for k, poly in enumerate(fence.get("polygons") or []):
        where = f"geoFence.polygons[{k}]"
        ring = poly.get("polygon") if isinstance(poly, dict) else None
        if not isinstance(ring, list) or not all(isinstance(p, list) and len(p) == 2 for p in ring):
            raise InputError(src, where, "expected a polygon of [latitude, longitude] pairs")
        if poly.get("inclusion", True):
            continue  # an inclusion fence: the map's bounds are the planning area here
        coords = [[p[1], p[0]] for p in ring]
        feats.append(_Feature(where, {"type": "Polygon", "coordinates": [coords + coords[:1]]}, {}))
    for k, circle in enumerate(fence.get("circles") or []):
        where = f"geoFence.circles[{k}]"
        c = circle.get("circle") if isinstance(circle, dict) else None
        center, radius = (c or {}).get("center"), (c or {}).get("radius")
        if not (isinstance(center, list) and len(center) == 2 and all(_finite(v) for v in [*center, radius])):
            raise InputError(src, where, "expected a circle with a center [latitude, longitude] and a radius")
        if circle.get("inclusion", True):
            continue
        around = Projection(float(center[0]), float(center[1]))  # a 32-gon that covers the circle
        r = float(radius) / math.cos(math.pi / 32)
        ring = around.to_geo([[r * math.cos(a), r * math.sin(a)] for a in np.linspace(0, 2 * math.pi, 33)])
        coords = ring.tolist()
        coords[-1] = coords[0]
        feats.append(_Feature(where, {"type": "Polygon", "coordinates": [coords]}, {}))
    speed = mission.get("cruiseSpeed")
    fleet = {"speed": float(speed) if _finite(speed) and speed > 0 else FLEET_DEFAULTS["speed"]}
    if points:  # the altitude flown between items, and at the depots: the first item's
        fleet["altitude"] = points[0][2]
    block = {"name": path.stem, "source": f"QGroundControl plan {path.name}", "fleet": fleet}
    return _mission(src, path.stem, feats, block)


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _all_features(node):
    for f in getattr(node, "features", None) or ():
        yield f
        yield from _all_features(f)


def _placemarks(node):
    return (f for f in _all_features(node) if type(f).__name__ == "Placemark")


def _extended(data) -> dict:
    out = {}
    for d in getattr(data, "elements", None) or ():
        if getattr(d, "name", None) is None:
            continue
        value = d.value
        try:
            value = json.loads(value)
        except (TypeError, ValueError):
            pass
        out[d.name] = value
    return out


def _nested(flat: dict) -> dict:
    """{"fleet.sizes": [2]} -> {"fleet": {"sizes": [2]}}."""
    out = {}
    for key, value in flat.items():
        *parents, last = key.split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return out


def _plain(geometry: dict) -> dict:
    """A __geo_interface__ with tuples as lists (the same shape as parsed GeoJSON)."""

    def lists(c):
        return [lists(x) for x in c] if isinstance(c, tuple | list) else c

    return {"type": geometry["type"], "coordinates": lists(geometry["coordinates"])}


def _json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(path, "", "not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise InputError(path, "", f"malformed JSON: {e.msg} at line {e.lineno}") from None
    except RecursionError:
        raise InputError(path, "", "malformed JSON: nested too deeply") from None


def _crs(src: str, field: str, obj: dict) -> str | None:
    """The legacy `crs` member (GeoJSON 2008), which must name WGS84 longitude/latitude if present."""
    crs = obj.get("crs")
    if crs is None:
        return None
    name = crs.get("properties", {}).get("name") if isinstance(crs, dict) else None
    if name not in WGS84:
        raise InputError(src, field, f"{name or crs!r}: only WGS84 longitude/latitude (RFC 7946) is read")
    return name


# ---------------------------------------------------------------- building the instance


def _mission(src: str, stem: str, features: list[_Feature], block: dict) -> Instance:
    try:
        mission = _Mission.model_validate(block)
    except ValidationError as e:
        raise schema_error(src, e) from None
    points, obstacles = [], []
    for f in features:
        kind, coords = _geometry(src, f)
        if kind == "Point":
            points.append((f, coords))
        else:
            obstacles.append((f, kind, coords))
    if not points:
        raise InputError(src, "features", "no Point features: a mission needs waypoints")
    ids, roles = [], {}
    for f, _ in points:
        wid = f.properties.get("id")
        if isinstance(wid, bool) or not isinstance(wid, int):
            raise InputError(src, f"{f.where}.id", f"a waypoint needs an integer id, got {wid!r}")
        role = f.properties.get("role")
        if role is not None and role not in ROLES:
            raise InputError(src, f"{f.where}.role", f"unknown role {role!r} (known: {', '.join(ROLES)})")
        for r in ("start", "end"):
            if role in (r, "depot"):
                if r in roles:
                    raise InputError(
                        src, f"{f.where}.role", f"a second {r} depot (the first is id {roles[r]})"
                    )
                roles[r] = wid
        ids.append(wid)
    if "start" not in roles:
        raise InputError(src, "features", "no start depot: give one waypoint the role start (or depot)")
    start = points[ids.index(roles["start"])][1]
    home = start[2] if len(start) > 2 else 0.0
    for f, c in points:  # a third coordinate is the ground's (home's) height; a waypoint's own is `alt`
        if len(c) > 2 and c[2] != home:
            why = "a waypoint's own altitude is its property `alt` (metres above home)"
            differs = f"altitude {c[2]:g} m differs from the start's {home:g} m"
            raise InputError(src, f"{f.where}.geometry.coordinates", f"{differs}: {why}; remove it")
    extras = []  # per waypoint, its name and altitude as the TOML waypoint keys
    for f, _ in points:
        extra = {}
        name, alt = f.properties.get("name"), f.properties.get("alt")
        if name is not None:
            if not isinstance(name, str | int) or isinstance(name, bool):
                raise InputError(src, f"{f.where}.name", f"a waypoint's name is text, got {name!r}")
            extra["name"] = str(name)
        if alt is not None:
            if isinstance(alt, bool) or not isinstance(alt, int | float) or not math.isfinite(alt):
                raise InputError(src, f"{f.where}.alt", f"metres above home (a number), got {alt!r}")
            extra["alt"] = float(alt)
        extras.append(extra)
    proj = Projection(lat=start[1], lon=start[0], alt=home)
    xy = proj.to_local(np.array([c[:2] for _, c in points]))
    geoms = [proj.geometry_to_local(_shape(kind, coords)) for _, kind, coords in obstacles]
    far = [(float(np.hypot(*p)), f.where, c) for (f, c), p in zip(points, xy)]
    far += [(float(np.hypot(*shapely.get_coordinates(g).T).max()), f.where, None)
            for (f, _, _), g in zip(obstacles, geoms)]  # fmt: skip
    reach, where, c = max(far, key=lambda x: x[0])
    if reach > MAX_REACH:
        at = f" ({c[0]:.6f}, {c[1]:.6f})" if c else ""
        why = f"more than {MAX_REACH / 1e3:,.0f} km: no mission flies that (a typo in a coordinate?)"
        raise InputError(src, where, f"lies {reach / 1e3:,.0f} km from the start depot{at}, {why}")
    fleet, defaults = dict(mission.fleet or {}), []
    for key, value in FLEET_DEFAULTS.items():
        if key not in fleet:
            fleet[key] = value
            unit = {"speed": " m/s", "altitude": " m above home"}.get(key, "")
            defaults.append(f"fleet.{key} = {value}{unit}")
    specs, owners = [], []  # the TOML obstacle entries and the feature each comes from
    for (f, _, _), g in zip(obstacles, geoms):
        timed = {k: f.properties[k] for k in ("active", "track") if k in f.properties}
        for entry in _obstacle_specs(g):
            specs.append({**entry, **timed})
            owners.append(f.where)
    spec = {
        "name": mission.name or stem,
        "description": mission.description,
        "source": mission.source,
        "map": _map(mission.map, xy, geoms),
        "depots": {"start": roles["start"], "end": roles.get("end", roles["start"])},
        "waypoints": [{"id": i, "x": float(x), "y": float(y), **e} for i, (x, y), e in zip(ids, xy, extras)],
        "obstacles": specs,
        "fleet": fleet,
    }
    try:
        inst = instance_from_dict(spec, src)
    except InputError as e:  # name the feature and lon/lat, not the projected lists and local metres
        if where := re.match(r"obstacles\[(\d+)\](.*)", e.field):
            raise InputError(src, owners[int(where[1])] + where[2], e.reason) from None
        if where := re.fullmatch(r"waypoints\[id=(-?\d+)\](\.\w+)?", e.field):
            f, c = points[ids.index(int(where[1]))]
            reason = re.sub(r"^\([^)]*\) ", f"(lon {c[0]:.7f}, lat {c[1]:.7f}) ", e.reason)
            raise InputError(src, f"{f.where} (id {where[1]}){where[2] or ''}", reason) from None
        if where := re.fullmatch(r"waypoints\[(\d+)\]\.(\w+)", e.field):  # a schema error: by position
            raise InputError(src, f"{points[int(where[1])][0].where}.{where[2]}", e.reason) from None
        raise
    return dataclasses.replace(inst, origin=proj.origin, defaults=tuple(defaults))


def _geometry(src: str, f: _Feature):
    """(kind, coordinates) of a Point, LineString or single-ring Polygon in valid lon/lat."""
    g = f.geometry
    kind = g.get("type") if isinstance(g, dict) else None
    where = f"{f.where}.geometry"
    if kind not in ("Point", "LineString", "Polygon"):
        raise InputError(src, f"{where}.type", f"{kind!r} is not read (Point, LineString or Polygon)")
    coords = g.get("coordinates")
    if kind == "Point":
        _position(src, f"{where}.coordinates", coords)
        return kind, coords
    if kind == "LineString":
        if not isinstance(coords, list) or len(coords) < 2:
            raise InputError(src, f"{where}.coordinates", "a LineString needs 2 or more positions")
        for k, c in enumerate(coords):
            _position(src, f"{where}.coordinates[{k}]", c)
        return kind, coords
    if not isinstance(coords, list) or not coords:
        raise InputError(src, f"{where}.coordinates", "a Polygon needs one ring of positions")
    if len(coords) > 1:
        raise InputError(
            src, f"{where}.coordinates", "holes are not read: give the no-fly zone one outer ring"
        )
    ring = coords[0]
    if not isinstance(ring, list) or len(ring) < 4:
        raise InputError(
            src, f"{where}.coordinates[0]", "a ring needs 4 or more positions, the last = the first"
        )
    for k, c in enumerate(ring):
        _position(src, f"{where}.coordinates[0][{k}]", c)
    if ring[0][:2] != ring[-1][:2]:
        raise InputError(
            src, f"{where}.coordinates[0]", "the ring is not closed (its last position must repeat the first)"
        )
    poly = _shape(kind, coords)
    if not poly.is_valid or poly.area <= 0:
        reason = shapely.is_valid_reason(poly)
        raise InputError(src, f"{where}.coordinates[0]", f"not a simple polygon: {reason}")
    return kind, coords


def _position(src: str, field: str, c) -> None:
    if (
        not isinstance(c, list)
        or not 2 <= len(c) <= 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in c)
    ):
        raise InputError(src, field, f"a position is [longitude, latitude] or with an altitude, got {c!r}")
    lon, lat = c[0], c[1]
    if not -90 <= lat <= 90:
        hint = " (longitude comes first)" if -90 <= lon <= 90 else ""
        raise InputError(src, field, f"latitude {lat:g} outside ±90°{hint}")
    if not -180 <= lon <= 180:
        raise InputError(src, field, f"longitude {lon:g} outside ±180°")


def _shape(kind: str, coords) -> shapely.Geometry:
    if kind == "Polygon":
        return shapely.Polygon([c[:2] for c in coords[0]])
    return shapely.LineString([c[:2] for c in coords])


def _obstacle_specs(g: shapely.Geometry) -> list[dict]:
    """The projected geometry as TOML obstacle entries: a polygon, or a wall's segments."""
    if isinstance(g, shapely.Polygon):
        return [{"points": [list(p) for p in np.asarray(g.exterior.coords)[:-1]]}]
    pts = np.asarray(g.coords)
    return [{"from": list(a), "to": list(b)} for a, b in zip(pts[:-1], pts[1:])]


def _map(m: _GeoMap, xy: np.ndarray, geoms: list) -> dict:
    """The map block: bounds around everything with a margin, and a grid resolution if none is given."""
    pts = np.vstack([xy, *[np.asarray(shapely.get_coordinates(g)) for g in geoms]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = max(50.0, 0.05 * float((hi - lo).max()), 2 * m.clearance)
    lo, hi = lo - pad, hi + pad
    resolution = m.resolution  # the grid's, also when another model is the mission's (--model grid)
    if resolution is None:
        resolution = float(max(1, math.ceil((hi - lo).max() / GRID_NODES)))
    bounds = [float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])]
    return {"model": m.model, "bounds": bounds, "resolution": resolution, "clearance": m.clearance}
