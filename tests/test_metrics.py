"""Every metric a reader accepts solves valid with every solver, and the validator checks every leg's cost
in it: the path's length in `exact`, the metric's formula on the two waypoints in TSPLIB's rounded and
spherical ones (`solvers.costs.metrics`, which the cost model's matrix uses too). A metric no reader
supports is refused in one line when the file is read."""

import json

import numpy as np
import pytest
from conftest import DATA, ROOT, run_cli

from benchmark.library.readers import read_instance
from solvers.interface import Budget
from solvers.problem import Problem
from solvers.registry import get_solver
from solvers.validator import validate

# (latitude, longitude) as DDD.MM for GEO (burma14's first seven nodes), plain metres for the others
GEO_XY = [(16.47, 96.10), (16.47, 94.44), (20.09, 92.54), (22.39, 93.37), (25.23, 97.24), (22.00, 96.05),
          (20.47, 97.02)]  # fmt: skip
PLANE_XY = [(0, 0), (1040.4, 0), (503, 531.7), (1000, 1000), (20.2, 960.6), (333.3, 712.1), (777, 222.5)]


def _toml(metric: str) -> str:
    xy = GEO_XY if metric == "geo" else PLANE_XY
    points = ", ".join(f"{{id = {k}, x = {x}, y = {y}}}" for k, (x, y) in enumerate(xy, 1))
    return f"""
name = "{metric}"
waypoints = [{points}]
[depots]
start = 1
end = 1
[fleet]
sizes = [3]
[map]
model = "euclidean"
metric = "{metric}"
"""


def _tsplib(kind: str) -> str:
    xy = GEO_XY if kind == "GEO" else PLANE_XY
    nodes = "\n".join(f"{k} {x} {y}" for k, (x, y) in enumerate(xy, 1))
    head = f"NAME: t\nTYPE: TSP\nDIMENSION: {len(xy)}\nEDGE_WEIGHT_TYPE: {kind}\n"
    return f"{head}NODE_COORD_SECTION\n{nodes}\nEOF\n"


def _mtsp(kind: str) -> str:
    xy = GEO_XY if kind == "GEO" else PLANE_XY
    return f"t {kind} {len(xy)} 3\n" + "\n".join(f"{k} {x} {y}" for k, (x, y) in enumerate(xy, 1)) + "\n"


# every (reader, metric) the readers accept; a geographic mission is projected to metres (exact)
FILES = {
    "toml-exact": ("m.toml", _toml("exact"), "exact"),
    "toml-nint": ("m.toml", _toml("nint"), "nint"),
    "toml-att": ("m.toml", _toml("att"), "att"),
    "toml-geo": ("m.toml", _toml("geo"), "geo"),
    "tsp-EUC_2D": ("m.tsp", _tsplib("EUC_2D"), "exact"),
    "tsp-ATT": ("m.tsp", _tsplib("ATT"), "att"),
    "tsp-GEO": ("m.tsp", _tsplib("GEO"), "geo"),
    "txt-EUC_2D": ("m.txt", _mtsp("EUC_2D"), "exact"),
    "txt-ATT": ("m.txt", _mtsp("ATT"), "att"),
    "txt-GEO": ("m.txt", _mtsp("GEO"), "geo"),
    "geojson": (None, ROOT / "instances" / "geo" / "powerline.geojson", "exact"),
}


def _file(key, tmp_path):
    name, text, metric = FILES[key]
    if name is None:
        return text, metric
    path = tmp_path / name
    path.write_text(text)
    return path, metric


def _solve(problem, solver, n_uavs=3, objective="max"):
    budget = {"aco": Budget(iterations=10), "aco-ls": Budget(iterations=10), "greedy": Budget()}
    return get_solver(solver).solve(problem, n_uavs, objective, budget.get(solver, Budget(time_limit=0.3)))


def _leg(routes):
    """A leg the routes fly between two different waypoints."""
    return next((a, b) for r in routes for a, b in zip(r, r[1:]) if a != b)


@pytest.mark.parametrize("key", sorted(FILES))
def test_every_reader_and_metric_solves_valid_and_a_changed_cost_is_caught(key, tmp_path):
    path, metric = _file(key, tmp_path)
    problem = Problem.from_instance(read_instance(path))
    assert problem.instance.metric == metric
    result = _solve(problem, "greedy")
    rep = validate(problem, result.routes, 3, result.f1, result.f2)
    assert rep.valid, rep.violations[:3]
    a, b = _leg(result.routes)
    problem.matrix[a, b] += 1.0  # one leg's cost changed: the validator recomputes it from the waypoints
    rep = validate(problem, result.routes, 3)
    ids = problem.ids
    assert any(v.startswith(f"leg {ids[a]}->{ids[b]}: ") for v in rep.violations), rep.violations


