import os
import sqlite3

import pytest
from conftest import ROOT, SEED, run_cli

pytestmark = pytest.mark.xdist_group("report")  # one worker builds the module's fixture

SECTIONS = (
    "summary",
    "table4",
    "pareto",
    "convergence",
    "routes",
    "fleet",
    "scaling",
    "statistics",
    "metadata",
)

LIAR = """
from solvers.interface import SolveResult, Solver


class Liar(Solver):
    # declares that it proves optimality, and calls the waypoints dealt round-robin in file order optimal

    proves_optimality = True

    def _solve(self, problem, n_uavs, objective, budget, rng):
        tasks = list(problem.tasks)
        routes = [[problem.start, *tasks[k::n_uavs], problem.end] for k in range(n_uavs)]
        return SolveResult(routes, "optimal")
"""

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
  {{ name = "dp", time_limit = 60.0, objectives = ["max", "sum", "pareto"] }},
  {{ name = "ortools", time_limit = 0.2, objectives = ["max", "sum"] }},
]
[[group]]  # a plug-in that lies `optimal` is the only one to claim a proof here
instances = ["{instance}"]
models = ["grid"]
fleet = [4]
objectives = ["max"]
solvers = [{{ name = "aco-ls", repetitions = 2, iterations = 100 }}, {{ name = "liar" }}]
"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """The report of a small real store; the bench's console summary beside it in bench.txt."""
    tmp = tmp_path_factory.mktemp("report")
    evil = tmp / "_test_evil.toml"  # the seed map under a hostile name, outside the project
    evil.write_text(
        SEED.read_text()
        .replace('name = "aguiar16"', 'name = "<script>alert(1)</script>"')
        .replace('description = "', 'description = "<img src=x onerror=alert(2)> ')
    )
    exp = tmp / "reportcheck.toml"
    exp.write_text(EXPERIMENT.format(instance=evil))
    (tmp / "liar_plugin.py").write_text(LIAR)
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(tmp))  # this process, and the runner's workers:
        mp.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(tmp), os.environ.get("PYTHONPATH")])))
        mp.setenv("UAVBENCH_EXTRA_SOLVERS", "liar=liar_plugin:Liar")
        r = run_cli("bench", exp, "--results", tmp / "results", "--no-progress")
        assert r.returncode == 0, r.stderr
        (tmp / "bench.txt").write_text(r.stdout)
        r = run_cli("report", "reportcheck", "--results", tmp / "results", "--out", tmp / "site")
        assert r.returncode == 0, r.stderr
    return tmp / "site"


def test_pages_tables_and_figures_are_written(report):
    index = (report / "index.html").read_text()
    assert 'id="digest"' in index and "tables/digest.csv" in index
    for section in SECTIONS:  # a page each, linked from the index
        assert f'href="{section}.html"' in index
        assert f'<h1 id="{section}">' in (report / f"{section}.html").read_text()
    assert "tables/summary.csv" in (report / "summary.html").read_text()
    pages = list(report.glob("instance-*.html"))
    assert len(pages) == 1
    assert len(list((report / "figures").glob("*.png"))) >= 10
    assert all(p.stat().st_size > 0 for p in (report / "tables").glob("*.csv"))
    for page in report.glob("*.html"):
        html = page.read_text()
        assert "http://" not in html and "https://" not in html  # offline: no CDN


def test_summary_carries_certified_gaps_to_the_proven_optima(report):
    import pandas as pd

    summary = pd.read_csv(report / "tables" / "summary.csv")
    assert {"median certified gap %", "worst certified gap %"} <= set(summary.columns)
    # every configuration of dp and ortools has an exact optimum: the certified gap is the gap to it
    exact = summary[summary.solver.isin(["dp", "ortools"])]
    assert (exact["median certified gap %"] - exact["median gap %"]).abs().max() < 1e-9
    assert (summary[summary.solver == "dp"]["worst certified gap %"] == 0).all()


def test_pareto_captions_name_every_solver_drawn(report):
    page = next(report.glob("instance-*.html")).read_text()
    assert "OR-Tools points" not in page
    drawn = "drawn: exact front, aco (pooled), aco-ls (pooled), dp, ortools."
    assert page.count(drawn) == 2 * 4  # alt text and caption of 2 models x 2 fleet sizes


