"""Best known values shipped in `instances/references.csv` (provenance in `instances/README.md`)."""

from __future__ import annotations

import csv
from pathlib import Path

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
                )
    return out
