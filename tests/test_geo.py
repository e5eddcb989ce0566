"""Geographic missions in and flight plans out, checked with the readers pilots' software uses: pymavlink's
mavwp, MAVSDK's mission import (its C++ parsers, on a loopback link that pymavlink's heartbeat opens),
fastkml against the KML 2.2 schema, and geojson / shapely."""

import json
import socket
import threading
import time
from pathlib import Path

import geojson
import numpy as np
import pyproj
import pytest
import shapely
from conftest import ROOT, SEED, run_cli

from benchmark.geo.plans import check_plans, export_plans, flown_paths
from benchmark.geo.projection import Projection
from benchmark.library.readers import read_instance
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate

MISSION = ROOT / "instances" / "geo" / "powerline.geojson"
GEOD = pyproj.Geod(ellps="WGS84")
LAT0, LON0 = 47.05, 8.30


def _fwd(az, distance):
    lon, lat, _ = GEOD.fwd(LON0, LAT0, az, distance)
    return lon, lat


@pytest.mark.parametrize("lat0", [0.0, 47.05, 70.0])
def test_projection_round_trip_and_distance_error(lat0):
    rng = np.random.default_rng(1)
    proj = Projection(lat0, LON0)
    for radius, ppm in ((5_000, 0.2), (10_000, 0.5)):
        az, d = rng.uniform(0, 360, 1000), rng.uniform(0, radius, 1000)
        lon, lat, _ = GEOD.fwd(np.full(1000, LON0), np.full(1000, lat0), az, d)
        xy = proj.to_local(np.c_[lon, lat])
        back = proj.to_geo(xy)
        assert GEOD.inv(lon, lat, back[:, 0], back[:, 1])[2].max() < 1e-3  # round trip within 1 mm
        i, j = np.arange(0, 1000, 2), np.arange(1, 1000, 2)
        true = GEOD.inv(lon[i], lat[i], lon[j], lat[j])[2]
        plane = np.hypot(*(xy[i] - xy[j]).T)
        assert (np.abs(plane - true) <= ppm * 1e-6 * true + 1e-6).all()


def _mission(points, polygons=(), lines=(), **props):
    """A GeoJSON mission: points = [(id, role, lon, lat)]."""
    feats = [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [lon, lat]},
         "properties": {"id": i, **({"role": r} if r else {})}}
        for i, r, lon, lat in points
    ]  # fmt: skip
    feats += [
        {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [p]}, "properties": {}}
        for p in polygons
    ]
    feats += [
        {"type": "Feature", "geometry": {"type": "LineString", "coordinates": c}, "properties": {}}
        for c in lines
    ]
    block = {"fleet": {"sizes": [2], "speed": 10.0, "altitude": 30.0}, **props}
    return {"type": "FeatureCollection", "properties": block, "features": feats}


def _kml(mission: dict) -> str:
    """The same mission as KML: Placemarks with ExtendedData, the block as dotted Document data."""
    marks = []
    for f in mission["features"]:
        g, props = f["geometry"], f["properties"]
        data = "".join(f'<Data name="{k}"><value>{v}</value></Data>' for k, v in props.items())
        if g["type"] == "Point":
            body = "<Point><coordinates>{},{}</coordinates></Point>".format(*g["coordinates"])
        elif g["type"] == "Polygon":
            ring = " ".join(f"{a},{b}" for a, b in g["coordinates"][0])
            ring = f"<LinearRing><coordinates>{ring}</coordinates></LinearRing>"
            body = f"<Polygon><outerBoundaryIs>{ring}</outerBoundaryIs></Polygon>"
        else:
            body = "<LineString><coordinates>{}</coordinates></LineString>".format(
                " ".join(f"{a},{b}" for a, b in g["coordinates"])
            )
        marks.append(f"<Placemark><ExtendedData>{data}</ExtendedData>{body}</Placemark>")
    block = "".join(
        f'<Data name="{part}.{k}"><value>{json.dumps(v)}</value></Data>'
        for part in ("fleet", "map")
        for k, v in mission["properties"].get(part, {}).items()
    )
    head = '<?xml version="1.0" encoding="UTF-8"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
    return f"{head}<ExtendedData>{block}</ExtendedData><Folder>{''.join(marks)}</Folder></Document></kml>"


