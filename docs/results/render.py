"""Render the results pages' tables from machine-readable benchmark output, never from typed-in numbers.

The data are the JSON files that `uavbench quality ... --json-out FILE` and `uavbench perf ... --json-out
FILE` write (each with its command, machine, commit and date), committed under `docs/results/data/`, and
the shipped references and certificates (`instances/references.csv`). Each page marks its generated
parts with

    <!-- begin generated: NAME -->
    ...
    <!-- end generated -->

and this script replaces what lies between the markers with the output of the generator NAME.

    python docs/results/render.py           # rewrite the generated parts of docs/results/*.md
    python docs/results/render.py --check   # exit 1 and name the pages that differ from their data

`tests/test_results_pages.py` runs the check, so a number on these pages can only change with its data.
To refresh a table, rerun the command its caption names with `--json-out docs/results/data/FILE.json`,
then run this script.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import statistics
import sys
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
PAGES = ("index.md", "performance.md", "quality.md")
BLOCK = re.compile(
    r"(<!-- begin generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.S
)
SOLVER_ORDER = ("aco-ls", "lkh", "pyvrp", "ortools", "aco", "greedy")  # columns in this order, then the rest
MTSPLIB = ("eil51", "berlin52", "eil76", "rat99")

Data = dict[str, dict]  # file stem -> the JSON of docs/results/data/STEM.json


def load(data_dir: Path = HERE / "data") -> Data:
    return {f.stem: json.loads(f.read_text()) for f in sorted(Path(data_dir).glob("*.json"))}


# ---------------------------------------------------------------------------------------------- helpers


def table(head: list[str], rows: list[list[str]], align: str = "") -> str:
    """A Markdown table; `align` has one letter per column, l or r (default: first l, the rest r)."""
    align = align or "l" + "r" * (len(head) - 1)
    rule = ["---:" if a == "r" else "---" for a in align]
    lines = [head, rule, *rows]
    return "\n".join("| " + " | ".join(cells) + " |" for cells in lines) + "\n"


def num(x, digits: int = 2) -> str:
    """A number as the CLI prints it; NaN (an invalid run) as a dash; -0.00 as 0.00."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    text = f"{x:.{digits}f}"
    return text[1:] if re.fullmatch(r"-0\.0*", text) else text


def source(data: Data, stems: list[str]) -> str:
    """The caption: which files, from which commands, where and when."""
    lines = []
    for stem in stems:
        d = data[stem]
        lines.append(f"`data/{stem}.json`: `{d['command']}`")
    machines = sorted({data[s]["machine"] for s in stems})
    commits = sorted({data[s]["commit"][:7] for s in stems})
    machine = "; ".join(machines) + (", commit " if len(commits) == 1 else ", commits ") + ", ".join(commits)
    dates = sorted(data[s]["date"] for s in stems)
    when = dates[0] if dates[0] == dates[-1] else f"{dates[0]} to {dates[-1]}"
    loads = [data[s]["load"][0] for s in stems if "load" in data[s]]
    span = (
        f"{min(loads):.1f}"
        if loads and min(loads) == max(loads)
        else f"{min(loads or [0]):.1f}–{max(loads or [0]):.1f}"
    )
    load = f", 1-minute load average {span} at the end of the run" if loads else ""
    return "\n\n*Generated from " + "; ".join(lines) + f". {machine}, {when}{load}.*\n"


def stems(data: Data, prefix: str) -> list[str]:
    """The files `prefix-SOLVER`, in SOLVER_ORDER, then the others by name."""
    found = [s for s in data if s.startswith(prefix + "-")]
    rank = {name: k for k, name in enumerate(SOLVER_ORDER)}
    return sorted(found, key=lambda s: (rank.get(data[s]["solver"], len(rank)), s))


def rows(d: dict, suite: str, summary: bool = False) -> list[dict]:
    return [r for r in d["rows"] if r.get("suite") == suite and bool(r.get("summary")) == summary]


