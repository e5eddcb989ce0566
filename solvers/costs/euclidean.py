"""Straight-line cost model (no obstacle avoidance), with TSPLIB's rounding conventions as options.

Metrics: `exact` real Euclidean (the default, and what the min-max mTSP literature reports), `nint`
TSPLIB EUC_2D (nearest integer), `att` TSPLIB ATT pseudo-Euclidean, `geo` TSPLIB GEO (km on a sphere,
coordinates as DDD.MM latitude/longitude, with TSPLIB's own PI = 3.141592 and truncated degrees).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

from . import CostModel

BLOCK_BYTES = 64 * 2**20  # work arrays per block of rows: the n x n result is the only large allocation


def distance_matrix(xy: np.ndarray, metric: str = "exact") -> np.ndarray:
    """The n x n matrix, filled a block of rows at a time (no n x n x 2 temporary)."""
    xy = np.asarray(xy, dtype=float)
    if metric not in ("exact", "nint", "att", "geo"):
        raise ValueError(f"unknown metric {metric!r}")
    n = len(xy)
    out = np.empty((n, n))
    rows = max(1, BLOCK_BYTES // (8 * 4 * max(n, 1)))  # _geo holds about four row-block arrays
    for a in range(0, n, rows):
        out[a : a + rows] = _rows(xy, a, min(n, a + rows), metric)
    return out


def _rows(xy: np.ndarray, a: int, b: int, metric: str) -> np.ndarray:
    if metric == "geo":
        return _geo(xy, a, b)
    d = cdist(xy[a:b], xy)
    if metric == "nint":
        return np.floor(d + 0.5)
    if metric == "att":
        rij = d / np.sqrt(10.0)
        tij = np.floor(rij + 0.5)
        return np.where(tij < rij, tij + 1, tij)
    return d


def _geo(xy: np.ndarray, a: int, b: int) -> np.ndarray:
    deg = np.trunc(xy)
    rad = 3.141592 * (deg + 5.0 * (xy - deg) / 3.0) / 180.0
    lat, lng = rad[:, 0], rad[:, 1]
    q1 = np.cos(lng[a:b, None] - lng[None, :])
    q2 = np.cos(lat[a:b, None] - lat[None, :])
    q3 = np.cos(lat[a:b, None] + lat[None, :])
    arg = np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0)
    d = np.trunc(6378.388 * np.arccos(arg) + 1.0)
    d[np.arange(b - a), np.arange(a, b)] = 0.0
    return d


class EuclideanCosts(CostModel):
    name = "euclidean"

    @property
    def lengths(self) -> bool:
        """Only real Euclidean costs are the legs' lengths; TSPLIB's rounded (nint, att) and spherical (geo)
        metrics define a leg's cost by their own formula. The metric is the option's, else the file's."""
        return (self.params.get("metric") or self.instance.metric) == "exact"

    @classmethod
    def compute(cls, instance, metric: str | None = None) -> dict:
        return {"matrix": distance_matrix(instance.xy, metric or instance.metric)}

    def path(self, a: int, b: int) -> np.ndarray:
        return self.instance.xy[[a, b]].astype(float)
