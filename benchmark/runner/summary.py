"""A console summary of an experiment's stored results (the HTML report is `uavbench report`)."""

from __future__ import annotations

import pandas as pd

from .store import Store


def print_summary(db, experiment: str) -> None:
    from ..report.analysis import below_proven, references

    df = Store(db, readonly=True).frame(experiment)
    if df.empty:
        print("no results")
        return
    status = df.pivot_table(index="solver", columns="status", values="key", aggfunc="count", fill_value=0)
    print("\njobs by solver and status:")
    print(status.to_string())
    runs = df[df.objective != "pareto"]
    best = runs.groupby(["instance_name", "model", "n_uavs", "solver"]).f2.min().unstack("solver")
    flagged = below_proven(df, references(df))
    with pd.option_context(
        "display.width", 160, "display.max_columns", 20, "display.float_format", "{:.4f}".format
    ):
        print(
            "\nbest f2 (longest route: m; makespan: s on dynamic missions) per instance, cost model and "
            "fleet size:"
        )
        print(best.to_string())
        print("\nmedian wall time (s) per solver:")
        print(runs.groupby("solver").wall_time.median().to_string())
        if len(flagged):
            print(
                f"\nWARNING: {len(flagged)} valid run(s) below a value taken as proven (an exact optimum, a "
                "shipped proven value or certified bound): the value is refuted, and the report calls it "
                "no longer proven:"
            )
            print(flagged.to_string(index=False))
