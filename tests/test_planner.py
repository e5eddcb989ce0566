"""The browser planner: its API against the real app (FastAPI's test client, the runner's real worker
process), and the page in real headless Chromium (Playwright) against a real uvicorn server."""

import json
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ARTIFACTS, ROOT, SEED, run_cli
from fastapi.testclient import TestClient

from benchmark.library.readers import read_instance
from benchmark.planner import app as planner_app
from benchmark.planner.app import Planner, cookie_name, create_app
from benchmark.planner.mission import from_instance
from solvers import registry
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver

pytestmark = pytest.mark.xdist_group("planner")  # one worker process per app; keep them on one runner


def _wait(client, job, timeout=60.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        j = client.get(f"/api/jobs/{job}").json()
        if j["state"] != "running":
            return j
        time.sleep(0.01)
    raise AssertionError("job did not end")


def _until_in_worker(client, planner, job, timeout=60.0):
    """Wait until `job` has reached the worker process: its step has begun and a child is running it."""
    deadline = time.monotonic() + timeout
    while not (client.get(f"/api/jobs/{job}").json()["progress"].get("step") and planner.worker.proc):
        assert time.monotonic() < deadline, "the job never reached the worker"
        time.sleep(0.01)
    return planner.worker.proc


def _put(client, mission: dict):
    """A write of the mission from the version the server holds now (as a page that is up to date)."""
    version = client.get("/api/state").json()["version"]
    return client.put("/api/mission", json={"version": version, "mission": mission})


def _client(planner) -> TestClient:
    """The app's test client as the planner's page: a local Host, the cookie and the page's token."""
    app = create_app(planner)
    own = {"X-Uavbench-Token": planner.token, "Cookie": f"{cookie_name(None)}={planner.cookie}"}
    return TestClient(app, base_url="http://127.0.0.1", headers=own)


@pytest.fixture
def seed_client(tmp_path):
    planner = Planner(from_instance(read_instance(SEED)), folder=tmp_path)
    with _client(planner) as client:
        yield client, planner


def test_edits_are_checked_like_files_and_a_refused_one_is_not_kept(seed_client):
    client, planner = seed_client
    mission = client.get("/api/mission").json()["mission"]
    r = _put(client, mission)
    assert r.status_code == 200 and "16 waypoints" in r.json()["summary"]
    version = r.json()["version"]
    bad = json.loads(json.dumps(mission))
    bad["waypoints"].append({"id": 3, "x": 2.0, "y": 2.0})  # a repeated id
    r = _put(client, bad)
    assert (
        r.status_code == 422
        and r.json()["error"]["message"] == "mission: waypoints[id=3]: duplicate waypoint id"
        and r.json()["version"] == version
    )
    held = client.get("/api/mission").json()
    assert held["mission"] == mission and held["version"] == version  # the mission held stays
    bad["waypoints"][-1] = {"id": 17, "x": 5.0, "y": 6.0}  # on the point obstacle at (5, 6)
    r = _put(client, bad)
    assert r.status_code == 422 and "waypoints[id=17]" in r.json()["error"]["field"]
    for body in ("not json", json.dumps([1, 2])):
        r = client.put("/api/mission", content=body, headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and r.json()["error"]["reason"]
    r = client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2})  # the mission held is solved
    assert r.status_code == 200 and _wait(client, r.json()["job"])["result"]["version"] == version
    with _client(Planner(folder=planner.folder)) as empty:  # nothing to solve yet: refused at once
        assert empty.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).status_code == 422


