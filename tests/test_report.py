import os
import shutil
from pathlib import Path

import pytest
from conftest import ROOT, SEED, run_cli

pytestmark = pytest.mark.xdist_group("report")  # one worker builds the module's fixture

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = ROOT / "reports" / "test-artifacts"

EXPERIMENT = """
name = "reportcheck"
description = "report test <b>bold?</b>"
seed = 3
[[group]]
instances = ["{instance}"]
models = ["grid", "visibility"]
fleet = [2, 3]
objectives = ["max"]
solvers = [
  {{ name = "aco", repetitions = 3, iterations = 150 }},
  {{ name = "aco-ls", repetitions = 2, iterations = 100 }},
  {{ name = "ilp-highs", time_limit = 60.0, objectives = ["max", "sum", "pareto"] }},
  {{ name = "ortools", time_limit = 0.5, objectives = ["max", "sum"] }},
]
"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    evil = tmp / "_test_evil.toml"  # the seed map under a hostile name, outside the project
    evil.write_text(
        SEED.read_text()
        .replace('name = "aguiar16"', 'name = "<script>alert(1)</script>"')
        .replace('description = "', 'description = "<img src=x onerror=alert(2)> ')
    )
    exp = tmp / "reportcheck.toml"
    exp.write_text(EXPERIMENT.format(instance=evil))
    r = run_cli("bench", exp, "--results", tmp / "results", "--no-progress")
    assert r.returncode == 0, r.stderr
    r = run_cli("report", "reportcheck", "--results", tmp / "results", "--out", tmp / "site")
    assert r.returncode == 0, r.stderr
    return tmp / "site"


def test_pages_tables_and_figures_are_written(report):
    index = (report / "index.html").read_text()
    for section in (
        "summary",
        "table4",
        "pareto",
        "convergence",
        "routes",
        "fleet",
        "scaling",
        "statistics",
        "metadata",
    ):
        assert f'id="{section}"' in index
    pages = list(report.glob("instance-*.html"))
    assert len(pages) == 1
    assert len(list((report / "figures").glob("*.png"))) >= 10
    assert all(p.stat().st_size > 0 for p in (report / "tables").glob("*.csv"))
    assert "http://" not in index and "https://" not in index  # offline: no CDN


def test_summary_carries_certified_gaps_to_the_proven_optima(report):
    import pandas as pd

    summary = pd.read_csv(report / "tables" / "summary.csv")
    assert {"median certified gap %", "worst certified gap %"} <= set(summary.columns)
    # every configuration here has an exact optimum: the certified gap is the gap to it
    assert (summary["median certified gap %"] - summary["median gap %"]).abs().max() < 1e-9
    assert (summary[summary.solver == "ilp-highs"]["worst certified gap %"] == 0).all()


def test_pareto_captions_name_every_solver_drawn(report):
    page = next(report.glob("instance-*.html")).read_text()
    assert "OR-Tools points" not in page
    drawn = "drawn: exact front, aco (pooled), aco-ls (pooled), ilp-highs, ortools."
    assert page.count(drawn) == 2 * 4  # alt text and caption of 2 models x 2 fleet sizes


def test_user_strings_are_escaped(report):
    for page in [report / "index.html", *report.glob("instance-*.html")]:
        html = page.read_text()
        assert "<script>alert(1)" not in html and "<img src=x" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in next(report.glob("instance-*.html")).read_text()


def test_report_needs_results(tmp_path):
    r = run_cli("report", "nothing-here", "--results", tmp_path)
    assert r.returncode == 2 and "no results for experiment 'nothing-here'" in r.stderr


@pytest.mark.skipif(
    not Path(CHROMIUM).exists() and not os.environ.get("CI"),
    reason="headless Chromium not installed (.ci/run installs it)",
)
def test_report_in_a_real_headless_browser(report):
    from playwright.sync_api import sync_playwright

    flags = [
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
    ]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=flags)
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        errors = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        for html in [report / "index.html", *report.glob("instance-*.html")]:
            page.goto(html.as_uri())
            page.wait_for_load_state("load")
            widths = page.eval_on_selector_all("img", "els => els.map(e => e.naturalWidth)")
            assert widths and all(w > 0 for w in widths), html.name
            assert page.locator("table.sortable").count() >= 1
        assert errors == []
        page.goto((report / "index.html").as_uri())
        assert page.locator("h2").count() == 9
        header = page.locator("#summary ~ table thead th").nth(3)  # sort the summary by a column
        header.click()
        assert "sorted-asc" in header.get_attribute("class")
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "index.png"), full_page=True)
        browser.close()
    assert (ARTIFACTS / "index.png").stat().st_size > 10_000


def test_table4_shows_the_papers_values_beside_ours_and_the_exact_optima(report):
    index = (report / "index.html").read_text()
    assert "DESIGN.md" not in index and "../shared" not in index  # nothing users do not have
    import pandas as pd

    dist = pd.read_csv(report / "tables" / "table4-Dist.csv")
    assert dist["N_v"].tolist() == [2, 4, 5, 6, 8]
    assert dist["paper mean"].tolist() == [49.63, 70.35, 83.61, 98.71, 128.20]  # as printed
    fleet = dist.dropna(subset=["aco grid mean"])  # this experiment runs N_v = 2 and 3
    assert fleet.N_v.tolist() == [2] and {"exact grid", "exact visibility"} <= set(dist.columns)
    assert fleet["exact grid"].iloc[0] == pytest.approx(50.6274, abs=1e-4)
    assert (fleet["aco grid min"] >= fleet["exact grid"] - 1e-9).all()
    assert "lies below it for N_v = 2 (the exact grid optimum of f1)" in index
    # the paper's cells carry exactly its printed digits (102.73, 128.20), in the CSV and on the page
    shipped = pd.read_csv(ROOT / "instances" / "seed" / "paper-table4.csv", dtype=str)
    for quantity, label in (("dist", "Dist"), ("t_max", "T_max"), ("cpu_time", "CPU")):
        ours = pd.read_csv(report / "tables" / f"table4-{label}.csv", dtype=str)
        paper = shipped[shipped.quantity == quantity]
        for stat in ("mean", "min", "max", "std"):
            assert ours[f"paper {stat}"].tolist() == paper[stat].tolist()
            assert all(f"<td>{text}</td>" in index for text in paper[stat])
    assert "its T_max is not f2 / speed" in index


def max_run(instance: str, m: int, f2: float) -> dict:
    """A stored row of a valid min-max run on a Euclidean instance, as the analysis reads it."""
    return dict(instance_name=instance, model="euclidean", n_uavs=m, objective="max", status="feasible",
                valid=1, f1=9999.0, f2=f2)  # fmt: skip


def test_a_shipped_value_is_beaten_only_beyond_its_decimals():
    import pandas as pd

    from benchmark.report.analysis import references, with_gaps

    unproven, proven = 195.7222, 280.8539  # eil76 m = 3 and m = 2 in instances/references.csv
    cases = {
        3: (unproven * (1 - 1e-6), "best known", unproven),  # rounding: at the value, gap 0
        5: (142.8842 * (1 - 1e-3), "found here (beats best known)", 142.8842 * (1 - 1e-3)),
        2: (proven * (1 - 1e-4), "best known", proven),  # nothing beats a proven optimum
    }
    df = pd.DataFrame([max_run("eil76", m, f2) for m, (f2, _, _) in cases.items()])
    refs = references(df).set_index("n_uavs")
    assert set(refs.objective) == {"max"}  # no sum rows: nobody optimised f1 here
    for m, (_, source, value) in cases.items():
        assert refs.loc[m, "reference_source"] == source and refs.loc[m, "reference"] == pytest.approx(value)
    gaps = with_gaps(df, references(df)).set_index("n_uavs").gap_pct
    assert gaps[3] == 0 and gaps[5] == 0 and gaps[2] == pytest.approx(-1e-2)


def test_shipped_values_keep_their_printed_digits_and_ours_are_rounded():
    import pandas as pd

    from benchmark.report.analysis import references, references_shown

    cases = (("eil51", 3, 170.0), ("berlin52", 2, 4200.0), ("mine", 2, 12.3456789))
    df = pd.DataFrame([max_run(name, m, f2) for name, m, f2 in cases])
    shown = references_shown(references(df)).set_index("instance_name").reference
    printed = pd.read_csv(ROOT / "instances" / "references.csv", dtype=str)
    printed = printed[printed.objective == "minmax"].set_index(["instance", "m"])
    assert shown["eil51"] == printed.loc[("eil51", "3"), "value"]
    assert shown["berlin52"] == printed.loc[("berlin52", "2"), "value"]
    assert shown["mine"] == "12.3457"  # found here: our rounding


def test_certified_gaps_use_shipped_lower_bounds_and_proven_values():
    import pandas as pd

    from benchmark.library.references import load_references
    from benchmark.report.analysis import references, with_gaps

    refs = load_references()
    df = pd.DataFrame([max_run("eil51", m, f2) for m, f2 in ((3, 160.0), (2, 230.0), (7, 113.0))])
    gaps = with_gaps(df, references(df)).set_index("n_uavs").certified_gap_pct
    bound3 = refs[("eil51", 3)].lower_bound  # a certified bound from instances/bounds/
    assert bound3 is not None and bound3 < refs[("eil51", 3)].value
    assert gaps[3] == pytest.approx((160.0 - bound3) / bound3 * 100)
    for m, f2 in ((2, 230.0), (7, 113.0)):  # proven optima are their own lower bounds
        assert refs[("eil51", m)].proven
        assert gaps[m] == pytest.approx((f2 - refs[("eil51", m)].value) / refs[("eil51", m)].value * 100)


def test_summary_counts_no_solution_apart_as_a_failure_of_the_solver():
    import pandas as pd

    from benchmark.report.analysis import summary

    runs = pd.DataFrame(
        {
            "instance": ["instances/seed/aguiar16.toml"] * 4,
            "solver": ["aco"] * 4,
            "objective": ["sum"] * 4,
            "status": ["feasible", "no_solution", "feasible", "no_solution"],
            "success": [True, False, True, False],
            "gap_pct": [0.0, None, 1.0, None],
            "certified_gap_pct": [None] * 4,
            "wall_time": [0.1] * 4,
            "setup_time": [0.0] * 4,
        }
    )
    row = summary(runs).iloc[0]
    assert row["no solution %"] == 50 and row["success %"] == 50
