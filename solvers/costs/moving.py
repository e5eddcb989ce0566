"""Dynamic obstacles on the grid: when is a move (or a hover) in conflict with a moving obstacle?

Semantics (README, "Dynamic obstacles"). An obstacle `Schedule` covers geometry + offset(t) while t lies in
one of its windows. A move u -> v flown during [t, t + d] is allowed only if its closed segment keeps the
clearance (the strict reading of `solvers.costs.geometry`) from the obstacle as it is at every instant of
the interval; hovering at u is the degenerate segment. The times at which one segment is in conflict form
a union of closed intervals [a, b]; the move is blocked when its open interval (t, t + d) meets one
(t < b and t + d > a): contact at the very instant an obstacle appears, vanishes or leaves is not a
collision, which makes every earliest time attained.

The intervals are exact: a polygon is split into triangles (convex pieces), a wall into segments. For a
segment S and a convex piece K, the offsets o at which S meets K + o form the convex polygon
D = S - K = hull{p - k} (p: S's end points, k: K's vertices); the segment is within clearance c exactly
when dist(o, D) <= c. Along one linear piece of the track, o(t) runs on a straight line, and the
parameter set where it lies within c of D is one interval, found from the capsules (segment + disc of
radius c) around all pairs of the points spanning D: their union lies inside D + B(c) and covers its
boundary.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
import shapely.affinity
from numba import njit

from .geometry import TOL

INF = np.inf


def polyline_edges(g: shapely.Geometry) -> list[np.ndarray]:
    """The (2, 2) edges of a geometry's outline (a point: one degenerate edge)."""
    rings = [g.exterior] if isinstance(g, shapely.Polygon) else [g]
    out = []
    for ring in rings:
        p = shapely.get_coordinates(ring)
        out += [p[[0, 0]]] if len(p) == 1 else [p[k : k + 2] for k in range(len(p) - 1)]
    return out


def sweep(g: shapely.Geometry, a, b) -> shapely.Geometry:
    """g translated continuously from offset a to offset b: the union of g + a, g + b and the band each
    edge of g sweeps."""
    ga = shapely.affinity.translate(g, *a)
    gb = shapely.affinity.translate(g, *b)
    w = np.subtract(b, a)
    bands = [shapely.convex_hull(shapely.MultiPoint(np.vstack([e, e + w]))) for e in polyline_edges(ga)]
    return shapely.union_all([ga, gb, *bands])


def swept(d) -> shapely.Geometry:
    """Every point the obstacle `d` (a Schedule) covers at some time."""
    offsets = [(dx, dy) for _, dx, dy in d.track] or [(0.0, 0.0)]
    if len(offsets) == 1:
        return shapely.affinity.translate(d.geometry, *offsets[0])
    return shapely.union_all([sweep(d.geometry, a, b) for a, b in zip(offsets, offsets[1:])])


def convex_pieces(g: shapely.Geometry) -> np.ndarray:
    """(k, 3, 2) triangles / segments / points (repeated vertices) whose union is g."""
    if isinstance(g, shapely.Polygon):
        tris = shapely.get_parts(shapely.constrained_delaunay_triangles(g))
        return np.array([shapely.get_coordinates(t)[:3] for t in tris])
    p = shapely.get_coordinates(g)
    if len(p) == 1:
        return np.array([[p[0], p[0], p[0]]])
    return np.array([[p[k], p[k + 1], p[k + 1]] for k in range(len(p) - 1)])


def track_pieces(d) -> np.ndarray:
    """(m, 6) rows (t_a, t_b, ox_a, oy_a, ox_b, oy_b): the offset moves linearly from a to b during
    [t_a, t_b]; the first and last rows are the stationary ends (from -inf, to +inf)."""
    tr = list(d.track) or [(0.0, 0.0, 0.0)]
    rows = [(-INF, tr[0][0], tr[0][1], tr[0][2], tr[0][1], tr[0][2])]
    rows += [(a[0], b[0], a[1], a[2], b[1], b[2]) for a, b in zip(tr, tr[1:])]
    rows.append((tr[-1][0], INF, tr[-1][1], tr[-1][2], tr[-1][1], tr[-1][2]))
    return np.array(rows, dtype=float)


def windows(d) -> np.ndarray:
    return np.array(d.active, dtype=float).reshape(-1, 2) if d.active else np.array([[-INF, INF]])


@njit(cache=True, inline="always")
def _interval_merge(lo1, hi1, lo2, hi2):
    if lo2 > hi2:
        return lo1, hi1
    if lo1 > hi1:
        return lo2, hi2
    return min(lo1, lo2), max(hi1, hi2)


