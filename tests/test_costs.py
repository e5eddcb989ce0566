import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
import shapely
from conftest import DATA, SEED, SMALL

from benchmark.library.readers import read_instance
from benchmark.perf import random_obstacle_map
from solvers import costs as costs_module
from solvers.costs.euclidean import distance_matrix
from solvers.costs.geometry import Obstacles, polyline_segments
from solvers.costs.grid import Grid, GridCosts, astar_matrix, dijkstra_matrix
from solvers.problem import Problem


@pytest.fixture(scope="module")
def seed():
    return read_instance(SEED)


def test_seed_start_to_end_matches_the_issue(seed):
    grid = Problem.from_instance(seed, "grid").matrix
    vis = Problem.from_instance(seed, "visibility").matrix
    assert grid[seed.start, seed.end] == pytest.approx(8 * math.sqrt(2) + 4, abs=1e-9)  # 15.3137
    assert vis[seed.start, seed.end] == pytest.approx(math.hypot(12, 8), abs=1e-9)  # 14.4222


def test_visibility_never_longer_than_grid_and_not_shorter_than_straight(seed):
    grid = Problem.from_instance(seed, "grid").matrix
    vis = Problem.from_instance(seed, "visibility").matrix
    eu = Problem.from_instance(seed, "euclidean").matrix
    assert np.all(vis <= grid + 1e-9)
    assert np.all(eu <= vis + 1e-9)
    assert np.any(vis > eu + 1e-6)  # the bars do get in the way somewhere
    assert np.allclose(vis, vis.T) and np.allclose(grid, grid.T)


@pytest.mark.parametrize("clearance", [0.0, 1.5])
def test_astar_equals_dijkstra_everywhere(seed, clearance):
    inst = random_obstacle_map(25, 12, 80.0, seed=3)
    for case in (seed, inst):
        obstacles = Obstacles(case.obstacles, clearance)
        grid = Grid.build(case.bounds, 1.0, obstacles)
        nodes = grid.nearest_node(case.xy)
        a, d = astar_matrix(grid, nodes), dijkstra_matrix(grid, nodes)
        assert np.allclose(a, d, rtol=0, atol=1e-9)
    assert GridCosts.compute(seed, method="astar")["matrix"] == pytest.approx(
        GridCosts.compute(seed, method="dijkstra")["matrix"], abs=1e-9
    )


@pytest.mark.parametrize("case", range(4))
def test_dijkstra_matrix_is_scipys_to_the_last_bit_on_any_number_of_threads(case):
    """The compiled Dijkstra (every core) against scipy's csgraph Dijkstra, an independent implementation:
    the same matrix bit for bit, on one thread and on all; with walls that cut nodes off (inf), waypoints
    sharing a node, and a clearance."""
    import numba
    from scipy.sparse.csgraph import dijkstra

    inst = random_obstacle_map(30, 40, 120.0, seed=10 + case)
    grid = Grid.build(inst.bounds, 1.0 if case % 2 else 0.7, Obstacles(inst.obstacles, 0.5 * (case > 1)))
    nodes = grid.nearest_node(np.vstack([inst.xy, inst.xy[:2]]))  # two repeated
    rng = np.random.default_rng(case)
    nodes = np.r_[nodes, rng.integers(0, grid.n_nodes, 10)]  # any nodes, some boxed in by obstacles
    want = dijkstra(grid.csr(), directed=False, indices=nodes)[:, nodes]
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = dijkstra_matrix(grid, nodes)
    finally:
        numba.set_num_threads(threads)
    every = dijkstra_matrix(grid, nodes)
    assert np.array_equal(one, want) and np.array_equal(every, want)
    assert case < 3 or np.isinf(want).any()  # the last map boxes nodes in


@pytest.mark.parametrize("model", ["grid", "visibility"])
def test_every_leg_path_is_clear_and_as_long_as_its_cost(seed, model):
    p = Problem.from_instance(seed, model)
    obstacles = Obstacles(seed.obstacles)
    for a in range(seed.n):
        for b in range(seed.n):
            if a == b:
                continue
            path = p.costs.path(a, b)
            assert np.allclose(path[0], seed.xy[a]) and np.allclose(path[-1], seed.xy[b])
            seg = polyline_segments(path)
            assert np.hypot(*(seg[:, 1] - seg[:, 0]).T).sum() == pytest.approx(p.matrix[a, b], abs=1e-9)
            assert not obstacles.segments_blocked(seg, grazing=p.costs.grazing).any()


