"""Shape errors of the coordinate formats (TSPLIB, MILS text), missions too big for memory, and empty
lists in experiment files: each one line naming the file, the field and the reason."""

import numpy as np
import pytest
from conftest import ROOT, SEED, run_cli
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmark.library.readers import read_instance
from benchmark.runner.experiment import load_experiment
from solvers.costs.euclidean import distance_matrix
from solvers.errors import InputError

HEAD = (
    "NAME : t\nTYPE : TSP\nCOMMENT : test\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n"
)


def tsplib(lines: list[str], n: int | None = None, tail: str = "") -> str:
    return HEAD.format(n=len(lines) if n is None else n) + "\n".join(lines) + "\n" + tail + "EOF\n"


def mils(lines: list[str]) -> str:
    return "t EUC_2D 3\n" + "\n".join(lines) + "\n"


NODES = ["1 0 0", "2 10 0", "3 10 10", "4 0 10", "5 5 5"]
NC = "NODE_COORD_SECTION"
CASES = [  # (suffix, text, field, reason)
    (".tsp", tsplib(NODES[:2] + ["2 10 10"] + NODES[3:]), NC, "node id 2 repeats: lines 8 and 9"),
    (".txt", mils(NODES[:2] + ["2 10 10"] + NODES[3:]), "nodes", "node id 2 repeats: lines 3 and 4"),
    (".tsp", tsplib(NODES[:4] + ["7 5 5"]), NC, "line 11: node id 7 outside 1..5"),
    (".txt", mils(NODES[:4] + ["7 5 5"]), "nodes", "line 6: node id 7 outside 1..5"),
    (".tsp", tsplib(NODES[:4], n=5), NC, "4 node lines, but DIMENSION says 5"),
    (".tsp", tsplib(NODES, n=4), NC, "5 node lines, but DIMENSION says 4"),
    (".tsp", tsplib(["1 0 0", "2 1", *NODES[2:]]), NC, "line 8: every node line needs `id x y`"),
    (".tsp", tsplib(["x 0 0", *NODES[1:]]), NC, "node id 'x' is not a positive integer"),
    (".tsp", tsplib(["-1 0 0", *NODES[1:]]), NC, "node id '-1' is not a positive integer"),
    (".tsp", tsplib(NODES, tail="DEPOT_SECTION\n9\n-1\n"), "DEPOT_SECTION", "depot '9' is not a node"),
    (".tsp", tsplib(NODES, tail="DEPOT_SECTION\n1\n"), "DEPOT_SECTION", "not terminated by -1"),
    (".tsp", tsplib(NODES, tail="DEPOT_SECTION\n1\n2\n-1\n"), "DEPOT_SECTION", "needs exactly one depot"),
    (".tsp", tsplib(NODES).replace("DIMENSION : 5\n", ""), "DIMENSION", "missing"),
    (".tsp", tsplib(NODES).replace("NODE_COORD_SECTION\n", "").replace("1 0 0\n", ""), "", "malformed"),
]  # fmt: skip


@pytest.mark.parametrize("suffix, text, field, reason", CASES)
def test_node_shape_errors_name_the_file_the_section_and_the_lines(tmp_path, suffix, text, field, reason):
    path = tmp_path / f"case{suffix}"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_instance(path)
    assert err.value.source == str(path) and err.value.field == field and reason in err.value.reason
    r = run_cli("check", path)
    assert (
        r.returncode == 2 and r.stderr.count("\n") == 1 and reason in r.stderr and "Traceback" not in r.stderr
    )


def test_a_depot_section_names_the_depot_and_ids_stay_the_files(tmp_path):
    path = tmp_path / "depot.tsp"
    path.write_text(tsplib(NODES, tail="DEPOT_SECTION\n 3\n -1\n"))
    inst = read_instance(path)
    assert inst.closed and inst.ids[inst.start] == 3 and inst.xy[inst.start].tolist() == [10, 10]
    assert sorted(inst.ids) == [1, 2, 3, 4, 5]
    assert {i: inst.xy[k].tolist() for k, i in enumerate(inst.ids)}[5] == [5, 5]