def perf_rows(data: Data, section: str) -> tuple[list[dict], list[str]]:
    """The rows of one `uavbench perf` table, from the most recent perf*.json that holds it."""
    holding = [s for s in data if s.startswith("perf") and any(r.get("section") == section
                                                                for r in data[s]["rows"])]  # fmt: skip
    if not holding:
        raise KeyError(f"no docs/results/data/perf*.json holds the {section!r} table")
    stem = max(holding, key=lambda s: (data[s]["date"], s))
    return [r for r in data[stem]["rows"] if r.get("section") == section], [stem]


def references(root: Path = ROOT) -> list[dict]:
    """The 16 MTSPLib min-max rows of instances/references.csv, in file order."""
    with (root / "instances" / "references.csv").open() as f:
        rows = csv.DictReader(f)
        return [r for r in rows if r["file"].startswith("mtsplib/") and r["objective"] == "minmax"]


def round_trip(root: Path, file: str) -> float:
    """2 max_i d(depot, i) of a TSPLIB EUC_2D file, real distances, depot node 1: the cheap bound on f2."""
    xy, section = {}, False
    for line in (root / "instances" / file).read_text().splitlines():
        if line.strip() == "NODE_COORD_SECTION":
            section = True
        elif section and line.strip() and line.strip() != "EOF":
            k, x, y = line.split()
            xy[int(k)] = (float(x), float(y))
    x0, y0 = xy[1]
    return 2 * max(math.hypot(x - x0, y - y0) for x, y in xy.values())


# ------------------------------------------------------------------------------------------ quality


def seed(data: Data, root: Path) -> str:
    d = data["quality-seed-aco"]
    out = [[str(r["n_uavs"]), num(r["optimum"], 4), num(r["median_f2"], 4), num(r["median_gap"], 3),
            f"{r['hits']} / {r['runs']}", num(r["ms"], 1)] for r in rows(d, "seed")]  # fmt: skip
    head = ["N_v", "optimum f2 (m)", "median f2 (m)", "median gap %", "runs at the optimum", "ms a run"]
    return table(head, out) + source(data, ["quality-seed-aco"])


def _exact_summary(data: Data, prefix: str, suite: str) -> str:
    out, used = [], stems(data, prefix)
    for stem in used:
        d = data[stem]
        summ = {r["objective"]: r for r in rows(d, suite, summary=True)}
        cases = rows(d, suite)
        times = [statistics.median(r["s_sum"] for r in cases), statistics.median(r["s_max"] for r in cases)]
        cells = [f"`{d['solver']}`"]
        for objective in ("sum", "max"):
            s = summ[objective]
            cells += [f"{s['hits']} / {s['cases']}", num(s["median"], 3), num(s["worst"], 3)]
        out.append(cells + [num(times[0], 2), num(times[1], 2)])
    head = ["solver", "f1: at optimum", "f1 median gap %", "f1 worst %", "f2: at optimum",
            "f2 median gap %", "f2 worst %", "median s (sum)", "median s (max)"]  # fmt: skip
    return table(head, out) + source(data, used)


def exact(data: Data, root: Path) -> str:
    return _exact_summary(data, "quality-exact", "exact")


def exact_cases(data: Data, root: Path) -> str:
    used = stems(data, "quality-exact")
    cases = [(r["map"], r["n_uavs"]) for r in rows(data[used[0]], "exact")]
    gaps = {stem: {(r["map"], r["n_uavs"]): r for r in rows(data[stem], "exact")} for stem in used}
    out = []
    for case in cases:
        cells = [case[0], str(case[1])]
        for stem in used:
            r = gaps[stem].get(case)
            cells.append("—" if r is None else f"{num(r['f1_gap'], 3)} / {num(r['f2_gap'], 3)}")
        out.append(cells)
    head = ["map", "N_v", *[f"`{data[s]['solver']}` f1 / f2 gap %" for s in used]]
    return table(head, out, "lr" + "r" * len(used)) + source(data, used)