def test_grid_path_never_touches_but_visibility_may_graze(seed):
    g, v = Problem.from_instance(seed, "grid"), Problem.from_instance(seed, "visibility")
    obstacles = Obstacles(seed.obstacles)
    touches = lambda path: bool(obstacles.segments_blocked(polyline_segments(path)).any())  # noqa: E731
    assert not any(touches(g.costs.path(a, b)) for a in range(16) for b in range(16) if a != b)
    assert any(touches(v.costs.path(a, b)) for a in range(16) for b in range(16) if a != b)


def test_visibility_goes_round_a_wall_by_its_end_point(write_toml):
    p = Problem.from_instance(
        read_instance(write_toml(SMALL.replace('model = "grid"', 'model = "visibility"')))
    )
    # 1 (0,0) -> 2 (10,0) around the wall x = 5, y in [-2, 2]: through (5, 2) or (5, -2)
    assert p.matrix[0, 1] == pytest.approx(2 * math.hypot(5, 2), abs=1e-9)
    assert p.matrix[0, 2] == pytest.approx(math.hypot(5, 5), abs=1e-9)


def test_clearance_is_kept_and_visibility_is_close_to_the_exact_detour(write_toml):
    # 1 (0,0) -> 2 (10,0) round the wall x = 5, y in [-2, 2] with clearance 2: the exact shortest path
    # is two tangents of length 5 to the disc of radius 2 at (5, 2) plus the arc between them
    c = 2.0
    exact = 2 * 5 + c * 2 * (math.pi / 2 + math.atan2(2, 5) - math.acos(c / math.sqrt(29)))
    wall = shapely.LineString([(5, -2), (5, 2)])
    text = SMALL.replace("resolution = 1.0", f"resolution = 0.25\nclearance = {c}")
    lengths = {}
    for model in ("grid", "visibility"):
        p = Problem.from_instance(
            read_instance(write_toml(text.replace('model = "grid"', f'model = "{model}"')))
        )
        lengths[model] = p.matrix[0, 1]
        for a, b in polyline_segments(p.costs.path(0, 1)):
            assert wall.distance(shapely.LineString([a, b])) >= c - 1e-7
    assert exact == pytest.approx(13.044, abs=1e-3)
    assert exact - 1e-9 <= lengths["visibility"] <= exact / math.cos(math.pi / 32)
    assert lengths["grid"] >= exact - 1e-9


def test_walls_joined_at_a_corner_do_not_let_paths_through(write_toml):
    # an L of two walls meeting at (5, 2); going from inside the L to outside must go round a free end
    text = SMALL.replace(
        "{from = [5, -2], to = [5, 2]}", "{from = [5, -2], to = [5, 2]}, {from = [5, 2], to = [9, 2]}"
    )
    p = Problem.from_instance(
        read_instance(write_toml(text.replace('model = "grid"', 'model = "visibility"')))
    )
    straight = math.hypot(10, 0)
    assert p.matrix[0, 1] > straight + 0.5
    assert p.matrix[0, 1] == pytest.approx(math.hypot(5, 2) + math.hypot(5, 2), abs=1e-5)


def test_euclidean_metrics_match_tsplib95():
    import tsplib95  # a test dependency: TSPLIB's own reference implementation

    inst = read_instance(DATA / "att532_3.txt")
    xy = inst.xy[:40]
    att = distance_matrix(xy, "att")
    nint = distance_matrix(xy, "nint")
    for i in range(40):
        for j in range(40):
            assert att[i, j] == tsplib95.distances.pseudo_euclidean(xy[i], xy[j])
            assert nint[i, j] == tsplib95.distances.euclidean(xy[i], xy[j])


def test_geo_metric_reproduces_burma14_optimum():
    # TSPLIB burma14 (GEO), optimal tour length 3323
    xy = np.array(
        [
            [16.47, 96.10],
            [16.47, 94.44],
            [20.09, 92.54],
            [22.39, 93.37],
            [25.23, 97.24],
            [22.00, 96.05],
            [20.47, 97.02],
            [17.20, 96.29],
            [16.30, 97.38],
            [14.05, 98.12],
            [16.53, 97.38],
            [21.52, 95.59],
            [19.41, 97.13],
            [20.09, 94.55],
        ]
    )
    tour = np.array([1, 2, 14, 3, 4, 5, 6, 12, 7, 13, 8, 11, 9, 10, 1]) - 1
    d = distance_matrix(xy, "geo")
    assert d[tour[:-1], tour[1:]].sum() == 3323


