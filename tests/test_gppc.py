"""The leg planner against the GPPC dynamic start kit: the map changes between queries (patches pasted
in), each query has its optimal octile cost; uavbench replays the changes as dynamic obstacles with windows
and answers each query by SIPP (benchmark.gppc)."""

import pytest
from conftest import DATA, run_cli

from benchmark.gppc import replay

SCEN = DATA / "gppc" / "dao_arena2.scen"


def test_first_queries_and_map_changes_equal_the_kits_optima():
    rows = replay(SCEN, queries=300)
    patched = sum(1 for line in SCEN.read_text().split("\n")[:400] if line.startswith("P"))
    assert len(rows) == 300 and patched > 20  # the first 300 queries span dozens of map changes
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
