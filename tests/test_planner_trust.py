"""The planner as pilots expect it (issue 33): every number is the validator's for what is drawn, stale
results are marked, tabs and reloads see one versioned mission, a warm spare worker, a base map, time.
API tests through FastAPI's test client on the real worker; page tests in real headless Chromium against
a real uvicorn server, each leaving a screenshot in reports/test-artifacts/ and checking the page's
structure (layers, rows, classes), not its pixels."""

import http.server
import json
import struct
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SEED
from test_planner import (
    ARTIFACTS,
    _client,
    _free_port,
    _goto,
    _link,
    _open,
    _put,
    _serve,
    _until_in_worker,
    _wait,
)

from benchmark.library.readers import read_instance
from benchmark.planner import app as planner_app
from benchmark.planner.app import Planner
from benchmark.planner.mission import from_instance
from solvers import registry
from solvers.aco import local_search
from solvers.problem import Problem
from solvers.validator import validate

pytestmark = pytest.mark.xdist_group("planner")
DYNAMIC = ROOT / "instances" / "dynamic" / "dyn-n9-s1.toml"
GEO = ROOT / "instances" / "geo" / "powerline.geojson"


def _front_map(tmp_path: Path):
    """A generated obstacle map (12 waypoints) whose exact front, N_v = 3, has 5 points."""
    from benchmark.library.generate import generate

    path = tmp_path / "front.toml"
    path.write_text(generate(12, 6, 1, "uniform", 60.0, 40.0, False, (2, 3), 0))
    return read_instance(path)


@pytest.fixture
def seed_client(tmp_path):
    planner = Planner(from_instance(read_instance(SEED)), folder=tmp_path, tiles=None)
    with _client(planner) as client:
        yield client, planner


def _check_scored(problem: Problem, entry: dict, n_uavs: int) -> None:
    """An entry the page shows against the validator run here on its routes: the same numbers, the
    legend's per-UAV values add up, the timed paths end at the arrivals."""
    routes = problem.from_ids(entry["routes"])
    rep = validate(problem, routes, n_uavs, check_paths=False)
    assert (entry["f1"], entry["f2"], entry["t_max"]) == pytest.approx((rep.f1, rep.f2, rep.t_max), rel=1e-12)
    assert [u["length"] for u in entry["uavs"]] == pytest.approx(rep.route_lengths, rel=1e-12)
    assert [u["time"] for u in entry["uavs"]] == pytest.approx(rep.arrivals, rel=1e-12)
    for uav, route in zip(entry["uavs"], routes):
        times = [t for _, _, t in uav["timed"]]
        assert times == sorted(times) and times[-1] == pytest.approx(uav["time"], rel=1e-9)
        assert [s[0] for s in uav["stops"]] == [int(problem.instance.ids[w]) for w in route]
        assert uav["stops"][-1][1] == pytest.approx(uav["time"], rel=1e-9)


def test_every_front_point_carries_its_own_validated_numbers(tmp_path):
    inst = _front_map(tmp_path)
    problem = Problem.from_instance(inst)
    with _client(Planner(from_instance(inst), folder=tmp_path, tiles=None)) as client:
        r = client.post("/api/front", json={"n_uavs": 3}).json()
        run = _wait(client, r["job"])["result"]["runs"][0]
    assert run["unit"] == "m" and len(run["archive"]) >= 2
    t_max = {round(p["t_max"], 9) for p in run["archive"]}
    assert len(t_max) == len(run["archive"])  # each point its own T_max, not the run's
    for point in run["archive"]:
        _check_scored(problem, point, 3)
        assert point["t_max"] == pytest.approx(point["f2"] / problem.speed, rel=1e-12)