def test_costs_are_cached_on_disk_and_a_damaged_entry_is_recomputed(seed, tmp_path, monkeypatch):
    monkeypatch.setenv("UAVBENCH_CACHE", str(tmp_path))
    first = Problem.from_instance(seed, "visibility").matrix
    files = list((tmp_path / "costs").glob("*.npz"))
    assert len(files) == 1
    again = Problem.from_instance(seed, "visibility").matrix
    assert np.array_equal(first, again)
    files[0].write_bytes(b"garbage")
    assert np.array_equal(Problem.from_instance(seed, "visibility").matrix, first)
    Problem.from_instance(seed, "grid")
    assert len(list((tmp_path / "costs").glob("*.npz"))) == 2
    assert costs_module.COST_VERSION >= 1


def test_grid_refuses_a_map_too_large_and_says_what_fits(seed):
    with pytest.raises(Exception, match=r"resolution [0-9.]+ m would fit"):
        Grid.build((0, 0, 1e7, 1e7), 0.01, Obstacles([]), "big.toml")


def test_visibility_does_not_run_along_a_bar_on_the_seed_map(seed):
    # 6 (2, 9) <-> 3 (8, 9) and 6 <-> 16 (13, 9): the line y = 9 runs through the bar x = 3..4 at y = 9.
    # Shortest ways round it, by hand: through the end (5, 8) of the bar x = 5..6 at y = 8, and through
    # its other end (6, 8).
    vis = Problem.from_instance(seed, "visibility")
    i = seed.index_of
    assert vis.matrix[i(3), i(6)] == pytest.approx(2 * math.sqrt(10), abs=1e-9)  # 6.3246
    assert vis.matrix[i(6), i(16)] == pytest.approx(math.sqrt(17) + math.sqrt(50), abs=1e-9)  # 11.1942
    assert not Obstacles(seed.obstacles).segments_blocked(
        polyline_segments(vis.costs.path(i(6), i(3))), True
    )[0]


def test_grazing_rule_walls_versus_polygon_edges():
    wall = Obstacles([shapely.LineString([(3, 0), (5, 0)])])
    box = Obstacles([shapely.Polygon([(3, 0), (5, 0), (5, 2), (3, 2)])])
    seg = lambda *pts: np.array([pts], dtype=float)  # noqa: E731
    assert wall.segments_blocked(seg((0, 0), (10, 0)), grazing=True)[0]  # runs through the whole wall
    assert wall.segments_blocked(seg((4, 0), (10, 0)), grazing=True)[0]  # overlaps half of it
    assert not wall.segments_blocked(seg((0, 0), (3, 0)), grazing=True)[0]  # stops at its end point
    assert not wall.segments_blocked(seg((3, 0), (3, 5)), grazing=True)[0]  # leaves from its end point
    assert wall.segments_blocked(seg((4, -1), (4, 1)), grazing=True)[0]  # crosses it
    assert not box.segments_blocked(seg((0, 0), (10, 0)), grazing=True)[0]  # along an edge, outside
    assert not box.segments_blocked(seg((0, -2), (3, 0)), grazing=True)[0]  # to a vertex
    assert box.segments_blocked(seg((0, 1), (10, 1)), grazing=True)[0]  # through the inside
    assert wall.segments_blocked(seg((0, 0), (3, 0)))[0]  # the strict reading: no touching at all


@pytest.mark.parametrize("seed_value", range(4))
def test_visibility_never_longer_than_grid_on_generated_maps(seed_value):
    from benchmark.library.generate import generate

    text = generate(14, 8, seed_value, "uniform", 60.0, 50.0, seed_value % 2 == 1, (2,))
    path = Path(tempfile.mkdtemp()) / "gen.toml"
    path.write_text(text)
    inst = read_instance(path)
    grid, vis = Problem.from_instance(inst, "grid").matrix, Problem.from_instance(inst, "visibility").matrix
    assert np.all(vis <= grid + 1e-9)
    assert np.all(distance_matrix(inst.xy) <= vis + 1e-9)


