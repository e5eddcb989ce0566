"""Flight plans out: what a ground station loads, for every UAV of a solution.

Into one folder (README, "Flight plans"):
- `AutoLoad<k>.plan`: a QGroundControl plan for UAV k (k = 1..N_v, its MAVLink system id: QGroundControl
  loads AutoLoad<sysid>.plan by itself when that vehicle connects): takeoff (MAV_CMD 22) at the start
  depot, a waypoint (16) at every point of the flown path, land (21) at the end depot, altitudes relative
  to home (frame 3), the no-fly zones as exclusion fences (`geoFence` version 2);
- `uav<k>.waypoints`: the same mission as `QGC WPL 110` text (ArduPilot, Mission Planner), home first;
- `routes.geojson`, `routes.kml`: every route (named `UAV k`, with the names of its plan files), waypoint
  (with its name and own altitude) and no-fly zone, for any GIS.

Altitudes: every item flies at its waypoint's altitude above home (`alt`, else fleet.altitude), and a
via-point between two waypoints at the straight climb or descent from one to the other along the path;
legs, costs and the validator stay 2-D (a climb adds no distance). Waypoint names have no place in a
`.plan` or `.waypoints` item; the GeoJSON and KML keep them.

The flown path, not the visit order: each leg is the cost model's obstacle-avoiding path (visibility:
its graph vertices; grid: the A* path reduced to the nodes where it turns; Euclidean: the straight leg),
so an autopilot flying straight from point to point stays clear. `margin` computes those paths with the
obstacles grown by that many metres more. `check_plans` reads the `.plan` files back and checks them.

On a dynamic mission the path is the one flown in time (`TimedLegs.path`: the SIPP paths from t = 0,
leaving each waypoint on arrival), reduced to where it turns or hovers, and a hover is the hold time of
its waypoint item (param 1 of MAV_CMD 16, seconds): flown at the fleet speed with every UAV leaving the
start depot at the mission's t = 0 (after the takeoff climb), the plan keeps clear of the moving
obstacles, which `check_plans` verifies on the plan's own timing.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import shapely

from solvers.costs import load_costs
from solvers.costs.geometry import Obstacles, polyline_segments
from solvers.errors import InputError
from solvers.problem import Problem, Route
from solvers.validator import dynamic_hit

from .projection import Projection

TAKEOFF, WAYPOINT, LAND = 22, 16, 21  # MAV_CMD
RELATIVE_ALT = 3  # MAV_FRAME_GLOBAL_RELATIVE_ALT
PX4, QUADROTOR = 12, 2  # MAV_AUTOPILOT, MAV_TYPE
MIN_ALTITUDE = 2.0  # metres above home: lower is flying into the ground, trees, people
# metres: paths that graze a corner exactly (a visibility graph at clearance 0) are flown this far off it,
# or the plan's lon/lat, projected back, may cut the corner by nanometres and fail its read-back
GRAZE_MARGIN = 0.01
MATCH = 1e-3  # metres: a plan point this close to a waypoint visits it
KML_NS = "http://www.opengis.net/kml/2.2"


def flown_paths(problem: Problem, routes: list[Route], margin: float = 0.0) -> list[np.ndarray]:
    """Per UAV, the (k, 2) polyline it flies in the local plane, waypoints and via-points in order."""
    return [stops[:, :2] for stops in flight_stops(problem, routes, margin)]


def flight_stops(problem: Problem, routes: list[Route], margin: float = 0.0) -> list[np.ndarray]:
    """Per UAV, (k, 3) rows (x, y, hold seconds): the points of the flown path and the hover at each
    (0 on a static mission)."""
    if margin > 0:
        inst = problem.instance
        grown = dataclasses.replace(inst, clearance=inst.clearance + margin)
        try:
            problem = Problem(grown, load_costs(grown, problem.costs.name))
            if problem.dynamic:
                problem.timed  # noqa: B018 -- the waypoints must stay clear with the margin too
        except InputError as e:
            raise InputError("--margin", "margin", f"{margin:g} m: {e.field} {e.reason}") from None
    out = []
    for route in routes:
        if problem.dynamic:
            out.append(_stops(problem.timed_path(route), {tuple(problem.instance.xy[k]) for k in route}))
            continue
        pts = [problem.instance.xy[route[0]]]
        for a, b in zip(route[:-1], route[1:]):
            pts.extend(problem.costs.path(a, b)[1:])
        out.append(np.c_[np.asarray(pts, dtype=float), np.zeros(len(pts))])
    return out


def _stops(timed: np.ndarray, waypoints: set) -> np.ndarray:
    """A timed path as (x, y, hold) stops: a hover becomes its point's hold, and points where the path
    goes straight on without holding are dropped (at a constant speed that changes no time), but never
    one of the `waypoints` (x, y)."""
    stops = [[*timed[0, :2], 0.0]]
    for (x0, y0, t0), (x1, y1, t1) in zip(timed[:-1], timed[1:]):
        if (x0, y0) == (x1, y1):
            stops[-1][2] += t1 - t0
            continue
        if len(stops) >= 2 and stops[-1][2] == 0.0 and (stops[-1][0], stops[-1][1]) not in waypoints:
            (ax, ay, _), (bx, by, _) = stops[-2], stops[-1]
            if (
                abs((bx - ax) * (y1 - by) - (by - ay) * (x1 - bx)) < 1e-9
                and (bx - ax) * (x1 - bx) + (by - ay) * (y1 - by) > 0
            ):
                stops[-1] = [x1, y1, 0.0]
                continue
        stops.append([x1, y1, 0.0])
    return np.array(stops)


def no_fly_zones(problem: Problem) -> list[shapely.Polygon]:
    """Fence polygons in the plane: every polygon obstacle, and walls and points grown to their clearance
    (at least 1 m), since a fence has no lines."""
    radius = max(problem.instance.clearance, 1.0)
    zones = []
    for g in problem.instance.obstacles:
        if shapely.area(g) <= 0:
            g = g.buffer(radius, quad_segs=2)
        zones.extend(shapely.get_parts(g))
    return zones


def export_plans(
    problem: Problem,
    routes: list[Route],
    folder: str | Path,
    origin: tuple[float, float, float] | None = None,
    margin: float = 0.0,
) -> list[Path]:
    """Write every file of the module docstring into `folder` (made if missing), read the plans back with
    `check_plans` (a failure is an InputError) and return the files' paths."""
    inst = problem.instance
    if origin is not None and inst.origin is not None and tuple(origin[:2]) != tuple(inst.origin[:2]):
        raise InputError("--origin", "origin", f"the mission is geographic, with its home at "
                         f"{inst.origin[0]:.7f}, {inst.origin[1]:.7f}: another origin would move every "
                         "waypoint (leave --origin out)")  # fmt: skip
    origin = origin or inst.origin
    if origin is None:
        raise InputError(
            "--origin", "origin", "a mission in local metres needs --origin LAT,LON[,ALT] to export"
        )
    if not routes:
        raise InputError("--export", "export", "no routes to export (the solver found no solution)")
    if inst.fleet.altitude < MIN_ALTITUDE:  # takeoff to ground level: no plan a pilot should get
        raise InputError(inst.path, "fleet.altitude", f"{inst.fleet.altitude:g} m above home: plans fly at "
                         f"this altitude, so give one of at least {MIN_ALTITUDE:g} m")  # fmt: skip
    low = [k for k in range(inst.n) if inst.altitude_of(k) < MIN_ALTITUDE]
    if low:
        k = low[0]
        raise InputError(
            inst.path,
            f"waypoints[id={inst.ids[k]}].alt",
            f"{inst.altitude_of(k):g} m above home: plans fly there at this altitude, so give one of at "
            f"least {MIN_ALTITUDE:g} m",
        )
    proj = Projection(*origin)
    folder = Path(folder)
    try:
        folder.mkdir(exist_ok=True)
    except OSError as e:
        raise InputError(folder, "", f"cannot make the export folder: {e.strerror}") from None
    if problem.costs.grazing and inst.clearance + margin == 0:
        margin = GRAZE_MARGIN
    stops = flight_stops(problem, routes, margin)
    paths = [s[:, :2] for s in stops]
    fences = [proj.to_geo(np.asarray(z.exterior.coords)[:-1]) for z in no_fly_zones(problem)]
    # written into a hidden folder beside the files, read back there, and moved in only if they check: a
    # ground station that auto-loads AutoLoad<k>.plan never sees a plan that failed
    try:
        staging = Path(tempfile.mkdtemp(prefix=".uavbench-export-", dir=folder))
    except OSError as e:
        raise InputError(folder, "", f"cannot write: {e.strerror}") from None
    try:
        written = []
        alts = [_altitudes(problem, route, path) for route, path in zip(routes, paths)]
        for k, (path, s, z) in enumerate(zip(paths, stops, alts), 1):
            items = _items(proj.to_geo(path), s[:, 2], z)
            plan = json.dumps(_plan(problem, items, proj, fences), indent=2)
            written.append(_write(staging / f"AutoLoad{k}.plan", plan))
            written.append(_write(staging / f"uav{k}.waypoints", _waypoints(items, proj)))
        features = _features(problem, routes, paths, alts, proj, fences)
        cut = {
            **features,
            "features": [{**f, "geometry": antimeridian_cut(f["geometry"])} for f in features["features"]],
        }
        written.append(_write(staging / "routes.geojson", json.dumps(cut, indent=1)))
        written.append(_write(staging / "routes.kml", _kml(problem, features)))
        bad = check_plans(problem, [f for f in written if f.suffix == ".plan"], origin, margin)
        if bad:
            raise InputError(
                folder, "export", "the exported plans do not check (nothing written): " + "; ".join(bad)
            )
        for f in written:
            os.replace(f, folder / f.name)
        return [folder / f.name for f in written]
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _write(path: Path, text: str) -> Path:
    try:
        path.write_text(text + "\n", encoding="utf-8")
    except OSError as e:
        raise InputError(path, "", f"cannot write: {e.strerror}") from None
    return path