def test_a_dynamic_mission_is_shown_in_seconds(tmp_path):
    inst = read_instance(DYNAMIC)
    problem = Problem.from_instance(inst)
    with _client(Planner(from_instance(inst), folder=tmp_path, tiles=None)) as client:
        body = {"solver": "aco", "n_uavs": 2, "iterations": 60}
        job = client.post("/api/solve", json=body).json()["job"]
        seen = []
        while (j := client.get(f"/api/jobs/{job}").json())["state"] == "running":
            if j["progress"].get("f2") is not None:
                seen.append(j["progress"]["f2"])
            time.sleep(0.01)
        run = j["result"]["runs"][0]
    assert run["unit"] == "s" and run["valid"]
    _check_scored(problem, run, 2)
    assert run["f1"] == pytest.approx(sum(u["time"] for u in run["uavs"]))  # f1: the sum of arrivals (s)
    # the progress line's best f2 is in seconds too (in metres it would be speed = 5 times as large)
    assert all(s >= run["f2"] * (1 - 1e-9) and s <= 2 * run["f2"] for s in seen)
    holds = [h for u in run["uavs"] for h in u["holds"]]
    assert sum(h[3] for h in holds) == pytest.approx(sum(validate(problem, problem.from_ids(run["routes"]),
                                                                   2).hovers))  # fmt: skip


def test_two_tabs_share_one_versioned_mission(seed_client):
    client, planner = seed_client
    mission = client.get("/api/mission").json()["mission"]
    v = client.get("/api/mission").json()["version"]
    a = json.loads(json.dumps(mission))
    a["waypoints"].append({"id": 17, "x": 2.0, "y": 9.0})
    r = client.put("/api/mission", json={"version": v, "mission": a})  # tab A writes
    assert r.status_code == 200 and r.json()["version"] == v + 1
    b = json.loads(json.dumps(mission))
    b["waypoints"].append({"id": 17, "x": 3.0, "y": 9.0})
    r = client.put("/api/mission", json={"version": v, "mission": b})  # tab B, from the old version
    assert r.status_code == 409 and r.json()["error"]["field"] == "version" and r.json()["version"] == v + 1
    assert planner.mission == a  # tab A's edit stands
    assert client.get("/api/state").json()["version"] == v + 1
    for bad in ({"mission": a}, {"version": v + 1}, {"version": str(v + 1), "mission": a}):
        assert client.put("/api/mission", json=bad).status_code in (409, 422)
    assert planner.mission == a


def test_routes_of_an_older_mission_are_not_exported(seed_client):
    client, planner = seed_client
    job = client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).json()["job"]
    result = _wait(client, job)["result"]
    mission = client.get("/api/mission").json()["mission"]
    mission["obstacles"].append({"from": [0.0, 4.5], "to": [7.0, 4.5]})  # a wall across routes
    assert _put(client, mission).status_code == 200
    body = {"routes": result["runs"][0]["routes"], "origin": [47.0, 8.0, 400.0], "version": result["version"]}
    r = client.post("/api/export", json=body)
    assert r.status_code == 422 and r.json()["error"]["field"] == "version"
    assert not (planner.folder / "plans").exists()


def test_a_solve_killed_at_its_hard_limit_says_so_and_the_spare_takes_over(seed_client, monkeypatch):
    client, planner = seed_client
    monkeypatch.setenv("UAVBENCH_EXTRA_SOLVERS", "test-hang=faulty_solvers:Hang")
    monkeypatch.setenv("PYTHONPATH", str(ROOT / "tests"))
    monkeypatch.setitem(registry.SOLVERS, "test-hang", "faulty_solvers:Hang")
    monkeypatch.setattr(planner_app, "GRACE", 0.5)
    planner.worker.stop()  # workers from here on see the test solver
    planner._make_spare()  # a warm spare, made now (the page's planner makes one after its warm-up)
    spare = planner.spare
    job = client.post("/api/solve", json={"solver": "test-hang", "n_uavs": 2, "time_limit": 0.5}).json()[
        "job"
    ]
    j = _wait(client, job)
    run = j["result"]["runs"][0]
    assert j["state"] == "done" and run["status"] == "timeout" and run["routes"] == []
    assert "hard limit" in run["message"]
    assert planner.worker is spare and spare.proc is not None  # the warm spare took over at once
    t0 = time.perf_counter()
    job = client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).json()["job"]
    assert _wait(client, job)["result"]["runs"][0]["valid"]
    print(f"planner: a solve after a killed one took {time.perf_counter() - t0:.2f} s (warm spare)")
    # a cancel from another solve says why
    job = client.post("/api/solve", json={"solver": "test-hang", "n_uavs": 2, "time_limit": 30}).json()["job"]
    child = _until_in_worker(client, planner, job)  # the hanging solve runs in the worker
    other = client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).json()["job"]
    first = client.get(f"/api/jobs/{job}").json()
    assert first["state"] == "cancelled" and "replaced by a new solve" in first["reason"]
    assert child.poll() is not None  # and its child was killed, not left hanging
    assert _wait(client, other)["state"] == "done"