def test_visibility_paths_clear_walls_that_join_under_a_clearance(tmp_path):
    """Regression: walls that join are thickened by WALL_EPS in the validator's obstacles; the visibility
    graph grows its obstacles by that much more, so its paths along them stay valid."""
    from solvers.validator import validate

    f = tmp_path / "wall.toml"
    f.write_text(
        'name = "wall"\n[map]\nmodel = "visibility"\nbounds = [-100, -100, 300, 300]\nclearance = 20.0\n'
        "[depots]\nstart = 1\nend = 1\n"
        "[[waypoints]]\nid = 1\nx = 0.0\ny = 100.0\n[[waypoints]]\nid = 2\nx = 200.0\ny = 100.0\n"
        "[[waypoints]]\nid = 3\nx = 100.0\ny = 250.0\n"
        "[[obstacles]]\nfrom = [100.0, 0.0]\nto = [100.0, 100.0]\n"
        "[[obstacles]]\nfrom = [100.0, 100.0]\nto = [101.0, 200.0]\n[fleet]\nsizes = [1]\n"
    )
    p = Problem.from_instance(read_instance(f), cache=False)
    for route in ([0, 1, 2, 0], [0, 2, 1, 0]):
        assert validate(p, [route], 1).valid


TOUCHING = {  # obstacles that meet without overlapping, across the line x = 5 (GIS snapping draws these)
    "squares meeting at a corner": [
        shapely.box(4, -4, 5, 0), shapely.box(5, 0, 6, 4),
        shapely.LineString([(4, -4), (4, -12)]), shapely.LineString([(6, 4), (6, 12)]),
    ],
    "a wall ending on a polygon's corner": [
        shapely.box(4, -12, 5, 0), shapely.LineString([(5, 0), (5, 12)]),
    ],
    "a wall ending on a polygon's edge": [
        shapely.box(4, -12, 6, 0), shapely.LineString([(5, 0), (5, 12)]),
    ],
    "polygons sharing an edge": [shapely.box(4, -12, 5, 0), shapely.box(4, 0, 5, 12)],
    "a point obstacle between two walls": [
        shapely.LineString([(5, -12), (5, -1)]), shapely.Point(5, -1),
        shapely.LineString([(5, -1), (5, 12)]),
    ],
}  # fmt: skip


@pytest.mark.parametrize("case", TOUCHING)
def test_touching_obstacles_are_one_barrier_in_every_model(write_toml, case):
    """No zero-width gap: the segment through the joint is blocked under both readings, and every cost
    model's leg across the barrier goes round its free ends (|y| = 12)."""
    obstacles = TOUCHING[case]
    obs = Obstacles(obstacles)
    for through in (
        [(0, 0), (10, 0)],
        [(0, -1), (10, 1)],
        [(3, -2), (7, 2)],
        [(0, 0.5), (10, -0.5)],
    ):  # across
        seg = np.array([through], dtype=float)
        if shapely.LineString(through).intersects(shapely.union_all(obstacles)):
            assert obs.segments_blocked(seg, grazing=True)[0] and obs.segments_blocked(seg)[0], through
    entries = []
    for g in obstacles:
        if isinstance(g, shapely.Polygon):
            entries.append("{points = %s}" % [list(c) for c in g.exterior.coords[:-1]])
        elif isinstance(g, shapely.Point):
            entries.append(f"{{from = [{g.x}, {g.y}], to = [{g.x}, {g.y}]}}")
        else:
            (a, b), (c, d) = g.coords
            entries.append(f"{{from = [{a}, {b}], to = [{c}, {d}]}}")
    for model in ("visibility", "grid"):
        text = (
            SMALL.replace("{from = [5, -2], to = [5, 2]}", ", ".join(entries))
            .replace('model = "grid"', f'model = "{model}"')
            .replace("bounds = [-1, -3, 11, 11]", "bounds = [-1, -14, 11, 14]")
            .replace("{id = 3, x = 5, y = 5}", "{id = 3, x = 0, y = 5}")
        )
        p = Problem.from_instance(read_instance(write_toml(text)), cache=False)
        round_the_end = 2 * math.hypot(5, 12)  # (0, 0) -> a free end at (5, +-12) -> (10, 0)
        assert p.matrix[0, 1] >= round_the_end - 1e-5, (model, p.matrix[0, 1])