def _square(az, distance, half):
    """A closed square ring of side 2 half around the point `distance` m from the origin at azimuth az."""
    cx, cy = _fwd(az, distance)
    d = half / 111_320
    e = d / np.cos(np.radians(cy))
    return [[cx - e, cy - d], [cx + e, cy - d], [cx + e, cy + d], [cx - e, cy + d], [cx - e, cy - d]]


NORTH, EAST = _fwd(0, 1000), _fwd(90, 1000)


def _small(tmp_path, fmt="geojson", **mission):
    m = mission.get("m") or _mission(
        [(1, "depot", LON0, LAT0), (2, None, *NORTH), (3, None, *EAST), (4, None, *_fwd(45, 1500))],
        polygons=[_square(45, 700, 60)],
        lines=[[list(_fwd(135, 400)), list(_fwd(160, 600))]],
    )
    f = tmp_path / f"m.{fmt}"
    f.write_text(json.dumps(m) if fmt == "geojson" else _kml(m))
    return f


def test_known_points_land_north_and_east_in_both_formats(tmp_path):
    a = read_instance(_small(tmp_path, "geojson"))
    b = read_instance(_small(tmp_path, "kml"))
    for inst in (a, b):
        assert inst.origin == (LAT0, LON0, 0.0) and inst.model == "visibility"
        xy = dict(zip(inst.ids, inst.xy))
        assert np.allclose(xy[1], [0, 0], atol=1e-6)
        assert np.allclose(xy[2], [0, 1000], atol=1e-3)  # north is +y
        assert np.allclose(xy[3], [1000, 0], atol=1e-3)  # east is +x
        assert len(inst.obstacles) >= 2 and inst.closed
    assert np.allclose(a.xy, b.xy, atol=1e-9) and a.content_hash() == b.content_hash()


def test_temporary_no_fly_zones_in_both_formats(tmp_path):
    """Polygon and LineString features with `active` (and `track`) are dynamic obstacles, the same from
    GeoJSON and KML; dp solves the mission in time; a bad window names its feature."""
    m = _mission(
        [(1, "depot", LON0, LAT0), (2, None, *NORTH), (3, None, *EAST), (4, None, *_fwd(45, 1500))],
        polygons=[_square(45, 700, 60)],
        lines=[[list(_fwd(135, 400)), list(_fwd(160, 600))]],
        map={"model": "grid", "resolution": 25.0},
    )
    m["features"][4]["properties"] = {"active": [[0, 60]], "track": [[0, 0, 0], [60, -100, 50]]}
    m["features"][5]["properties"] = {"active": [10, 50], "name": "crane"}
    a, b = read_instance(_small(tmp_path, "geojson", m=m)), read_instance(_small(tmp_path, "kml", m=m))
    zone, *wall = a.dynamic  # the wall: one obstacle per segment of its projected line, all timed alike
    assert zone.active == ((0.0, 60.0),) and zone.track == ((0.0, 0.0, 0.0), (60.0, -100.0, 50.0))
    assert wall and {d.active for d in wall} == {((10.0, 50.0),)} and not a.obstacles
    assert [(d.active, d.track) for d in a.dynamic] == [(d.active, d.track) for d in b.dynamic]
    p = Problem.from_instance(a)
    r = get_solver("dp").solve(p, 2, "max")
    assert r.status == "optimal" and validate(p, r.routes, 2).valid
    m["features"][4]["properties"]["active"] = [[5, 2]]
    r = run_cli("check", _small(tmp_path, "geojson", m=m))
    assert r.returncode == 2 and "features[4].active: window [5, 2] needs t_on < t_off" in r.stderr, r.stderr


def _mutate(tmp_path, change):
    m = _mission(
        [(1, "start", LON0, LAT0), (2, None, *NORTH), (3, "end", *EAST)],
        polygons=[_square(45, 700, 60)],
    )
    change(m)
    f = tmp_path / "bad.geojson"
    f.write_text(json.dumps(m))
    return f


def _swap(m):
    c = m["features"][1]["geometry"]["coordinates"]
    c[0], c[1] = c[1], c[0] + 50  # lat/lon swapped, the latitude now outside +-90
    m["features"][1]["geometry"]["coordinates"] = [c[1], c[0]]