def test_the_archive_keeps_no_point_dominated_within_its_tolerance():
    # two sums of the same legs differ by ~1e-15: the better f1 at "the same" f2 must replace the other
    arch_f = np.empty((8, 2))
    arch_rt, arch_cnt = np.zeros((8, 2, 3), dtype=np.int64), np.zeros((8, 2), dtype=np.int64)
    rt, cnt = np.zeros((2, 3), dtype=np.int64), np.zeros(2, dtype=np.int64)
    size = local_search._archive_insert(70.28, 25.8995 + 3e-15, rt, cnt, arch_f, arch_rt, arch_cnt, 0)
    size = local_search._archive_insert(68.87, 25.8995, rt, cnt, arch_f, arch_rt, arch_cnt, size)
    assert size == 1 and tuple(arch_f[0]) == (68.87, 25.8995)
    size = local_search._archive_insert(
        68.87 + 1e-14, 25.8995 - 1e-14, rt, cnt, arch_f, arch_rt, arch_cnt, size
    )
    assert size == 1  # a duplicate within the tolerance
    size = local_search._archive_insert(60.0, 30.0, rt, cnt, arch_f, arch_rt, arch_cnt, size)
    assert size == 2  # a real trade-off stays
    # and on real runs: the archives the solvers return, rescored by the validator, are mutually
    # non-dominated within the tolerance
    from benchmark.library.generate import generated_problem
    from solvers.interface import Budget
    from solvers.registry import get_solver

    for seed in range(1, 5):
        problem = generated_problem(14, seed, seed % 2 == 0)
        for name in ("aco", "aco-ls"):
            res = get_solver(name).solve(problem, 3, "max", Budget(iterations=150), seed=seed)
            values = [problem.objectives(r) for r in res.archive]
            for i, (a1, a2) in enumerate(values):
                for j, (b1, b2) in enumerate(values):
                    if i != j:
                        assert not (a1 <= b1 * (1 + 1e-9) and a2 <= b2 * (1 + 1e-9)), (name, seed, values)


# ---------------------------------------------------------------- the page in a real browser


def _structure(page) -> dict:
    """What the page shows, counted: the layers and rows the screenshot is made of."""
    return page.evaluate(
        """(() => { const n = (s) => document.querySelectorAll(s).length; return {
        routes: n('path.route'), stale_routes: n('path.route.stale'), uavs: n('path.uav'),
        waypoints: n('path.waypoint'), legend: n('#legend tr.legend-row'), items: n('#items tr.item'),
        dynamic: n('path.obstacle.dynamic'), inactive: n('path.obstacle.dynamic.inactive'),
        points: n('circle.front-point'), ticks: n('#chart text.tick'), titles: n('#chart text.axis-title'),
        grid: n('.blank-grid'), tiles: n('img.leaflet-tile'), scale: n('.leaflet-control-scale-line'),
        stale_note: document.getElementById('stale-note').textContent,
        export_disabled: document.getElementById('export').disabled }; })()"""
    )


