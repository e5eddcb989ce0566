"""The leg planner against the GPPC dynamic start kit: the map changes between queries (patches pasted
in), each query has its optimal octile cost; uavbench replays the changes as dynamic obstacles with windows
and answers each query by SIPP (benchmark.gppc)."""

import pytest
from conftest import DATA, run_cli

from benchmark.gppc import replay

SCEN = DATA / "gppc" / "dao_arena2.scen"


def test_first_queries_and_map_changes_equal_the_kits_optima():
    rows = replay(SCEN, queries=150)  # all 2000 in test-slow
    patched = sum(1 for line in SCEN.read_text().split("\n")[:188] if line.startswith("P"))
    assert len(rows) == 150 and patched > 20  # the first 150 queries (lines 1-188) span 32 map changes
    for line, want, got in rows:
        assert got == pytest.approx(want, rel=1e-9, abs=1e-6), line


@pytest.mark.slow
def test_the_whole_scenario_through_the_cli():
    r = run_cli("gppc", SCEN)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2000 queries, 2000 equal" in r.stdout


def test_a_bad_scenario_is_one_line(tmp_path):
    bad = tmp_path / "bad.scen"
    bad.write_text("version 1\n")
    r = run_cli("gppc", bad)
    assert r.returncode == 2 and "not a GPPC dynamic scenario" in r.stderr and "Traceback" not in r.stderr


def _kit(tmp_path, scen=None, patch=None):
    """A copy of the kit's files with the scenario's and the patch file's text changed by the functions
    given (each takes and returns the text)."""
    s, p = SCEN.read_text(), SCEN.with_suffix(".patch").read_text()
    (tmp_path / "dao_arena2.patch").write_text(patch(p) if patch else p)
    out = tmp_path / "case.scen"
    out.write_text(scen(s) if scen else s)
    return out


def _first(text, old, new):
    assert old in text
    return text.replace(old, new, 1)


PATCH0 = "patch 0\nheight 12\nwidth 10\nmap\n"
BAD_SCENARIOS = {  # name -> (change to the scenario, change to the patch file, what the message says)
    "binary": (lambda s: "\x00\x01\xff" * 50, None, "not a text file"),
    "no height": (lambda s: _first(s, "height 209\n", ""), None, "height"),
    "height not a number": (lambda s: _first(s, "height 209", "height tall"), None, "not an integer"),
    "huge map": (lambda s: _first(s, "height 209", "height 100000"), None, "outside"),
    "truncated query": (lambda s: s.rstrip().rsplit(" ", 2)[0] + "\n", None, "expected 'P bucket"),
    "unknown command": (lambda s: s + "X 0 1 2\n", None, "expected 'P bucket"),
    "unknown patch id": (lambda s: _first(s, "commands\n", "commands\nP 0 9999 0 0\n"), None, "P patch id"),
    "negative patch id": (lambda s: _first(s, "commands\n", "commands\nP 0 -1 0 0\n"), None, "P patch id"),
    "patch over the edge": (lambda s: _first(s, "commands\n", "commands\nP 0 0 275 0\n"), None, "P x"),
    "query outside the map": (lambda s: _first(s, "Q 0 6 144 ", "Q 0 6 999999 "), None, "Q sy"),
    "start at (-1, -1)": (lambda s: _first(s, "Q 0 6 144 ", "Q 0 -1 -1 "), None, "Q sx"),
    "cost not a number": (lambda s: _first(s, "279.69848480984", "nan"), None, "Q cost"),
    "negative cost": (lambda s: _first(s, "279.69848480984", "-5"), None, "Q cost"),
    "patch file missing": (
        lambda s: _first(s, "patch dao_arena2.patch", "patch nowhere.patch"),
        None,
        "beside",
    ),
    "patch file elsewhere": (
        lambda s: _first(s, "patch dao_arena2.patch", "patch ../x.patch"),
        None,
        "beside",
    ),
    "patch without height": (None, lambda p: _first(p, PATCH0, "patch 0\nwidth 10\nmap\n"), "height"),
    "patch row too short": (None, lambda p: _first(p, PATCH0 + "@@@@@@@@@@", PATCH0 + "@@@"), "row 0"),
    "patch letter unknown": (
        None,
        lambda p: _first(p, PATCH0 + "@@@@@@@@@@", PATCH0 + "@@@@@x@@@@"),
        "letter",
    ),
    "patch numbered out of order": (None, lambda p: _first(p, "patch 1\n", "patch 7\n"), "in order"),
    "fewer patches than announced": (None, lambda p: _first(p, "patches 336", "patches 337"), "ends early"),
    "more patches than announced": (None, lambda p: _first(p, "patches 336", "patches 335"), "after the 335"),
}


@pytest.mark.parametrize("name", BAD_SCENARIOS)
def test_a_bad_scenario_or_patch_file_is_one_line_naming_the_line(tmp_path, capsys, name):
    """Every hand-read field is checked before it is used (no traceback, and no index that compiled code
    has not seen checked: a query outside the map once crashed the process)."""
    from benchmark.cli import main

    scen, patch, says = BAD_SCENARIOS[name]
    path = _kit(tmp_path, scen, patch)
    assert main(["gppc", str(path), "--queries", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and says in err, err
    file, line = err.split(":")[:2]
    assert file.endswith((".scen", ".patch")) and (line.isdigit() or name == "binary"), err


def test_a_query_on_a_blocked_cell_has_no_path_and_sipp_refuses_unchecked_nodes(tmp_path):
    import numpy as np

    from solvers.costs.sipp import sipp

    # a patch that blocks the start cell of the next query: that query has no path
    path = _kit(tmp_path, lambda s: _first(s, "Q 0 6 144 ", "P 0 1 6 144\nQ 0 6 144 "))
    rows = replay(path, queries=1)
    assert rows[0][2] == np.inf
    free = np.ones((4, 3, 3), dtype=np.uint8)
    ptr, iv = np.arange(10, dtype=np.int64), np.array([[0.0, np.inf]] * 9)
    mv_ptr, mv_iv = np.zeros(37, dtype=np.int64), np.zeros((0, 2))
    work = [np.zeros(9), np.zeros(9, np.int64), np.zeros(9, np.int64), np.zeros(9, np.int64), np.zeros(9)]
    heap = [np.zeros(16), np.zeros(16), np.zeros(16, np.int64)]
    for s, goal in ((-1, 4), (0, 9), (9, 0), (0, -4)):
        assert sipp(free, 3, 1.0, 1.0, ptr, iv, mv_ptr, mv_iv, s, 0.0, goal, *work, *heap, 1)[0] == np.inf
    assert sipp(free, 3, 1.0, 1.0, ptr, iv, mv_ptr, mv_iv, 0, 0.0, 8, *work, *heap, 1)[0] > 0
