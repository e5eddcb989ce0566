"""What a leg costs under each metric of the `euclidean` model: one function per metric, c(p, q) for
points p, q given as arrays (..., 2) that broadcast against each other. The model's matrix
(`solvers.costs.euclidean.distance_matrix`) and the validator's check of every leg both call these, so a
metric is defined here and nowhere else.

- `exact`: real Euclidean, sqrt(dx^2 + dy^2).
- `nint`: TSPLIB EUC_2D, nint(sqrt(dx^2 + dy^2)).
- `att`: TSPLIB ATT pseudo-Euclidean, r = sqrt((dx^2 + dy^2) / 10), rounded up unless nint(r) >= r.
- `geo`: TSPLIB GEO, km on a sphere of radius 6378.388; coordinates are latitude, longitude as DDD.MM
  (degrees, minutes), converted with TSPLIB's PI = 3.141592 and truncated degrees; int(R acos(...) + 1).

The formulas are TSPLIB 95's (Reinelt 1995, section 2), with its integer truncations; a waypoint to itself
costs 0 in every metric (GEO's formula would give 1 km), which the matrix builder applies to its diagonal
and the validator to a UAV that stays where it is.
"""

from __future__ import annotations

import numpy as np


def exact(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    d = np.asarray(p, dtype=float) - np.asarray(q, dtype=float)
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])


def nint(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.floor(exact(p, q) + 0.5)


def att(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    d = np.asarray(p, dtype=float) - np.asarray(q, dtype=float)
    r = np.sqrt((d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) / 10.0)
    t = np.floor(r + 0.5)
    return np.where(t < r, t + 1.0, t)


def _radians(p: np.ndarray) -> np.ndarray:
    deg = np.trunc(p)
    return 3.141592 * (deg + 5.0 * (p - deg) / 3.0) / 180.0


def geo(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    a, b = _radians(np.asarray(p, dtype=float)), _radians(np.asarray(q, dtype=float))
    q1 = np.cos(a[..., 1] - b[..., 1])
    q2 = np.cos(a[..., 0] - b[..., 0])
    q3 = np.cos(a[..., 0] + b[..., 0])
    arg = np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0)  # rounding may leave [-1, 1]
    return np.trunc(6378.388 * np.arccos(arg) + 1.0)


METRICS = {"exact": exact, "nint": nint, "att": att, "geo": geo}

# how each input names a metric: TSPLIB's EDGE_WEIGHT_TYPE (also the DIST of a min-max mTSP text file);
# EUC_2D is read as real distances, what the min-max mTSP literature reports
TSPLIB_METRICS = {"EUC_2D": "exact", "ATT": "att", "GEO": "geo"}
