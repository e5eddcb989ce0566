"""Tables for the report, computed from the results store alone (no re-solving)."""

from __future__ import annotations

import functools

import moocore
import numpy as np
import pandas as pd
from scipy import stats

from solvers.errors import InputError
from solvers.registry import solver_class

from ..library.references import load_paper_table4, load_references, seed_map_hash
from .numbers import number

CONFIG = ["instance_name", "model", "n_uavs"]
OK = ("optimal", "feasible")
REF_TOLERANCE = 1e-5  # relative: a run this close to a shipped value is at it, not better
NOISE = 1e-9  # relative: float noise between two sums of the same legs


@functools.cache
def proves_optimality(solver: str) -> bool:
    """Whether the solver's class declares that it proves optimality (dp, ilp-*, bnp): only its `optimal` is
    taken as proven. A solver the registry does not know here (a plug-in not registered) proves nothing."""
    try:
        return solver_class(solver).proves_optimality
    except InputError:
        return False


def proven_runs(rows: pd.DataFrame) -> pd.Series:
    """The rows whose `optimal` status is a proof: claimed by a solver that proves optimality."""
    return (rows.status == "optimal") & rows.solver.map(proves_optimality).astype(bool)


def references(df: pd.DataFrame) -> pd.DataFrame:
    """Per configuration and objective: the value to score against, and where it comes from.

    An `optimal` row of a solver that proves optimality gives the exact optimum (proven); else a shipped
    best known value (euclidean instances, `instances/references.csv`), proven or not; else the best any
    solver found here (not proven). A value taken as proven (an exact optimum, a shipped proven value or
    certified lower bound) that a valid run lies below, beyond rounding, is refuted: it is neither the
    reference nor a lower bound, and `refuted` names it; `refuted_below` is the value below which a run
    refutes it (`below_proven` lists those runs). So is a job's own certified bound (`bound = SECONDS`),
    which `with_gaps` then ignores; `best_found` is the least value of any valid run.
    """
    rows = []
    known = {"max": load_references("max"), "sum": load_references("sum")}
    valid = df[(df.valid == 1) & (df.objective != "pareto")]
    for (name, model, m), g in valid.groupby(CONFIG):
        for objective, col in (("sum", "f1"), ("max", "f2")):
            if not (g.objective == objective).any():
                continue  # nobody optimised it here: no reference to list
            found = g[col].min()
            exact = g[proven_runs(g) & (g.objective == objective)].groupby("solver")[col].min()
            ref = known[objective].get((name, m)) if model == "euclidean" else None
            claims = _claims(exact, ref)
            refuted = [c for c in claims if found < c[0] * (1 - c[2])]
            standing = [c[0] for c in claims if c not in refuted]
            if objective == "max":
                refuted += _refuted_job_bound(g, found)
            exact = exact[exact.isin(standing)]
            bound = max(standing, default=None)
            if len(exact):
                row = (exact.min(), True, "exact", None)
            elif ref is not None and not (ref.proven and ref.value not in standing):
                beats = not ref.proven and found < ref.value * (1 - REF_TOLERANCE)
                source = "found here (beats best known)" if beats else "best known"
                row = (found, False, source, None) if beats else (ref.value, ref.proven, source, ref.printed)
            else:
                row = (found, False, "best found here" + (" (below a proven value)" if refuted else ""), None)
            below = max((v * (1 - t) for v, _, t in refuted), default=np.nan)
            refuted_text = "; ".join(c[1] for c in refuted)
            rows.append((name, model, m, objective, *row, bound, found, refuted_text, below))
    columns = [*CONFIG, "objective", "reference", "proven", "reference_source", "printed"]
    columns += ["lower_bound", "best_found", "refuted", "refuted_below"]
    return pd.DataFrame(rows, columns=columns)


def _claims(exact: pd.Series, ref) -> list[tuple[float, str, float]]:
    """What would be taken as proven for one configuration and objective, as (value, what, tolerance): the
    exact optima (per solver) and a shipped proven value or certified bound. A run refutes a claim only below
    value (1 - tolerance): a shipped value carries 2 to 4 decimals (REF_TOLERANCE), ours only float noise."""
    claims = [(v, f"optimal from {s} ({number(v)})", NOISE) for s, v in exact.items()]
    if ref is not None and ref.proven:
        claims.append((ref.value, f"shipped proven value ({ref.printed})", REF_TOLERANCE))
    elif ref is not None and ref.lower_bound is not None:
        what = f"shipped certified bound ({number(ref.lower_bound)})"
        claims.append((ref.lower_bound, what, REF_TOLERANCE))
    return claims


