"""A file's metric is its cost model's: missions in TSPLIB ATT, GEO or a TOML `metric = "nint"` solve
valid. Their legs are straight lines, but a leg's cost follows the metric's formula, not the line's length,
so the validator does not compare the two there (it does for real Euclidean costs)."""

import json

import pytest
from conftest import DATA, run_cli

BURMA14 = """NAME: burma14
TYPE: TSP
DIMENSION: 14
EDGE_WEIGHT_TYPE: GEO
NODE_COORD_SECTION
1 16.47 96.10
2 16.47 94.44
3 20.09 92.54
4 22.39 93.37
5 25.23 97.24
6 22.00 96.05
7 20.47 97.02
8 17.20 96.29
9 16.30 97.38
10 14.05 98.12
11 16.53 97.38
12 21.52 95.59
13 19.41 97.13
14 20.09 94.55
EOF
"""

NINT = """
name = "nint"
waypoints = [
  {id = 1, x = 0, y = 0}, {id = 2, x = 10.4, y = 0}, {id = 3, x = 5, y = 5.3}, {id = 4, x = 10, y = 10},
  {id = 5, x = 0.2, y = 9.6}, {id = 6, x = 3.3, y = 7.1},
]
[depots]
start = 1
end = 1
[fleet]
sizes = [3]
[map]
model = "euclidean"
metric = "nint"
"""


def _mission(fmt, tmp_path):
    if fmt == "att":
        return DATA / "att532_3.txt"
    path = tmp_path / ("burma14.tsp" if fmt == "geo" else "nint.toml")
    path.write_text(BURMA14 if fmt == "geo" else NINT)
    return path


@pytest.mark.parametrize("fmt", ["att", "geo", "nint"])
@pytest.mark.parametrize("solver", ["greedy", "aco"])
def test_missions_in_every_metric_solve_valid(fmt, solver, tmp_path):
    r = run_cli("solve", _mission(fmt, tmp_path), "--solver", solver, "--uavs", "3", "--objective", "max",
                "--iterations", "5", "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["valid"] and out["violations"] == [], out["violations"][:3]


def test_real_euclidean_legs_are_still_measured(tmp_path):
    """The same file in the exact metric: the validator compares each leg's line with its cost (and a
    cost model that lied about them would be caught), so the check is skipped only where it cannot hold."""
    from benchmark.library.readers import read_instance
    from solvers.problem import Problem

    path = tmp_path / "exact.toml"
    path.write_text(NINT.replace('metric = "nint"', 'metric = "exact"'))
    assert Problem.from_instance(read_instance(path)).costs.lengths
    path = _mission("nint", tmp_path)
    assert not Problem.from_instance(read_instance(path)).costs.lengths
