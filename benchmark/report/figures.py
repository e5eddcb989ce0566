"""Report figures (PNG, matplotlib/seaborn). Each function writes one file and returns what it measured."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import moocore  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import seaborn as sns  # noqa: E402

from solvers.bounds.front import BoundSet, hypervolume  # noqa: E402

from ..runner.jobs import expand  # noqa: E402
from .analysis import hv_ratio, mean_ci, nondominated, proven_runs  # noqa: E402

sns.set_theme(style="whitegrid", context="paper")
ARCHIVE_SOLVERS = ("aco", "aco-ls")  # a Pareto archive a run, pooled; every other solver: one point a run
COLORS = dict(
    zip(
        ["aco", "aco-ls", "ortools", "ilp-highs", "ilp-cbc", "ilp-cvxpy", "greedy", "dp", "lkh", "pyvrp"],
        sns.color_palette("tab10", 10),
    )
)


def _save(fig, path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _solutions(rows: pd.DataFrame, solver: str) -> pd.DataFrame:
    """The solver's single-objective runs that returned a solution."""
    return rows[(rows.solver == solver) & rows.f1.notna() & (rows.objective != "pareto")]


def pareto(rows: pd.DataFrame, path, f2_bound: float | None = None) -> list[dict]:
    """Exact front, pooled ACO archives and their median attainment surface, every other solver's runs as
    points (ortools, pyvrp, lkh, greedy, the ilp-* and dp single-objective optima, plug-ins); hypervolume
    of each set, normalised to [0, 1] by the ideal and nadir points of all sets, reference point
    (1.1, 1.1); and, where the exact front is known, each solver's median per-run ratio to it. Below a
    proven lower bound `f2_bound` on f2 lies a shaded band: no solution can be there. Where runs carry a
    certified bound set (`bound_set` in the solver spec) and no exact front is known, its corners are drawn
    (dotted) and each set gets its certified HV gap: the corners' hypervolume less its own, over the
    corners' (the true front's hypervolume lies between the two)."""
    sets = {}
    exact = rows[(rows.objective == "pareto") & proven_runs(rows)]
    if len(exact):
        sets["exact front"] = np.array([[a["f1"], a["f2"]] for a in exact.iloc[0].archive])
    for solver in ARCHIVE_SOLVERS:
        arch = rows[(rows.solver == solver) & rows.archive.map(len).gt(0)]
        if len(arch):
            pts = [(a["f1"], a["f2"], k) for k, (_, r) in enumerate(arch.iterrows()) for a in r.archive]
            sets[f"{solver} (pooled)"] = np.array(pts)
    points = sorted(set(rows.solver) - set(ARCHIVE_SOLVERS))
    for solver in points:  # one solution a run: its points
        runs = _solutions(rows, solver)
        if len(runs):
            sets[solver] = runs[["f1", "f2"]].to_numpy()
    if not sets:
        return []
    allpts = np.vstack([s[:, :2] for s in sets.values()])
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    out = []
    for label, pts in sets.items():
        color = COLORS.get(label.split(" ")[0], "black")
        front = nondominated(pts)
        hv = moocore.hypervolume((front - lo) / span, ref=[1.1, 1.1])
        out.append({"set": label, "points": len(front), "hypervolume": hv})
        if label == "exact front":
            ax.step(front[:, 0], front[:, 1], where="post", color="black", lw=1.5, label=label, zorder=3)
            ax.scatter(front[:, 0], front[:, 1], color="black", s=18, zorder=3)
        elif label in points:
            ax.scatter(pts[:, 0], pts[:, 1], marker="x", color=color, s=40, label=label, zorder=4)
        else:
            ax.scatter(pts[:, 0], pts[:, 1], color=color, s=8, alpha=0.25, label=label)
            if pts.shape[1] == 3 and len(np.unique(pts[:, 2])) > 1:
                med = moocore.eaf(pts[:, :2], pts[:, 2], percentiles=[50])
                if len(med):
                    ax.step(
                        med[:, 0],
                        med[:, 1],
                        where="post",
                        color=color,
                        lw=1.2,
                        ls="--",
                        label=f"{label.split(' ')[0]} median attainment",
                    )
    bounds = BoundSet.union(list(rows.bound_set)) if "bound_set" in rows else None
    if bounds is not None and "exact front" not in sets:  # each set's certified gap to the true front
        corners = bounds.corners()
        corners = corners[np.argsort(corners[:, 0])]
        norm = lambda p: (p[:, :2] - lo) / span  # noqa: E731
        ref = np.maximum(1.1, norm(corners).max(axis=0) + 0.1)
        upper = hypervolume(norm(corners), ref)
        for r, pts in zip(out, sets.values()):
            r["certified HV gap"] = (upper - hypervolume(norm(nondominated(pts)), ref)) / upper
        ax.step(corners[:, 0], corners[:, 1], where="post", color="grey", lw=1.2, ls=":", zorder=2,
                label="certified bound set (no solution below)")  # fmt: skip
        ax.scatter(corners[:, 0], corners[:, 1], marker="+", color="grey", s=30, zorder=2)
    if "exact front" in sets:  # per run: its archive's hypervolume over the exact front's (analysis.hv_ratio)
        for r in out:
            runs = _solutions(rows, r["set"].split(" ")[0])
            ratios = [
                hv_ratio(
                    np.array([[a["f1"], a["f2"]] for a in x.archive] or [[x.f1, x.f2]]), sets["exact front"]
                )
                for x in runs.itertuples()
            ]
            r["median ratio to exact (per run)"] = float(np.median(ratios)) if ratios else None
    if f2_bound is not None and np.isfinite(f2_bound):
        bottom = min(ax.get_ylim()[0], f2_bound - 0.02 * span[1])
        ax.axhspan(bottom, f2_bound, color="grey", alpha=0.15, lw=0, label="below the proven f2 bound")
        ax.set_ylim(bottom=bottom)
    ax.set_xlabel("f1, total distance (m)")
    ax.set_ylabel("f2, longest route (m)")
    ax.legend(fontsize=7)
    _save(fig, path)
    return out