BAD = {
    "latitude": lambda m: m["features"][1]["geometry"].update(coordinates=[LAT0, 95.0]),
    "longitude": lambda m: m["features"][1]["geometry"].update(coordinates=[190.0, LAT0]),
    "not a simple polygon": lambda m: m["features"][3]["geometry"]["coordinates"][0].__setitem__(
        slice(1, 3), m["features"][3]["geometry"]["coordinates"][0][2:0:-1]
    ),
    "not closed": lambda m: m["features"][3]["geometry"]["coordinates"][0].pop(),
    "no start depot": lambda m: m["features"][0]["properties"].pop("role"),
    "mixed coordinate reference systems": lambda m: [
        m.update(crs={"type": "name", "properties": {"name": "EPSG:4326"}}),
        m["features"][1].update(
            crs={"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}
        ),
    ],
    "only WGS84": lambda m: m.update(crs={"type": "name", "properties": {"name": "EPSG:32632"}}),
    "unknown role": lambda m: m["features"][1]["properties"].update(role="home"),
    "a second start": lambda m: m["features"][1]["properties"].update(role="start"),
    "integer id": lambda m: m["features"][1]["properties"].update(id="two"),
    "holes": lambda m: m["features"][3]["geometry"]["coordinates"].append(_square(45, 700, 10)),
    "is not read": lambda m: m["features"][3]["geometry"].update(type="MultiPoint"),
    "duplicate waypoint id": lambda m: m["features"][2]["properties"].update(id=2),
    "lies on an obstacle": lambda m: m["features"][1]["geometry"].update(coordinates=list(_fwd(45, 700))),
}


@pytest.mark.parametrize("reason", sorted(BAD))
def test_bad_missions_are_one_line_errors(tmp_path, reason):
    f = _mutate(tmp_path, BAD[reason])
    r = run_cli("check", f)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith(str(f)) and reason in r.stderr and "Traceback" not in r.stderr


def test_malformed_files_are_one_line_errors(tmp_path):
    for name, text in (
        ("a.geojson", "{not json"),
        ("b.kml", "<kml><Document>"),
        ("c.geojson", '{"type": "Feature"}'),
    ):
        f = tmp_path / name
        f.write_text(text)
        r = run_cli("check", f)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr


# ---------------------------------------------------------------- plans out, read by other software


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The shipped mission solved for 3 UAVs and exported (with a margin) into a folder."""
    p = Problem.from_instance(read_instance(MISSION))
    r = get_solver("aco-ls").solve(p, 3, "max", Budget(time_limit=2, iterations=200))
    folder = tmp_path_factory.mktemp("plans")
    files = export_plans(p, r.routes, folder, margin=5.0)
    return p, r.routes, folder, files


def test_exported_plans_read_back_clear_and_complete(exported):
    p, routes, folder, files = exported
    names = sorted(f.name for f in files)
    expected = [f"AutoLoad{k}.plan" for k in (1, 2, 3)] + [f"uav{k}.waypoints" for k in (1, 2, 3)]
    assert names == sorted([*expected, "routes.geojson", "routes.kml"])
    plans = sorted(folder.glob("AutoLoad*.plan"))
    assert check_plans(p, plans, margin=5.0) == []
    plan = json.loads(plans[0].read_text())
    assert plan["fileType"] == "Plan" and plan["version"] == 1 and plan["geoFence"]["version"] == 2
    assert {"mission", "geoFence", "rallyPoints", "groundStation"} <= plan.keys()
    assert all(len(it["params"]) == 7 for it in plan["mission"]["items"])
    assert all(poly["inclusion"] is False for poly in plan["geoFence"]["polygons"])


def test_the_flown_path_is_clear_of_every_obstacle_after_reprojection(exported):
    p, routes, folder, _ = exported
    inst = p.instance
    proj = Projection(*inst.origin)
    obstacles = shapely.union_all(list(inst.obstacles))
    text = (folder / "routes.geojson").read_text()
    collection = geojson.loads(text)
    assert collection.is_valid, collection.errors()
    # the coordinates themselves from plain JSON: the geojson package rounds them to 6 decimals (~0.1 m)
    lines = [f for f in json.loads(text)["features"] if f["geometry"]["type"] == "LineString"]
    assert len(lines) == len(routes)
    for f in lines:  # lon/lat -> the plane again: every leg keeps the clearance plus the margin
        xy = proj.to_local(np.asarray(f["geometry"]["coordinates"]))
        assert shapely.LineString(xy).distance(obstacles) >= inst.clearance + 5.0 - 1e-3
    # without a margin the paths only keep the clearance, and visit the same waypoints
    plain = flown_paths(p, routes)
    assert min(shapely.LineString(xy).distance(obstacles) for xy in plain) < inst.clearance + 5.0


def test_waypoints_files_read_by_pymavlink(exported):
    from pymavlink import mavwp

    p, routes, folder, _ = exported
    for k, route in enumerate(routes, 1):
        loader = mavwp.MAVWPLoader()
        n = loader.load(str(folder / f"uav{k}.waypoints"))
        items = [loader.wp(i) for i in range(n)]
        assert items[1].command == 22 and items[-1].command == 21
        assert all(w.command == 16 for w in items[2:-1]) and all(w.frame == 3 for w in items[1:])
        home = items[0]
        assert (home.x, home.y) == pytest.approx(p.instance.origin[:2])  # latitude first in this format
        visited = Projection(*p.instance.origin).to_local(np.array([[w.y, w.x] for w in items[1:]]))
        for task in route[1:-1]:  # every waypoint of the route is a point of the plan
            assert np.hypot(*(visited - p.instance.xy[task]).T).min() < 1e-3


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def mavsdk_system():
    """MAVSDK (C++ core) as a ground station on loopback; pymavlink plays the vehicle's heartbeat."""
    from mavsdk.component_type import ComponentType
    from mavsdk.mavsdk import Configuration, Mavsdk
    from pymavlink import mavutil

    port, stop = _free_udp_port(), threading.Event()

    def beat():
        link = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
        while not stop.is_set():
            link.mav.heartbeat_send(
                mavutil.mavlink.MAV_TYPE_QUADROTOR, mavutil.mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0
            )
            time.sleep(0.1)

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    assert int(sdk.add_any_connection(f"udpin://127.0.0.1:{port}")) == 0
    threading.Thread(target=beat, daemon=True).start()
    system = sdk.first_autopilot(10.0)
    assert system is not None
    yield system
    stop.set()
    sdk.destroy()


def test_plans_and_waypoints_imported_by_mavsdk(exported, mavsdk_system):
    from mavsdk.plugins.mission_raw.mission_raw import MissionRaw

    p, routes, folder, _ = exported
    mission = MissionRaw(mavsdk_system)
    fence_vertices = sum(
        len(poly["polygon"])
        for poly in json.loads((folder / "AutoLoad1.plan").read_text())["geoFence"]["polygons"]
    )
    lat0, lon0, _ = p.instance.origin
    for k in range(1, len(routes) + 1):
        plan = mission.import_qgroundcontrol_mission(str(folder / f"AutoLoad{k}.plan"))
        items = plan.mission_items
        assert [items[0].command, items[-1].command] == [22, 21] and items[0].frame == 3
        assert (items[0].x, items[0].y) == (
            round(lat0 * 1e7),
            round(lon0 * 1e7),
        )  # MISSION_ITEM_INT: lat first
        assert len(plan.geofence_items) == fence_vertices > 0
        assert all(
            g.command == 5002 for g in plan.geofence_items
        )  # MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        wp = mission.import_mission_planner_mission(str(folder / f"uav{k}.waypoints"))
        assert len(wp.mission_items) == len(items) + 1  # plus home
        assert [(i.command, i.x, i.y) for i in wp.mission_items[1:]] == [(i.command, i.x, i.y) for i in items]


def test_dynamic_plans_hold_where_the_uavs_hover_and_keep_clear_on_their_timing(tmp_path, mavsdk_system):
    """A gated dynamic mission exported: read back by pymavlink (hold = param1 of each waypoint) and
    MAVSDK, flown at the fleet speed with those holds from t = 0, every UAV keeps clear of the moving
    obstacles (the validator's swept-shape test) and arrives when the solution says."""
    from mavsdk.plugins.mission_raw.mission_raw import MissionRaw
    from pymavlink import mavwp

    from solvers.validator import dynamic_hit

    p = Problem.from_instance(read_instance(ROOT / "instances/dynamic/gates-n10-s1.toml"))
    r = get_solver("dp").solve(p, 2, "max")
    flights = [p.fly(route) for route in r.routes]
    assert sum(f.hover for f in flights) > 0.5  # the UAVs wait at the doors
    origin = (47.39, 8.54, 400.0)
    export_plans(p, r.routes, tmp_path, origin=origin)
    proj, v = Projection(*origin), p.speed
    for k, flight in enumerate(flights, 1):
        loader = mavwp.MAVWPLoader()
        items = [loader.wp(i) for i in range(loader.load(str(tmp_path / f"uav{k}.waypoints")))][1:]
        xy = proj.to_local(np.array([[w.y, w.x] for w in items]))
        t, rows = 0.0, [(*xy[0], 0.0)]
        for q in range(1, len(items)):  # fly it: straight at the fleet speed, in steps of at most 1 m
            a, b = xy[q - 1], xy[q]
            pieces = max(1, int(np.ceil(np.hypot(*(b - a)) - 1e-9)))
            for f in range(1, pieces + 1):
                rows.append((*(a + (b - a) * f / pieces), t + np.hypot(*(b - a)) * f / pieces / v))
            t += np.hypot(*(b - a)) / v
            if items[q].command == 16 and items[q].param1 > 0:
                t += items[q].param1
                rows.append((*b, t))
        assert dynamic_hit(p.instance, np.array(rows)) is None
        assert t == pytest.approx(flight.arrival, abs=1e-6)
        assert sum(w.param1 for w in items if w.command == 16) == pytest.approx(flight.hover, abs=1e-6)
        plan = MissionRaw(mavsdk_system).import_qgroundcontrol_mission(str(tmp_path / f"AutoLoad{k}.plan"))
        assert [i.param1 for i in plan.mission_items if i.command == 16] == pytest.approx(
            [w.param1 for w in items if w.command == 16], abs=1e-6
        )


def test_kml_export_valid_against_the_kml_schema(exported):
    from fastkml import kml

    p, routes, folder, _ = exported
    doc = kml.KML.parse(str(folder / "routes.kml"), strict=True, validate=True)
    marks = list(doc.features[0].features)
    lines = [m for m in marks if m.geometry is not None and m.geometry.geom_type == "LineString"]
    assert len(lines) == len(routes)
    lon, lat = lines[0].geometry.coords[0][:2]
    assert (lat, lon) == pytest.approx(p.instance.origin[:2])  # KML: longitude first


def test_solve_export_cli_for_geo_and_metric_missions(tmp_path):
    out = tmp_path / "geo"
    r = run_cli("solve", MISSION, "--solver", "greedy", "--uavs", "2", "--export", out)
    assert r.returncode == 0 and "plans read back" in r.stdout, r.stderr
    r = run_cli("solve", SEED, "--solver", "greedy", "--uavs", "2", "--export", tmp_path / "seed")
    assert r.returncode == 2 and "--origin" in r.stderr and r.stderr.count("\n") == 1
    r = run_cli("solve", SEED, "--solver", "greedy", "--uavs", "2", "--export", tmp_path / "seed",
                "--origin", "47.05,8.30,500")  # fmt: skip
    assert r.returncode == 0, r.stderr
    plan = json.loads((tmp_path / "seed" / "AutoLoad1.plan").read_text())
    assert plan["mission"]["plannedHomePosition"] == [47.05, 8.30, 500.0]
    r = run_cli("solve", MISSION, "--solver", "greedy", "--uavs", "2", "--export", out, "--margin", "500")
    assert r.returncode == 2 and "margin" in r.stderr and r.stderr.count("\n") == 1
    for bad in ("95,8", "47", "x,y"):
        r = run_cli("solve", SEED, "--solver", "greedy", "--uavs", "2", "--export", out, "--origin", bad)
        assert r.returncode == 2 and r.stderr.count("\n") == 1


def test_the_shipped_mission_checks(tmp_path):
    r = run_cli("check", MISSION)
    assert r.returncode == 0 and "27 waypoints" in r.stdout
    assert Path(MISSION).with_suffix(".geojson").exists()


def test_every_leg_of_the_shipped_mission_keeps_its_clearance():
    """Regression: GEOS splits an arc into round(A / q) chords, so a chord may span 1.5 q; the visibility
    model's grown obstacles must circumscribe the clearance circle for those too (the densified polygons
    of a geographic mission have many small corners)."""
    from solvers.costs.geometry import Obstacles, polyline_segments

    p = Problem.from_instance(read_instance(MISSION), cache=False)
    inst = p.instance
    obstacles = Obstacles(inst.obstacles, inst.clearance)
    segments = [
        s
        for a in range(inst.n)
        for b in range(inst.n)
        if a != b
        for s in polyline_segments(p.costs.path(a, b))
    ]
    assert not obstacles.segments_blocked(np.asarray(segments), grazing=True).any()


def test_export_plan_writes_the_best_stored_result(tmp_path):
    exp = tmp_path / "geoexp.toml"
    exp.write_text(
        f'name = "geoexp"\n[[group]]\ninstances = ["{MISSION}"]\nfleet = [2]\n'
        'objectives = ["max"]\n'
        'solvers = [{ name = "greedy", repetitions = 2 }, { name = "aco-ls", iterations = 50 }]\n'
    )
    results = tmp_path / "results"
    assert run_cli("bench", exp, "--results", results, "--no-progress").returncode == 0
    out = tmp_path / "plans"
    r = run_cli("export-plan", out, "--experiment", "geoexp", "--results", results)
    assert r.returncode == 0, r.stderr
    line = r.stdout.splitlines()[0]
    best = min(float(v) for v in _stored_f2(results / "geoexp.sqlite"))
    assert f"f2 = {best:.4f} m" in line and (out / "AutoLoad2.plan").is_file()
    r = run_cli("export-plan", out, "--experiment", "geoexp", "--results", results, "--solver", "dp")
    assert r.returncode == 2 and "no valid stored result" in r.stderr


def _stored_f2(db: Path):
    import sqlite3

    with sqlite3.connect(db) as c:
        return [row[0] for row in c.execute("SELECT f2 FROM results WHERE valid = 1")]


# ---------------------------------------------------------------- missions a pilot must never fly


def _write(tmp_path, m, name="m.geojson"):
    f = tmp_path / name
    f.write_text(json.dumps(m) if name.endswith(".geojson") else m)
    return f


PILOT_REFUSALS = {  # change -> what the one line says
    "a point 5,000 km away": (
        lambda m: m["features"][1]["geometry"].update(coordinates=list(_fwd(10, 5_000_000))),
        "features[1]: lies 5,000 km from the start depot",
    ),
    "a polygon 2,000 km away": (
        lambda m: m["features"][3]["geometry"]["coordinates"].__setitem__(0, _square(80, 2_000_000, 50)),
        "features[3]: lies 2,000 km from the start depot",
    ),
    "an altitude that would be dropped": (
        lambda m: m["features"][1]["geometry"]["coordinates"].append(45.0),
        "features[1].geometry.coordinates: altitude 45 m differs from the start's 0 m",
    ),
    "a waypoint on a no-fly zone, in lon/lat": (
        lambda m: m["features"][1]["geometry"].update(coordinates=list(_fwd(45, 700))),
        "features[1] (id 2): (lon 8.3",
    ),
}


@pytest.mark.parametrize("case", PILOT_REFUSALS)
def test_missions_no_uav_should_fly_are_refused_naming_the_feature(tmp_path, capsys, case):
    from benchmark.cli import main

    change, says = PILOT_REFUSALS[case]
    f = _mutate(tmp_path, change)
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err and "\n" not in err, err


def test_equal_third_coordinates_are_fine_and_a_kml_network_link_is_refused(tmp_path, capsys):
    from benchmark.cli import main

    def flat(m):  # every position at 0 m, as Google Earth writes KML coordinates
        for feat in m["features"]:
            g = feat["geometry"]
            if g["type"] == "Point":
                g["coordinates"].append(0.0)

    assert main(["check", str(_mutate(tmp_path, flat))]) == 0
    link = _write(tmp_path, '<?xml version="1.0"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
                  "<NetworkLink><name>feed</name><Link><href>http://example.com/m.kml</href></Link></NetworkLink>"
                  "</Document></kml>", "link.kml")  # fmt: skip
    capsys.readouterr()
    assert main(["check", str(link)]) == 2
    assert "NetworkLink 'feed': linked KML is not followed" in capsys.readouterr().err


def test_a_mission_without_a_fleet_block_flies_the_defaults_it_shows(tmp_path, capsys):
    """GIS tools write no mission block: the fleet defaults are taken and said; --uavs sets the fleet."""
    from benchmark.cli import main

    f = _mutate(tmp_path, lambda m: m["properties"].pop("fleet"))
    assert main(["check", str(f)]) == 0
    out = capsys.readouterr().out
    assert "assumed: fleet.altitude = 30.0 m above home" in out and "assumed: fleet.speed = 10.0 m/s" in out
    plans = tmp_path / "plans"
    assert main(["solve", str(f), "--solver", "greedy", "--uavs", "2", "--export", str(plans)]) == 0
    plan = json.loads((plans / "AutoLoad1.plan").read_text())
    assert {i["Altitude"] for i in plan["mission"]["items"][:-1]} == {30.0}  # all but the landing


def test_a_plan_at_ground_level_is_refused_and_a_failed_export_leaves_nothing(tmp_path, capsys, monkeypatch):
    from benchmark.cli import main
    from benchmark.geo import plans as plans_module

    low = _mutate(tmp_path, lambda m: m["properties"]["fleet"].update(altitude=0.0))
    out = tmp_path / "plans"
    assert main(["solve", str(low), "--solver", "greedy", "--uavs", "2", "--export", str(out)]) == 2
    assert "fleet.altitude: 0 m above home" in capsys.readouterr().err
    assert not list(out.glob("*")) if out.exists() else True
    ok = _mutate(tmp_path, lambda m: None)
    monkeypatch.setattr(plans_module, "check_plans", lambda *a, **k: ["UAV 1: mutated read-back"])
    assert main(["solve", str(ok), "--solver", "greedy", "--uavs", "2", "--export", str(out)]) == 2
    assert "mutated read-back" in capsys.readouterr().err
    assert list(out.iterdir()) == []  # no AutoLoad<k>.plan for a ground station to pick up, no staging left


def test_the_grid_model_on_a_geographic_mission_gets_the_readers_resolution():
    """`--model grid` on a visibility mission: the grid the reader would choose, not 1 m over kilometres."""
    inst = read_instance(MISSION)
    x0, y0, x1, y1 = inst.bounds
    nodes = ((x1 - x0) / inst.resolution + 1) * ((y1 - y0) / inst.resolution + 1)
    assert inst.model == "visibility" and nodes <= 401 * 401


def test_routes_across_the_antimeridian_are_cut_there_in_geojson(tmp_path):
    """RFC 7946 section 3.1.9: a mission east of Fiji flies across 180 degrees; the plans check, and the
    GeoJSON route is a MultiLineString cut at +-180 (not a line the long way round the globe)."""
    m = _mission([(1, "start", 179.995, -17.0), (2, None, -179.995, -17.0), (3, "end", 179.995, -16.99)])
    f = _write(tmp_path, m)
    p = Problem.from_instance(read_instance(f))
    assert p.matrix[0, 1] == pytest.approx(GEOD.inv(179.995, -17.0, -179.995, -17.0)[2], rel=1e-6)
    r = get_solver("greedy").solve(p, 1, "max")
    export_plans(p, r.routes, tmp_path / "plans")
    routes = geojson.loads((tmp_path / "plans" / "routes.geojson").read_text())
    line = next(g["geometry"] for g in routes["features"] if "uav" in g["properties"])
    assert line["type"] == "MultiLineString" and line.is_valid
    for part in line["coordinates"]:
        lons = [c[0] for c in part]
        assert np.abs(np.diff(lons)).max() < 1 and max(map(abs, lons)) <= 180
    assert {180.0, -180.0} <= {abs(c[0]) * np.sign(c[0]) for part in line["coordinates"] for c in part}