def dynamic(data: Data, root: Path) -> str:
    return _exact_summary(data, "quality-dynamic", "dynamic")


def mtsplib(data: Data, root: Path) -> str:
    used = stems(data, "quality-mtsplib")
    out = []
    for stem in used:
        d = data[stem]
        cases = rows(d, "gaps")
        summ = rows(d, "gaps", summary=True)
        valid = sum(bool(r["valid"]) for r in cases)
        median, worst = (num(summ[0]["median"]), num(summ[0]["worst"])) if summ else ("—", "—")
        out.append([f"`{d['solver']}`", f"{d['time_limit']:g} s", f"{valid} / {len(cases)}", median, worst,
                    num(statistics.median(r["time"] for r in cases), 1)])  # fmt: skip
    head = ["solver", "budget", "valid runs", "median gap %", "worst gap %", "median s"]
    return table(head, out) + source(data, used)


def mtsplib_cases(data: Data, root: Path) -> str:
    used = stems(data, "quality-mtsplib")
    by = {stem: {(r["instance"], r["m"]): r for r in rows(data[stem], "gaps")} for stem in used}
    out = []
    for ref in references(root):
        case = (ref["instance"], int(ref["m"]))
        mark = " ✓" if ref["proven_optimal"] == "true" else ""
        cells = [ref["instance"], ref["m"], ref["value"] + mark]
        cells += [num(by[s][case]["gap"]) if case in by[s] else "—" for s in used]
        out.append(cells)
    head = ["instance", "m", "best known f2", *[f"`{data[s]['solver']}` gap %" for s in used]]
    return table(head, out, "lrr" + "r" * len(used)) + source(data, used)


def bounds_shipped(data: Data, root: Path) -> str:
    out, gaps, proven = [], [], 0
    for ref in references(root):
        value, lower = float(ref["value"]), ref["lower_bound"]
        is_proven = ref["proven_optimal"] == "true"
        proven += is_proven
        ours = ref["proof"].startswith("uavbench proof")
        if lower:
            cert = f"`{Path(ref['lower_bound_certificate']).name}`"
        else:  # the round-trip bound, f2 >= it (no certificate needed)
            lower, cert = f"{round_trip(root, ref['file']):.4f}", "round trip"
        gap = (value - float(lower)) / float(lower) * 100
        gaps.append(gap)
        status = "proven here" if ours else ("proven (round trip)" if "2*max" in ref["proof"] else
                                              "proven (literature)" if is_proven else "open")  # fmt: skip
        out.append([ref["instance"], ref["m"], ref["value"], lower or "—", num(gap), status, cert])
    head = ["instance", "m", "best known f2", "lower bound", "gap %", "optimality", "certificate"]
    text = table(head, out, "lrrrrll")
    text += (f"\nMedian gap {statistics.median(gaps):.2f} %, worst {max(gaps):.2f} % over {len(gaps)} cases; "
             f"{proven} of {len(out)} proven optimal.\n")  # fmt: skip
    return text + ("\n*Generated from `instances/references.csv` (columns `value`, `lower_bound`, "
                   "`lower_bound_certificate`, `proven_optimal`, `proof`) and the certificates in "
                   "`instances/bounds/mtsplib/`.*\n")  # fmt: skip