def convergence(rows: pd.DataFrame, optima: dict, path) -> bool:
    """Best f2 and best f1 over iterations: mean and 90 % t-interval over seeds, per solver; exact optima
    (`optima`: {"f1": ..., "f2": ...}) as dotted lines."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    drawn = False
    for ax, column, label in ((axes[0], 3, "f2"), (axes[1], 2, "f1")):
        for solver, g in rows.groupby("solver"):
            hist = [np.array(expand(h, column)) for h in g.history if len(h)]
            if len(hist) < 2:
                continue
            n = min(map(len, hist))
            mean, low, high = mean_ci(np.vstack([h[:n] for h in hist]))
            it = np.arange(1, n + 1)
            color = COLORS.get(solver, "grey")
            ax.plot(it, mean, color=color, label=f"{solver} (mean of {len(hist)} seeds)")
            ax.fill_between(it, low, high, color=color, alpha=0.25, label=f"{solver} 90 % CI")
            drawn = True
        if optima.get(label) is not None:
            ax.axhline(optima[label], color="black", ls=":", label="exact optimum")
        ax.set_xscale("log")
        ax.set_xlabel("iteration")
        ax.set_ylabel(f"best {label} so far (m)")
    if not drawn:
        plt.close(fig)
        return False
    axes[0].legend(fontsize=7)
    _save(fig, path)
    return True


def fleet(rows: pd.DataFrame, exact: pd.DataFrame, path) -> None:
    """T_max and f1 against N_v: mean and 90 % interval of each solver's runs; exact optima as points."""
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.4))
    for ax, col, label in ((axes[0], "t_max", "T_max (s)"), (axes[1], "f1", "f1, total distance (m)")):
        for solver, g in rows.groupby("solver"):
            stats = g.groupby("n_uavs")[col].apply(lambda v: mean_ci(v.to_numpy()))
            x = stats.index.to_numpy()
            mean = np.array([s[0] for s in stats])
            err = np.array([[s[0] - s[1], s[2] - s[0]] for s in stats]).T
            ax.errorbar(
                x, mean, yerr=err, capsize=3, marker="o", ms=3, color=COLORS.get(solver), label=solver
            )
        if len(exact):
            ax.scatter(exact.n_uavs, exact[col], marker="*", s=90, color="black", label="exact", zorder=5)
        ax.set_xlabel("N_v")
        ax.set_ylabel(label)
    axes[0].legend(fontsize=7)
    _save(fig, path)


def scaling(runs: pd.DataFrame, path) -> None:
    med = runs.groupby(["solver", "n_waypoints"]).wall_time.median().reset_index()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for solver, g in med.groupby("solver"):
        ax.plot(g.n_waypoints, g.wall_time, marker="o", color=COLORS.get(solver), label=solver)
    ax.set_yscale("log")
    ax.set_xlabel("waypoints")
    ax.set_ylabel("median wall time (s)")
    ax.legend(fontsize=7)
    _save(fig, path)


def profile(ratios: pd.DataFrame, path) -> None:
    """Performance profile: share of configurations where a solver is within a factor tau of the best."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    taus = np.linspace(1, max(1.05, float(np.nanmax(ratios.to_numpy())) * 1.02), 200)
    for solver in ratios.columns:
        r = ratios[solver].dropna().to_numpy()
        ax.step(
            taus,
            [(r <= t + 1e-12).mean() for t in taus],
            where="post",
            color=COLORS.get(solver),
            label=solver,
        )
    ax.set_xlabel("tau (f2 / best f2 of the configuration)")
    ax.set_ylabel("share of configurations")
    ax.legend(fontsize=7)
    _save(fig, path)