def _until(page, element: str, text: str, timeout: float = 30000) -> None:
    """Wait until the element with id `element` shows `text`."""
    page.wait_for_function(
        f"() => document.getElementById({element!r}).textContent.includes({text!r})", timeout=timeout
    )


def _server_until(holds, timeout: float = 30.0) -> None:
    """Wait until the server's state satisfies `holds()`: the browser's edit reaches it by a request."""
    deadline = time.monotonic() + timeout
    while not holds():
        assert time.monotonic() < deadline, "the server never saw the edit"
        time.sleep(0.05)


def _shot(page, name: str) -> dict:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"planner-{name}.png"))
    return _structure(page)


def _solve(page, solver="aco", uavs=4, button="#solve"):
    page.fill("#uavs", str(uavs))
    page.select_option("#solver", solver)
    page.click(button)
    page.wait_for_function(
        "() => document.getElementById('job').textContent.includes('shown after')", timeout=60000
    )


@pytest.fixture
def seed_page(tmp_path):
    planner = Planner(from_instance(read_instance(SEED)), folder=tmp_path, tiles=None)
    planner.warm()
    srv, thread, url = _serve(planner)
    yield planner, url
    srv.should_exit = True
    thread.join(10)


def test_an_edit_makes_the_result_stale_and_undo_restores_the_mission(seed_page, new_context):
    planner, url = seed_page
    seed = planner.mission
    page, errors = _open(new_context, url)
    failed = []
    page.on("response", lambda r: failed.append((r.url, r.status, r.text())) if r.status >= 400 else None)
    _until(page, "mission-ok", "16 waypoints")
    _solve(page)
    s = _shot(page, "solved")
    assert (s["routes"], s["legend"], s["stale_routes"], s["export_disabled"]) == (4, 4, 0, False)
    assert s["uavs"] == 4 and s["scale"] == 1 and s["grid"] > 0 and s["items"] == 16
    text = page.inner_text("#result")
    f1 = float(text.split("f1 = ")[1].split()[0])
    lengths = page.eval_on_selector_all("#legend tr.legend-row", "rs => rs.map(r => +r.cells[1].textContent)")
    # the legend adds up to f1: each length printed to 0.1 (off by <= 0.05), f1 to 4 decimals
    assert sum(lengths) == pytest.approx(f1, abs=0.05 * len(lengths) + 1e-4)
    colours = page.eval_on_selector_all("path.route", "ps => ps.map(p => p.getAttribute('stroke'))")
    swatches = page.eval_on_selector_all("#legend .swatch", "ss => ss.map(s => s.style.background)")
    assert len(set(colours)) == 4 and len(swatches) == 4
    # an edit (a wall drawn across the map) makes all of it stale, and the export refuses
    page.check("input[name=tool][value=wall]")
    box = page.locator("#map").bounding_box()
    taken = {(w["x"], w["y"]) for w in seed["waypoints"]}
    x0, y0 = next(
        (x, y) for y in range(1, 10) for x in range(13) if not {(x, y), (x + 1, y), (x + 2, y)} & taken
    )  # a short wall on free grid nodes
    done = (  # what each click has done once the page has handled it
        "() => layers.draft.getLayers().length === 1",
        f"() => mission.obstacles.length === {len(seed['obstacles']) + 1} && draft.length === 0",
    )
    for (x, y), handled in zip(((x0, y0), (x0 + 2, y0)), done):
        px, py = page.evaluate(f"(() => {{ const q = map.latLngToContainerPoint(L.latLng({y}, {x})); "
                               "return [q.x, q.y] })()")  # fmt: skip
        page.mouse.click(box["x"] + px, box["y"] + py)
        page.wait_for_function(handled)
    page.wait_for_function("() => document.getElementById('stale-note').textContent.startsWith('stale')")
    s = _shot(page, "stale")
    assert s["stale_routes"] == 4 and s["export_disabled"] and "solve again" in s["stale_note"]
    assert len(planner.mission["obstacles"]) == len(seed["obstacles"]) + 1
    # undo brings the mission back, on the server too
    page.click("#undo")
    page.wait_for_function(f"() => layers.obstacles.getLayers().length === {len(seed['obstacles']) + 1}")
    _server_until(lambda: len(planner.mission["obstacles"]) == len(seed["obstacles"]))
    assert errors == [] and failed == []