def test_user_strings_are_escaped(report):
    pages = list(report.glob("*.html"))
    assert len(pages) == 2 + len(SECTIONS)  # the index, the instance page, a page per section
    for page in pages:
        html = page.read_text()
        assert "<script>alert(1)" not in html and "<img src=x" not in html
    escaped = "&lt;script&gt;alert(1)&lt;/script&gt;"
    for page in ("instance-*.html", "index.html", "summary.html"):  # the name in a table and in the warning
        assert escaped in next(report.glob(page)).read_text()


def test_report_needs_results(tmp_path):
    r = run_cli("report", "nothing-here", "--results", tmp_path)
    assert r.returncode == 2 and "no results for experiment 'nothing-here'" in r.stderr


def test_report_in_a_real_headless_browser(report, new_context):
    """In conftest's Chromium (a skip without it, a failure where the run provides it: CI)."""
    page = new_context(viewport={"width": 1200, "height": 900}).new_page()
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
    page.set_viewport_size({"width": 1280, "height": 900})
    page.goto((report / "index.html").as_uri())
    # the index reads first: a few screens, the long sections on their own pages
    assert page.evaluate("document.body.scrollHeight") <= 5000
    assert page.locator("#digest ~ table tbody tr").count() == 2  # user: max and sum
    assert page.locator(".warning").is_visible()
    for section in SECTIONS:
        page.goto((report / f"{section}.html").as_uri())
        assert page.locator(f"h1#{section}").is_visible()
        assert page.locator("nav a").count() == 1 + len(SECTIONS)
    page.goto((report / "summary.html").as_uri())
    assert page.locator(".warning table").is_visible()  # the runs below a proven value
    header = page.locator("#summary ~ table thead th").nth(3)  # sort the summary by a column
    header.click()
    assert "sorted-asc" in header.get_attribute("class")
    shot = report.parent / "index.png"
    page.goto((report / "index.html").as_uri())
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10_000


def test_table4_shows_the_papers_values_beside_ours_and_the_exact_optima(report):
    for page in report.glob("*.html"):
        html = page.read_text()
        assert "DESIGN.md" not in html and "../shared" not in html  # nothing users do not have
    index = (report / "table4.html").read_text()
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


def max_run(instance: str, m: int, f2: float, solver: str = "aco", status: str = "feasible") -> dict:
    """A stored row of a valid min-max run on a Euclidean instance, as the analysis reads it."""
    return dict(instance_name=instance, model="euclidean", n_uavs=m, objective="max", status=status,
                valid=1, f1=9999.0, f2=f2, solver=solver, seed=1)  # fmt: skip


def test_a_shipped_value_is_beaten_only_beyond_its_decimals():
    import pandas as pd

    from benchmark.report.analysis import references, with_gaps

    proven, unproven = 280.8539, 142.8842  # eil76 m = 2 and m = 5 in instances/references.csv
    cases = {
        2: (proven * (1 - 1e-6), "best known", proven),  # rounding: at the value, gap 0
        5: (unproven * (1 - 1e-3), "found here (beats best known)", unproven * (1 - 1e-3)),
        7: (127.5617 * (1 + 1e-3), "best known", 127.5617),
    }
    df = pd.DataFrame([max_run("eil76", m, f2) for m, (f2, _, _) in cases.items()])
    refs = references(df).set_index("n_uavs")
    assert set(refs.objective) == {"max"}  # no sum rows: nobody optimised f1 here
    for m, (_, source, value) in cases.items():
        assert refs.loc[m, "reference_source"] == source and refs.loc[m, "reference"] == pytest.approx(value)
    assert refs.loc[2, "proven"] and refs.loc[2, "refuted"] == ""
    gaps = with_gaps(df, references(df)).set_index("n_uavs").gap_pct
    assert gaps[2] == 0 and gaps[5] == 0 and gaps[7] == pytest.approx(0.1)


