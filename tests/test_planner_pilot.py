"""The planner as a pilot uses it: opening mission files from the page, names and altitudes per waypoint
through the page into the flight plans (read back by pymavlink and as QGroundControl JSON), an undo back
to the solved mission, routes edited on a leg; then the page itself in real headless Chromium on a
1366 x 768 screen, one browser for the module."""

import json
import time

import pytest
from conftest import ARTIFACTS, ROOT, SEED
from test_planner import _client, _put, _serve, _wait

from benchmark.geo.plans import export_plans
from benchmark.library.readers import read_instance
from benchmark.planner.app import Planner
from benchmark.planner.mission import from_instance
from solvers.problem import Problem
from solvers.validator import validate

pytestmark = pytest.mark.xdist_group("planner-pilot")
GEO = ROOT / "instances" / "geo" / "powerline.geojson"


def _named(alt_of: dict[int, float]) -> str:
    """The shipped GeoJSON mission with altitudes of its own on some waypoints (its names are kept)."""
    m = json.loads(GEO.read_text())
    for f in m["features"]:
        if f["geometry"] and f["geometry"]["type"] == "Point" and f["properties"]["id"] in alt_of:
            f["properties"]["alt"] = alt_of[f["properties"]["id"]]
    return json.dumps(m)


def test_names_and_altitudes_reach_the_plans_and_a_plan_opens_again(tmp_path):
    from pymavlink import mavwp

    path = tmp_path / "m.geojson"
    path.write_text(_named({2: 55.0, 3: 70.0}))
    inst = read_instance(path)
    assert inst.name_of(inst.index_of(2)) == "pylon 1" and inst.altitude_of(inst.index_of(3)) == 70.0
    assert inst.altitude_of(inst.index_of(4)) == inst.fleet.altitude  # no alt of its own: the fleet's
    problem = Problem.from_instance(inst)
    routes = [problem.from_ids([[1, 2, 3, 1]])[0]] + problem.from_ids(
        [[1, *[w for w in inst.ids if w > 3], 1]]
    )
    files = export_plans(problem, routes, tmp_path / "plans")
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(tmp_path / "plans" / "uav1.waypoints"))
    items = [loader.wp(i) for i in range(n)]
    plan = json.loads((tmp_path / "plans" / "AutoLoad1.plan").read_text())
    alts = [it["params"][6] for it in plan["mission"]["items"]]
    assert [w.z for w in items[1:]] == pytest.approx(alts)  # the same altitudes in both formats
    assert 55.0 in alts and 70.0 in alts and alts[0] == inst.fleet.altitude and alts[-1] == 0.0
    # via-points climb straight between two waypoints: never above or below both
    assert min(alts[1:-1]) >= inst.fleet.altitude - 1e-9 and max(alts[1:-1]) <= 70.0 + 1e-9
    routes_geo = json.loads((tmp_path / "plans" / "routes.geojson").read_text())["features"]
    names = {
        f["properties"]["id"]: f["properties"].get("name") for f in routes_geo if "id" in f["properties"]
    }
    assert names[2] == "pylon 1" and names[1] == "launch site"
    assert [f["properties"]["name"] for f in routes_geo if "uav" in f["properties"]] == ["UAV 1", "UAV 2"]
    kml = (tmp_path / "plans" / "routes.kml").read_text()
    assert "<name>pylon 1</name>" in kml and "<name>UAV 2</name>" in kml and ",55.0 " in kml
    # the exported QGroundControl plan read as a mission: home is the depot, each item a waypoint at its
    # altitude above home, the fences no-fly zones
    again = read_instance(tmp_path / "plans" / "AutoLoad1.plan")
    assert again.origin[:2] == pytest.approx(inst.origin[:2]) and again.closed
    assert sorted(a for a in again.altitudes if a is not None) == sorted(alts[1:-1])
    assert len(again.obstacles) == len(plan["geoFence"]["polygons"]) and files


HOME = [47.397742, 8.545594, 488.0]