def fronts(data: Data, root: Path) -> str:
    used = stems(data, "quality-fronts")
    keyed = {stem: {(r["map"], r["n_uavs"]): r for r in rows(data[stem], "fronts")} for stem in used}
    out = []
    for r0 in rows(data[used[0]], "fronts"):
        cells = [r0["map"], str(r0["n_uavs"]), str(r0["points"])]
        for stem in used:
            r = keyed[stem].get((r0["map"], r0["n_uavs"]))
            cells += ["—", "—"] if r is None else [num(r["median"], 3), num(r["worst"], 3)]
        out.append(cells)
    head = ["map", "N_v", "exact front points"]
    for stem in used:
        head += [f"`{data[stem]['solver']}` median HV ratio", f"`{data[stem]['solver']}` worst"]
    text = table(head, out)
    for stem in used:
        summ = rows(data[stem], "fronts", summary=True)
        if summ:
            text += (f"\n`{data[stem]['solver']}`: median hypervolume ratio {num(summ[0]['median'], 3)} over "
                     f"{summ[0]['runs']} runs.\n")  # fmt: skip
    large = [(stem, r) for stem in used for r in rows(data[stem], "fronts-large")]
    if large:
        text += "\nPast `dp` (generated open maps, N_v = 3):\n\n"
        measure = {True: "HV ratio to the exact front", False: "certified HV gap"}
        big = [[f"`{data[stem]['solver']}`", r["map"], r["reference"], num(r["median"], 4),
                num(r["worst"], 4), measure[bool(r["exact"])]] for stem, r in large]  # fmt: skip
        text += table(["solver", "map", "reference", "median", "worst", "measure"], big, "lllrrl")
    return text + source(data, used)


def limits(data: Data, root: Path) -> str:
    used = stems(data, "quality-limits")
    keyed = {stem: {(r["map"], r["factor"]): r for r in rows(data[stem], "limits")} for stem in used}
    out = []
    for r0 in rows(data[used[0]], "limits"):
        cells = [r0["map"], f"{r0['factor']:.2f}"]
        for stem in used:
            r = keyed[stem][(r0["map"], r0["factor"])]
            cells += [f"{r['feasible']} / {r['runs']}", num(r["median"], 3)]
        out.append(cells)
    head = ["map", "limit × optimum"]
    for stem in used:
        head += [f"`{data[stem]['solver']}` feasible", f"`{data[stem]['solver']}` median f1 gap %"]
    text = table(head, out, "lr" + "rr" * len(used))
    for stem in used:
        s = rows(data[stem], "limits", summary=True)[0]
        text += (f"\n`{data[stem]['solver']}`: feasible in {num(s['feasible_share'], 1)} % of {s['runs']} "
                 f"runs, median f1 gap {num(s['median'], 3)} %, worst {num(s['worst'], 3)} %.\n")  # fmt: skip
    return text + source(data, used)


# -------------------------------------------------------------------------------------- performance


def perf_aco(data: Data, root: Path) -> str:
    found, used = perf_rows(data, "aco")
    out = [[f"`{r['solver']}`", r["instance"], str(r["n_uavs"]), num(r["seconds"] * 1e3, 1),
            str(r["runs"])] for r in found]  # fmt: skip
    head = ["solver", "instance", "N_v", "ms a run (median)", "runs"]
    return table(head, out, "llrrr") + source(data, used)


def perf_dp(data: Data, root: Path) -> str:
    found, used = perf_rows(data, "dp")
    out = [[str(r["tasks"]), str(r["n_uavs"]), num(r["sum_s"]), num(r["max_s"]), num(r["front_s"]),
            "—" if r["points"] is None else str(r["points"]), num(r["memory_mib"], 0)]
           for r in found]  # fmt: skip
    head = ["tasks", "N_v", "sum s", "max s", "front s", "front points", "memory MiB"]
    return table(head, out, "rrrrrrr") + source(data, used)


def perf_dynamic(data: Data, root: Path) -> str:
    found, used = perf_rows(data, "dynamic")
    out = [[str(r["tasks"]), num(r["legs_s"]), num(r["query_us"], 0), num(r["dp_s"])] for r in found]
    head = ["tasks", "legs built s", "one leg query µs (no memo)", "dp s (max, N_v = 3)"]
    return table(head, out, "rrrr") + source(data, used)


