"""The paper's cost model: A* on an 8-connected grid around the obstacles.

Nodes lie every `resolution` metres inside `bounds`; a move to one of the 8 neighbours costs r or r·√2
and is allowed only if the closed move segment keeps `clearance` from every obstacle (strict reading of
`solvers.costs.geometry`). A waypoint that is not on a node is joined to its nearest node by a straight
connector, which must be clear too. The octile heuristic is consistent, so A* paths are shortest paths
of the grid graph.

The matrix is computed by Dijkstra from each waypoint (the default, `method="dijkstra"`; numba, one
search per source on every core, with an indexed binary heap and a mask of each node's free moves: the
same matrix to the last bit as scipy's csgraph Dijkstra, tested, and as on one core) or by pairwise A*
in numba (`method="astar"`); they agree to 1e-9. `make perf` measures both: for 100
waypoints on a 501 x 501 grid, one Dijkstra per source (100 searches) beats 4950 pairwise A* searches
by about 8x, since A* with obstacles still expands a large share of the grid per pair. Leg paths are
found on demand by A* (a few milliseconds each).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import InputError
from . import CostModel
from .geometry import Obstacles
from .lattice import DI, DJ, SQRT2, astar_path, astar_scratch, astar_search, grid_shape
from .memory import available_memory, check_memory

BYTES_PER_NODE = 160  # move flags and masks, the CSR graph of the connectivity check: measured upper bound
SEARCH_BYTES_PER_NODE = 24  # each thread's Dijkstra: distances, heap places, heap keys and nodes


def bytes_per_node() -> int:
    """The grid model's memory per node, with a Dijkstra's work arrays on each of numba's threads."""
    return BYTES_PER_NODE + SEARCH_BYTES_PER_NODE * numba.get_num_threads()


