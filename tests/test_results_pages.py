"""The results pages (docs/results/*.md) are what docs/results/render.py makes of the committed data, and
the data come from `uavbench quality|perf --json-out`, with their command, machine, commit and date."""

import importlib.util
import json

import pytest
from conftest import ROOT, run_cli

from benchmark import perf, quality
from benchmark.library.generate import generated_problem

RESULTS = ROOT / "docs" / "results"


def _render():
    spec = importlib.util.spec_from_file_location("results_render", RESULTS / "render.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


render = _render()


@pytest.mark.parametrize("page", render.PAGES)
def test_each_committed_page_equals_what_its_data_render(page):
    text = (RESULTS / page).read_text()
    assert render.BLOCK.search(text), f"{page} has no generated block"
    assert render.render(text, render.load()) == text, (
        f"docs/results/{page} differs from its data: run `python docs/results/render.py` (never edit the "
        "generated numbers by hand)"
    )


def test_every_data_file_names_its_command_machine_commit_and_date():
    data = render.load()
    assert data, "docs/results/data/ holds no JSON"
    for stem, d in data.items():
        assert d["command"].startswith("uavbench "), stem
        assert d["machine"] and len(d["commit"]) == 40 and d["date"].endswith("UTC"), stem
        assert d["rows"], stem


def test_a_changed_number_in_the_data_changes_the_page():
    text = (RESULTS / "quality.md").read_text()
    data = json.loads(json.dumps(render.load()))  # a deep copy
    data["quality-seed-aco"]["rows"][0]["hits"] = 7
    assert render.render(text, data) != text


def test_an_unknown_block_is_an_error():
    with pytest.raises(KeyError, match="no-such-table"):
        render.render("<!-- begin generated: no-such-table -->\n<!-- end generated -->\n", {})


def test_quality_json_out_keeps_the_printed_rows(monkeypatch, tmp_path):
    maps = [("generated 9 wp open", generated_problem(9, 3, False), (2,))]
    monkeypatch.setattr(quality, "front_maps", lambda: maps)
    out = tmp_path / "q.json"
    r = run_cli("quality", "--suite", "exact", "--solver", "greedy", "--time-limit", "1", "--json-out", out)
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["command"] == "uavbench quality --solver greedy --suite exact --time-limit 1 -j 2"
    assert d["solver"] == "greedy" and len(d["commit"]) == 40 and len(d["load"]) == 3
    cases = [row for row in d["rows"] if not row.get("summary")]
    summary = {row["objective"]: row for row in d["rows"] if row.get("summary")}
    assert [(row["map"], row["n_uavs"]) for row in cases] == [("generated 9 wp open", 2)]
    assert f"{cases[0]['f2_gap']:9.3f}" in r.stdout  # the row as printed
    assert summary["max"]["cases"] == 1 and summary["max"]["worst"] == pytest.approx(cases[0]["f2_gap"])
    # and the pages' renderer reads it
    table = render.exact({"quality-exact-greedy": d}, ROOT)
    assert "`greedy`" in table and "uavbench quality --solver greedy" in table


def test_perf_only_runs_the_named_tables_and_json_out_keeps_them(monkeypatch, tmp_path):
    ran = []
    for name in ("aco_figures", "dp_figures", "dynamic_figures", "colony_in_time", "candidate_figures",
                 "exact_frontier", "grid_figures"):  # fmt: skip
        monkeypatch.setattr(perf, name, lambda *a, name=name: ran.append(name))

    def colony(repeats):
        ran.append("colony_in_time")
        perf._row("colony", instance="x", static_ms=1.0, cold_ms=3.0, warm_ms=2.0)

    monkeypatch.setattr(perf, "colony_in_time", colony)
    out = tmp_path / "p.json"
    r = run_cli("perf", "--repeats", "1", "--only", "colony", "--json-out", out)
    assert r.returncode == 0, r.stderr
    assert ran == ["colony_in_time"]
    d = json.loads(out.read_text())
    assert d["command"] == "uavbench perf --repeats 1 --exact-limit 60 --exact-instances 5 --only colony"
    assert d["sections"] == ["colony"] and d["rows"] == [
        {"section": "colony", "instance": "x", "static_ms": 1.0, "cold_ms": 3.0, "warm_ms": 2.0}
    ]
    assert "| dynamic, first solve after loading | 3.0 | 3.0 |" in render.perf_colony({"perf": d}, ROOT)
    d["rows"].append({"section": "colony", "figure": "fresh processes", "static_ms": 2.0, "dynamic_ms": 5.0,
                      "ratio": 2.5})  # fmt: skip
    assert "| dynamic | 5.0 | 2.5 |" in render.perf_colony({"perf": d}, ROOT)
    d["rows"].append({"section": "kernel", "aco_ms": 15.0, "plain_ms": 30.0, "ratio": 0.5, "runs": 21})
    assert "| 15.0 | 30.0 | 0.50 | 21 |" in render.perf_kernel({"perf": d}, ROOT)


def test_json_out_must_name_a_json_file_in_an_existing_folder(tmp_path):
    r = run_cli("quality", "--suite", "seed", "--json-out", tmp_path / "no" / "q.json")
    assert r.returncode == 2 and "no such folder" in r.stderr
    r = run_cli("perf", "--json-out", tmp_path / "p.txt")
    assert r.returncode == 2 and ".json" in r.stderr