def test_tabs_see_each_other_and_a_reload_reattaches(seed_page, new_context):
    planner, url = seed_page
    a, errors = _open(new_context, url)
    b = new_context().new_page()  # another browser (a context of its own): the next link
    _goto(b, _link(planner, url))
    for page in (a, b):
        page.wait_for_function(
            "() => document.getElementById('mission-ok').textContent.includes('16 waypoints')"
        )
    a.fill("#speed", "12")
    a.dispatch_event("#speed", "change")
    b.wait_for_function("() => document.getElementById('speed').value === '12'", timeout=5000)
    assert "another tab" in b.inner_text("#sync") and planner.mission["fleet"]["speed"] == 12
    # a long solve started in A, B reloads mid-solve and reattaches; A shows the result too
    a.fill("#time-limit", "3")
    a.fill("#iterations", "10000000")
    a.fill("#uavs", "4")
    a.click("#solve")
    _until(a, "job", "running")
    b.reload()
    b.wait_for_function(
        "() => document.getElementById('job').textContent.includes('shown after')", timeout=30000
    )
    a.wait_for_function(
        "() => document.getElementById('job').textContent.includes('shown after')", timeout=30000
    )
    assert _structure(b)["routes"] == 4 and _structure(a)["routes"] == 4
    assert a.inner_text("#result") == b.inner_text("#result")  # the same validated numbers
    # a solve from B replaces A's: A says so and follows B's job
    a.fill("#time-limit", "20")
    a.click("#solve")
    _until(a, "job", "running")
    b.fill("#time-limit", "")
    b.fill("#iterations", "50")
    b.click("#solve")
    a.wait_for_function(
        "() => document.getElementById('job').textContent.includes('shown after')", timeout=30000
    )
    _shot(a, "tabs")
    assert errors == []


def test_front_points_and_a_timed_out_solve(tmp_path, monkeypatch, new_context):
    planner = Planner(from_instance(_front_map(tmp_path)), folder=tmp_path, tiles=None)
    srv, thread, url = _serve(planner)
    speed = planner.mission["fleet"]["speed"]
    monkeypatch.setenv("UAVBENCH_EXTRA_SOLVERS", "test-hang=faulty_solvers:Hang")
    monkeypatch.setenv("PYTHONPATH", str(ROOT / "tests"))
    monkeypatch.setitem(registry.SOLVERS, "test-hang", "faulty_solvers:Hang")
    monkeypatch.setattr(planner_app, "GRACE", 0.5)
    page, errors = _open(new_context, url)
    _until(page, "mission-ok", "12 waypoints")
    _solve(page, uavs=3, button="#front")
    s = _shot(page, "front")
    assert s["points"] >= 2 and s["ticks"] >= 4 and s["titles"] == 2
    assert page.locator("#chart text.axis-title").first.text_content() == "f1 (m)"
    for k in range(s["points"]):
        point = page.locator("circle.front-point").nth(k)
        page.evaluate("window.before = shown")
        point.dispatch_event("click")
        page.wait_for_function("() => shown !== window.before")  # the point drawn (result text with it)
        text = page.inner_text("#result")
        f2 = float(text.split("f2 = ")[1].split()[0])
        assert f2 == pytest.approx(float(point.text_content().split()[-1]), abs=1e-3)  # the one clicked
        t_max = float(text.split("T_max = ")[1].split()[0])
        # this point's T_max, not the run's: printed to 2 decimals (off by <= 0.005), f2 to 4
        assert t_max == pytest.approx(f2 / speed, abs=0.005 + 1e-4 / speed)
    planner.worker.stop()  # the next worker sees the test solver
    planner.spare = None
    page.fill("#time-limit", "0.5")
    page.select_option("#solver", "test-hang")
    page.click("#solve")
    page.wait_for_function(
        "() => document.getElementById('result').textContent.includes('timed out')", timeout=60000
    )
    assert page.locator("#result pre.timed-out").count() == 1 and _structure(page)["routes"] == 0
    srv.should_exit = True
    thread.join(10)
    assert errors == []


