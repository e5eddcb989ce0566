"""`uavbench report`: HTML pages from the results store alone (no re-solving), offline, PNG figures.

Writes reports/<experiment>/index.html (the digest: per instance family who is best, by how much, how
far from proven optima; runs below a proven value), one page per section 1-9 (`SECTIONS`), one page per
instance, figures/ and tables/ (a CSV beside every table). Every string from a file or the store is
HTML-escaped (jinja2 autoescape, pandas `to_html(escape=True)`).
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
from jinja2 import Environment, FileSystemLoader, select_autoescape

from solvers.errors import InputError
from solvers.problem import Problem

from .. import ROOT
from ..library.readers import read_instance
from ..library.references import seed_map_hash
from ..runner.run import experiment_name, experiment_store
from . import analysis, figures, timeline
from .digest import digest
from .numbers import formatters, number
from .plot import plot_routes

TEMPLATES = Path(__file__).resolve().parent / "templates"


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", str(text))


class _Writer:
    def __init__(self, out: Path):
        self.out = out
        (out / "figures").mkdir(parents=True, exist_ok=True)
        (out / "tables").mkdir(parents=True, exist_ok=True)

    def table(self, df: pd.DataFrame, name: str) -> dict:
        csv = f"tables/{_slug(name)}.csv"
        df.to_csv(self.out / csv, index=False)
        html = df.to_html(
            index=False,
            classes="sortable",
            border=0,
            na_rep="",
            escape=True,
            formatters=formatters(df),
        )
        return {"html": html, "csv": csv}

    def figure(self, name: str, ext: str = "png") -> tuple[Path, str]:
        rel = f"figures/{_slug(name)}.{ext}"
        return self.out / rel, rel


SECTIONS = [  # (page, link, heading, what it holds): a page each, linked from the index and every page's bar
    ("summary", "Summary", "1. Summary by instance family", "gap to the reference, certified gap, success "
     "and time per family, solver and objective; the references used; runs below a proven value"),
    ("table4", "Table 4", "2. The seed paper's Table 4, side by side", "the paper's Dist, T_max and CPU "
     "time beside ours and the exact optima, with the differences stated"),
    ("pareto", "Pareto", "3. Pareto fronts", "hypervolumes of every set drawn (the fronts are on the "
     "instance pages)"),
    ("convergence", "Convergence", "4. Convergence", "best f2 and f1 per iteration of the colonies, mean "
     "over seeds"),
    ("routes", "Routes", "5. Route maps", "the best solution of each solver on the seed map (every "
     "instance's on its page)"),
    ("fleet", "Fleet", "6. Fleet-size advice", "the smallest fleet within 5 % of the best T_max; T_max and "
     "f1 against N_v"),
    ("scaling", "Scaling", "7. Scaling", "median solve time against waypoints per solver"),
    ("statistics", "Statistics", "8. Statistics", "paired Wilcoxon signed-rank tests (Holm) and a "
     "performance profile"),
    ("metadata", "Metadata", "9. Run metadata", "machine, cores, commit, package versions, seeds, the "
     "experiment file"),
]  # fmt: skip


def write_report(
    experiment: str = "default", results: str | Path | None = None, out: str | Path | None = None
) -> Path:
    experiment = experiment_name(experiment)  # a name, or an experiment file
    store = experiment_store(experiment, results)
    df, meta = store.frame(experiment), store.runs()
    store.close()
    if df.empty:
        raise InputError(str(store.path), "", f"no results for experiment {experiment!r}")
    out = Path(out or Path("reports") / experiment).resolve()  # default: reports/ in the current directory
    w = _Writer(out)
    env = Environment(loader=FileSystemLoader(TEMPLATES), autoescape=select_autoescape(["html"]))
    env.globals.update(experiment=experiment, sections=SECTIONS)
    env.filters["number"] = number
    refs = analysis.references(df)
    runs = analysis.with_gaps(df, refs)
    instances = {path: read_instance(ROOT / path) for path in sorted(df.instance.unique())}
    speed = {inst.name: inst.fleet.speed for inst in instances.values()}

    hv_rows, conv_figs, route_figs, fleet_figs, pages = [], [], [], [], []
    for path, inst in instances.items():
        page = f"instance-{_slug(inst.name)}.html"
        pages.append({"name": inst.name, "page": page, "family": analysis.family(path), "n": inst.n})
        blocks = _instance_blocks(
            w,
            df[df.instance == path],
            runs[runs.instance == path],
            refs,
            inst,
            path,
            hv_rows,
            conv_figs,
            route_figs,
            fleet_figs,
        )
        results_table = (
            runs[runs.instance == path]
            .groupby(["model", "n_uavs", "objective", "solver"])
            .agg(
                **{
                    "runs": ("key", "size"),
                    "best f1": ("f1", "min"),
                    "best f2": ("f2", "min"),
                    "median gap %": ("gap_pct", "median"),
                    "median time s": ("wall_time", "median"),
                }
            )
            .reset_index()
        )
        (out / page).write_text(
            env.get_template("instance.html").render(
                page=page,
                name=inst.name,
                description=inst.description,
                path=path,
                n=inst.n,
                n_obstacles=len(inst.obstacles),
                results=w.table(results_table, f"{inst.name}-results"),
                blocks=blocks,
            )
        )

    flagged = analysis.below_proven(df, refs)
    seed_routes = [f for f in route_figs if f["seed_map"]]
    last = meta.iloc[-1].metadata if len(meta) else {}
    context = {
        "summary": dict(
            summary=w.table(analysis.summary(runs), "summary"),
            refs=w.table(analysis.references_shown(refs), "references"),
            flagged=w.table(flagged, "below-proven"),
            n_flagged=len(flagged),
        ),
        "table4": _table4(w, runs, refs, speed),
        "pareto": dict(hv=w.table(pd.DataFrame(hv_rows), "hypervolumes")),
        "convergence": dict(convergence=conv_figs),
        "routes": dict(routes=seed_routes or route_figs[:2]),
        "fleet": dict(fleet=w.table(analysis.fleet_advice(runs, refs), "fleet-advice"), figures=fleet_figs),
        "scaling": dict(scaling=_scaling(w, runs)),
        "statistics": _statistics(w, runs),
        "metadata": _metadata(w, df, meta, last),
    }
    for page, _, heading, _ in SECTIONS:
        html = env.get_template(f"{page}.html").render(heading=heading, page=page, **context[page])
        (out / f"{page}.html").write_text(html)
    html = env.get_template("index.html").render(
        page="index",
        description=_description(last),
        n_rows=len(df),
        solvers=sorted(df.solver.unique()),
        instances=pages,
        machine=last.get("machine", ""),
        commit=last.get("commit", "")[:12],
        digest=w.table(digest(runs, refs), "digest"),
        flagged=flagged.head(FLAGS_SHOWN).to_dict("records"),
        n_flagged=len(flagged),
        route=(seed_routes or route_figs)[:1],
    )
    (out / "index.html").write_text(html)
    return out / "index.html"


FLAGS_SHOWN = 5  # runs below a proven value listed on the index (all of them on the summary page)


def _table4(w, runs, refs, speed) -> dict:
    tables = analysis.table4(runs, refs, speed)
    return dict(
        tables=[(label, w.table(t, f"table4-{label.split()[0]}")) for label, t in tables.items()],
        notes=analysis.table4_notes(tables),
    )


def _scaling(w, runs) -> dict:
    path, src = w.figure("scaling")
    figures.scaling(runs[runs.success], path)
    caption = (
        "Median wall time per solver against the number of waypoints (log scale), over every stored run "
        "of this experiment."
    )
    return {"src": src, "caption": caption}


def _statistics(w, runs) -> dict:
    path, src = w.figure("performance-profile")
    figures.profile(analysis.performance_profile(runs), path)
    caption = (
        "Performance profile on f2: for each solver, the share of configurations (instance, cost model, "
        "N_v) where its median f2 is within a factor tau of the best solver's."
    )
    return dict(
        tests=w.table(analysis.paired_tests(runs), "paired-tests"), profile={"src": src, "caption": caption}
    )


def _metadata(w, df, meta, last) -> dict:
    meta_table = pd.DataFrame(
        [
            {
                "run": r.run_id,
                "started": r.started,
                "machine": r.metadata.get("machine"),
                "cores": r.metadata.get("cores"),
                "commit": r.metadata.get("commit", "")[:12],
                "versions": ", ".join(f"{k} {v}" for k, v in r.metadata.get("versions", {}).items()),
            }
            for r in meta.itertuples()
        ]
    )
    seeds = df.groupby("solver").seed.nunique().rename("distinct seeds").reset_index()
    return dict(
        meta=w.table(pd.concat([meta_table, seeds], axis=1), "metadata"),
        experiment_text=last.get("experiment_text", ""),
    )


def _description(meta: dict) -> str:
    for line in meta.get("experiment_text", "").splitlines():
        if line.startswith("description"):
            return line.split("=", 1)[1].strip().strip('"')
    return ""


def _dynamic_figures(w, problem, best, tag, solver, model, m) -> list[dict]:
    """A dynamic mission's best solution (least makespan) of one solver: timeline and animation."""
    routes = problem.from_ids(best.routes)
    label = f"{problem.instance.name} · N_v={m} · {solver} · f1={best.f1:.2f} s f2={best.f2:.2f} s"
    note = ""
    if solver not in ("dp", "aco", "aco-ls", "greedy"):
        note = (
            " It planned on a static variant (dynamic obstacles present or absent at all times) and its "
            "routes were flown in the moving world: the price of planning as if the world stood still."
        )
    fpath, src = w.figure(f"{tag}-{solver}-timeline")
    timeline.plot_timeline(problem, routes, fpath, label)
    apath, asrc = w.figure(f"{tag}-{solver}-animation", "svg")
    timeline.animate_svg(problem, routes, apath, label)
    flown = ""
    if pd.notna(best.get("distance")):
        flown = f" All UAVs: {best.distance:.1f} m flown, {best.hover:.2f} s hovered, {best.energy:.3f} Wh."
    timeline_caption = (
        f"Timeline of the best solution (least f2) of {solver}: per UAV flight, hover and arrivals, "
        "beside the dynamic obstacles' windows." + flown + note
    )
    animation_caption = (
        f"Animation (looping) of the same solution of {solver}: UAVs as dots along their timed paths; "
        "dynamic obstacles red, shown during their windows and moved along their tracks."
    )
    return [{"src": src, "caption": timeline_caption}, {"src": asrc, "caption": animation_caption}]


