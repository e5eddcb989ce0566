"""Shipped reference values: best known values (`instances/references.csv`) and the seed paper's own Table 4
(`instances/seed/paper-table4.csv`); provenance in `instances/README.md`."""

from __future__ import annotations

import csv
import functools
from pathlib import Path

import pandas as pd

from solvers.instance import Reference

from .. import INSTANCES


def load_references(
    objective: str = "max", path: Path = INSTANCES / "references.csv"
) -> dict[tuple[str, int], Reference]:
    """(instance name, m) -> the reference value for `objective` ("max": min-max rows, "sum": min-sum)."""
    want = {"max": "minmax", "sum": "minsum"}[objective]
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["objective"] == want:
                out[(row["instance"], int(row["m"]))] = Reference(
                    objective,
                    int(row["m"]),
                    float(row["value"]),
                    row["proven_optimal"] == "true",
                    row["source"],
                    row["value"],
                    float(row["lower_bound"]) if row.get("lower_bound") else None,
                )
    return out


SEED_MAP = INSTANCES / "seed" / "aguiar16.toml"


@functools.cache
def seed_map_hash() -> str:
    """The seed paper's map is known by its content (any copy of it, under any name or path, is it)."""
    from .readers import read_instance

    return read_instance(SEED_MAP).content_hash()


def load_paper_table4(path: Path = INSTANCES / "seed" / "paper-table4.csv") -> pd.DataFrame:
    """The seed paper's Table 4 as printed: n_uavs, quantity (dist m, t_max s, cpu_time s), mean/min/max/std
    over its 20 MOACS + A* runs on the 16-waypoint map (CPU: MATLAB on an Intel i7-7500U). The statistics
    stay text, with exactly the paper's digits (`102.73`, `128.20`); convert where a number is needed."""
    return pd.read_csv(path, dtype={"mean": str, "min": str, "max": str, "std": str})