def test_a_valid_run_below_a_proven_value_refutes_it_and_is_flagged():
    import pandas as pd

    from benchmark.report.analysis import below_proven, references, with_gaps

    proven = 280.8539  # eil76 m = 2, proven in instances/references.csv
    df = pd.DataFrame(
        [
            max_run("eil76", 2, proven * (1 - 1e-4)),  # beyond the shipped value's decimals
            max_run("eil76", 2, proven * 1.01, solver="dp", status="optimal"),  # a false proof
            max_run("mine", 2, 10.0, solver="ilp-highs", status="optimal"),
            max_run("mine", 2, 10.0),
        ]
    )
    refs = references(df).set_index("instance_name")
    assert not refs.loc["eil76", "proven"] and pd.isna(refs.loc["eil76", "lower_bound"])
    assert refs.loc["eil76", "reference"] == pytest.approx(proven * (1 - 1e-4))
    assert refs.loc["eil76", "reference_source"] == "best found here (below a proven value)"
    assert refs.loc["eil76", "refuted"] == "optimal from dp (283.6624); shipped proven value (280.8539)"
    assert refs.loc["mine", "proven"] and refs.loc["mine", "refuted"] == ""
    flagged = below_proven(df, references(df))
    assert flagged[["instance", "solver", "refutes"]].values.tolist() == [["eil76", "aco", "max"]]
    gaps = with_gaps(df, references(df)).set_index(["instance_name", "solver"])
    assert gaps.loc[("eil76", "aco"), "gap_pct"] == 0 and gaps.certified_gap_pct.loc["eil76"].isna().all()


def test_a_jobs_certified_bound_that_a_valid_run_lies_below_is_refuted_and_ignored():
    import pandas as pd

    from benchmark.report.analysis import below_proven, references, with_gaps

    df = pd.DataFrame([max_run("mine", 2, 12.0), max_run("mine", 2, 10.0, solver="lkh")])
    df["certified_bound"] = [11.0, 9.0]  # the aco job's bound lies above lkh's solution: a false bound
    refs = references(df)
    assert refs.refuted.tolist() == ["certified bound of aco's job (11)"]
    assert below_proven(df, refs).solver.tolist() == ["lkh"]
    gaps = with_gaps(df, refs).set_index("solver").certified_gap_pct
    assert pd.isna(gaps["aco"]) and gaps["lkh"] == pytest.approx(100 / 9)


def test_only_a_solver_that_proves_optimality_gives_an_exact_optimum():
    import pandas as pd

    from benchmark.report.analysis import references

    df = pd.DataFrame([max_run("mine", 2, 10.0, solver="aco", status="optimal")])
    assert references(df).reference_source.tolist() == ["best found here"]
    df = pd.DataFrame([max_run("mine", 2, 10.0, solver="bnp", status="optimal")])
    assert references(df).reference_source.tolist() == ["exact"]
    df = pd.DataFrame([max_run("mine", 2, 10.0, solver="not-registered-here", status="optimal")])
    assert not references(df).proven.any()


def test_a_lying_plug_in_is_refuted_in_the_report_and_in_the_bench_summary(report):
    import pandas as pd

    refs = pd.read_csv(report / "tables" / "references.csv").set_index("n_uavs")
    assert not refs.loc[4, "proven"] and refs.loc[4, "refuted"].startswith("optimal from liar (")
    assert refs.loc[4, "reference_source"] == "best found here (below a proven value)"
    assert refs.loc[[2, 3], "proven"].all()  # ilp-highs proved those
    flagged = pd.read_csv(report / "tables" / "below-proven.csv")
    assert len(flagged) == 2 and set(flagged.solver) == {"aco-ls"} and set(flagged.N_v) == {4}
    index = (report / "index.html").read_text()
    assert "2 valid runs below a value taken as\nproven" in index and "below the optimal from liar (" in index
    bench = (report.parent / "bench.txt").read_text()
    assert "WARNING: 2 valid run(s) below a value taken as proven" in bench
    assert "optimal from liar (" in bench
    # every table the bench prints has a heading
    for heading in ("jobs by solver and status:", "best f2 (", "median wall time (s) per solver:"):
        assert heading in bench