def _instance_blocks(
    w, rows, runs, refs, inst, path, hv_rows, conv_figs, route_figs, fleet_figs
) -> list[dict]:
    blocks = []
    indexed = refs.set_index(["instance_name", "model", "n_uavs", "objective"])
    r, lower = indexed.reference, indexed.lower_bound
    for model in sorted(rows.model.unique()):
        problem = Problem.from_instance(inst, model) if inst.n <= 200 else None
        for m in sorted(rows[rows.model == model].n_uavs.unique()):
            g = rows[(rows.model == model) & (rows.n_uavs == m)]
            tag = f"{inst.name}-{model}-{m}"
            block = {"title": f"{model} model · N_v = {m}", "figures": [], "hv": None}
            fpath, src = w.figure(f"{tag}-pareto")
            hv = figures.pareto(g, fpath, lower.get((inst.name, model, m, "max")))
            if hv:
                drawn = ", ".join(h["set"] for h in hv)
                for h in hv:
                    hv_rows.append({"instance": inst.name, "model": model, "N_v": m, **h})
                block["hv"] = w.table(pd.DataFrame(hv), f"{tag}-hypervolume")
                block["figures"].append(
                    {
                        "src": src,
                        "caption": f"Pareto front, {inst.name}, {model}, N_v = {m}, drawn: {drawn}. "
                        "The exact front is black; ACO archives are pooled over seeds (dots) with their "
                        "median attainment surface (dashed); every other solver's runs are points (x), one "
                        "per run; the shaded band lies below the proven lower bound on f2 (no solution "
                        "there), where there is one. Hypervolumes are computed "
                        "after normalising both objectives to [0, 1] by the ideal and nadir points of "
                        "all sets shown, with reference point (1.1, 1.1).",
                    }
                )
            fpath, src = w.figure(f"{tag}-convergence")
            conv = g[g.solver.isin(["aco", "aco-ls"]) & (g.objective == "max") & g.iterations.notna()]
            optima = {"f2": r.get((inst.name, model, m, "max")), "f1": r.get((inst.name, model, m, "sum"))}
            if figures.convergence(conv, optima, fpath):
                fig = {
                    "src": src,
                    "caption": f"Convergence, {inst.name}, {model}, N_v = {m}: best f2 (left) and best "
                    "f1 (right) in the archive per iteration, mean over seeds with a 90 % t-interval; "
                    "dotted lines "
                    "are the exact optima (or the reference values) of each objective.",
                }
                block["figures"].append(fig)
                conv_figs.append(fig)
            if problem is not None:
                for solver, s in runs[(runs.model == model) & (runs.n_uavs == m) & runs.success].groupby(
                    "solver"
                ):
                    best = s.loc[s.f2.idxmin()]
                    if problem.dynamic:
                        block["figures"] += _dynamic_figures(w, problem, best, tag, solver, model, m)
                        continue
                    fpath, src = w.figure(f"{tag}-{solver}-routes")
                    plot_routes(
                        problem,
                        problem.from_ids(best.routes),
                        fpath,
                        f"{inst.name} · {model} · N_v={m} · {solver} · f1={best.f1:.2f} f2={best.f2:.2f}",
                    )
                    fig = {
                        "seed_map": inst.content_hash() == seed_map_hash(),
                        "src": src,
                        "caption": f"Best solution (least f2) of {solver}: each UAV along its "
                        f"{model}-model path; start ▲, end ▼.",
                    }
                    block["figures"].append(fig)
                    route_figs.append(fig)
            blocks.append(block)
        fr = runs[(runs.model == model) & runs.success & (runs.objective == "max")]
        if fr.n_uavs.nunique() > 1:
            fpath, src = w.figure(f"{inst.name}-{model}-fleet")
            proven = analysis.proven_runs(fr)  # dp, ilp-*, bnp
            heur = fr[~proven]
            exact = fr[proven].groupby("n_uavs")[["t_max", "f1"]].min().reset_index()
            figures.fleet(heur, exact, fpath)
            fig = {
                "src": src,
                "caption": f"Fleet size, {inst.name}, {model} model: T_max and f1 of the min-max "
                "solutions against N_v (mean and 90 % interval over runs); stars are the exact optima of f2 "
                "(with the f1 of that solution).",
            }
            blocks.append({"title": f"{model} model · fleet size", "figures": [fig], "hv": None})
            fleet_figs.append(fig)
    return blocks