def _altitudes(problem: Problem, route: Route, path: np.ndarray) -> np.ndarray:
    """The altitude above home at each point of a flown path: a waypoint's own (`Instance.altitude_of`),
    and between two waypoints the straight climb or descent from one to the next along the path (a
    via-point's altitude by its share of the path's length)."""
    inst = problem.instance
    if not inst.altitudes:
        return np.full(len(path), inst.fleet.altitude)
    marks, j = {0: inst.altitude_of(route[0])}, 1  # path index -> the altitude of the waypoint it is
    for i in range(1, len(path)):
        if j < len(route) and np.hypot(*(path[i] - inst.xy[route[j]])) <= MATCH:
            marks[i], j = inst.altitude_of(route[j]), j + 1
    marks[len(path) - 1] = inst.altitude_of(route[-1])
    along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))]
    at = sorted(marks)
    return np.interp(along, along[at], [marks[i] for i in at]) if len(path) > 1 else np.array([marks[0]])


def _items(
    geo: np.ndarray, hold: np.ndarray, alt: np.ndarray
) -> list[tuple[int, float, float, float, float]]:
    """(command, hold s, lat, lon, relative altitude): takeoff at the start to its altitude (then a
    waypoint there if the UAV first hovers), the path's points with their holds and altitudes, land at
    the end."""
    items = [(TAKEOFF, 0.0, geo[0, 1], geo[0, 0], float(alt[0]))]
    if hold[0] > 0:
        items.append((WAYPOINT, float(hold[0]), geo[0, 1], geo[0, 0], float(alt[0])))
    items += [
        (WAYPOINT, float(h), lat, lon, float(z)) for (lon, lat), h, z in zip(geo[1:-1], hold[1:-1], alt[1:-1])
    ]
    items.append((LAND, 0.0, geo[-1, 1], geo[-1, 0], 0.0))
    return items