def _refuted_job_bound(g: pd.DataFrame, found: float) -> list[tuple[float, str, float]]:
    """The largest certified bound a job of this configuration gave its own run (`bound = SECONDS`), as a
    refuted claim if a valid run lies below it."""
    jobs = g.get("certified_bound", pd.Series(np.nan, index=g.index))
    if not jobs.notna().any():
        return []
    job = g.loc[jobs.idxmax()]
    bound = job.certified_bound
    if found >= bound * (1 - NOISE):
        return []
    return [(bound, f"certified bound of {job.solver}'s job ({number(bound)})", NOISE)]


def below_proven(df: pd.DataFrame, refs: pd.DataFrame) -> pd.DataFrame:
    """The valid runs below a value the report would take as proven (see `references`): a false proof, a
    solver that lies `optimal`, or a shipped value on other distances. One row a run and refuted objective."""
    valid = df[(df.valid == 1) & (df.objective != "pareto")]
    out = []
    for objective, col in (("max", "f2"), ("sum", "f1")):
        r = refs[(refs.objective == objective) & refs.refuted_below.notna()]
        hit = valid.merge(r, on=CONFIG, suffixes=("", "_ref"))
        hit = hit[hit[col] < hit.refuted_below]
        out.append(hit.assign(refuted_objective=objective, value=hit[col]))
    flagged = pd.concat(out)
    columns = {"instance_name": "instance", "model": "model", "n_uavs": "N_v", "refuted_objective": "refutes"}
    columns |= {"solver": "solver", "objective": "run objective", "status": "status", "seed": "seed"}
    columns |= {"value": "value", "refuted": "refuted"}
    return flagged[list(columns)].rename(columns=columns).reset_index(drop=True)


def references_shown(refs: pd.DataFrame) -> pd.DataFrame:
    """The references table as the report shows it: a shipped value with exactly its printed digits,
    ours rounded like every other measurement."""
    shown = refs.assign(
        reference=[p if isinstance(p, str) else number(v) for v, p in zip(refs.reference, refs.printed)],
        # a lower bound is rounded down, so the page never shows more than was proven
        lower_bound=[number(np.floor(v * 1e4) / 1e4) if pd.notna(v) else "" for v in refs.lower_bound],
        best_found=refs.best_found.map(number),
    )
    return shown.drop(columns=["printed", "refuted_below"])


def with_gaps(df: pd.DataFrame, refs: pd.DataFrame) -> pd.DataFrame:
    runs = df[df.objective.isin(["sum", "max"])].merge(refs, on=[*CONFIG, "objective"], how="left")
    value = np.where(runs.objective == "sum", runs.f1, runs.f2)
    gap = (value - runs.reference) / runs.reference * 100
    # rounding noise is no gap; a shipped value is only as exact as its printed decimals
    noise = np.where(runs.reference_source == "best known", REF_TOLERANCE * 100, NOISE * 100)
    runs["gap_pct"] = np.where(np.abs(gap) < noise, 0.0, gap)
    # to a proven lower bound (an exact optimum, a shipped certified bound, or the one this run's job
    # certified itself, the larger): the run is at most this far from optimal
    own = pd.to_numeric(runs.get("certified_bound", pd.Series(np.nan, index=runs.index)), errors="coerce")
    own = own.where(~(runs.best_found < own * (1 - NOISE)))  # a bound that a valid run lies below: refuted
    lower = np.fmax(runs.lower_bound.astype(float), own)
    certified = (value - lower) / lower * 100
    runs["certified_gap_pct"] = np.where(np.abs(certified) < NOISE * 100, 0.0, certified)
    runs["success"] = runs.status.isin(OK) & (runs.valid == 1)
    return runs


FAMILIES = {"instances/seed/": "seed map", "instances/mtsplib/": "MTSPLib", "instances/mils/": "MILS",
            "instances/scaling/": "generated", "instances/geo/": "geographic",
            "instances/dynamic/": "dynamic"}  # fmt: skip


def family(instance_path: str) -> str:
    """The instance family of a stored instance path (files elsewhere count as user instances)."""
    return next((name for prefix, name in FAMILIES.items() if instance_path.startswith(prefix)), "user")


def summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Section 1: per instance family, solver and objective, the gap to the reference, success and time."""
    g = runs.assign(family=runs.instance.map(family)).groupby(["family", "solver", "objective"])
    out = pd.DataFrame(
        {
            "runs": g.size(),
            "median gap %": g.gap_pct.median(),
            "mean gap %": g.gap_pct.mean(),
            "worst gap %": g.gap_pct.max(),
            "median certified gap %": g.certified_gap_pct.median(),
            "worst certified gap %": g.certified_gap_pct.max(),
            "at reference %": g.apply(lambda x: 100 * (x.gap_pct < 1e-6).mean(), include_groups=False),
            "success %": g.success.mean() * 100,
            # a heuristic that found nothing (a failure of the solver, not of the instance)
            "no solution %": g.apply(
                lambda x: 100 * (x.status == "no_solution").mean(), include_groups=False
            ),
            "median time s": g.wall_time.median(),
            "median setup s": g.setup_time.median(),  # one-off per process, not in the time
        }
    )
    return out.reset_index()


TABLE4 = {"dist": ("Dist (m)", "f1"), "t_max": ("T_max (s)", "t_max"), "cpu_time": ("CPU (s)", "cpu_time")}
STATS = ("mean", "min", "max", "std")


def table4(runs: pd.DataFrame, refs: pd.DataFrame, speed: dict) -> dict[str, pd.DataFrame]:
    """Section 2: the paper's Table 4 (Dist, T_max, CPU time; mean, min, max, std over its 20 runs) beside
    ours: `aco` on the seed map, per cost model, Dist = f1 and T_max = f2 / speed of each run's best-f2
    solution, and the exact optima (min f1; min f2 / speed). One table per quantity, a row per N_v."""
    paper = load_paper_table4()
    aco = runs[(runs.solver == "aco") & (runs.instance_hash == seed_map_hash()) & runs.success]
    r = refs.set_index([*CONFIG, "objective"]).reference
    out = {}
    for quantity, (label, col) in TABLE4.items():
        rows = []
        for _, p in paper[paper.quantity == quantity].iterrows():
            m = int(p.n_uavs)
            row = {"N_v": m, **{f"paper {s}": p[s] for s in STATS}}  # text, as printed
            for (name, model), g in aco[aco.n_uavs == m].groupby(["instance_name", "model"]):
                row.update({f"aco {model} {s}": getattr(g[col], s)() for s in STATS})
                if quantity == "dist":
                    row[f"exact {model}"] = r.get((name, model, m, "sum"))
                elif quantity == "t_max" and (name, model, m, "max") in r:
                    row[f"exact {model}"] = r[(name, model, m, "max")] / speed.get(name, 20.0)
            rows.append(row)
        out[label] = pd.DataFrame(rows)
    return out


def table4_notes(tables: dict[str, pd.DataFrame]) -> list[str]:
    """What differs between the paper's Table 4 and ours, stated from the numbers themselves."""
    notes = []
    tables = {k: t.apply(pd.to_numeric) for k, t in tables.items()}  # the paper's columns are text
    dist = tables["Dist (m)"]
    for model in ("grid", "visibility"):
        if f"exact {model}" not in dist:
            continue
        below = dist[dist["paper min"] < dist[f"exact {model}"] - 1e-9].N_v.tolist()
        above = dist[dist["paper min"] > dist[f"exact {model}"] + 1e-9].N_v.tolist()
        sides = [f"{word} it for N_v = {_list(v)}" for word, v in (("below", below), ("above", above)) if v]
        notes.append(
            f"Dist: the paper's minimum lies {' and '.join(sides)} (the exact {model} optimum of f1)."
        )
    if any(c.startswith("exact") for c in dist) and len(notes) == 2:
        notes.append(
            "A best run below an optimum is impossible on the same distances: the paper's Dist minima sit "
            "between our grid (1 m, 8-connected) and visibility (exact Euclidean) optima, so its grid or its "
            "distances were not ours."
        )
    t_max = tables["T_max (s)"]
    exact = [c for c in t_max if c.startswith("exact")]
    if exact:
        ratio = (t_max["paper mean"] / t_max[exact[0]]).median()
        whole = dist["paper mean"] / 20.0
        notes.append(
            f"T_max: the paper's values are about {ratio:.0f} times f2 / 20 m/s of the exact optimum, and "
            f"even its total distance Dist / 20 m/s is only {whole.min():.1f} to {whole.max():.1f} s: its "
            "T_max is not f2 / speed. Ours is, by definition."
        )
    cpu = tables["CPU (s)"]
    ours = [c for c in cpu if c.startswith("aco") and c.endswith("mean")]
    if ours:
        notes.append(
            f"CPU: the paper's runs took {cpu['paper mean'].min():.0f} to {cpu['paper mean'].max():.0f} s "
            f"each (MATLAB, Intel i7-7500U); ours take {1e3 * cpu[ours].median().median():.0f} ms of CPU "
            "each (this machine: see Run metadata)."
        )
    return notes