def test_a_huge_mission_is_refused_with_the_cli_error(seed_client):
    client, _ = seed_client
    mission = client.get("/api/mission").json()["mission"]
    n = 60_000
    mission.update(
        map={"model": "euclidean"},
        obstacles=[],
        depots={"start": 1, "end": 1},
        waypoints=[{"id": k + 1, "x": float(k % 1000), "y": float(k // 1000)} for k in range(n)],
    )
    r = _put(client, mission)
    assert r.status_code == 422 and "GiB" in r.json()["error"]["reason"]


def test_solve_returns_the_real_paths_and_matches_the_cli(seed_client, tmp_path):
    client, _ = seed_client
    _put(client, client.get("/api/mission").json()["mission"])
    job = client.post(
        "/api/solve", json={"solver": "aco", "n_uavs": 4, "objective": "max", "seed": 3}
    ).json()["job"]
    run = _wait(client, job)["result"]["runs"][0]
    assert run["valid"] and len(run["routes"]) == len(run["paths"]) == 4
    problem = Problem.from_instance(read_instance(SEED))
    for route, path in zip(run["routes"], run["paths"]):
        assert path[0] == [1.0, 1.0] and path[-1] == [13.0, 9.0]  # start 1 to end 16
        assert len(path) >= len(route)  # via-points of the grid paths around the bars
    saved = client.post("/api/save", json={"path": "seed.toml"}).json()["path"]
    cli = run_cli(
        "solve", saved, "--solver", "aco", "--uavs", "4", "--objective", "max", "--seed", "3", "--json"
    )
    assert cli.returncode == 0, cli.stderr
    again = json.loads(cli.stdout)
    assert (again["f1"], again["f2"]) == pytest.approx((run["f1"], run["f2"]))
    assert read_instance(saved).content_hash() == problem.instance.content_hash()


def test_front_and_fleet_advice(seed_client):
    client, _ = seed_client
    _put(client, client.get("/api/mission").json()["mission"])
    r = client.post("/api/front", json={"n_uavs": 2}).json()
    assert r["exact"]
    run = _wait(client, r["job"])["result"]["runs"][0]
    points, complete = get_solver("dp").pareto(Problem.from_instance(read_instance(SEED)), 2)
    assert complete and len(run["archive"]) == len(points) >= 1
    assert sorted(a["f2"] for a in run["archive"]) == pytest.approx(sorted(p[1] for p in points))
    job = client.post("/api/fleet", json={"solver": "dp", "objective": "max", "max_uavs": 4}).json()["job"]
    runs = _wait(client, job)["result"]["runs"]
    assert [r["n_uavs"] for r in runs] == [1, 2, 3, 4]
    f2 = [r["f2"] for r in runs]
    assert all(a >= b - 1e-9 for a, b in zip(f2, f2[1:]))  # one more UAV never lengthens the optimum


def test_cancel_and_a_crashing_solver(seed_client, monkeypatch):
    client, planner = seed_client
    _put(client, client.get("/api/mission").json()["mission"])
    monkeypatch.setenv(
        "UAVBENCH_EXTRA_SOLVERS", "test-crash=faulty_solvers:Crash,test-hang=faulty_solvers:Hang"
    )
    monkeypatch.setenv("PYTHONPATH", str(ROOT / "tests"))
    monkeypatch.setitem(registry.SOLVERS, "test-crash", "faulty_solvers:Crash")
    monkeypatch.setitem(registry.SOLVERS, "test-hang", "faulty_solvers:Hang")
    planner.worker.stop()  # the next job starts a worker that sees the test solvers
    job = client.post("/api/solve", json={"solver": "test-hang", "n_uavs": 2, "time_limit": 30}).json()["job"]
    child = _until_in_worker(client, planner, job)
    assert client.post(f"/api/jobs/{job}/cancel").json()["state"] == "cancelled"
    assert client.get(f"/api/jobs/{job}").json()["state"] == "cancelled"
    assert child.poll() is not None and planner.worker.proc is not child  # the hanging child was killed
    job = client.post("/api/solve", json={"solver": "test-crash", "n_uavs": 2}).json()["job"]
    run = _wait(client, job)["result"]["runs"][0]
    assert run["status"] == "error" and "SIGABRT" in run["message"]
    job = client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).json()["job"]
    assert _wait(client, job)["result"]["runs"][0]["valid"]  # a fresh worker took over
    for bad in ({"solver": "nope"}, {"n_uavs": 0}, {"objective": "min"}, {"time_limit": "5"}):
        assert client.post("/api/solve", json=bad).status_code == 422


def test_export_and_add_to_an_experiment(seed_client, tmp_path):
    client, _ = seed_client
    _put(client, client.get("/api/mission").json()["mission"])
    job = client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).json()["job"]
    result = _wait(client, job)["result"]
    routes, v = result["runs"][0]["routes"], result["version"]
    r = client.post("/api/export", json={"routes": routes, "version": v})
    assert r.status_code == 422 and "origin field" in r.json()["error"]["reason"]  # the page's words
    body = {"routes": routes, "origin": [47.0, 8.0, 400.0], "folder": "p", "version": v}
    r = client.post("/api/export", json=body)
    assert r.status_code == 200 and (tmp_path / "p" / "AutoLoad2.plan").is_file()
    r = client.post("/api/export", json=body)
    assert r.status_code == 422 and r.json()["error"]["field"] == "overwrite"  # not without the page's yes
    body["overwrite"] = True
    assert client.post("/api/export", json=body).status_code == 200
    r = client.post("/api/experiment", json={"name": "drawn"}).json()
    assert Path(r["instance"]) == tmp_path / "drawn.toml" and run_cli("check", r["instance"]).returncode == 0
    assert str(tmp_path / "drawn.toml") in Path(r["experiment"]).read_text()
    from benchmark.runner.experiment import load_experiment

    assert load_experiment(r["experiment"])[1]  # `uavbench bench FILE` runs it


# ---------------------------------------------------------------- the page in a real browser


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve(planner):
    """`uavbench plan`'s uvicorn server for the app, in a thread: (server, thread, the one-time link that
    `uavbench plan` would print, for a browser's first visit)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))  # bound here and handed over: no other process can take the port between
    port = sock.getsockname()[1]
    srv = planner_app.server(planner, port)
    thread = threading.Thread(target=srv.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    while not srv.started:
        assert thread.is_alive(), "the planner's server stopped before it started"
        time.sleep(0.05)
    return srv, thread, f"http://127.0.0.1:{port}/?token={planner.login}"


@pytest.fixture
def server(tmp_path):
    planner = Planner(folder=tmp_path)
    planner.warm()
    srv, thread, url = _serve(planner)
    yield url, tmp_path
    srv.should_exit = True
    thread.join(10)


def _link(planner, url: str) -> str:
    """The one-time link `uavbench plan` prints now (the one `url` had is used by the first browser)."""
    return f"{url.split('?')[0]}?token={planner.login}"


def _open(new_context, url):
    """The planner's page in a fresh context of the module's headless Chromium: (page, the page's
    uncaught errors)."""
    page, errors = new_context().new_page(), []
    page.on("pageerror", lambda e: errors.append(str(e)))
    _goto(page, url)
    return page, errors


def _goto(page, link: str) -> None:
    """Open a one-time link as a browser does: it signs in, then moves on to the page's clean address."""
    page.goto(link)
    page.wait_for_url(link.split("?")[0])


def test_build_the_seed_map_by_clicks_solve_and_save(server, new_context):
    url, folder = server
    seed = read_instance(SEED)
    page, errors = _open(new_context, url)
    page.wait_for_function("() => document.querySelectorAll('#solver option').length > 0")
    for field, value in (
        ("#bounds", "0,0,14,10"),
        ("#model", "grid"),
        ("#sizes", "2,4,5,6,8"),
        ("#name", "drawn"),
    ):
        (page.select_option if field == "#model" else page.fill)(field, value)
        page.dispatch_event(field, "change")
    box = page.locator("#map").bounding_box()

    def click(x, y):
        px, py = page.evaluate(
            f"(() => {{ const q = map.latLngToContainerPoint(L.latLng({y}, {x})); return [q.x, q.y] }})()"
        )
        page.mouse.click(box["x"] + px, box["y"] + py)

    def tool(name):
        page.check(f"input[name=tool][value={name}]")

    tool("waypoint")
    for k, (x, y) in enumerate(seed.xy):
        click(x, y)
        page.wait_for_function(f"() => mission.waypoints.length === {k + 1}")  # this click handled
    tool("wall")
    for k, g in enumerate(seed.obstacles):
        coords = list(g.coords)
        click(*coords[0])
        page.wait_for_function("() => layers.draft.getLayers().length === 1")  # the wall's first end
        click(*coords[-1])
        page.wait_for_function(f"() => mission.obstacles.length === {k + 1} && draft.length === 0")
    tool("end")
    click(*seed.xy[seed.end])
    page.wait_for_function(
        "() => document.getElementById('mission-ok').textContent.includes('16 waypoints, 8 obstacles')"
    )
    page.fill("#uavs", "4")
    t0 = time.perf_counter()
    page.click("#solve")
    page.wait_for_function("() => document.getElementById('job').textContent.includes('shown after')")
    shown = time.perf_counter() - t0
    assert page.locator("path.route").count() == 4
    page.click("#front")
    page.wait_for_function("() => document.getElementById('chart-caption').textContent.includes('points')")
    points, _ = get_solver("dp").pareto(Problem.from_instance(seed), 4)
    assert page.locator("circle.front-point").count() == len(points)
    page.locator("circle.front-point").first.click()
    assert page.locator("path.route").count() >= 1
    page.fill("#save-path", "drawn.toml")
    page.click("#save")
    page.wait_for_function("() => document.getElementById('keep').textContent.startsWith('saved')")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "planner.png"))
    assert errors == []
    saved = folder / "drawn.toml"
    assert run_cli("check", saved).returncode == 0
    assert read_instance(saved).content_hash() == seed.content_hash()  # the same mission, by clicks
    a = get_solver("dp").solve(Problem.from_instance(read_instance(saved)), 4, "max", Budget())
    b = get_solver("dp").solve(Problem.from_instance(seed), 4, "max", Budget())
    assert (a.f1, a.f2) == pytest.approx((b.f1, b.f2))
    print(f"planner: routes shown {shown:.2f} s after clicking Solve (aco, seed map, N_v = 4)")


