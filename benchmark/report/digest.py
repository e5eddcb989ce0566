"""The digest at the top of the report: per instance family and objective, who is best and by how much."""

from __future__ import annotations

import pandas as pd

from .analysis import CONFIG, family
from .numbers import number

OBJECTIVES = {"max": "max (f2)", "sum": "sum (f1)"}
TIE = 1e-9  # percentage points: mean gaps closer than this are equal


def _standing(g: pd.DataFrame) -> pd.DataFrame:
    """Per solver: configurations run, success share, mean gap, worst certified gap, median time; best first
    (most configurations, then highest success, lowest mean gap, least median time)."""
    per = g.groupby("solver")
    out = pd.DataFrame(
        {
            "configurations": per.config.nunique(),
            "success": per.success.mean() * 100,
            "gap": per.gap_pct.mean(),
            "certified": per.certified_gap_pct.max(),
            "time": per.wall_time.median(),
        }
    )
    order = ["configurations", "success", "gap", "time"]
    return out.sort_values(order, ascending=[False, False, True, True])  # no gap (no solution): last


def _lead(best: pd.Series, nxt: pd.Series) -> str:
    """What the best solver has over the next one, in the first of the ranking's terms that differs."""
    if nxt.configurations != best.configurations:
        return f"ran {int(nxt.configurations)} of {int(best.configurations)} configurations"
    if nxt.success != best.success:
        return f"success {number(best.success, True)} % vs {number(nxt.success, True)} %"
    return f"{number(nxt.gap - best.gap, True)} pp lower gap"


def digest(runs: pd.DataFrame, refs: pd.DataFrame) -> pd.DataFrame:
    """One row per instance family and objective: configurations and how many have a proven reference; the
    best solver with its mean gap to the reference, worst certified gap (how far from optimal it is at
    most) and median time; the next solver and the best one's lead over it; the solvers tied with it (same
    coverage, success and mean gap, slower)."""
    runs = runs.assign(family=runs.instance.map(family), config=list(zip(*(runs[c] for c in CONFIG))))
    proven = refs.set_index([*CONFIG, "objective"]).proven
    rows = []
    for (fam, objective), g in runs.groupby(["family", "objective"]):
        configs = set(g.config)
        ranked = _standing(g)
        best = ranked.iloc[0]
        same = ranked[
            (ranked.configurations == best.configurations)
            & (ranked.success == best.success)
            & ((ranked.gap - best.gap).abs() < TIE)
        ]
        rest = ranked.drop(same.index)
        nxt = rest.iloc[0] if len(rest) else None
        rows.append(
            {
                "family": fam,
                "objective": OBJECTIVES[objective],
                "configurations": len(configs),
                "proven optima": sum(bool(proven.get((*c, objective), False)) for c in configs),
                "best": best.name,
                "mean gap %": best.gap,
                "worst certified gap %": best.certified,
                "median time s": best.time,
                "next": "" if nxt is None else nxt.name,
                "next mean gap %": None if nxt is None else nxt.gap,
                "lead": "" if nxt is None else _lead(best, nxt),
                "tied with": ", ".join(same.index[1:]),
            }
        )
    return pd.DataFrame(rows)
