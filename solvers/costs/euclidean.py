"""Straight-line cost model (no obstacle avoidance), with TSPLIB's rounding conventions as options.

Metrics: `exact` real Euclidean (the default, and what the min-max mTSP literature reports), `nint`
TSPLIB EUC_2D (nearest integer), `att` TSPLIB ATT pseudo-Euclidean, `geo` TSPLIB GEO (km on a sphere,
coordinates as DDD.MM latitude/longitude, with TSPLIB's own PI = 3.141592 and truncated degrees).
"""

from __future__ import annotations

import numpy as np

from . import CostModel


def distance_matrix(xy: np.ndarray, metric: str = "exact") -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    if metric == "geo":
        return _geo(xy)
    d = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2))
    if metric == "exact":
        return d
    if metric == "nint":
        return np.floor(d + 0.5)
    if metric == "att":
        rij = d / np.sqrt(10.0)
        tij = np.floor(rij + 0.5)
        return np.where(tij < rij, tij + 1, tij)
    raise ValueError(f"unknown metric {metric!r}")


def _geo(xy: np.ndarray) -> np.ndarray:
    deg = np.trunc(xy)
    rad = 3.141592 * (deg + 5.0 * (xy - deg) / 3.0) / 180.0
    lat, lng = rad[:, 0], rad[:, 1]
    q1 = np.cos(lng[:, None] - lng[None, :])
    q2 = np.cos(lat[:, None] - lat[None, :])
    q3 = np.cos(lat[:, None] + lat[None, :])
    arg = np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0)
    d = np.trunc(6378.388 * np.arccos(arg) + 1.0)
    np.fill_diagonal(d, 0.0)
    return d


class EuclideanCosts(CostModel):
    name = "euclidean"

    @property
    def lengths(self) -> bool:
        return self.params.get("metric", "exact") == "exact"

    @classmethod
    def compute(cls, instance, metric: str | None = None) -> dict:
        return {"matrix": distance_matrix(instance.xy, metric or instance.metric)}

    def path(self, a: int, b: int) -> np.ndarray:
        return self.instance.xy[[a, b]].astype(float)