def test_a_running_colony_streams_its_progress(seed_client):
    client, _ = seed_client
    _put(client, client.get("/api/mission").json()["mission"])
    job = client.post(
        "/api/solve", json={"solver": "aco", "n_uavs": 4, "time_limit": 1.5, "iterations": 10**6}
    )
    job = job.json()["job"]
    seen = []
    while (j := client.get(f"/api/jobs/{job}").json())["state"] == "running":
        if j["progress"].get("iterations"):
            seen.append(j["progress"])
        time.sleep(0.05)
    assert j["state"] == "done" and len({s["iterations"] for s in seen}) >= 3  # it moved while we watched
    assert all(s["f2"] >= j["result"]["runs"][0]["f2"] - 1e-9 for s in seen)  # best so far, never better


def test_project_endpoint_round_trips(tmp_path):
    inst = read_instance(ROOT / "instances" / "geo" / "powerline.geojson")
    with _client(Planner(from_instance(inst), inst.origin, tmp_path)) as client:
        geo = client.post("/api/project", json={"to": "geo", "points": inst.xy.tolist()}).json()["points"]
        back = client.post("/api/project", json={"to": "local", "points": geo}).json()["points"]
        assert np.allclose(back, inst.xy, atol=1e-6)
        assert client.post("/api/project", json={"to": "geo", "points": [["a", 1]]}).status_code == 422
    with _client(Planner(from_instance(read_instance(SEED)), folder=tmp_path)) as client:
        assert client.post("/api/project", json={"to": "geo", "points": []}).status_code == 422