class Grid:
    """Node lattice and the free moves between nodes."""

    def __init__(self, x0: float, y0: float, r: float, nx: int, ny: int, free: np.ndarray | None = None):
        self.x0, self.y0, self.r, self.nx, self.ny = float(x0), float(y0), float(r), int(nx), int(ny)
        self.free = free

    @classmethod
    def build(cls, bounds, resolution: float, obstacles: Obstacles, source: str = "<memory>") -> Grid:
        check_grid_memory(bounds, resolution, 0, source)
        nx, ny = grid_shape(bounds, resolution)
        grid = cls(bounds[0], bounds[1], float(resolution), nx, ny)
        grid.free = grid._free_moves(obstacles)
        return grid

    @property
    def n_nodes(self) -> int:
        return self.nx * self.ny

    def node_xy(self, nodes: np.ndarray) -> np.ndarray:
        nodes = np.asarray(nodes)
        return np.column_stack([self.x0 + (nodes // self.ny) * self.r, self.y0 + (nodes % self.ny) * self.r])

    def nearest_node(self, xy: np.ndarray) -> np.ndarray:
        i = np.clip(np.rint((xy[:, 0] - self.x0) / self.r), 0, self.nx - 1).astype(np.int64)
        j = np.clip(np.rint((xy[:, 1] - self.y0) / self.r), 0, self.ny - 1).astype(np.int64)
        return i * self.ny + j

    def _free_moves(self, obstacles: Obstacles) -> np.ndarray:
        """free[d, i, j]: the canonical move d from node (i, j) stays on the grid and clear of obstacles."""
        nx, ny = self.nx, self.ny
        free = np.zeros((4, nx, ny), dtype=np.uint8)
        for d in range(4):
            i0, i1 = max(0, -DI[d]), nx - max(0, DI[d])
            free[d, i0:i1, 0 : ny - DJ[d]] = 1
        reach = obstacles.clearance + 2 * self.r
        for g in obstacles.parts:  # only moves near an obstacle need a geometric test
            gx0, gy0, gx1, gy1 = g.bounds
            ia = max(0, int(math.floor((gx0 - reach - self.x0) / self.r)))
            ib = min(nx - 1, int(math.ceil((gx1 + reach - self.x0) / self.r)))
            ja = max(0, int(math.floor((gy0 - reach - self.y0) / self.r)))
            jb = min(ny - 1, int(math.ceil((gy1 + reach - self.y0) / self.r)))
            if ia > ib or ja > jb:
                continue
            ii, jj = np.meshgrid(np.arange(ia, ib + 1), np.arange(ja, jb + 1), indexing="ij")
            for d in range(4):
                sel = free[d, ii, jj] == 1
                i, j = ii[sel], jj[sel]
                a = np.column_stack([self.x0 + i * self.r, self.y0 + j * self.r])
                b = a + self.r * np.array([DI[d], DJ[d]])
                hit = obstacles.segments_blocked(np.stack([a, b], axis=1))
                free[d, i[hit], j[hit]] = 0
        return free

    def csr(self):
        """The grid graph as a sparse matrix (each undirected move stored once)."""
        rows, cols, w = [], [], []
        for d in range(4):
            i, j = np.nonzero(self.free[d])
            rows.append(i * self.ny + j)
            cols.append((i + DI[d]) * self.ny + j + DJ[d])
            w.append(np.full(len(i), self.r * (SQRT2 if d >= 2 else 1.0)))
        n = self.n_nodes
        return coo_matrix(
            (np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
        ).tocsr()

    def components(self) -> np.ndarray:
        return connected_components(self.csr(), directed=False)[1]


def check_grid_memory(bounds, resolution: float, n_waypoints: int, source: str) -> None:
    """Refuse a grid whose work arrays (with the n x n matrix) would not fit in half the available memory,
    naming a resolution that would fit."""
    nx, ny = grid_shape(bounds, resolution)
    need = nx * ny * bytes_per_node() + 8 * n_waypoints**2
    room = available_memory() // 2 - 8 * n_waypoints**2
    if room <= 0:
        return  # the matrix alone is too big: the check of every model's matrix names the waypoints
    xmin, ymin, xmax, ymax = bounds
    fit = math.sqrt((xmax - xmin) * (ymax - ymin) / max(room // bytes_per_node(), 1))
    hint = f"resolution {float(f'{fit * 1.05:.2g}'):g} m would fit"
    check_memory(
        need,
        source,
        "map.resolution",
        f"grid of {nx * ny:,} nodes at {float(resolution):g} m with {n_waypoints:,} waypoints",
        hint,
    )


@njit(cache=True, parallel=True)
def _astar_matrix(free, ny, r, nodes):
    k = len(nodes)
    n = free.shape[1] * ny
    out = np.zeros((k, k))
    for a in prange(k):
        row = a // 2 if a % 2 == 0 else k - 1 - a // 2  # interleave long and short rows across threads
        g, gstamp, cstamp, parent, hf, hg, hn = astar_scratch(n)
        gen = 0
        for b in range(row + 1, k):
            gen += 1
            out[row, b] = astar_search(
                free, ny, r, nodes[row], nodes[b], g, gstamp, cstamp, parent, hf, hg, hn, gen
            )
    return out


def astar_matrix(grid: Grid, nodes: np.ndarray) -> np.ndarray:
    """Node-to-node grid distances by pairwise A* (upper triangle, mirrored)."""
    out = _astar_matrix(grid.free, grid.ny, grid.r, np.asarray(nodes, dtype=np.int64))
    return np.triu(out, 1) + np.triu(out, 1).T


@njit(cache=True)
def _move_masks(free, ny):
    """mask[u]: bit m set when move m (DI, DJ) from node u stays on the grid and is free."""
    nx = free.shape[1]
    mask = np.zeros(nx * ny, np.uint8)
    for ui in range(nx):
        for uj in range(ny):
            bits = 0
            for m in range(8):
                vi, vj = ui + DI[m], uj + DJ[m]
                if 0 <= vi < nx and 0 <= vj < ny and (free[m, ui, uj] if m < 4 else free[m - 4, vi, vj]):
                    bits |= 1 << m
            mask[ui * ny + uj] = bits
    return mask


@njit(cache=True)
def _dijkstra_row(mask, ny, r, s, targets, dist, pos, hk, hn, out):
    """out[k] = the grid distance s -> targets[k], by Dijkstra with an indexed binary heap (pos[u]: u's
    place in the heap, -1 unseen, -2 settled); stops once every target is settled."""
    step = DI * ny + DJ  # node offset of each move
    diag = r * SQRT2
    pos[:] = -1
    left = 0
    for k in range(len(targets)):
        if pos[targets[k]] == -1:
            pos[targets[k]] = -3  # a target, unseen
            left += 1
    dist[s] = 0.0
    size = _heap_set(hk, hn, pos, 0, 0.0, s, pos[s] == -3)
    while size > 0 and left > 0:
        u, du = hn[0], hk[0]
        size = _heap_pop(hk, hn, pos, size)
        left -= pos[u] == -4
        pos[u] = -2
        bits = mask[u]
        for m in range(8):
            if not (bits >> m) & 1:
                continue
            v = u + step[m]
            if pos[v] == -2:
                continue
            dv = du + (diag if (m & 3) >= 2 else r)
            if pos[v] < 0:  # unseen (-1) or an unseen target (-3)
                dist[v] = dv
                size = _heap_set(hk, hn, pos, size, dv, v, pos[v] == -3)
            elif dv < dist[v]:
                dist[v] = dv
                _heap_up(hk, hn, pos, pos[v] >> 1, dv)
    for k in range(len(targets)):
        out[k] = dist[targets[k]] if pos[targets[k]] == -2 else np.inf


# the heap keeps pos[u] = 2 * place + (1 if u is a target), so that settling a target is one test
@njit(cache=True, inline="always")
def _heap_set(hk, hn, pos, size, key, u, target):
    hn[size] = u
    pos[u] = 2 * size + (1 if target else 0)
    _heap_up(hk, hn, pos, size, key)
    return size + 1


@njit(cache=True, inline="always")
def _heap_place(hk, hn, pos, i, key, u):
    hk[i], hn[i] = key, u
    pos[u] = 2 * i + (pos[u] & 1)


@njit(cache=True, inline="always")
def _heap_up(hk, hn, pos, i, key):
    u = hn[i]
    while i > 0:
        p = (i - 1) // 2
        if hk[p] <= key:
            break
        _heap_place(hk, hn, pos, i, hk[p], hn[p])
        i = p
    _heap_place(hk, hn, pos, i, key, u)


@njit(cache=True, inline="always")
def _heap_pop(hk, hn, pos, size):
    """Remove the root; pos of the root becomes -4 if it was a target, else -2 (the caller settles it)."""
    root = hn[0]
    pos[root] = -4 if pos[root] & 1 else -2
    size -= 1
    if size == 0:
        return 0
    key, u = hk[size], hn[size]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= size:
            break
        if a + 1 < size and hk[a + 1] < hk[a]:
            a += 1
        if hk[a] >= key:
            break
        _heap_place(hk, hn, pos, i, hk[a], hn[a])
        i = a
    _heap_place(hk, hn, pos, i, key, u)
    return size


@njit(cache=True, parallel=True)
def _dijkstra_matrix(free, ny, r, nodes):
    k, mask = len(nodes), _move_masks(free, ny)
    n = len(mask)
    out = np.empty((k, k))
    for row in prange(k):  # each row's search is the same whichever thread runs it
        dist, pos = np.empty(n), np.empty(n, np.int32)
        hk, hn = np.empty(n), np.empty(n, np.int32)
        _dijkstra_row(mask, ny, r, nodes[row], nodes, dist, pos, hk, hn, out[row])
    return out


def dijkstra_matrix(grid: Grid, nodes: np.ndarray) -> np.ndarray:
    """Node-to-node grid distances by Dijkstra from each node (numba, one search per source on every
    core: a row does not depend on which thread computes it, so the matrix is the same on any number)."""
    return _dijkstra_matrix(grid.free, grid.ny, grid.r, np.asarray(nodes, dtype=np.int64))


# ---------------------------------------------------------------- the cost model


class GridCosts(CostModel):
    name = "grid"

    @classmethod
    def memory(cls, instance, method: str = "dijkstra") -> int:
        check_grid_memory(instance.bounds, instance.resolution, instance.n, instance.path)
        nx, ny = grid_shape(instance.bounds, instance.resolution)
        return nx * ny * bytes_per_node() + 8 * instance.n**2

    @classmethod
    def compute(cls, instance, method: str = "dijkstra") -> dict:
        obstacles = Obstacles(instance.obstacles, instance.clearance)
        grid = Grid.build(instance.bounds, instance.resolution, obstacles, instance.path)
        nodes = grid.nearest_node(instance.xy)
        snapped = grid.node_xy(nodes)
        connector = np.hypot(*(instance.xy - snapped).T)
        off = connector > 1e-12
        if off.any():  # a waypoint off the lattice flies straight to its nearest node
            hit = obstacles.segments_blocked(np.stack([instance.xy[off], snapped[off]], axis=1))
            if hit.any():
                wid = np.asarray(instance.ids)[off][hit][0]
                raise InputError(
                    instance.path,
                    f"waypoints[id={wid}]",
                    "its nearest grid node cannot be reached in a straight line clear of "
                    "obstacles; move the waypoint or refine map.resolution",
                )
        labels = grid.components()[nodes]
        cut = labels != labels[instance.start]
        if cut.any():
            wid = np.asarray(instance.ids)[cut][0]
            raise InputError(
                instance.path,
                f"waypoints[id={wid}]",
                f"unreachable from start depot {instance.ids[instance.start]} on the grid "
                f"at resolution {grid.r:g} m",
            )
        if method == "astar":
            d = astar_matrix(grid, nodes)
        elif method == "dijkstra":
            d = dijkstra_matrix(grid, nodes)
        else:
            raise InputError("--method", "method", f"unknown grid method {method!r} (known: astar, dijkstra)")
        matrix = d  # in place: no second n x n array
        matrix += connector[:, None]
        matrix += connector[None, :]
        np.fill_diagonal(matrix, 0.0)
        meta = np.array([grid.x0, grid.y0, grid.r, grid.nx, grid.ny], dtype=float)
        return {"matrix": matrix, "nodes": nodes, "meta": meta, "free": np.packbits(grid.free)}

    @property
    def grid(self) -> Grid:
        if not hasattr(self, "_grid"):
            x0, y0, r, nx, ny = self.state["meta"]
            nx, ny = int(nx), int(ny)
            free = np.unpackbits(self.state["free"], count=4 * nx * ny).reshape(4, nx, ny)
            self._grid = Grid(x0, y0, r, nx, ny, free)
        return self._grid

    def path(self, a: int, b: int) -> np.ndarray:
        xy = self.instance.xy
        if a == b:
            return xy[[a, b]].astype(float)
        nodes = astar_path(self.grid, self.state["nodes"][a], self.state["nodes"][b])
        pts = np.vstack([xy[a], self.grid.node_xy(_turns(nodes)), xy[b]])
        keep = np.r_[True, np.any(pts[1:] != pts[:-1], axis=1)]  # drop repeats (waypoint on its node)
        return pts[keep]


def _turns(nodes: np.ndarray) -> np.ndarray:
    """Keep the end points and the nodes where the path changes direction."""
    if len(nodes) <= 2:
        return nodes
    step = np.diff(nodes)
    keep = np.r_[True, step[1:] != step[:-1], True]
    return nodes[keep]