def _plan(problem: Problem, items: list, proj: Projection, fences: list[np.ndarray]) -> dict:
    speed = problem.instance.fleet.speed
    items = [
        {
            "type": "SimpleItem",
            "autoContinue": True,
            "command": command,
            "doJumpId": k,
            "frame": RELATIVE_ALT,
            "params": [hold, 0, 0, None, float(lat), float(lon), float(alt)],
            "Altitude": float(alt),
            "AltitudeMode": 1,
            "AMSLAltAboveTerrain": None,
        }
        for k, (command, hold, lat, lon, alt) in enumerate(items, 1)
    ]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "uavbench",
        "mission": {
            "version": 2,
            "firmwareType": PX4,
            "vehicleType": QUADROTOR,
            "cruiseSpeed": speed,
            "hoverSpeed": speed,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [proj.lat, proj.lon, proj.alt],
            "items": items,
        },
        "geoFence": {
            "version": 2,
            "circles": [],
            "polygons": [
                {"version": 1, "inclusion": False, "polygon": [[float(lat), float(lon)] for lon, lat in ring]}
                for ring in fences
            ],
        },
        "rallyPoints": {"version": 2, "points": []},
    }


def _waypoints(items: list, proj: Projection) -> str:
    """QGC WPL 110: index, current, frame, command, p1..p4, lat, lon, alt, autocontinue (tab-separated);
    line 0 is home (absolute altitude); p1 of a waypoint is its hold time."""
    rows = [(0, 1, 0, WAYPOINT, 0.0, proj.lat, proj.lon, proj.alt)]
    rows += [(k, 0, RELATIVE_ALT, c, h, lat, lon, alt) for k, (c, h, lat, lon, alt) in enumerate(items, 1)]
    lines = ["QGC WPL 110"]
    for k, current, frame, command, hold, lat, lon, alt in rows:
        fields = [
            k,
            current,
            frame,
            command,
            repr(float(hold)) if hold else 0,
            0,
            0,
            0,
            repr(float(lat)),
            repr(float(lon)),
            repr(float(alt)),
            1,
        ]
        lines.append("\t".join(map(str, fields)))
    return "\n".join(lines)