@settings(max_examples=60, deadline=None)
@given(
    xy=st.lists(st.tuples(st.integers(-99, 99), st.integers(-99, 99)), min_size=2, max_size=12),
    data=st.data(),
)
def test_node_lines_in_any_order_read_the_same_and_any_repeat_is_named(tmp_path_factory, xy, data):
    """Ids 1..n in any order give the instance of the sorted file; one line's id changed to another's
    is an error naming that id and both its line numbers, in both formats."""
    n = len(xy)
    lines = [f"{i} {x} {y}" for i, (x, y) in enumerate(xy, 1)]
    order = data.draw(st.permutations(range(n)))
    folder = tmp_path_factory.mktemp("ids")
    for suffix, make, first_line in ((".tsp", tsplib, 7), (".txt", mils, 2)):
        sorted_file, shuffled = folder / f"a{suffix}", folder / f"b{suffix}"
        sorted_file.write_text(make(lines))
        shuffled.write_text(make([lines[k] for k in order]))
        a, b = read_instance(sorted_file), read_instance(shuffled)
        assert a.ids == b.ids and np.array_equal(a.xy, b.xy)
        src, dst = data.draw(st.sampled_from([(i, j) for i in range(n) for j in range(n) if i != j]))
        bad = [lines[k] for k in order]
        node = int(bad[src].split()[0])
        bad[dst] = f"{node} {' '.join(bad[dst].split()[1:])}"
        broken = folder / f"c{suffix}"
        broken.write_text(make(bad))
        lo, hi = sorted((src, dst))
        with pytest.raises(
            InputError, match=rf"node id {node} repeats: lines {first_line + lo} and {first_line + hi}"
        ):
            read_instance(broken)


def test_shipped_coordinate_files_still_read():
    for file in (
        sorted((ROOT / "instances").rglob("*.tsp")) + sorted((ROOT / "instances" / "mils").glob("*.txt"))[:5]
    ):
        inst = read_instance(file)
        assert inst.ids == tuple(range(1, inst.n + 1)) and inst.start == 0


# ---------------------------------------------------------------- memory


@pytest.mark.parametrize("metric", ["exact", "nint", "att", "geo"])
def test_blocked_euclidean_matrix_equals_the_broadcast_formula(metric):
    rng = np.random.default_rng(7)
    xy = rng.uniform(-60, 60, (3000, 2)) if metric == "geo" else rng.uniform(0, 1e4, (3000, 2))
    d = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))
    if metric == "nint":
        d = np.floor(d + 0.5)
    elif metric == "att":
        r = d / np.sqrt(10.0)
        t = np.floor(r + 0.5)
        d = np.where(t < r, t + 1, t)
    elif metric == "geo":
        deg = np.trunc(xy)
        rad = 3.141592 * (deg + 5.0 * (xy - deg) / 3.0) / 180.0
        lat, lng = rad[:, 0], rad[:, 1]
        q1, q2 = np.cos(lng[:, None] - lng[None, :]), np.cos(lat[:, None] - lat[None, :])
        q3 = np.cos(lat[:, None] + lat[None, :])
        d = np.trunc(6378.388 * np.arccos(np.clip(0.5 * ((1 + q1) * q2 - (1 - q1) * q3), -1, 1)) + 1.0)
        np.fill_diagonal(d, 0.0)
    got = distance_matrix(xy, metric)  # several blocks of rows at n = 3000
    assert np.allclose(got, d, rtol=0, atol=1e-9) and np.array_equal(got, got.T)


def _big_toml(tmp_path, model: str, n: int) -> str:
    side = int(np.ceil(np.sqrt(n)))
    pts = ", ".join(f"{{id = {k + 1}, x = {k % side}, y = {k // side}}}" for k in range(n))
    path = tmp_path / f"big-{model}.toml"
    path.write_text(
        f'name = "big"\nwaypoints = [{pts}]\n[map]\nmodel = "{model}"\nbounds = [0, 0, {side}, {side}]\n'
        f"[depots]\nstart = 1\nend = 2\n[fleet]\nsizes = [2]\n"
    )
    return path


