"""Odd files and odd names, refused on one line (exit 2, no traceback) and nothing overwritten: things that
exist but are no regular file, files too large to read whole, names that look like numbers to one reader
and not to the next, and outputs that are links to other files."""

import os

import pytest
from conftest import SEED, run_cli


def _experiment(tmp_path, name: str, solvers: str):
    """An experiment file `name` on the seed map for N_v = 2 with the given solvers line."""
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\n[[group]]\ninstances = ["{SEED}"]\nfleet = [2]\nsolvers = [{solvers}]\n'
    )
    return path


def _bench(exp, tmp_path):
    return run_cli("bench", exp, "--results", tmp_path / "r", "--no-progress")


def _one_line(r, *expected):
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    for text in expected:
        assert text in r.stderr, r.stderr


@pytest.mark.parametrize("kind", ["folder", "fifo", "device"])
def test_a_path_that_is_no_regular_file_is_named_as_such(kind, tmp_path):
    path = tmp_path / "odd.toml"
    if kind == "folder":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    expected = {"folder": "a folder", "fifo": "a FIFO", "device": "a device"}[kind]
    _one_line(run_cli("check", path), f"{path}: not a regular file ({expected})")
    _one_line(_bench(path, tmp_path), "not a regular file")


@pytest.mark.parametrize("suffix", [".toml", ".tsp"])
def test_a_huge_file_is_refused_before_it_is_read(suffix, tmp_path):
    path = tmp_path / f"huge{suffix}"
    with open(path, "wb") as f:
        f.truncate(2 * 2**30)  # sparse: 2 GB of size, nothing on disk
    _one_line(run_cli("check", path), "2,147,483,648 bytes, more than the")


@pytest.mark.parametrize("name", ["²", "--3", "٣"])
def test_kml_placemark_names_that_only_look_like_numbers(name, tmp_path):
    """`isdigit()` says yes to "²" and "٣" and, after stripping every "-", to "--3"; int() says no. Such a
    name is a name, not an id: the file is read (ids are then given by order) or refused on one line."""
    placemarks = "".join(
        f"<Placemark><name>{n}</name><Point><coordinates>{8.3 + k * 1e-3},47.05</coordinates></Point>"
        "</Placemark>"
        for k, n in enumerate(["1", name, "3"])
    )
    path = tmp_path / "odd.kml"
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?><kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
        f"{placemarks}</Document></kml>",
        encoding="utf-8",
    )
    r = run_cli("check", path)
    assert "Traceback" not in r.stderr and r.returncode in (0, 2), r.stderr
    if r.returncode == 2:
        assert r.stderr.count("\n") == 1


def test_an_output_that_is_a_link_to_the_input_is_refused_and_the_input_kept(tmp_path):
    mission = tmp_path / "mission.toml"
    mission.write_text(SEED.read_text())
    before = mission.read_bytes()
    link = tmp_path / "cert.json"
    link.symlink_to(mission)
    r = run_cli("bound", mission, "--uavs", "2", "--time-limit", "1", "--certificate", link)
    _one_line(r, "is a symbolic link")
    assert mission.read_bytes() == before


@pytest.mark.parametrize("size", ["nanx100", "100xinf", "1e308x1e308", "0x10", "-5x10"])
def test_map_sizes_are_checked_before_use(size):
    _one_line(run_cli("generate", "--waypoints", "5", f"--map={size}"), "map sides must lie in [1, 100000] m")


def test_a_one_metre_map_is_refused_for_its_own_reason_or_made(tmp_path):
    r = run_cli("generate", "--waypoints", "2", "--map", "1x1", "--out", tmp_path / "tiny.toml")
    assert r.returncode == 0 and "--gates" not in r.stderr, r.stderr  # 4 grid nodes hold 2 waypoints


def test_crowded_obstacles_on_a_tiny_map_are_one_line():
    r = run_cli("generate", "--waypoints", "2", "--obstacles", "1000", "--map", "3x3")
    assert "Traceback" not in r.stderr and r.returncode in (0, 2), r.stderr
    if r.returncode == 2:
        assert r.stderr.count("\n") == 1 and "--obstacles" in r.stderr


@pytest.mark.slow
def test_a_large_clustered_mission_stays_within_a_memory_limit(tmp_path):
    """The clustered layout measures each candidate node against every centre a block at a time: 20,000
    waypoints on a 300 m map within 3 GB of address space (the whole table took 14.9 GiB)."""
    import subprocess
    import sys

    code = (
        "import resource, sys; resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30)); "
        "from benchmark.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    args = ["generate", "--waypoints", "20000", "--layout", "clustered", "--map", "300x300"]
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.count("{ id = ") == 20000


@pytest.mark.parametrize(
    "warm, where",
    [
        ("[[99], [2, 3]]", "not a solution of this mission: an index beyond the 16 waypoints"),
        ("[[0, 1, 15], [0, 2, 15]]", "not a solution of this mission:"),
        ("[[1], []]", "routes are lists of waypoint indices, one per UAV"),
        ("[[1.5]]", "routes are lists of waypoint indices, one per UAV"),
    ],
)
@pytest.mark.parametrize("solver", ["bnp", "ilp-highs"])
def test_warm_start_routes_are_data_and_are_checked(warm, where, solver):
    r = run_cli("solve", SEED, "--solver", solver, "--uavs", "2", "--objective", "max",
                "--model", "visibility", "--time-limit", "5", "--param", f"warm_start={warm}")  # fmt: skip
    _one_line(r, where)


def test_warm_start_routes_of_the_wrong_shape_are_refused_when_the_experiment_loads(tmp_path):
    exp = _experiment(tmp_path, "warm", '{ name = "bnp", params = { warm_start = [[[1], []]] } }')
    _one_line(_bench(exp, tmp_path), "group[0].solvers[0]: warm_start")


def test_pareto_on_a_solver_spec_is_blamed_on_that_spec(tmp_path):
    exp = _experiment(tmp_path, "p", '{ name = "dp" }, { name = "greedy", objectives = ["pareto"] }')
    _one_line(_bench(exp, tmp_path), "group[0].solvers[1].objectives:")


def test_the_same_solver_spec_twice_is_one_job_and_one_row(tmp_path):
    from benchmark.runner.experiment import load_experiment

    _, jobs = load_experiment(_experiment(tmp_path, "twice", '{ name = "greedy" }, { name = "greedy" }'))
    assert len(jobs) == 1 and len({j.key for j in jobs}) == 1


def test_a_planner_port_in_use_is_one_line_before_anything_is_printed(tmp_path, monkeypatch):
    import socket

    opened = tmp_path / "opened"
    browser = tmp_path / "browser.sh"  # a "browser" that records being asked to open anything
    browser.write_text(f'#!/bin/sh\necho "$1" >> {opened}\n')
    browser.chmod(0o700)
    monkeypatch.setenv("BROWSER", f"{browser} %s")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        r = run_cli("plan", SEED, "--port", str(port), "--workdir", tmp_path / "work", isolated=True)
    _one_line(r, f"--port: port: 127.0.0.1:{port} cannot be used")
    assert r.stdout == "" and not opened.exists()  # no link printed, no page opened on the port's holder
