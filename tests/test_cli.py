import argparse
import json
import math

import numpy as np
import pytest
from conftest import DATA, ROOT, SEED, SMALL, run_cli

from solvers.registry import SOLVERS


def test_check_accepts_the_seed_map_and_the_test_data():
    r = run_cli("check", SEED, DATA / "eil51.tsp", DATA / "mtsp51_3.txt")
    assert r.returncode == 0, r.stderr
    assert r.stdout.count(": ok (") == 3


def test_costs_json_is_the_matrix_in_file_order():
    r = run_cli("costs", SEED, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["ids"] == list(range(1, 17))
    assert out["matrix"][0][15] == pytest.approx(8 * math.sqrt(2) + 4, abs=1e-9)
    vis = json.loads(run_cli("costs", SEED, "--json", "--model", "visibility").stdout)
    assert vis["matrix"][0][15] == pytest.approx(math.hypot(12, 8), abs=1e-9)
    table = run_cli("costs", SEED)
    assert table.returncode == 0 and "15.3137" in table.stdout


def test_solve_json_and_plot(tmp_path):
    png = tmp_path / "routes.png"
    r = run_cli("solve", SEED, "--solver", "greedy", "--uavs", "4", "--seed", "3", "--json", "--plot", png)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out) >= {
        "instance",
        "solver",
        "n_uavs",
        "objective",
        "status",
        "f1",
        "f2",
        "t_max",
        "routes",
        "wall_time",
        "valid",
    }
    assert out["valid"] and out["n_uavs"] == 4 and len(out["routes"]) == 4
    assert all(r[0] == 1 and r[-1] == 16 for r in out["routes"])
    assert sorted(w for r in out["routes"] for w in r[1:-1]) == list(range(2, 16))
    assert out["t_max"] == pytest.approx(out["f2"] / 20)
    assert 0 < out["wall_time"] < 1
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    human = run_cli("solve", SEED, "--solver", "greedy", "--uavs", "2")
    assert human.returncode == 0 and "UAV 2:" in human.stdout and "valid" in human.stdout


@pytest.mark.parametrize(
    "args, expected",
    [
        (["solve", SEED, "--solver", "nope", "--uavs", "2"], "--solver: solver: unknown solver 'nope'"),
        (["solve", SEED, "--solver", "greedy", "--uavs", "0"], "--uavs: must lie in (0, 1000], got 0"),
        (["solve", SEED, "--solver", "greedy", "--uavs", "2", "--model", "hex"], "invalid choice: 'hex'"),
        (["solve", SEED, "--solver", "greedy", "--uavs", "2", "--time-limit", "abc"], "not a number"),
        (["costs", "does/not/exist.toml"], "does/not/exist.toml: no such file"),
        (["bogus"], "invalid choice: 'bogus'"),
    ],
)
def test_bad_options_one_line_exit_2(args, expected):
    r = run_cli(*args)
    assert r.returncode == 2
    assert expected in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_check_reports_each_bad_file_on_one_line(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text(SMALL)
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.replace("speed = 10.0", "speed = 0.0"))
    typo = tmp_path / "typo.toml"
    typo.write_text(SMALL.replace("[fleet]", "[fleet]\nsizse = [1]"))
    r = run_cli("check", good, bad, typo)
    assert r.returncode == 2
    assert r.stderr.splitlines() == [
        f"{bad}: fleet.speed: 0 is outside the physical range [0.01, 300] m/s",
        f"{typo}: fleet.sizse: unknown field",
    ]
    assert "good.toml: ok" in r.stdout


def test_help_everywhere():
    for cmd in ([], ["check"], ["costs"], ["solve"], ["perf"]):
        r = run_cli(*cmd, "--help")
        assert r.returncode == 0 and "usage: uavbench" in r.stdout
        assert "SUPPRESS" not in r.stdout and "worker" not in r.stdout  # the runner's own command is hidden