@pytest.mark.parametrize("model", ["euclidean", "grid", "visibility"])
def test_a_mission_too_big_for_memory_is_refused_before_allocating(tmp_path, model):
    """More waypoints than an n x n matrix of float64 can hold in all of this machine's available memory:
    refused with the size needed and the memory available, whatever the machine."""
    from solvers.costs.memory import available_memory

    n = int(np.sqrt(available_memory() / 8)) + 1
    if model == "euclidean":
        path = tmp_path / "big.txt"
        rows = np.column_stack([np.arange(1, n + 1), np.random.default_rng(0).uniform(0, 1e5, (n, 2))])
        np.savetxt(path, rows, fmt=["%d", "%.2f", "%.2f"], header="big EUC_2D 3", comments="")
    else:
        path = _big_toml(tmp_path, model, n)
    r = run_cli("solve", path, "--solver", "greedy", "--uavs", "2")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"{path}: ") and "GiB available" in lines[0]
    assert f"{path}: waypoints: the {model} cost matrix of {n:,} waypoints needs" in lines[0]


def test_memory_estimates_are_refused_only_above_half_the_available_memory():
    from solvers.costs.memory import available_memory, check_memory

    avail = available_memory()
    check_memory(avail // 4, "x.toml", "waypoints", "a small matrix")  # passes
    with pytest.raises(
        InputError, match=r"x.toml: waypoints: a big matrix needs ~[0-9.]+ GiB, more than half"
    ):
        check_memory(avail, "x.toml", "waypoints", "a big matrix")


# ---------------------------------------------------------------- empty lists in experiment files

GROUP = f"""
name = "empty"
[[group]]
instances = ["{SEED}"]
{{extra}}
solvers = [{{{{ name = "greedy"{{solver}} }}}}]
"""


@pytest.mark.parametrize(
    "extra, solver, field",
    [
        ("fleet = []", "", "group[0].fleet"),
        ("models = []", "", "group[0].models"),
        ("objectives = []", "", "group[0].objectives"),
        ("", ", objectives = []", "group[0].solvers[0].objectives"),
        ("", ", params = { seed_offset = [] }", "group[0].solvers[0].params"),
    ],
)
def test_an_empty_list_is_a_mistake_not_the_default(tmp_path, extra, solver, field):
    exp = tmp_path / "empty.toml"
    exp.write_text(GROUP.format(extra=extra, solver=solver))
    with pytest.raises(InputError) as err:
        load_experiment(exp)
    assert err.value.field == field and ("empty list" in err.value.reason or "= []" in err.value.reason)
    r = run_cli("bench", exp, "--results", tmp_path / "results", "--no-progress")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and field in r.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("key", ["instances", "solvers"])
def test_empty_instances_or_solvers_name_the_group(tmp_path, key):
    text = GROUP.format(extra="", solver="")
    text = (
        text.replace(f'instances = ["{SEED}"]', "instances = []")
        if key == "instances"
        else (text.replace('solvers = [{ name = "greedy" }]', "solvers = []"))
    )
    exp = tmp_path / "empty.toml"
    exp.write_text(text)
    with pytest.raises(InputError, match=rf"group\[0\]\.{key}: empty list"):
        load_experiment(exp)


def test_an_omitted_key_still_means_the_default():
    exp = ROOT / "benchmark" / "experiments" / "quick.toml"
    _, jobs = load_experiment(exp)
    assert jobs


def _numeric_parameters():
    import inspect

    from solvers.registry import SOLVERS, get_solver

    for name in sorted(SOLVERS):
        cls = type(get_solver(name))
        for p in inspect.signature(cls.__init__).parameters.values():
            if type(p.default) in (int, float) or any(t in str(p.annotation) for t in ("int", "float")):
                yield name, p.name


@pytest.mark.parametrize("solver, field", list(_numeric_parameters()))
def test_every_numeric_solver_parameter_is_bounded_on_both_sides(solver, field):
    """A parameter that passes "> 0" must not reach arithmetic that overflows or work that never ends:
    huge, negative and non-numbers are refused when the solver is made, in one line naming it."""
    from solvers.registry import get_solver

    for value in (1e300, -1e300, 10**15, "3", True):
        with pytest.raises(InputError) as err:
            get_solver(solver, **{field: value})
        assert err.value.field == field and "\n" not in str(err.value), (value, str(err.value))