SOLVERS = ["greedy", "aco", "aco-ls", "ortools", "dp", "ilp-highs", "lkh", "pyvrp"]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("metric", ["exact", "nint", "att", "geo"])
def test_every_metric_solves_valid_with_every_solver(metric, solver, tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(_toml(metric))
    problem = Problem.from_instance(read_instance(path))
    for objective in ("max", "sum"):
        result = _solve(problem, solver, objective=objective)
        assert result.routes, result.info
        rep = validate(problem, result.routes, 3, result.f1, result.f2)
        assert rep.valid, rep.violations[:3]
    truth = problem.matrix.copy()
    assert np.array_equal(truth, truth.T) and (np.diag(truth) == 0).all()


@pytest.mark.parametrize("metric", ["exact", "nint", "att", "geo"])
def test_an_idle_uav_must_cost_nothing(metric, tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(_toml(metric))
    problem = Problem.from_instance(read_instance(path))
    routes = [[0, *problem.tasks, 0], [0, 0], [0, 0]]
    assert validate(problem, routes, 3).valid
    problem.matrix[0, 0] = 1.0
    assert validate(problem, routes, 3).violations == ["leg 1->1: staying at a waypoint costs 1, not 0"]


@pytest.mark.parametrize("m", [3, 5, 10, 20])
def test_shipped_att532_missions_validate(m):
    problem = Problem.from_instance(read_instance(ROOT / "instances" / "mils" / f"att532_{m}.txt"))
    result = get_solver("greedy").solve(problem, m, "max")
    rep = validate(problem, result.routes, m, result.f1, result.f2)
    assert rep.valid, rep.violations[:3]


def test_the_cli_answers_att_valid():
    r = run_cli("solve", DATA / "att532_3.txt", "--solver", "aco", "--uavs", "3", "--objective", "max",
                "--iterations", "5", "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["valid"] and out["violations"] == [], out["violations"][:3]


UNSUPPORTED = [
    ("m.tsp", _tsplib("CEIL_2D"), "EDGE_WEIGHT_TYPE: 'CEIL_2D' not supported (supported: EUC_2D, ATT, GEO)"),
    ("m.tsp", _tsplib("MAN_2D"), "EDGE_WEIGHT_TYPE: 'MAN_2D' not supported"),
    ("m.tsp", _tsplib("MAX_2D"), "EDGE_WEIGHT_TYPE: 'MAX_2D' not supported"),
    ("m.tsp", _tsplib("EUC_3D"), "EDGE_WEIGHT_TYPE: 'EUC_3D' not supported"),
    (
        "m.tsp",
        "NAME: e\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\nEDGE_WEIGHT_FORMAT: FULL_MATRIX\n"
        "EDGE_WEIGHT_SECTION\n0 1 2\n1 0 3\n2 3 0\nEOF\n",
        "EDGE_WEIGHT_TYPE: 'EXPLICIT' not supported",
    ),
    ("m.tsp", _tsplib("ATT").replace("EDGE_WEIGHT_TYPE: ATT\n", ""), "EDGE_WEIGHT_TYPE: missing"),
    ("m.txt", _mtsp("CEIL_2D"), "header: DIST 'CEIL_2D' not supported (supported: EUC_2D, ATT, GEO)"),
    ("m.toml", _toml("att").replace('"att"', '"ceil"'), "map.metric: input should be"),
    (
        "m.toml",
        _toml("nint").replace('model = "euclidean"', 'model = "visibility"'),
        "map.metric: 'nint' is a metric of the euclidean model; visibility measures real lengths",
    ),
]


@pytest.mark.parametrize("name, text, message", UNSUPPORTED)
def test_an_unsupported_metric_is_refused_when_read(name, text, message, tmp_path):
    path = tmp_path / name
    path.write_text(text)
    r = run_cli("check", path)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.startswith(f"{path}: {message}") and r.stderr.count("\n") == 1, r.stderr


def test_another_model_does_not_replace_the_files_metric(tmp_path):
    """`--model grid` or `models = ["visibility"]` would measure real lengths where the file says ATT:
    refused, on the command line and when an experiment is loaded."""
    r = run_cli("solve", DATA / "att532_3.txt", "--model", "grid", "--solver", "greedy", "--uavs", "3")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "map.metric: the att metric is the euclidean model's; grid measures real lengths" in r.stderr
    exp = tmp_path / "e.toml"
    group = [
        f'instances = ["{DATA / "att532_3.txt"}"]',
        'models = ["visibility"]',
        'solvers = [{name = "greedy"}]',
    ]
    exp.write_text("\n".join(['name = "e"', "[[group]]", *group, ""]))
    r = run_cli("bench", exp, "--results", tmp_path / "r.sqlite")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "group[0].models: " in r.stderr and "map.metric: the att metric" in r.stderr, r.stderr