def _plan_text(**change) -> str:
    plan = {"fileType": "Plan", "version": 1, "mission": {
        "plannedHomePosition": HOME, "cruiseSpeed": 15, "items": [
            {"type": "SimpleItem", "command": 22, "frame": 3, "params": [0, 0, 0, None, *HOME[:2], 30]},
            {"type": "SimpleItem", "command": 16, "frame": 3, "params": [0, 0, 0, None, 47.3985, 8.5462, 40]},
            {"type": "SimpleItem", "command": 16, "frame": 0, "params": [0, 0, 0, None, 47.399, 8.544, 538]},
            {"type": "SimpleItem", "command": 178, "frame": 2, "params": [1, 5, -1, 0, 0, 0, 0]},
            {"type": "SimpleItem", "command": 20, "frame": 2, "params": [0, 0, 0, 0, 0, 0, 0]}]},
        "geoFence": {"polygons": [], "circles": [
            {"circle": {"center": [47.3982, 8.5450], "radius": 20}, "inclusion": False}]}}  # fmt: skip
    plan["mission"]["items"] += change.get("items", [])
    return json.dumps(plan)


def test_a_file_opened_on_the_page_is_read_as_the_cli_reads_it(tmp_path):
    planner = Planner(from_instance(read_instance(SEED)), folder=tmp_path)
    with _client(planner) as client:
        v = client.get("/api/state").json()["version"]
        r = client.post("/api/open", json={"version": v, "name": "survey.plan", "text": _plan_text()})
        assert r.status_code == 200, r.text
        got = client.get("/api/mission").json()
        m, origin = got["mission"], got["origin"]
        assert origin == pytest.approx([47.397742, 8.545594, 488.0]) and got["version"] == v + 1
        assert [w.get("alt") for w in m["waypoints"]] == [None, 40.0, 50.0]  # AMSL 538 = 50 m above home
        assert m["fleet"]["speed"] == 15 and len(m["obstacles"]) == 1  # the exclusion circle
        # refused files are never kept, and their errors name the file
        v = got["version"]
        complex_item = {"type": "ComplexItem", "complexItemType": "survey"}
        for name, text, reason in (
            ("survey.plan", _plan_text(items=[complex_item]), "a survey is not read"),
            ("m.geojson", _named({2: "high"}), "metres above home"),
            ("m.geojson", "{", "malformed JSON"),
            ("m.exe", "x", "the planner opens"),
        ):
            r = client.post("/api/open", json={"version": v, "name": name, "text": text})
            assert r.status_code == 422 and reason in r.json()["error"]["message"], r.text
            assert r.json()["error"]["source"] == name
        assert client.get("/api/mission").json()["mission"] == m
        r = client.post("/api/open", json={"version": v - 1, "name": "m.geojson", "text": _named({})})
        assert r.status_code == 409  # made from an older version
        r = client.post("/api/open", json={"version": v, "name": "m.geojson", "text": _named({2: 55.0})})
        held = client.get("/api/mission").json()["mission"]
        assert r.status_code == 200 and held["waypoints"][1]["name"] == "pylon 1"
        assert held["waypoints"][1]["alt"] == 55.0


def test_undo_to_the_solved_mission_exports_and_an_edited_route_is_scored(tmp_path):
    planner = Planner(from_instance(read_instance(GEO)), read_instance(GEO).origin, folder=tmp_path)
    with _client(planner) as client:
        mission = client.get("/api/mission").json()["mission"]
        solved = _put(client, mission).json()
        run = _wait(client, client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).json()["job"])
        res = run["result"]
        assert res["key"] == solved["key"] and res["version"] == solved["version"]
        legs = res["runs"][0]["uavs"][0]["legs"]
        assert sum(leg["length"] for leg in legs) == pytest.approx(res["runs"][0]["uavs"][0]["length"])
        moved = json.loads(json.dumps(mission))
        moved["waypoints"][3]["x"] += 5.0
        assert _put(client, moved).json()["key"] != solved["key"]
        body = {"routes": res["runs"][0]["routes"], "version": res["version"], "folder": "a"}
        r = client.post("/api/export", json=body)
        assert r.status_code == 422 and "solve again" in r.json()["error"]["reason"]
        assert _put(client, mission).json()["key"] == solved["key"]  # the undo: the same mission again
        r = client.post("/api/export", json=body)
        assert r.status_code == 200, r.text
        assert [u["plan"].rsplit("/", 1)[1] for u in r.json()["uavs"]] == ["AutoLoad1.plan", "AutoLoad2.plan"]
        # a waypoint inserted on a leg: the mission gains it, the edited routes are scored by the validator
        w = {"id": 99, "x": (mission["waypoints"][1]["x"] + mission["waypoints"][2]["x"]) / 2,
             "y": (mission["waypoints"][1]["y"] + mission["waypoints"][2]["y"]) / 2}  # fmt: skip
        added = _put(client, {**mission, "waypoints": [*mission["waypoints"], w]}).json()
        routes = [list(r) for r in res["runs"][0]["routes"]]
        routes[0].insert(1, 99)
        r = client.post("/api/score", json={"routes": routes, "version": added["version"]}).json()["run"]
        problem = Problem.from_instance(planner.problem().instance)
        rep = validate(problem, problem.from_ids(routes), 2)
        assert (
            r["status"] == "edited" and r["valid"] and (r["f1"], r["f2"]) == pytest.approx((rep.f1, rep.f2))
        )
        bad = client.post("/api/score", json={"routes": [[1, 12345, 1]], "version": added["version"]})
        assert bad.status_code == 422
    # a metric mission without an origin, and nothing solved: said in the page's words
    metric = Planner(from_instance(read_instance(SEED)), folder=tmp_path)
    with _client(metric) as client:
        v = client.get("/api/state").json()["version"]
        r = client.post("/api/export", json={"routes": [], "version": v}).json()["error"]["reason"]
        assert r == "nothing to export yet: solve the mission first"
        r = client.post("/api/export", json={"routes": [[1, 16]], "version": v}).json()["error"]["reason"]
        assert "origin field" in r and "--origin" not in r