def test_the_digest_names_the_best_solver_its_lead_and_the_proven_optima(report):
    import pandas as pd

    digest = pd.read_csv(report / "tables" / "digest.csv").set_index("objective")
    assert set(digest.family) == {"user"}  # the seed map under another name, outside the project
    top = digest.loc["max (f2)"]
    assert top["configurations"] == 5 and top["proven optima"] == 4  # the liar's N_v = 4 is refuted
    # coverage first: only aco-ls ran all five configurations; then dp or ortools (four each, no gap):
    # the one of least median wall time in the store, whichever this machine made faster
    assert (top["best"], top["lead"]) == ("aco-ls", "ran 4 of 5 configurations")
    with sqlite3.connect(report.parent / "results" / "reportcheck.sqlite") as db:
        runs = pd.read_sql_query("SELECT solver, wall_time FROM results WHERE objective = 'max'", db)
    times = runs[runs.solver.isin(["dp", "ortools"])].groupby("solver").wall_time.median()
    assert top["next"] == times.idxmin(), times
    summary = pd.read_csv(report / "tables" / "summary.csv").set_index(["solver", "objective"])
    assert top["mean gap %"] == pytest.approx(summary.loc[(top["best"], "max"), "mean gap %"])
    assert digest.loc["sum (f1)", "configurations"] == 4


def test_digest_ranks_by_coverage_success_gap_then_time():
    import pandas as pd

    from benchmark.report.digest import digest

    def run(solver, m, gap, time, success=True):
        return dict(instance="instances/mils/x.txt", instance_name="x", model="euclidean", n_uavs=m,
                    objective="max", solver=solver, success=success, gap_pct=gap, certified_gap_pct=gap,
                    wall_time=time)  # fmt: skip

    runs = pd.DataFrame(
        [run("exact", 2, 0.0, 5.0), run("fast", 2, 0.0, 0.1), run("fast", 3, 0.0, 0.1)]
        + [run("slow", 2, 0.0, 1.0), run("slow", 3, 0.0, 1.0)]
        + [run("rough", 2, 1.5, 0.01), run("rough", 3, 2.5, 0.01)]
    )
    refs = pd.DataFrame({"instance_name": ["x", "x"], "model": ["euclidean"] * 2, "n_uavs": [2, 3],
                         "objective": ["max"] * 2, "proven": [True, False]})  # fmt: skip
    row = digest(runs, refs).iloc[0]
    assert (row.family, row.objective, row.configurations, row["proven optima"]) == ("MILS", "max (f2)", 2, 1)
    assert (row.best, row["tied with"], row.next) == ("fast", "slow", "rough")
    assert row.lead == "2 pp lower gap" and row["next mean gap %"] == 2.0
    runs.loc[runs.solver == "rough", "success"] = [True, False]
    assert digest(runs, refs).iloc[0].lead == "success 100 % vs 50 %"
    assert digest(runs[runs.solver.isin(["exact", "fast"])], refs).iloc[0].lead == "ran 1 of 2 configurations"


@pytest.mark.parametrize(
    "value, significant, text",
    [
        (0.4123, True, "0.412"),
        (3.4149, True, "3.41"),
        (12.34, True, "12.3"),
        (100.0, True, "100"),
        (0.0, True, "0"),
        (-0.0, False, "0"),
        (50.0, True, "50"),
        (1234.5678, True, "1235"),
        (9.996, True, "10"),
        (0.00012345, True, "0.000123"),
        (-0.01, True, "-0.01"),
        (50.6274, False, "50.6274"),
        (50.62, False, "50.62"),
        (7706.054123, False, "7706.0541"),
        (4200.0, False, "4200"),
        (0.001234, False, "0.00123"),
        (None, False, ""),
        (float("nan"), True, ""),
        ("195.7222", False, "195.7222"),  # a shipped value: exactly its printed digits
        ("128.20", True, "128.20"),
    ],
)
def test_numbers_are_printed_to_the_precision_that_means_something(value, significant, text):
    from benchmark.report.numbers import number

    assert number(value, significant) == text


def test_every_table_prints_percentages_and_seconds_to_3_significant_digits(report):
    summary = (report / "summary.html").read_text()
    assert ".0000<" not in summary and "100.0<" not in summary
    assert "<td>100</td>" in summary and "<td>0</td>" in summary
    from benchmark.report.numbers import significant

    assert significant("median gap %") and significant("median time s") and significant("best T_max s")
    assert not significant("best f2") and not significant("reference")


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
