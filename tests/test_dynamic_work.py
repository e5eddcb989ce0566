"""Dynamic missions with many obstacle windows, over every command that builds time-dependent legs
(`solve`, `bench`, `front`, `bound`, the planner's solve API). SIPP's searches, the leg tables and the
validator find windows by binary search, so tens of thousands of windows over a cell cost what the
path meets, not their count (a SIPP search used to push every window of a node next to a free one,
each after a linear scan of its conflicts: minutes for one leg); what does grow with the windows, the
conflict intervals of every near node and move, is estimated from the file and refused in one line
before any of it is built."""

import json
import sqlite3

import pytest
from conftest import run_cli
from fastapi.testclient import TestClient

from benchmark.library.readers import read_instance
from benchmark.planner.app import Planner, cookie_name, create_app
from benchmark.planner.mission import from_instance
from solvers.costs.sipp import MAX_PASSES, state_estimate

pytestmark = pytest.mark.xdist_group("planner")  # the planner's worker process, one per app


def _mission(windows: int, period: float, bounds=(20, 20), square=(9, 11)) -> str:
    """A square blinking `windows` times (1 s present, then period - 1 s absent) in the middle of the
    map, with legs across it. A period under 2 s leaves gaps shorter than a move (1 s, or 1.41 s on a
    diagonal at 1 m/s): no move crosses the square until its last window closes."""
    active = ", ".join(f"[{period * k + 0.5}, {period * k + 1.5}]" for k in range(windows))
    (x1, y1), (a, b) = bounds, square
    return f"""\
name = "windows"
waypoints = [{{id = 1, x = 1, y = 1}}, {{id = 2, x = {x1 - 1}, y = {y1 / 2}}},
             {{id = 3, x = {x1 / 2}, y = {y1 - 1}}}, {{id = 4, x = {x1 - 1}, y = {y1 - 1}}}]
obstacles = [{{points = [[{a}, {a}], [{b}, {a}], [{b}, {b}], [{a}, {b}]], active = [{active}]}}]
[depots]
start = 1
end = 1
[map]
model = "grid"
bounds = [0, 0, {x1}, {y1}]
resolution = 1.0
[fleet]
sizes = [2]
speed = 1.0
"""


MISSIONS = {
    "waits": lambda: _mission(20_000, 2.0),  # a UAV may cross between two windows
    "blinks": lambda: _mission(20_000, 1.5),  # it may not: around, or after the last window
}
# passes over nodes beyond MAX_PASSES: a large square over a fine map (few windows), or many windows
REFUSED = {
    "large": lambda: _mission(30, 2.0, (1000, 1000), (50, 950)),
    "many": lambda: _mission(6_000, 2.0, (100, 100), (20, 80)),
}


def _write(tmp_path, text: str):
    path = tmp_path / "m.toml"
    path.write_text(text)
    return path


def _one_line(r, *expected):
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    for text in expected:
        assert text in r.stderr, r.stderr


def _experiment(tmp_path, mission, solvers: str):
    exp = tmp_path / "e.toml"
    exp.write_text(f'name = "e"\n[[group]]\ninstances = ["{mission}"]\nfleet = [2]\nsolvers = [{solvers}]\n')
    return exp


@pytest.mark.parametrize("kind", sorted(MISSIONS))
def test_solve_and_front_answer_a_mission_of_many_windows(kind, tmp_path):
    path = _write(tmp_path, MISSIONS[kind]())
    for solver in ("greedy", "aco", "dp", "ortools"):
        budget = ["--param", "solution_limit=20"] if solver == "ortools" else []  # not its whole second
        r = run_cli("solve", path, "--solver", solver, "--uavs", "2", "--objective", "max",
                    "--iterations", "3", "--time-limit", "1", *budget, "--json")  # fmt: skip
        assert r.returncode == 0, r.stderr
        out = json.loads(r.stdout)
        assert out["valid"] and out["violations"] == [] and out["f2"] > 0, (solver, out["violations"][:3])
    r = run_cli("front", path, "--uavs", "2", "--solver", "dp", "--time-limit", "30", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["front"]
    # certified bounds bound distances, not times: refused on one line, before any leg is built
    _one_line(run_cli("bound", path, "--uavs", "2"), str(path), "dynamic")


def test_bench_stores_valid_runs_of_a_mission_of_many_windows(tmp_path):
    path = _write(tmp_path, MISSIONS["blinks"]())
    exp = _experiment(tmp_path, path, '{name = "greedy"}, {name = "dp"}, {name = "aco", iterations = 3}')
    r = run_cli("bench", exp, "--results", tmp_path / "r", "--no-progress")
    assert r.returncode == 0, r.stderr
    with sqlite3.connect(tmp_path / "r" / "e.sqlite") as db:
        rows = db.execute("SELECT solver, status, valid FROM results").fetchall()
    assert sorted(solver for solver, _, _ in rows) == ["aco", "dp", "greedy"]
    assert all(valid == 1 and status in ("optimal", "feasible") for _, status, valid in rows), rows


def test_the_planner_solves_a_mission_of_many_windows(tmp_path):
    planner = Planner(from_instance(read_instance(_write(tmp_path, MISSIONS["waits"]()))), folder=tmp_path)
    app = create_app(planner)
    with TestClient(app, base_url="http://127.0.0.1", headers=_page(planner)) as client:
        assert client.get("/api/mission").json()["check"]["ok"]
        job = client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).json()["job"]
        j = _wait(client, job)
        run = j["result"]["runs"][0]
        assert run["valid"] and len(run["routes"]) == 2, j


def _page(planner) -> dict:
    """What the planner's page sends: its header token and the cookie."""
    return {"X-Uavbench-Token": planner.token, "Cookie": f"{cookie_name(None)}={planner.cookie}"}


def _wait(client, job):
    import time

    deadline = time.monotonic() + 120
    while (j := client.get(f"/api/jobs/{job}").json())["state"] == "running":
        assert time.monotonic() < deadline, "the job did not end"
        time.sleep(0.02)
    return j


@pytest.mark.parametrize("kind", sorted(REFUSED))
def test_every_command_refuses_too_much_work_before_it(kind, tmp_path):
    path = _write(tmp_path, REFUSED[kind]())
    assert state_estimate(read_instance(path))[1] > MAX_PASSES
    expected = (f"{path}: obstacles: the time-dependent grid", "fewer windows or a coarser map.resolution")
    for args in (
        ["check", path],
        ["solve", path, "--solver", "greedy", "--uavs", "2"],
        ["solve", path, "--solver", "ortools", "--uavs", "2", "--time-limit", "1"],
        ["front", path, "--uavs", "2", "--solver", "dp"],
        ["bound", path, "--uavs", "2"],
    ):
        _one_line(run_cli(*args), *expected)
    r = run_cli("bench", _experiment(tmp_path, path, '{name = "greedy"}'), "--results", tmp_path / "r")
    _one_line(r, *expected)  # at load: no job runs, nothing is stored
    assert not (tmp_path / "r" / "e.sqlite").exists()
    planner = Planner(from_instance(read_instance(path)), folder=tmp_path)
    app = create_app(planner)
    with TestClient(app, base_url="http://127.0.0.1", headers=_page(planner)) as client:
        check = client.get("/api/mission").json()["check"]
        assert not check["ok"] and check["error"]["field"] == "obstacles", check
        assert "fewer windows" in check["error"]["reason"]
        assert client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).status_code == 422
