import numpy as np
import pytest
from conftest import DATA, SEED, SMALL

from benchmark.library.readers import read_instance
from benchmark.library.schema import RANGES
from solvers.errors import InputError
from solvers.problem import Problem


def test_seed_map_reads_as_the_paper_gives_it():
    inst = read_instance(SEED)
    assert inst.n == 16 and inst.ids == tuple(range(1, 17))
    assert (inst.ids[inst.start], inst.ids[inst.end]) == (1, 16) and not inst.closed
    assert inst.xy[inst.index_of(5)].tolist() == [13, 7]
    assert len(inst.obstacles) == 8 and inst.obstacles[1].geom_type == "Point"  # bar (5, 5, 6)
    assert inst.fleet.sizes == (2, 4, 5, 6, 8) and inst.fleet.speed == 20 and inst.fleet.altitude == 15
    assert inst.bounds == (0, 0, 14, 10) and inst.resolution == 1


def test_all_obstacle_kinds_and_references(write_toml):
    path = write_toml(
        SMALL.replace(
            "obstacles = [{from = [5, -2], to = [5, 2]}]",
            "obstacles = [{from = [5, -2], to = [5, 2]}, {points = [[2, 7], [3, 7], [3, 8]]}, "
            "{x_from = 6, x_to = 8, y = 8}]",
        )
        + """
[[reference]]
objective = "max"
n_uavs = 2
value = 12.5
proven = true
source = "hand"
"""
    )
    inst = read_instance(path)
    assert [g.geom_type for g in inst.obstacles] == ["LineString", "Polygon", "LineString"]
    assert inst.references[0].value == 12.5 and inst.references[0].proven


def test_tsplib_reader_gives_a_closed_tour_instance():
    inst = read_instance(DATA / "eil51.tsp")
    assert inst.n == 51 and inst.closed and inst.ids[inst.start] == 1
    assert inst.model == "euclidean" and inst.metric == "exact" and not inst.obstacles
    assert inst.xy[0].tolist() == [37, 52]


@pytest.mark.parametrize(
    "file, n, m, metric", [("mtsp51_3.txt", 51, 3, "exact"), ("att532_3.txt", 532, 3, "att")]
)
def test_mtsp_text_reader(file, n, m, metric):
    inst = read_instance(DATA / file)
    assert inst.n == n and inst.fleet.sizes == (m,) and inst.metric == metric and inst.closed


def _bad(write_toml, old, new, name="case.toml"):
    assert old in SMALL, old
    return write_toml(SMALL.replace(old, new), name)


BAD = [
    # (what, old text, new text, expected field, expected reason fragment)
    ("malformed TOML", 'name = "small"', 'name = "small', "", "line 1"),
    ("missing field", 'name = "small"\n', "", "name", "missing field"),
    ("unknown field", "resolution = 1.0", "resolutoin = 1.0", "map.resolutoin", "unknown field"),
    ("wrong type", "resolution = 1.0", 'resolution = "1"', "map.resolution", "valid number"),
    (
        "duplicate id",
        "{id = 3, x = 5, y = 5}",
        "{id = 2, x = 5, y = 5}",
        "waypoints[id=2]",
        "duplicate waypoint id",
    ),
    ("depot not a waypoint", "end = 4", "end = 9", "depots.end", "waypoint 9 is not among the waypoints"),
    (
        "outside bounds",
        "{id = 3, x = 5, y = 5}",
        "{id = 3, x = 50, y = 5}",
        "waypoints[id=3]",
        "outside map.bounds",
    ),
    (
        "on an obstacle",
        "{id = 3, x = 5, y = 5}",
        "{id = 3, x = 5, y = 1}",
        "waypoints[id=3]",
        "lies on an obstacle",
    ),
    (
        "within clearance",
        "resolution = 1.0",
        "resolution = 1.0\nclearance = 3.5",
        "waypoints[id=3]",
        "within clearance 3.5 m",
    ),
    (
        "zero resolution",
        "resolution = 1.0",
        "resolution = 0.0",
        "map.resolution",
        "outside the physical range [0.001, 100000] m",
    ),
    (
        "negative speed",
        "speed = 10.0",
        "speed = -1.0",
        "fleet.speed",
        "-1 is outside the physical range [0.01, 300] m/s",
    ),
    ("fleet size 0", "sizes = [1, 2]", "sizes = [0, 2]", "fleet.sizes", "at least 1"),
    (
        "degenerate polygon",
        "{from = [5, -2], to = [5, 2]}",
        "{points = [[1, 1], [2, 2], [3, 3]]}",
        "obstacles[0].points",
        "degenerate polygon",
    ),
    (
        "bowtie polygon",
        "{from = [5, -2], to = [5, 2]}",
        "{points = [[1, 1], [3, 3], [3, 1], [1, 3]]}",
        "obstacles[0].points",
        "degenerate polygon",
    ),
    (
        "unknown obstacle",
        "{from = [5, -2], to = [5, 2]}",
        "{centre = [5, 2]}",
        "obstacles[0]",
        "an obstacle needs",
    ),
    (
        "empty waypoints",
        "waypoints = [\n  {id = 1, x = 0, y = 0}, {id = 2, x = 10, y = 0}, {id = 3, x = 5, y = 5}, "
        "{id = 4, x = 10, y = 10},\n]",
        "waypoints = []",
        "waypoints",
        "empty waypoint list",
    ),
    (
        "grid too large",
        "bounds = [-1, -3, 11, 11]\nresolution = 1.0",
        "bounds = [-1, -3, 1e7, 1e7]\nresolution = 0.01",
        "map.resolution",
        "would fit",
    ),
]