def perf_colony(data: Data, root: Path) -> str:
    found, used = perf_rows(data, "colony")
    r = found[0]
    base = r["static_ms"]
    out = [["static map (no dynamic obstacles)", num(base, 1), "1.0"]]
    for label, key in (("first solve after loading", "cold_ms"), ("later solves", "warm_ms")):
        out.append([f"dynamic, {label}", num(r[key], 1), num(r[key] / base, 1)])
    head = [f"`{r['instance']}`, `aco`, N_v = 3, 200 iterations, one process", "ms", "× static"]
    text = table(head, out)
    fresh = [x for x in found if x.get("figure") == "fresh processes"]
    if fresh:
        f = fresh[0]
        out = [["static map (no dynamic obstacles)", num(f["static_ms"], 1), "1.0"],
               ["dynamic", num(f["dynamic_ms"], 1), num(f["ratio"], 1)]]  # fmt: skip
        text += "\n" + table([f"`{r['instance']}`, `aco`, N_v = 2, a process per run", "ms", "× static"], out)
    return text + source(data, used)


def perf_kernel(data: Data, root: Path) -> str:
    found, used = perf_rows(data, "kernel")
    r = found[0]
    out = [[num(r["aco_ms"], 1), num(r["plain_ms"], 1), num(r["ratio"]), str(r["runs"])]]
    return table(["`aco` ms (median)", "plain kernel ms (median)", "ratio", "runs"], out, "rrrr") + source(data, used)


def perf_candidates(data: Data, root: Path) -> str:
    found, used = perf_rows(data, "candidates")
    out = [[r["instance"], str(r["cities"]), "on (15)" if r["lists"] else "off", num(r["seconds"]),
            num(r["f2"], 1), num(r["gap"], 1)] for r in found]  # fmt: skip
    head = ["instance", "cities", "candidate lists", "seconds", "f2", "gap % to the reference"]
    return table(head, out, "lrlrrr") + source(data, used)


def perf_grid(data: Data, root: Path) -> str:
    found, used = perf_rows(data, "grid")
    small = next(r for r in found if r["figure"] == "501")
    big = next(r for r in found if r["figure"] == "1001")
    t = small["threads"]
    out = [["100 waypoints, 501 × 501, 50 obstacles", "obstacle test of all moves", num(small["build_s"], 3)],
           ["", f"A* pairwise (numba, {t} threads; 1 run)", num(small["astar_s"], 3)],
           ["", f"Dijkstra per source ({t} threads)", num(small["dijkstra_s"], 3)],
           ["", "whole cost model (Dijkstra)", num(small["model_s"], 3)],
           ["800 waypoints, 1001 × 1001, 200 obstacles", f"Dijkstra per source ({t} threads; 1 run)",
            num(big["dijkstra_s"], 1)]]  # fmt: skip
    text = table(["grid", "step", "seconds"], out, "llr")
    text += (f"\nA* and Dijkstra agree: {small['agree']} (largest difference "
             f"{small['max_diff']:.1e}).\n")  # fmt: skip
    return text + source(data, used)


# ------------------------------------------------------------------------------------------- index