def antimeridian_cut(geometry: dict) -> dict:
    """RFC 7946 section 3.1.9: a LineString or Polygon that crosses the antimeridian is cut there into a
    MultiLineString or MultiPolygon (else a GIS draws it the long way round the globe)."""
    kind = geometry["type"]
    if kind not in ("LineString", "Polygon"):
        return geometry
    rings = [geometry["coordinates"]] if kind == "LineString" else geometry["coordinates"]
    if not any((np.abs(np.diff([c[0] for c in ring])) > 180).any() for ring in rings):
        return geometry
    unwrapped = [np.c_[np.unwrap([c[0] for c in ring], period=360), [c[1] for c in ring]] for ring in rings]
    shape = (
        shapely.LineString(unwrapped[0])
        if kind == "LineString"
        else shapely.Polygon(unwrapped[0], unwrapped[1:])
    )
    pieces, dim = [], shapely.get_dimensions(shape)
    for k in (-1, 0, 1):  # the continuous shape spans at most two of these 360-degree windows
        part = shape.intersection(shapely.box(360 * k - 180, -90, 360 * k + 180, 90))
        part = shapely.transform(part, lambda xy, k=k: xy - [360 * k, 0])
        pieces += [g for g in shapely.get_parts(part) if not g.is_empty and shapely.get_dimensions(g) == dim]
    multi = shapely.MultiLineString(pieces) if kind == "LineString" else shapely.MultiPolygon(pieces)
    return json.loads(shapely.to_geojson(multi))


def _features(problem, routes, paths, alts, proj: Projection, fences) -> dict:
    inst, feats = problem.instance, []
    for k, (route, path, z) in enumerate(zip(routes, paths, alts), 1):
        coords = [[float(lon), float(lat)] for lon, lat in proj.to_geo(path)]
        props = {"uav": k, "name": f"UAV {k}", "plan": f"AutoLoad{k}.plan",
                 "waypoints_file": f"uav{k}.waypoints", "waypoints": [inst.ids[w] for w in route],
                 "length_m": problem.route_length(route), "altitudes_m": [float(a) for a in z]}  # fmt: skip
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": coords},
                "properties": props,
            }
        )
    for w, (lon, lat) in enumerate(proj.to_geo(inst.xy)):
        role = (
            "depot"
            if w == inst.start == inst.end
            else "start"
            if w == inst.start
            else "end"
            if w == inst.end
            else None
        )
        props = {"id": inst.ids[w], **({"role": role} if role else {})}
        if inst.name_of(w):
            props["name"] = inst.name_of(w)
        if inst.altitudes and inst.altitudes[w] is not None:
            props["alt"] = float(inst.altitudes[w])
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]},
                "properties": props,
            }
        )
    for ring in fences:
        coords = [[float(lon), float(lat)] for lon, lat in np.vstack([ring, ring[:1]])]
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [coords]},
                "properties": {"kind": "no-fly"},
            }
        )
    return {
        "type": "FeatureCollection",
        "properties": {"name": inst.name, "origin": list(proj.origin)},
        "features": feats,
    }