def test_console_script_is_installed():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(sys.executable).parent / "uavbench"
    r = subprocess.run([script, "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("uavbench ")


QUIET = ("aco", "aco-ls", "dp", "greedy")  # print nothing of their own on fd 1: checked in test-slow


@pytest.mark.parametrize(
    "solver", [pytest.param(s, marks=pytest.mark.slow) if s in QUIET else s for s in sorted(SOLVERS)]
)
def test_solve_json_stdout_is_exactly_one_json_document(solver, tmp_path):
    mission = tmp_path / "mission.toml"
    assert (
        run_cli(
            "generate", "--waypoints", "9", "--obstacles", "4", "--seed", "5", "--out", mission
        ).returncode
        == 0
    )
    args = ["solve", mission, "--solver", solver, "--uavs", "2", "--objective", "max", "--json"]
    # heuristics run their whole budget (0.5 s); the exact ones stop once proven (~0.1 s here), so their
    # limit is only a guard against a loaded CI machine (a fresh-clone run once cut CBC short at 5 s)
    limit = "60" if solver.startswith(("ilp-", "bnp", "dp")) else "0.5"
    budget = ["--iterations", "20"] if solver.startswith("aco") else ["--time-limit", limit]
    r = run_cli(*args, *budget, isolated=True)  # banners that C libraries print on fd 1 must not reach stdout
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)  # the whole of stdout, banners and all
    assert out["solver"] == solver and out["valid"]
    if solver.startswith("ilp-"):
        assert out["status"] == "optimal" and out["bound"] == pytest.approx(out["f2"], rel=1e-5)
        assert out["bound"] <= out["f2"] + 1e-9


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--param", "foo=1"], "aco: foo: unknown parameter (known: n_groups,"),
        (["--param", 'q0="high"'], "aco: q0: expected a number, got 'high'"),
        (["--param", "n_groups=2.5"], "aco: n_groups: expected an integer, got 2.5"),
        (["--seed", "-1"], "--seed: must lie in [0, "),
        (["--plot", "no/such/folder/x.png"], "no such folder 'no/such/folder'"),
        (["--plot", "routes.txt"], "must end in .png or .pdf or .svg"),
    ],
)
def test_bad_solve_options_one_line_exit_2(args, expected):
    r = run_cli("solve", SEED, "--solver", "aco", "--uavs", "2", "--iterations", "5", *args)
    assert r.returncode == 2 and expected in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_a_mission_with_nothing_to_visit_is_solved_trivially(solver, tmp_path):
    f = tmp_path / "empty.toml"
    f.write_text(
        'name = "empty"\nwaypoints = [{id = 7, x = 1, y = 2}]\n[map]\nmodel = "euclidean"\n'
        "[depots]\nstart = 7\nend = 7\n[fleet]\nsizes = [3]\n"
    )
    r = run_cli("solve", f, "--solver", solver, "--uavs", "3", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["status"] == "optimal" and out["f1"] == 0 and out["routes"] == [[7, 7]] * 3


@pytest.mark.parametrize(
    "argv, says",
    [
        (["bench", "quick", "--scheduler", "tcp://127.0.0.1:8786"], "only with --executor dask"),
        (["bench", "quick", "--executor", "dask", "--scheduler", "not an address"], "tcp://HOST:PORT"),
        (["bench", "quick", "--executor", "dask", "--scheduler", "tcp://host:99999"], "tcp://HOST:PORT"),
    ],
)
def test_a_scheduler_option_that_cannot_work_is_one_line_and_exit_2(argv, says, capsys):
    from benchmark.cli import main

    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own error for an option of the wrong form
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and says in err and "Traceback" not in err


@pytest.mark.parametrize("command", [["solve", "--solver", "greedy"], ["costs"], ["bound"]])
def test_a_dynamic_mission_under_another_model_is_refused_the_same_way_everywhere(command, capsys):
    """`--model visibility` on a dynamic mission: the reader's "dynamic needs grid" rule, one line, exit 2."""
    from benchmark.cli import main

    argv = [command[0], "instances/dynamic/dyn-n10-s2.toml", *command[1:], "--model", "visibility"]
    if command[0] in ("solve", "bound"):
        argv += ["--uavs", "2"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "map.model: dynamic obstacles need the grid model" in err, err


def test_another_origin_for_a_geographic_mission_is_refused_and_nothing_is_written(tmp_path, capsys):
    """`--origin 0,0` on a mission that has its own home would move every waypoint: one line, exit 2."""
    from benchmark.cli import main

    out = tmp_path / "plans"
    argv = ["solve", "instances/geo/powerline.geojson", "--solver", "greedy", "--uavs", "2"]
    assert main([*argv, "--export", str(out), "--origin", "0,0", "--json"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--origin: origin: the mission is geographic" in err
    assert not out.exists() or not any(out.iterdir())
    assert main([*argv, "--export", str(out), "--json"]) == 0  # its own home: fine


def _numeric_options():
    from benchmark.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for command, parser in sub.choices.items():
        for action in parser._actions:
            if action.type is not None and getattr(action.type, "__qualname__", "").startswith("number."):
                yield command, action.option_strings[0] if action.option_strings else action.dest, action.type
            else:  # no bare int/float option: each is bounded on both sides
                assert action.type not in (int, float), (command, action.dest)


@pytest.mark.parametrize("command, option, parse", list(_numeric_options()), ids=lambda v: str(v)[:20])
def test_every_numeric_option_is_bounded_on_both_sides(command, option, parse):
    for text in ("1e308", "-1e308", "inf", "nan", "1e30", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)


def test_the_costs_table_keeps_large_numbers_apart(capsys):
    """Every cell is a number of its own, also for costs of 1000 m and more (a geographic mission)."""
    from benchmark.cli import main
    from benchmark.library.readers import read_instance
    from solvers.problem import Problem

    mission = ROOT / "instances" / "geo" / "powerline.geojson"
    assert main(["costs", str(mission)]) == 0
    lines = capsys.readouterr().out.splitlines()
    matrix = Problem.from_instance(read_instance(mission)).matrix
    assert matrix.max() >= 1000
    rows = [line.split() for line in lines[1:]]
    assert all(len(r) == len(matrix) + 1 for r in rows)
    assert np.allclose([[float(v) for v in r[1:]] for r in rows], matrix, atol=1e-4)