def glance(data: Data, root: Path) -> str:
    out = []
    s = rows(data["quality-seed-aco"], "seed")
    out.append(["the paper's protocol on the seed map (`aco`, 20 seeds × 1000 iterations, every N_v)",
                f"{sum(r['hits'] for r in s)} / {sum(r['runs'] for r in s)} runs at the exact f2 optimum",
                "[quality](quality.md#the-papers-protocol-on-the-seed-map)"])  # fmt: skip
    for stem in stems(data, "quality-exact"):
        summ = {r["objective"]: r for r in rows(data[stem], "exact", summary=True)}
        out.append([f"exact optima, 22 small maps, `{data[stem]['solver']}` at "
                    f"{data[stem]['time_limit']:g} s a run",
                    f"f1 {summ['sum']['hits']} / {summ['sum']['cases']}, "
                    f"f2 {summ['max']['hits']} / {summ['max']['cases']} at the optimum",
                    "[quality](quality.md#exact-optima-on-small-maps)"])  # fmt: skip
    for stem in stems(data, "quality-mtsplib"):
        summ, cases = rows(data[stem], "gaps", summary=True), rows(data[stem], "gaps")
        invalid = sum(not r["valid"] for r in cases)
        if summ:
            solver, budget = data[stem]["solver"], data[stem]["time_limit"]
            out.append([f"MTSPLib min-max, 16 cases, `{solver}` at {budget:g} s",
                        f"median gap {num(summ[0]['median'])} %, worst {num(summ[0]['worst'])} %"
                        + (f"; {invalid} of {len(cases)} runs without a valid solution" if invalid else ""),
                        "[quality](quality.md#mtsplib-min-max-gaps)"])  # fmt: skip
    for stem in stems(data, "quality-fronts"):
        summ = rows(data[stem], "fronts", summary=True)
        if summ:
            out.append([f"Pareto fronts on small maps, `{data[stem]['solver']}`'s archive (1000 iterations)",
                        f"median hypervolume ratio {num(summ[0]['median'], 3)} to the exact front "
                        f"over {summ[0]['runs']} runs", "[quality](quality.md#pareto-fronts)"])  # fmt: skip
    refs = references(root)
    ours = sum(r["proof"].startswith("uavbench proof") for r in refs)
    proven = sum(r["proven_optimal"] == "true" for r in refs)
    out.append(["MTSPLib min-max optima proven", f"{proven} of {len(refs)} ({ours} by uavbench's proofs)",
                "[quality](quality.md#certified-lower-bounds-on-mtsplib)"])  # fmt: skip
    return table(["what", "result", "details"], out, "lll") + (
        "\n*Generated from `docs/results/data/*.json` and `instances/references.csv`; each linked table "
        "names its command, machine, commit and date.*\n"
    )


def data_files(data: Data, root: Path) -> str:
    out = []
    for stem, d in sorted(data.items()):
        load = "—" if "load" not in d else f"{d['load'][0]:.1f}"
        out.append([f"`{stem}.json`", f"`{d['command']}`", d["date"], d["commit"][:7], load])
    head = ["file", "command", "date", "commit", "load (1 min)"]
    return (
        table(head, out, "lllll")
        + f"\nMachine: {'; '.join(sorted({d['machine'] for d in data.values()}))}.\n"
    )


GENERATORS: dict[str, Callable[[Data, Path], str]] = {
    "seed": seed,
    "exact": exact,
    "exact-cases": exact_cases,
    "dynamic": dynamic,
    "mtsplib": mtsplib,
    "mtsplib-cases": mtsplib_cases,
    "bounds-shipped": bounds_shipped,
    "fronts": fronts,
    "limits": limits,
    "perf-aco": perf_aco,
    "perf-dp": perf_dp,
    "perf-dynamic": perf_dynamic,
    "perf-colony": perf_colony,
    "perf-kernel": perf_kernel,
    "perf-candidates": perf_candidates,
    "perf-grid": perf_grid,
    "glance": glance,
    "data-files": data_files,
}


def render(text: str, data: Data, root: Path = ROOT) -> str:
    """`text` with every generated block replaced by its generator's output for `data`."""

    def one(m: re.Match) -> str:
        name = m.group("name")
        if name not in GENERATORS:
            raise KeyError(f"unknown generated block {name!r} (known: {', '.join(GENERATORS)})")
        return m.group(1) + GENERATORS[name](data, root) + m.group(4)

    return BLOCK.sub(one, text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if a page is out of date")
    ap.add_argument("--data", type=Path, default=HERE / "data", help="the JSON files (docs/results/data)")
    args = ap.parse_args(argv)
    data, stale = load(args.data), []
    for page in PAGES:
        path = HERE / page
        text = path.read_text()
        new = render(text, data)
        if new != text:
            stale.append(page)
            if not args.check:
                path.write_text(new)
    if args.check and stale:
        print(f"out of date with their data: {', '.join(stale)} (run python docs/results/render.py)")
        return 1
    print(("checked: " if args.check else "rendered: ") + ", ".join(PAGES))
    return 0


if __name__ == "__main__":
    sys.exit(main())