@njit(cache=True)
def _line_capsule(ox, oy, wx, wy, ax, ay, bx, by, c):
    """{lam in R : dist(o + lam w, segment ab) <= c}, an interval (lo > hi when empty); w != 0."""
    lo, hi = INF, -INF
    for px, py in ((ax, ay), (bx, by)):  # the two discs: |o + lam w - p|^2 <= c^2
        qa = wx * wx + wy * wy
        qb = 2.0 * (wx * (ox - px) + wy * (oy - py))
        qc = (ox - px) ** 2 + (oy - py) ** 2 - c * c
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            r = math.sqrt(disc)
            lo, hi = _interval_merge(lo, hi, (-qb - r) / (2.0 * qa), (-qb + r) / (2.0 * qa))
    ux, uy = bx - ax, by - ay
    length = math.hypot(ux, uy)
    if length > 0.0:  # the band: 0 <= along <= length and |across| <= c, both linear in lam
        ux, uy = ux / length, uy / length
        l_lo, l_hi = -INF, INF
        for base, slope, lo_b, hi_b in (
            ((ox - ax) * ux + (oy - ay) * uy, wx * ux + wy * uy, 0.0, length),
            (-(ox - ax) * uy + (oy - ay) * ux, -wx * uy + wy * ux, -c, c),
        ):
            if slope == 0.0:
                if base < lo_b or base > hi_b:
                    l_lo, l_hi = INF, -INF
            else:
                x1, x2 = (lo_b - base) / slope, (hi_b - base) / slope
                l_lo, l_hi = max(l_lo, min(x1, x2)), min(l_hi, max(x1, x2))
        lo, hi = _interval_merge(lo, hi, l_lo, l_hi)
    return lo, hi


@njit(cache=True)
def _point_segment(px, py, ax, ay, bx, by):
    ux, uy = bx - ax, by - ay
    q = ux * ux + uy * uy
    s = 0.0 if q == 0.0 else min(1.0, max(0.0, ((px - ax) * ux + (py - ay) * uy) / q))
    return math.hypot(px - ax - s * ux, py - ay - s * uy)


@njit(cache=True)
def conflict_times(seg, pieces, tracks, wins, c, out):
    """The closed time intervals during which segment seg (2, 2) is within c of the obstacle (convex
    `pieces`, `tracks` rows, windows `wins`), merged and sorted into out (k, 2); returns k."""
    pts = np.empty((6, 2))
    k = 0
    for ti in range(len(tracks)):
        ta, tb, oax, oay, obx, oby = tracks[ti]
        wx, wy = obx - oax, oby - oay
        for q in range(len(pieces)):
            for a in range(2):
                for v in range(3):
                    pts[3 * a + v, 0] = seg[a, 0] - pieces[q, v, 0]
                    pts[3 * a + v, 1] = seg[a, 1] - pieces[q, v, 1]
            lo, hi = INF, -INF
            if wx == 0.0 and wy == 0.0:  # stationary: all of [ta, tb] or nothing
                hit = False
                for i in range(6):
                    for j in range(i, 6):
                        if _point_segment(oax, oay, pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1]) <= c:
                            hit = True
                if not hit:  # inside D itself (c tiny): D is convex, test by the triangle fan
                    hit = _in_hull(oax, oay, pts)
                if hit:
                    lo, hi = ta, tb
            else:
                for i in range(6):
                    for j in range(i, 6):
                        l1, l2 = _line_capsule(
                            oax, oay, wx, wy, pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1], c
                        )
                        lo, hi = _interval_merge(lo, hi, l1, l2)
                lo, hi = max(lo, 0.0), min(hi, 1.0)
                if lo <= hi:
                    lo, hi = ta + lo * (tb - ta), ta + hi * (tb - ta)
                else:
                    lo, hi = INF, -INF
            if lo > hi:
                continue
            for wi in range(len(wins)):
                a, b = max(lo, wins[wi, 0]), min(hi, wins[wi, 1])
                if a <= b:
                    out[k, 0], out[k, 1] = a, b
                    k += 1
    if k == 0:
        return 0
    order = np.argsort(out[:k, 0])
    tmp = out[:k][order].copy()
    m = 0
    for i in range(k):
        if m and tmp[i, 0] <= out[m - 1, 1]:
            out[m - 1, 1] = max(out[m - 1, 1], tmp[i, 1])
        else:
            out[m, 0], out[m, 1] = tmp[i, 0], tmp[i, 1]
            m += 1
    return m