def _list(values) -> str:
    return ", ".join(map(str, values))


def nondominated(points: np.ndarray) -> np.ndarray:
    """The non-dominated (f1, f2) points of a set, sorted by f1."""
    pts = np.unique(np.asarray(points, float)[:, :2], axis=0)
    keep, best = [], np.inf
    for p in pts[np.lexsort((pts[:, 1], pts[:, 0]))]:
        if p[1] < best - 1e-9:
            keep.append(p)
            best = p[1]
    return np.array(keep)


def hv_ratio(points: np.ndarray, exact: np.ndarray) -> float:
    """Hypervolume of `points` over that of the exact front, both normalised by the exact front's ideal
    and nadir points (a side of zero width is scaled by its ideal value instead), reference (1.1, 1.1)."""
    exact = nondominated(exact)
    lo, hi = exact.min(axis=0), exact.max(axis=0)
    span = np.where(hi > lo, hi - lo, np.abs(lo))
    norm = lambda p: (nondominated(p) - lo) / span  # noqa: E731
    return float(
        moocore.hypervolume(norm(points), ref=[1.1, 1.1]) / moocore.hypervolume(norm(exact), ref=[1.1, 1.1])
    )


def mean_ci(values: np.ndarray, level: float = 0.90, axis: int = 0):
    """Mean and a `level` t-interval over the first axis."""
    values = np.asarray(values, float)
    n = values.shape[axis]
    mean = values.mean(axis=axis)
    if n < 2:
        return mean, mean, mean
    half = stats.t.ppf(0.5 + level / 2, n - 1) * values.std(axis=axis, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def fleet_advice(runs: pd.DataFrame, refs: pd.DataFrame, tolerance: float = 0.05) -> pd.DataFrame:
    """Section 6: per instance and model, the smallest N_v whose T_max is within `tolerance` of the best."""
    rows = []
    best = runs[runs.success & (runs.objective == "max")]
    for (name, model), g in best.groupby(["instance_name", "model"]):
        per = g.groupby("n_uavs").t_max.min()
        if len(per) < 2:
            continue
        target = per.min() * (1 + tolerance)
        rows.append(
            {
                "instance": name,
                "model": model,
                "fleet sizes": ", ".join(map(str, per.index)),
                "best T_max s": per.min(),
                "smallest N_v within 5 %": int(per[per <= target].index.min()),
            }
        )
    return pd.DataFrame(rows).round(4)


def holm(pvalues: list[float]) -> list[float]:
    """Holm's step-down adjustment."""
    order = np.argsort(pvalues)
    adjusted, running = np.empty(len(pvalues)), 0.0
    for rank, i in enumerate(order):
        running = max(running, (len(pvalues) - rank) * pvalues[i])
        adjusted[i] = min(1.0, running)
    return adjusted.tolist()


def paired_tests(runs: pd.DataFrame) -> pd.DataFrame:
    """Section 8: Wilcoxon signed-rank on the per-configuration median f2 of each pair of solvers."""
    med = (
        runs[runs.success & (runs.objective == "max")]
        .groupby([*CONFIG, "solver"])
        .f2.median()
        .unstack("solver")
    )
    pairs, p = [], []
    cols = list(med.columns)
    for i, a in enumerate(cols):
        for b in cols[i + 1 :]:
            both = med[[a, b]].dropna()
            diff = both[a] - both[b]
            if len(both) < 2 or np.allclose(diff, 0):
                continue
            res = stats.wilcoxon(both[a], both[b], zero_method="zsplit")
            pairs.append(
                {
                    "solver A": a,
                    "solver B": b,
                    "configurations": len(both),
                    "A better": int((diff < -1e-9).sum()),
                    "B better": int((diff > 1e-9).sum()),
                    "median f2 A - B": float(diff.median()),
                    "p": float(res.pvalue),
                }
            )
            p.append(float(res.pvalue))
    out = pd.DataFrame(pairs)
    if len(out):
        out["p (Holm)"] = holm(p)
    return out.round(6)


def performance_profile(runs: pd.DataFrame) -> pd.DataFrame:
    """Ratio of each solver's median f2 to the best solver's, per configuration (Dolan-More)."""
    med = (
        runs[runs.success & (runs.objective == "max")]
        .groupby([*CONFIG, "solver"])
        .f2.median()
        .unstack("solver")
    )
    return med.div(med.min(axis=1), axis=0)
