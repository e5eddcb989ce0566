"""`uavbench quality`: its suites produce honest gaps (never below a proven optimum)."""

import re

import pytest

from benchmark import quality
from benchmark.library.generate import generated_problem
from benchmark.library.references import INSTANCES, load_references


def test_a_mtsplib_run_is_validated_and_meets_the_proven_optimum():
    """One LKH-3 run of one trial (the time limit only a cap): the same search on any load, and it reaches
    the proven 112.0714 (measured: 112.07140581 in 0.1 s; 2 s of default runs found the same)."""
    ref = load_references()[("eil51", 7)]
    assert ref.proven and ref.printed == "112.0714"
    one_trial = {"runs": 1, "max_trials": 1}
    r = quality.run_job(str(INSTANCES / "mtsplib" / "eil51.tsp"), 7, "lkh", one_trial, 30.0)
    assert r["valid"] and r["f2"] == pytest.approx(ref.value, abs=0.5e-4)  # to the reference's 4 decimals


def test_exact_suite_gaps_against_dp(monkeypatch, capsys):
    maps = [("generated 9 wp open", generated_problem(9, 3, False), (2, 3))]
    monkeypatch.setattr(quality, "front_maps", lambda: maps)
    quality.exact_suite("greedy", {}, 1.0)
    greedy = capsys.readouterr().out
    quality.exact_suite("lkh", {}, 2.0)
    lkh = capsys.readouterr().out
    rows = re.findall(r"^generated 9 wp open\s+(\d)\s+(\S+)\s+(\S+)", lkh, re.M)
    assert [int(m) for m, _, _ in rows] == [2, 3]
    assert all(
        float(a) == pytest.approx(0, abs=1e-3) and float(b) == pytest.approx(0, abs=1e-3) for _, a, b in rows
    )
    assert "sum: median gap 0.000 %, worst 0.000 %, at the optimum 2 / 2" in lkh
    worst = float(re.search(r"max: median gap \S+ %, worst (\S+) %", greedy).group(1))
    assert worst > 0  # the nearest-neighbour start is not optimal here: the suite can tell


def test_dynamic_suite_scores_against_the_exact_dynamic_optimum(capsys):
    maps = quality.dynamic_maps()
    assert len(maps) == 10 and all(p.dynamic for _, p, _ in maps)
    quality.exact_suite("greedy", {}, 1.0, maps[:2], "dynamic")
    out = capsys.readouterr().out
    assert out.startswith("dynamic: greedy") and "at the optimum" in out
    gaps = [float(g) for g in re.findall(r"^dyn-\S+\s+\d\s+(\S+)\s+(\S+)", out, re.M) for g in g]
    assert len(gaps) == 8 and min(gaps) >= 0 and max(gaps) > 0  # greedy is never below dp, and not optimal


def test_fronts_past_dp_score_against_bnp_s_exact_front(monkeypatch, capsys):
    monkeypatch.setattr(quality, "LARGE_FRONTS", (12,))
    quality.large_fronts("aco-ls", {}, 2, 200, 12.0)
    out = capsys.readouterr().out
    row = re.search(r"^generated 12 wp open\s+exact, (\d+) pts\s+(\S+)\s+(\S+)", out, re.M)
    assert row, out
    median, worst = float(row.group(2)), float(row.group(3))
    assert 0 < worst <= median <= 1 + 1e-9  # a ratio to the exact front's hypervolume
    assert worst >= 1 - 5e-5  # 200 iterations reach the exact front's hypervolume: 1.0000 printed (measured)
