"""Exact Euclidean shortest paths around the obstacles: Dijkstra on a visibility graph.

Graph nodes are the waypoints and the obstacle vertices inside the map bounds; an edge joins two nodes
when the straight segment between them is free in the grazing reading of `solvers.costs.geometry` (it may
touch an obstacle but not cross it). Shortest paths in the plane around polygonal obstacles bend only at
obstacle vertices, so this is exact for clearance 0: the length the grid approaches as its resolution
goes to 0. With clearance c > 0 the obstacles are first grown by c into polygons whose edges all stay at
least c away (arc vertices placed at radius c / cos(pi / 4q), q segments a quarter circle), so paths keep
the clearance and are within a fraction of a percent of the exact rounded-corner length.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from . import CostModel
from .geometry import WALL_EPS, Obstacles

QUAD_SEGS = 8
PAIRS_PER_BLOCK = 1 << 18  # node pairs tested at a time: bounds the shapely work arrays (~100 MiB)
BYTES_PER_PAIR = 40  # a visible pair kept as a graph edge: COO (i, j, w) and its CSR copy


def grown(instance) -> Obstacles:
    """The obstacles as the visibility graph sees them (grown by the clearance if there is one). The
    buffer polygon circumscribes the clearance circle: GEOS splits a corner's arc of angle A into
    round(A / q) chords (q = pi / (2 QUAD_SEGS)), so a chord spans up to 1.5 q, and its middle lies at
    radius cos(0.75 q) from the corner; plus WALL_EPS, by which the validator's obstacles thicken walls
    that join (`Obstacles`), so that a path along a grown wall stays clear of them too."""
    c = instance.clearance
    if c <= 0:
        return Obstacles(instance.obstacles)
    radius = c / math.cos(0.75 * math.pi / (2 * QUAD_SEGS)) + WALL_EPS
    return Obstacles([g.buffer(radius, quad_segs=QUAD_SEGS) for g in instance.obstacles])


def _vertices(obstacles: Obstacles, bounds) -> np.ndarray:
    """Corner points of walls and polygons (points need none: a path may graze them)."""
    rings = shapely.get_rings(obstacles.parts[obstacles.areal]) if obstacles.areal.any() else []
    lines = [g for g in obstacles.parts[~obstacles.areal] if shapely.get_dimensions(g) == 1]
    coords = [shapely.get_coordinates(g) for g in list(rings) + lines]
    pts = np.unique(np.vstack(coords), axis=0) if coords else np.empty((0, 2))
    if bounds is not None and len(pts):
        xmin, ymin, xmax, ymax = bounds
        inside = (pts[:, 0] >= xmin) & (pts[:, 0] <= xmax) & (pts[:, 1] >= ymin) & (pts[:, 1] <= ymax)
        pts = pts[inside]
    return pts


class VisibilityCosts(CostModel):
    name = "visibility"
    grazing = True

    @classmethod
    def memory(cls, instance) -> int:
        """Every node pair may be an edge (BYTES_PER_PAIR), Dijkstra's distances and predecessors from
        each waypoint (n x N), one block of pair tests."""
        big = len(instance.xy) + len(_vertices(grown(instance), instance.bounds))
        return BYTES_PER_PAIR * big * (big - 1) // 2 + 20 * instance.n * big + 100 * 2**20

    @classmethod
    def compute(cls, instance) -> dict:
        obstacles = grown(instance)
        nodes = np.vstack([instance.xy, _vertices(obstacles, instance.bounds)])
        i, j, w = _visible_pairs(obstacles, nodes)
        graph = coo_matrix((w, (i, j)), shape=(len(nodes),) * 2).tocsr()
        dist, pred = dijkstra(graph, directed=False, indices=np.arange(instance.n), return_predecessors=True)
        return {"matrix": dist[:, : instance.n], "nodes": nodes, "pred": pred.astype(np.int32)}

    def path(self, a: int, b: int) -> np.ndarray:
        pred, out = self.state["pred"][a], [b]
        while out[-1] != a and pred[out[-1]] >= 0:
            out.append(int(pred[out[-1]]))
        return self.state["nodes"][out[::-1]].astype(float)


def _visible_pairs(obstacles: Obstacles, nodes: np.ndarray):
    """Node pairs (i < j) whose straight segment is free, with its length, a block of rows at a time."""
    n = len(nodes)
    out_i, out_j, out_w = [], [], []
    rows = max(1, PAIRS_PER_BLOCK // max(n, 1))
    for a in range(0, n, rows):
        i, j = _pairs(n, a, min(n, a + rows))
        ok = ~obstacles.segments_blocked(np.stack([nodes[i], nodes[j]], axis=1), grazing=True)
        i, j = i[ok], j[ok]
        out_i.append(i.astype(np.int32))
        out_j.append(j.astype(np.int32))
        # two coincident nodes: keep the edge (scipy drops explicit zeros)
        out_w.append(np.maximum(np.hypot(*(nodes[i] - nodes[j]).T), 1e-300))
    return np.concatenate(out_i), np.concatenate(out_j), np.concatenate(out_w)


def _pairs(n: int, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (i, j), a <= i < b, i < j < n."""
    rows = np.arange(a, b)
    counts = n - 1 - rows  # row i pairs with i + 1 .. n - 1
    i = np.repeat(rows, counts)
    offset = np.arange(len(i)) - np.repeat(np.cumsum(counts) - counts, counts)  # 0, 1, .. within a row
    return i, i + 1 + offset