@njit(cache=True)
def _in_hull(x, y, pts):
    """Is (x, y) inside some triangle of the points (their hull = the union of all such triangles)."""
    for i in range(6):
        for j in range(i + 1, 6):
            for k in range(j + 1, 6):
                ax, ay, bx, by, cx, cy = pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1], pts[k, 0], pts[k, 1]
                d1 = (bx - ax) * (y - ay) - (by - ay) * (x - ax)
                d2 = (cx - bx) * (y - by) - (cy - by) * (x - bx)
                d3 = (ax - cx) * (y - cy) - (ay - cy) * (x - cx)
                if (d1 >= 0 and d2 >= 0 and d3 >= 0) or (d1 <= 0 and d2 <= 0 and d3 <= 0):
                    if abs(d1) + abs(d2) + abs(d3) > 0:
                        return True
    return False


def effective_clearance(clearance: float) -> float:
    """The strict reading's distance: blocked when within c - TOL (c > 0), or touching (c = 0)."""
    return clearance - TOL if clearance > 0 else TOL


class Moving:
    """The dynamic obstacles of an instance, prepared for exact conflict queries on segments: each
    obstacle's convex pieces, track rows and windows packed into flat arrays (CSR by obstacle)."""

    def __init__(self, schedules, clearance: float):
        self.schedules = list(schedules)
        self.c = effective_clearance(clearance)
        parts = [(convex_pieces(d.geometry), track_pieces(d), windows(d)) for d in self.schedules]
        self.packed = tuple(x for k in range(3) for x in _pack([p[k] for p in parts], (3, 6, 2)[k]))
        self.reach = [swept(d).buffer(clearance + 1e-6).bounds for d in self.schedules]
        self._tree = shapely.STRtree([shapely.box(*b) for b in self.reach])

    def conflicts(self, seg: np.ndarray) -> np.ndarray:
        """(k, 2) merged closed intervals during which the segment (2, 2) conflicts with any obstacle."""
        ptr, iv = self.conflicts_many(np.asarray(seg, float)[None])
        return iv[ptr[0] : ptr[1]]

    def conflicts_many(self, segs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For (S, 2, 2) segments: (ptr, iv), segment s's merged conflict intervals being
        iv[ptr[s] : ptr[s + 1]]. The obstacles near each segment come from one bulk STRtree query."""
        segs = np.asarray(segs, dtype=float).reshape(-1, 2, 2)
        lo, hi = segs.min(axis=1), segs.max(axis=1)
        seg_idx, obs_idx = self._tree.query(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
        order = np.lexsort((obs_idx, seg_idx))
        return _conflicts_batch(segs, seg_idx[order], obs_idx[order], *self.packed, self.c)


def _pack(arrays, width):
    """Arrays of rows (per obstacle) as one flat array and its CSR pointer."""
    ptr = np.zeros(len(arrays) + 1, dtype=np.int64)
    np.cumsum([len(a) for a in arrays], out=ptr[1:])
    shape = (3, 2) if width == 3 else (width,)
    flat = np.concatenate(arrays) if arrays else np.empty((0, *shape))
    return np.ascontiguousarray(flat, dtype=float), ptr


@njit(cache=True)
def _conflicts_batch(segs, seg_idx, obs_idx, pieces, p_ptr, tracks, t_ptr, wins, w_ptr, c):
    """`Moving.conflicts_many` over the (segment, obstacle) pairs, grouped by segment."""
    n = len(segs)
    ptr = np.zeros(n + 1, dtype=np.int64)
    cap = 16
    out = np.empty((cap, 2))
    size, q = 0, 0
    for s in range(n):
        start = size
        while q < len(seg_idx) and seg_idx[q] == s:
            k = obs_idx[q]
            pk, tk, wk = (
                pieces[p_ptr[k] : p_ptr[k + 1]],
                tracks[t_ptr[k] : t_ptr[k + 1]],
                wins[w_ptr[k] : w_ptr[k + 1]],
            )
            need = len(pk) * len(tk) * len(wk) + 1
            while size + need > cap:
                cap *= 2
                grown = np.empty((cap, 2))
                grown[:size] = out[:size]
                out = grown
            size += conflict_times(segs[s], pk, tk, wk, c, out[size:])
            q += 1
        if size - start > 1:  # several obstacles: merge their intervals
            block = out[start:size]
            block = block[np.argsort(block[:, 0])].copy()
            m = 0
            for i in range(len(block)):
                if m and block[i, 0] <= out[start + m - 1, 1]:
                    out[start + m - 1, 1] = max(out[start + m - 1, 1], block[i, 1])
                else:
                    out[start + m, 0], out[start + m, 1] = block[i, 0], block[i, 1]
                    m += 1
            size = start + m
        ptr[s + 1] = size
    return ptr, out[:size].copy()