@pytest.mark.parametrize("what, old, new, field, reason", BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_file_field_and_reason(write_toml, what, old, new, field, reason):
    path = _bad(write_toml, old, new)
    with pytest.raises(InputError) as err:
        Problem.from_instance(read_instance(path), cache=False)
    msg = str(err.value)
    assert msg.startswith(f"{path}: "), msg
    assert err.value.field == field, msg
    assert reason in msg, msg
    assert "\n" not in msg


def test_unreachable_waypoint_is_named(write_toml):
    # waypoint 3 at (5, 5) inside a closed ring of walls: neither model may slip through a corner
    ring = ", ".join(
        f"{{from = [{a}], to = [{b}]}}"
        for a, b in (("4, 4", "6, 4"), ("6, 4", "6, 6"), ("6, 6", "4, 6"), ("4, 6", "4, 4"))
    )
    for model in ("grid", "visibility"):
        path = write_toml(
            SMALL.replace("{from = [5, -2], to = [5, 2]}", ring).replace(
                'model = "grid"', f'model = "{model}"'
            )
        )
        with pytest.raises(InputError, match=r"waypoints\[id=3\]: unreachable from start depot 1"):
            Problem.from_instance(read_instance(path), cache=False)


BAD_FILES = [
    ("missing.toml", None, "no such file"),
    ("dir.toml", "DIR", "not a regular file \\(a folder\\)"),
    ("bin.toml", b"\xff\xfe\x00", "not UTF-8"),
    ("x.csv", b"", "unsupported file type"),
    ("bad.txt", b"foo EUC_2D 3\n1 0 0\n2 x 1\n", "not a number"),
    ("head.txt", b"foo EUC_2D three\n1 0 0\n", "expected `name DIST"),
    ("bad.tsp", b"NAME: x\nEDGE_WEIGHT_TYPE: MAN_2D\nNODE_COORD_SECTION\n1 0 0\nEOF\n", "MAN_2D"),
]


@pytest.mark.parametrize("name, content, reason", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_files(tmp_path, name, content, reason):
    path = tmp_path / name
    if content == "DIR":
        path.mkdir()
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=reason) as err:
        read_instance(path)
    assert str(err.value).startswith(str(path))


def test_waypoint_off_the_lattice_gets_a_straight_connector(write_toml):
    inst = read_instance(write_toml(SMALL.replace("{id = 3, x = 5, y = 5}", "{id = 3, x = 5.3, y = 5.2}")))
    p = Problem.from_instance(inst, cache=False)
    path = p.costs.path(2, 3)
    assert np.allclose(path[0], [5.3, 5.2]) and np.allclose(path[1], [5, 5])
    assert np.isclose(p.matrix[2, 3], np.hypot(0.3, 0.2) + 5 * np.sqrt(2))


def _with(field: str, value: float) -> str:
    """SMALL with one physical field set (a battery, so that the power model is used too)."""
    text = SMALL.replace("speed = 10.0", "speed = 10.0\nbattery_wh = 50.0")
    section, key = field.rsplit(".", 1)
    line = f"{key} = {value!r}"
    if section == "map" or section == "fleet":
        keys = {"resolution": "resolution = 1.0", "speed": "speed = 10.0", "battery_wh": "battery_wh = 50.0"}
        if key in keys:
            return text.replace(keys[key], line)
        return text.replace(f"[{section}]\n", f"[{section}]\n{line}\n")
    return text + f"[fleet.airframe]\n{line}\n"


@pytest.mark.parametrize("field", sorted(RANGES))
def test_every_physical_number_has_a_range_with_its_unit_and_its_extremes_solve(write_toml, field):
    """Values that pass "> 0" but break arithmetic later (1e-300, 1e300, 1e308) are refused with the unit;
    the ends of each range read, cost, solve and validate to finite numbers (or refuse with one line)."""
    from solvers.interface import Budget
    from solvers.registry import get_solver
    from solvers.validator import validate

    lo, hi, unit = RANGES[field]
    for value in (1e-300, 1e300, 1e308, -1e308, lo * 0.5 - 1, hi * 2 + 1):
        if lo <= value <= hi:
            continue
        with pytest.raises(InputError) as err:
            read_instance(write_toml(_with(field, value)))
        assert err.value.field == field and f"physical range [{lo:g}, {hi:g}] {unit}" in str(err.value)
    for value in (lo, hi):
        try:
            problem = Problem.from_instance(read_instance(write_toml(_with(field, value))), cache=False)
            result = get_solver("greedy").solve(problem, 2, "max", Budget(iterations=1))
        except InputError as e:  # refused on one line
            assert "\n" not in str(e)
            continue
        if not result.routes:  # e.g. a battery too small for any route
            assert result.status == "infeasible", (field, value, result.status)
            continue
        check = validate(problem, result.routes, 2)
        assert np.isfinite(problem.matrix[np.isfinite(problem.matrix)]).all()
        assert check.f1 is None or np.isfinite(check.f1), (field, value, check)
