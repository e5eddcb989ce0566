"""Solver parameters that are data about one mission (`Solver.data_params`: `warm_start` routes of `bnp` and
`ilp-*`) are checked when an experiment loads, against every instance, model and fleet size of their
group, by the check the solve itself makes (`solvers.starts.check_start`, the validator): a bad one is
one line and exit 2 before any job runs, and the same reason as `uavbench solve` gives."""

import json

import pytest
from conftest import run_cli

# five waypoints on a line, start index 0, end index 4, tasks 1 to 3; 3 s at 20 m/s = 60 m per UAV
LINE = """
name = "line"
waypoints = [{id = 1, x = 0, y = 0}, {id = 2, x = 10, y = 0}, {id = 3, x = 20, y = 0},
             {id = 4, x = 30, y = 0}, {id = 5, x = 40, y = 0}]
[depots]
start = 1
end = 5
[fleet]
sizes = [2]
speed = 20.0
max_flight_time = 3.0
[map]
model = "euclidean"
"""
GOOD = [[0, 1, 2, 4], [0, 3, 4]]


def _experiment(tmp_path, solver: str, warm, fleet=(2,), name="warm") -> object:
    (tmp_path / "line.toml").write_text(LINE)
    path = tmp_path / f"{name}.toml"
    params = f"{{ warm_start = [{json.dumps(warm)}] }}"  # a list value is a grid: routes are its one value
    path.write_text(
        f'name = "{name}"\n[[group]]\ninstances = ["line.toml"]\nfleet = {list(fleet)}\n'
        f'solvers = [{{ name = "greedy" }}, {{ name = "{solver}", time_limit = 5.0, params = {params} }}]\n'
    )
    return path


BAD = [  # (kind, routes, fleet, the reason's words)
    ("unknown waypoint", [[0, 99, 4], [0, 1, 2, 3, 4]], (2,), "an index beyond the 5 waypoints (0 to 4)"),
    ("task twice", [[0, 1, 2, 4], [0, 2, 3, 4]], (2,), "waypoint 3 visited 2 times"),
    ("task missing", [[0, 1, 4], [0, 2, 4]], (2,), "waypoint 4 visited 0 times"),
    ("flight limit", [[0, 3, 1, 4], [0, 2, 4]], (2,), "UAV 1: flight time 4 s (80 m) exceeds"),
    ("depot inside", [[0, 1, 0, 2, 4], [0, 3, 4]], (2,), "depot 1 visited inside a route"),
    ("not from the depot", [[1, 2, 4], [0, 3, 4]], (2,), "UAV 1: route must run from depot 1 to depot 5"),
    ("too many routes", [[0, 1, 4], [0, 2, 4], [0, 3, 4]], (2,), "3 routes for 2 UAVs"),
    ("wrong N_v of the grid", GOOD, (2, 3), "2 routes for 3 UAVs"),
]


@pytest.mark.parametrize("kind, routes, fleet, why", BAD, ids=[b[0] for b in BAD])
def test_a_bad_warm_start_is_refused_when_the_experiment_loads(kind, routes, fleet, why, tmp_path):
    exp = _experiment(tmp_path, "bnp", routes, fleet)
    r = run_cli("bench", exp, "--results", tmp_path / "r", "--no-progress")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    m = fleet[-1]
    expected = (
        f"{exp}: group[0].solvers[1].params.warm_start: {tmp_path / 'line.toml'} (euclidean model, "
        f"N_v = {m}): not a solution of this mission: {why}"
    )
    assert r.stderr.startswith(expected), r.stderr
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())  # no store written
    # the solve checks the same routes with the same function: the same reason
    solve = run_cli("solve", tmp_path / "line.toml", "--solver", "ilp-highs", "--uavs", str(m),
                    "--objective", "max", "--param", f"warm_start={json.dumps(routes)}")  # fmt: skip
    assert solve.returncode == 2 and solve.stderr.count("\n") == 1, solve.stderr
    assert f"ilp-highs: warm_start: not a solution of this mission: {why}" in solve.stderr


def test_a_grid_of_warm_starts_names_the_bad_one(tmp_path):
    (tmp_path / "line.toml").write_text(LINE)
    exp = tmp_path / "grid.toml"
    grid = json.dumps([GOOD, "greedy", [[0, 1, 4], [0, 2, 4]]])
    exp.write_text(
        f'name = "grid"\n[[group]]\ninstances = ["line.toml"]\n'
        f'solvers = [{{ name = "ilp-highs", params = {{ warm_start = {grid} }} }}]\n'
    )
    r = run_cli("bench", exp, "--results", tmp_path / "r", "--no-progress")
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "group[0].solvers[0].params.warm_start[2]: " in r.stderr and "visited 0 times" in r.stderr


def test_a_good_warm_start_is_accepted_and_used(tmp_path, monkeypatch):
    from benchmark.runner import jobs
    from benchmark.runner.experiment import load_experiment
    from solvers import starts

    exp = _experiment(tmp_path, "ilp-highs", GOOD)
    _, loaded = load_experiment(exp)
    (job,) = [j for j in loaded if j.solver == "ilp-highs"]
    assert job.params == {"warm_start": GOOD}
    seen = []
    check = starts.check_start
    monkeypatch.setattr(starts, "check_start", lambda *a: (seen.append((a[1].n, a[3])), check(*a))[1])
    out = jobs.execute(job.to_dict())  # in this process: the start's check is seen on this mission
    assert (5, GOOD) in seen
    assert out["status"] == "optimal" and out["valid"], out
    r = run_cli("bench", exp, "--results", tmp_path / "r", "--no-progress")
    assert r.returncode == 0, (r.stdout, r.stderr)
    assert (tmp_path / "r" / "warm.sqlite").is_file()