def test_a_dynamic_mission_plays_in_time(tmp_path, new_context):
    inst = read_instance(DYNAMIC)
    problem = Problem.from_instance(inst)
    planner = Planner(from_instance(inst), folder=tmp_path, tiles=None)
    srv, thread, url = _serve(planner)
    try:
        page, errors = _open(new_context, url)
        page.wait_for_selector("path.obstacle.dynamic")
        _solve(page, solver="aco", uavs=2)
        text = page.inner_text("#result")
        assert " s  f2 = " in text and text.split("f2 = ")[1].split()[1] == "s"  # seconds, not m
        horizon = float(page.get_attribute("#time", "max"))
        run_routes = [
            [int(w) for w in line.split(":")[1].split()]
            for line in text.splitlines()
            if line.startswith("UAV ")
        ]
        routes = problem.from_ids(run_routes)
        for frac in (0.0, 0.3, 0.6, 1.0):
            t = frac * horizon
            # evaluate returns once drawTime's promise has resolved: the layers are drawn for t
            page.evaluate(f"(async () => {{ $('time').value = {t}; await drawTime(); }})()")
            s = _shot(page, f"dynamic-{int(100 * frac)}")
            present = [d.present(t) for d in inst.dynamic]
            assert s["dynamic"] == len(inst.dynamic) and s["inactive"] == present.count(False)
            shown = page.evaluate("layers.uavs.getLayers().map(m => [m.getLatLng().lng, m.getLatLng().lat])")
            for (x, y), route in zip(shown, routes):
                rows = problem.timed_path(route)
                k = min(np.searchsorted(rows[:, 2], t, side="right"), len(rows) - 1)
                assert np.hypot(*(rows[max(k - 1, 0), :2] - (x, y))) <= np.hypot(
                    *(rows[max(k - 1, 0), :2] - rows[k, :2])) + 1e-6  # fmt: skip
        page.evaluate("playSeconds = 0.5")  # what is drawn is checked above; here only that Play ends
        page.click("#play")
        page.wait_for_function("() => document.getElementById('play').textContent === 'Play'", timeout=20000)
        assert float(page.input_value("#time")) == pytest.approx(horizon)
        assert errors == []
    finally:
        srv.should_exit = True
        thread.join(10)


def _png() -> bytes:
    """A 256 x 256 one-colour PNG tile."""
    raw = b"".join(b"\x00" + b"\xcc\xdd\xcc" * 256 for _ in range(256))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 256, 256, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))  # fmt: skip


def _tile_server():
    tile = _png()

    class Tiles(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802
            self.send_response(200)
            self.send_header("Content-Type", "image/png")
            self.send_header("Content-Length", str(len(tile)))
            self.end_headers()
            self.wfile.write(tile)

        def log_message(self, *args):
            pass

    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Tiles)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv


