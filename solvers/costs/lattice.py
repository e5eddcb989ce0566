"""The 8-connected lattice that the grid model and SIPP share: the moves, the grid's shape, a binary heap
ordered by f then deeper g, and A* with the octile heuristic (numba)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the 8 moves; the first 4 are the canonical directions E, N, NE, NW, the last 4 their reverses
DI = np.array([1, 0, 1, -1, -1, 0, -1, 1], dtype=np.int64)
DJ = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)
SQRT2 = math.sqrt(2.0)


def grid_shape(bounds, resolution: float) -> tuple[int, int]:
    xmin, ymin, xmax, ymax = bounds
    r = float(resolution)
    return int(math.floor((xmax - xmin) / r + 1e-9)) + 1, int(math.floor((ymax - ymin) / r + 1e-9)) + 1


@njit(cache=True, inline="always")
def _octile(u, ti, tj, ny, r):
    dx = abs(u // ny - ti)
    dy = abs(u % ny - tj)
    return r * ((dx + dy) + (SQRT2 - 2.0) * min(dx, dy))


@njit(cache=True, inline="always")
def _less(hf, hg, a, b):
    # order by f, then prefer the larger g (deeper node): fewer ties expanded
    return hf[a] < hf[b] or (hf[a] == hf[b] and hg[a] > hg[b])


@njit(cache=True)
def heap_push(hf, hg, hn, size, f, g, node):
    i = size
    hf[i], hg[i], hn[i] = f, g, node
    while i > 0:
        p = (i - 1) // 2
        if not _less(hf, hg, i, p):
            break
        hf[i], hf[p] = hf[p], hf[i]
        hg[i], hg[p] = hg[p], hg[i]
        hn[i], hn[p] = hn[p], hn[i]
        i = p
    return size + 1


@njit(cache=True)
def heap_pop(hf, hg, hn, size):
    size -= 1
    hf[0], hg[0], hn[0] = hf[size], hg[size], hn[size]
    i = 0
    while True:
        a, b, m = 2 * i + 1, 2 * i + 2, i
        if a < size and _less(hf, hg, a, m):
            m = a
        if b < size and _less(hf, hg, b, m):
            m = b
        if m == i:
            return size
        hf[i], hf[m] = hf[m], hf[i]
        hg[i], hg[m] = hg[m], hg[i]
        hn[i], hn[m] = hn[m], hn[i]
        i = m


@njit(cache=True)
def astar_search(free, ny, r, s, t, g, gstamp, cstamp, parent, hf, hg, hn, gen):
    """Shortest grid distance s -> t (inf if unreachable); fills parent[] along the way."""
    nx = free.shape[1]
    ti, tj = t // ny, t % ny
    diag = r * SQRT2
    g[s], gstamp[s], parent[s] = 0.0, gen, -1
    size = heap_push(hf, hg, hn, 0, _octile(s, ti, tj, ny, r), 0.0, s)
    while size > 0:
        gu, u = hg[0], hn[0]
        size = heap_pop(hf, hg, hn, size)
        if cstamp[u] == gen:
            continue
        cstamp[u] = gen
        if u == t:
            return gu
        ui, uj = u // ny, u % ny
        for m in range(8):
            vi, vj = ui + DI[m], uj + DJ[m]
            if vi < 0 or vi >= nx or vj < 0 or vj >= ny:
                continue
            ok = free[m, ui, uj] if m < 4 else free[m - 4, vi, vj]
            if ok == 0:
                continue
            v = vi * ny + vj
            if cstamp[v] == gen:
                continue
            ng = gu + (diag if (m & 3) >= 2 else r)
            if gstamp[v] != gen or ng < g[v]:
                g[v], gstamp[v], parent[v] = ng, gen, u
                size = heap_push(hf, hg, hn, size, ng + _octile(v, ti, tj, ny, r), ng, v)
    return np.inf


@njit(cache=True)
def astar_scratch(n):
    return (
        np.empty(n, np.float64),
        np.zeros(n, np.int32),
        np.zeros(n, np.int32),
        np.empty(n, np.int64),
        np.empty(8 * n + 1, np.float64),
        np.empty(8 * n + 1, np.float64),
        np.empty(8 * n + 1, np.int64),
    )


@njit(cache=True)
def _astar_path(free, ny, r, s, t):
    n = free.shape[1] * ny
    g, gstamp, cstamp, parent, hf, hg, hn = astar_scratch(n)
    if not np.isfinite(astar_search(free, ny, r, s, t, g, gstamp, cstamp, parent, hf, hg, hn, 1)):
        return np.empty(0, np.int64)
    path = [t]
    while path[-1] != s:
        path.append(parent[path[-1]])
    return np.array(path[::-1], dtype=np.int64)


def astar_path(grid, s: int, t: int) -> np.ndarray:
    """Grid nodes of one shortest path s -> t (empty if unreachable)."""
    return _astar_path(grid.free, grid.ny, grid.r, int(s), int(t))