def _kml(problem: Problem, features: dict) -> str:
    """The GeoJSON features as KML 2.2 Placemarks (routes at the flight altitude above ground)."""
    ET.register_namespace("", KML_NS)
    q = lambda tag: f"{{{KML_NS}}}{tag}"  # noqa: E731
    root = ET.Element(q("kml"))
    doc = ET.SubElement(root, q("Document"))
    ET.SubElement(doc, q("name")).text = problem.instance.name
    for f in features["features"]:
        g, props = f["geometry"], f["properties"]
        mark = ET.SubElement(doc, q("Placemark"))
        # a route by its UAV, a waypoint by its name (its id without one): KML's name is what tools show
        name = props.get("name") or str(props.get("id", "no-fly zone"))
        ET.SubElement(mark, q("name")).text = name
        data = ET.SubElement(mark, q("ExtendedData"))
        for key, value in props.items():
            if key in ("name", "altitudes_m"):
                continue
            item = ET.SubElement(data, q("Data"), name=key)
            ET.SubElement(item, q("value")).text = json.dumps(value) if not isinstance(value, str) else value
        if g["type"] == "LineString":
            line = ET.SubElement(mark, q("LineString"))
            ET.SubElement(line, q("altitudeMode")).text = "relativeToGround"
            ET.SubElement(line, q("coordinates")).text = " ".join(
                f"{lon!r},{lat!r},{float(alt)!r}"
                for (lon, lat), alt in zip(g["coordinates"], props["altitudes_m"])
            )
        elif g["type"] == "Point":
            point = ET.SubElement(mark, q("Point"))
            ET.SubElement(point, q("coordinates")).text = "{!r},{!r}".format(*g["coordinates"])
        else:
            ring = ET.SubElement(
                ET.SubElement(ET.SubElement(mark, q("Polygon")), q("outerBoundaryIs")), q("LinearRing")
            )
            ET.SubElement(ring, q("coordinates")).text = " ".join(
                f"{lon!r},{lat!r}" for lon, lat in g["coordinates"][0]
            )
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode")


def check_plans(problem: Problem, files: list[Path], origin=None, margin: float = 0.0) -> list[str]:
    """Read `.plan` files back: every task on some plan (a path may also pass over another waypoint, a
    node of the visibility graph, so a waypoint may appear twice), each plan from the start depot to the
    end depot, every segment clear of the obstacles (with their clearance + margin); on a dynamic mission,
    the plan flown at its cruise speed with its hold times from t = 0 clear of the moving obstacles too.
    Returns the violations (empty: the plans are sound)."""
    inst = problem.instance
    grown = dataclasses.replace(inst, clearance=inst.clearance + margin)
    proj = Projection(*(origin or inst.origin))
    obstacles = Obstacles(inst.obstacles, grown.clearance) if inst.obstacles else None
    visits, out = np.zeros(inst.n, dtype=int), []
    for f in files:
        mission = json.loads(Path(f).read_text())["mission"]
        items = mission["items"]
        xy = proj.to_local(np.array([[it["params"][5], it["params"][4]] for it in items]))
        if inst.dynamic:
            holds = [it["params"][0] or 0.0 for it in items]
            timing = _plan_timing(xy, holds, mission["cruiseSpeed"], inst.resolution)
            hit = dynamic_hit(grown, timing)
            if hit is not None:
                out.append(f"{Path(f).name}: flown on its timing, it meets dynamic obstacle {hit}")
        ends = (inst.start, inst.end)
        for end, point in zip(ends, (xy[0], xy[-1])):
            if np.hypot(*(point - inst.xy[end])) > MATCH:
                out.append(f"{Path(f).name}: does not start and end at the depots")
                break
        near = np.hypot(*(xy[:, None, :] - inst.xy[None, :, :]).transpose(2, 0, 1)) <= MATCH
        visits += near[1:-1].any(axis=0)
        if (
            obstacles is not None
            and obstacles.segments_blocked(polyline_segments(xy), grazing=problem.costs.grazing).any()
        ):
            out.append(f"{Path(f).name}: a segment crosses an obstacle")
    missed = [inst.ids[w] for w in problem.tasks if visits[w] == 0]
    if missed:
        out.append(f"waypoints on no plan: {missed}")
    return out


def _plan_timing(xy: np.ndarray, holds: list[float], speed: float, step: float) -> np.ndarray:
    """(m, 3) rows (x, y, t) of a plan flown from its first item at t = 0 at `speed`, holding at each item
    for its hold time; segments cut into pieces of at most `step` m (the grid's moves: the validator's
    swept-shape test is as fine as the planner's)."""
    t, rows = 0.0, [(*xy[0], 0.0)]
    for k, (p, hold) in enumerate(zip(xy, holds)):
        if k:
            q, length = xy[k - 1], float(np.hypot(*(p - xy[k - 1])))
            pieces = max(1, math.ceil(length / step - 1e-9))
            for f in range(1, pieces + 1):
                rows.append((*(q + (p - q) * f / pieces), t + length * f / pieces / speed))
            t += length / speed
        if hold > 0:
            t += hold
            rows.append((*p, t))
    return np.array(rows)