def test_a_geographic_mission_on_a_base_map(tmp_path, new_context):
    inst = read_instance(GEO)
    tiles = _tile_server()
    closed = _free_port()
    cases = (
        ("tiles", f"http://127.0.0.1:{tiles.server_address[1]}/{{z}}/{{x}}/{{y}}.png"),
        ("offline", f"http://127.0.0.1:{closed}/{{z}}/{{x}}/{{y}}.png"),
        ("osm", planner_app.OSM_TILES),
    )
    try:
        for name, url_template in cases:
            planner = Planner(from_instance(inst), inst.origin, tmp_path, tiles=url_template)
            srv, thread, url = _serve(planner)
            context = new_context()  # a browser of its own for each base map
            try:
                page, errors, asked = context.new_page(), [], []
                page.on("pageerror", lambda e, errors=errors: errors.append(str(e)))
                page.on("request", lambda r, asked=asked: asked.append(r.url))
                _goto(page, url)
                page.wait_for_function("() => layers && layers.waypoints.getLayers().length === 27")
                if name == "tiles":
                    page.wait_for_selector("img.leaflet-tile-loaded")
                    s = _shot(page, "geo-tiles")
                    assert s["tiles"] > 0 and s["grid"] == 0 and s["scale"] == 1
                elif name == "offline":
                    page.wait_for_selector(".blank-grid", state="attached")
                    assert "unreachable" in page.inner_text("#tiles-note")
                    _shot(page, "geo-offline")
                else:  # OpenStreetMap by default: its tiles with its attribution, or the grid offline
                    page.wait_for_function("() => document.querySelector('img.leaflet-tile-loaded') || "
                                           "document.querySelector('.blank-grid')")  # fmt: skip
                    assert any(u.startswith("https://tile.openstreetmap.org/") for u in asked)
                    shown = page.inner_text(".leaflet-control-attribution")
                    assert "OpenStreetMap" in shown or "unreachable" in page.inner_text("#tiles-note")
                    continue
                bounds = page.input_value("#bounds")  # lon, lat to 7 decimals (~1 cm), not 17 digits
                assert all(len(v.strip().split(".")[-1]) <= 7 for v in bounds.split(","))
                assert _structure(page)["items"] == 27
                # the cursor's lon/lat is the map's
                box = page.locator("#map").bounding_box()
                page.mouse.move(box["x"] + 200, box["y"] + 150)
                lonlat = page.evaluate("(() => { const q = map.containerPointToLatLng([200, 150]); "
                                       "return [q.lng, q.lat] })()")  # fmt: skip
                shown = page.inner_text("#cursor")
                assert shown == f"lon {lonlat[0]:.6f}, lat {lonlat[1]:.6f}"
                # a click outside the waypoints' extent adds a waypoint and grows the bounds
                before = list(planner.mission["map"]["bounds"])
                west = page.evaluate(
                    "(() => { const b = mission.map.bounds; "
                    "return map.latLngToContainerPoint(ll(b[0], b[1])).x })()"
                )
                page.mouse.click(box["x"] + west - 25, box["y"] + 150)  # left of the bounds
                page.wait_for_function(
                    "() => document.getElementById('mission-ok').textContent.includes('28 waypoints')"
                )
                after = planner.mission["map"]["bounds"]
                new = planner.mission["waypoints"][-1]
                assert after[0] < before[0] and after[0] < new["x"] < before[0]  # grown to take it in
                assert after[1] <= new["y"] <= after[3] and after[2] == before[2]
                # an item's longitude edited in the list moves that waypoint by as much, east
                page.click("#items-box summary")
                first = page.locator("#items tr.item").first
                lon = float(first.locator("input.item-a").input_value())
                x0 = planner.mission["waypoints"][0]["x"]
                first.locator("input.item-a").fill(f"{lon + 0.001:.7f}")
                first.locator("input.item-a").dispatch_event("change")
                _server_until(lambda p=planner, x=x0: p.mission["waypoints"][0]["x"] != x)
                # 0.001 degree of longitude on the WGS84 ellipsoid at the origin's latitude (the input's
                # 7 decimals move it by < 6 mm of these ~76 m: rel < 1e-4)
                a, e2, phi = 6378137.0, 0.00669437999014, np.radians(inst.origin[0])
                east = 0.001 * np.pi / 180 * a * np.cos(phi) / np.sqrt(1 - e2 * np.sin(phi) ** 2)
                assert planner.mission["waypoints"][0]["x"] - x0 == pytest.approx(east, rel=1e-3)
                assert errors == []
            finally:
                context.close()
                srv.should_exit = True
                thread.join(10)
    finally:
        tiles.shutdown()
