"""Straight-line cost model (no obstacle avoidance) in the instance's metric: `exact` real Euclidean (the
default, and what the min-max mTSP literature reports), or TSPLIB's `nint` (EUC_2D), `att` or `geo`
(`solvers.costs.metrics`, where each metric's leg cost is defined)."""

from __future__ import annotations

import numpy as np

from . import CostModel
from .metrics import METRICS

BLOCK_BYTES = 64 * 2**20  # work arrays per block of rows: the n x n result is the only large allocation


def distance_matrix(xy: np.ndarray, metric: str = "exact") -> np.ndarray:
    """The n x n matrix of `METRICS[metric]`, filled a block of rows at a time (no n x n x 2 temporary);
    a waypoint to itself costs 0."""
    xy = np.asarray(xy, dtype=float)
    if metric not in METRICS:
        raise ValueError(f"unknown metric {metric!r}")
    cost, n = METRICS[metric], len(xy)
    out = np.empty((n, n))
    rows = max(1, BLOCK_BYTES // (8 * 6 * max(n, 1)))  # the metric functions hold about six block arrays
    for a in range(0, n, rows):
        b = min(n, a + rows)
        out[a:b] = cost(xy[a:b, None, :], xy[None, :, :])
        out[np.arange(a, b), np.arange(a, b)] = 0.0
    return out


class EuclideanCosts(CostModel):
    name = "euclidean"

    @classmethod
    def compute(cls, instance) -> dict:
        return {"matrix": distance_matrix(instance.xy, instance.metric)}

    def path(self, a: int, b: int) -> np.ndarray:
        return self.instance.xy[[a, b]].astype(float)