def test_a_geographic_mission_is_shown_in_lon_lat(tmp_path, new_context):
    path = ROOT / "instances" / "geo" / "powerline.geojson"
    inst = read_instance(path)
    lonlat = {
        f["properties"]["id"]: f["geometry"]["coordinates"][:2]
        for f in json.loads(path.read_text())["features"]
        if f["geometry"]["type"] == "Point"
    }
    planner = Planner(from_instance(inst), inst.origin, tmp_path)
    srv, thread, url = _serve(planner)
    try:
        page, errors = _open(new_context, url)
        page.wait_for_function("() => layers && layers.waypoints.getLayers().length === 27")
        shown = page.evaluate("layers.waypoints.getLayers().map(m => [m.getLatLng().lng, m.getLatLng().lat])")
        for (lon, lat), w in zip(shown, inst.ids):
            assert (lon, lat) == pytest.approx(lonlat[w], abs=1e-9)  # lon/lat as the file gives them
        page.fill("#uavs", "3")
        page.select_option("#solver", "greedy")
        page.click("#solve")
        page.wait_for_function("() => document.getElementById('job').textContent.includes('shown after')")
        assert page.locator("path.route").count() == 3
        assert errors == []
    finally:
        srv.should_exit = True
        thread.join(10)


def test_a_dynamic_mission_shows_its_dynamic_obstacles(tmp_path, new_context):
    inst = read_instance(Path(__file__).resolve().parents[1] / "instances" / "dynamic" / "dyn-n9-s1.toml")
    planner = Planner(from_instance(inst), folder=tmp_path)
    srv, thread, url = _serve(planner)
    try:
        page, errors = _open(new_context, url)
        page.wait_for_selector("path.obstacle")
        dashed = page.locator("path.obstacle[stroke-dasharray]")
        assert dashed.count() == len(inst.dynamic) and not errors
        assert page.locator("path.obstacle").count() == len(inst.obstacles) + len(inst.dynamic)
    finally:
        srv.should_exit = True
        thread.join(10)