# ---------------------------------------------------------------- the page, as a pilot uses it


def _server_until(holds, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not holds():
        assert time.monotonic() < deadline, "the server never saw the edit"
        time.sleep(0.05)


def _text(page, element: str, text: str, timeout: float = 30000) -> None:
    page.wait_for_function(
        f"() => document.getElementById({element!r}).textContent.includes({text!r})", timeout=timeout
    )


def _at(page, x: float, y: float) -> tuple[float, float]:
    """The page coordinates of the mission's local point (x, y)."""
    box = page.locator("#map").bounding_box()
    q = page.evaluate(
        f"(() => {{ const q = map.latLngToContainerPoint(ll({x}, {y})); return [q.x, q.y] }})()"
    )
    return box["x"] + q[0], box["y"] + q[1]


def test_build_solve_edit_resolve_and_export_a_geographic_mission(new_context, tmp_path):
    inst = read_instance(GEO)
    planner = Planner(from_instance(inst), inst.origin, tmp_path, tiles=None)
    planner.warm()
    srv, thread, url = _serve(planner)
    context = new_context(viewport={"width": 1366, "height": 768})
    page, errors = context.new_page(), []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(url)
        page.wait_for_url(url.split("?")[0])
        page.wait_for_function("() => layers && layers.waypoints.getLayers().length === 27")
        original = json.loads(json.dumps(planner.mission))
        # geographic bounds in lon/lat; names on the map; messages in the page's words before any solve
        _text(page, "bounds-label", "lon, lat")
        lon0, lat0, lon1, lat1 = map(float, page.input_value("#bounds").split(","))
        assert lon0 < inst.origin[1] < lon1 and lat0 < inst.origin[0] < lat1
        assert any(
            "pylon 1" in t for t in page.eval_on_selector_all(".wp-label", "ls => ls.map(l => l.textContent)")
        )
        page.click("#export")
        _text(page, "keep-error", "nothing to export yet: solve the mission first")
        # a typo in a field is refused in the page, never stored
        page.fill("#bounds", "0,0,14")
        page.dispatch_event("#bounds", "change")
        _text(page, "mission-error", "bounds are four numbers")
        assert planner.mission == original and page.input_value("#bounds") != "0,0,14"
        # solve: the status says the run's result, and the results fit on a 1366 x 768 screen
        page.fill("#uavs", "3")
        page.select_option("#solver", "greedy")
        page.click("#solve")
        _text(page, "job", "shown after", 60000)
        assert page.inner_text("#job").startswith("solve done: ") and "iteration" not in page.inner_text(
            "#job"
        )
        shown = page.evaluate("""() => ['legend', 'time', 'chart', 'stats-mission', 'result'].map((id) => {
            const r = document.getElementById(id).getBoundingClientRect();
            return [id, r.top >= 0 && r.bottom <= innerHeight && r.height > 0]; })""")
        assert all(ok for _, ok in shown), shown
        assert page.evaluate("document.getElementById('results').scrollTop") == 0
        assert "distance" in page.inner_text("#stats-mission") and page.locator("path.leg").count() > 3
        # after the solve a click on a waypoint adds nothing and a drag moves it (the routes lie below)
        w = next(w for w in original["waypoints"] if w["id"] == 8)
        x, y = _at(page, w["x"], w["y"])
        page.mouse.click(x, y)
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x + 30, y + 20, steps=4)
        page.mouse.up()
        _server_until(lambda: next(v for v in planner.mission["waypoints"] if v["id"] == 8)["x"] != w["x"])
        assert len(planner.mission["waypoints"]) == 27
        page.wait_for_function("() => document.getElementById('export').disabled")
        _text(page, "stale-note", "stale")
        # undo back to the solved mission: the routes are current again and export
        page.click("#undo")
        page.wait_for_function("() => !document.getElementById('export').disabled")
        assert page.inner_text("#stale-note") == "" and planner.mission == original
        # delete on the start depot does what the hint says: the depot moves to the first other waypoint
        page.check("input[name=tool][value=delete]")
        page.mouse.click(*_at(page, 0.0, 0.0))
        _text(page, "sync", "depot is now waypoint 2")
        assert planner.mission["depots"] == {"start": 2, "end": 2}
        page.click("#undo")
        _server_until(lambda: planner.mission == original)
        # a waypoint inserted on a leg of UAV 1: in the mission, in that route, scored, still exportable
        page.check("input[name=tool][value=waypoint]")
        # the middle of a piece of one of UAV 1's legs, where no waypoint covers it
        leg = page.evaluate("""() => { const box = map.getContainer().getBoundingClientRect();
            for (const g of shown.run.uavs[0].legs) for (let k = 0; k + 1 < g.path.length; k++) {
                const a = map.latLngToContainerPoint(ll(...g.path[k]));
                const b = map.latLngToContainerPoint(ll(...g.path[k + 1]));
                const x = box.left + (a.x + b.x) / 2, y = box.top + (a.y + b.y) / 2;
                const e = document.elementFromPoint(x, y);
                if (e && e.classList.contains("leg")) return [x, y, g.from, g.to]; } }""")
        page.wait_for_function("() => !document.getElementById('export').disabled")
        page.mouse.click(leg[0], leg[1])
        _text(page, "job", "inserted on UAV 1")
        route = page.evaluate("shown.run.routes[0]")
        assert 28 in route and route[route.index(28) - 1] == leg[2] and route[route.index(28) + 1] == leg[3]
        assert len(planner.mission["waypoints"]) == 28 and not page.is_disabled("#export")
        # export: which plan goes to which vehicle
        page.click("#export")
        _text(page, "keep", "UAV 1 (system id 1): AutoLoad1.plan, uav1.waypoints")
        assert (tmp_path / "plans" / "AutoLoad3.plan").exists()
        # Play runs to the end and stops there (in half a second: how long it takes is not checked)
        page.evaluate("playSeconds = 0.5")
        page.click("#play")
        page.wait_for_function("() => document.getElementById('play').textContent === 'Play'", timeout=20000)
        assert float(page.input_value("#time")) == pytest.approx(float(page.get_attribute("#time", "max")))
        # Pareto front: it says it is working, then draws its points in the results column (27 waypoints,
        # over dp's 16: the aco-ls archive, within the iterations given)
        page.fill("#iterations", "20")
        page.click("#front")
        _text(page, "job", "Pareto front")
        _text(page, "chart-caption", "points", 60000)
        assert page.locator("circle.front-point").count() >= 1 and "Pareto front" in page.inner_text(
            "#chart-title"
        )
        # open the exported plan from the page: it replaces the mission (read as the CLI reads it)
        page.set_input_files("#open-file", str(tmp_path / "plans" / "AutoLoad1.plan"))
        _server_until(lambda: planner.mission["name"] == "AutoLoad1")
        n = len(planner.mission["waypoints"])
        page.wait_for_function(f"() => layers && layers.waypoints.getLayers().length === {n}")
        assert errors == []
    finally:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "planner-pilot.png"))
        context.close()
        srv.should_exit = True
        thread.join(10)
