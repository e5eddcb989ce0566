"""Time-dependent legs on the grid: A_ij(t), the earliest arrival at waypoint j leaving waypoint i at t,
by Safe Interval Path Planning (Phillips & Likhachev, ICRA 2011), compiled with numba.

The graph is the grid model's (`solvers.costs.grid`: 8 moves, static obstacles as free flags); the UAV
flies at the fleet speed and may hover at any node. The dynamic obstacles (`solvers.costs.moving`) give
each node its safe intervals (the closed stretches of time between its conflict intervals) and each move
its conflict intervals. A state is (node, safe interval); its label is the earliest arrival time. From
(u, i) reached at g, a move u -> v of duration d into v's safe interval [s_v, e_v] departs at the
earliest t >= max(g, s_v - d) that clears the move's conflicts, provided t <= e_u (u stays safe while
the UAV waits) and t + d <= e_v. Searching by earliest arrival per (node, interval) rather than per
node keeps the paths that must wait for an obstacle to pass or leave a node before it is covered. The
octile distance / speed is a consistent heuristic, so the first label popped at the goal is optimal.

Waypoints, their grid nodes and the connectors between them are clear at all times (checked when the
legs are built), so a UAV can always hover at a waypoint: leaving later never arrives earlier (FIFO), and
leaving at once is optimal on every leg of a route.
"""

from __future__ import annotations

import math
import os
from functools import cached_property
from pathlib import Path

import numpy as np
from numba import njit

from ..errors import InputError
from .lattice import DI, DJ, SQRT2, astar_path, grid_shape, heap_pop, heap_push
from .memory import check_memory
from .moving import Moving

INF = np.inf


@njit(cache=True, inline="always")
def _h(u, gi, gj, ny, r, speed):
    dx = abs(u // ny - gi)
    dy = abs(u % ny - gj)
    return r * ((dx + dy) + (SQRT2 - 2.0) * min(dx, dy)) / speed


@njit(cache=True, inline="always")
def _first_ending(iv, lo, hi, t):
    """The first k in [lo, hi) whose interval iv[k] ends at or after t (hi if none): the intervals are
    sorted and disjoint, so their ends increase."""
    while lo < hi:
        mid = (lo + hi) // 2
        if iv[mid, 1] < t:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, inline="always")
def _clear_departure(mv_ptr, mv_iv, cm, t, d):
    """The earliest departure >= t whose move cm, flown for d, meets none of its conflicts: from the first
    conflict that has not ended by t (a binary search), pushed past each conflict it meets."""
    for k in range(_first_ending(mv_iv, mv_ptr[cm], mv_ptr[cm + 1], t), mv_ptr[cm + 1]):
        if t + d <= mv_iv[k, 0]:
            break
        if t < mv_iv[k, 1]:
            t = mv_iv[k, 1]
    return t


@njit(cache=True)
def sipp(free, ny, r, speed, node_ptr, node_iv, mv_ptr, mv_iv, s, t0, goal, g, stamp, shut, parent, pdep,
         hf, hg, hn, gen):  # fmt: skip
    """Earliest arrival at node `goal` from node `s` at time t0, and the goal's state (-1: none).

    Successors are generated lazily: expanding (u, i) over a move into v pushes one *candidate* per move,
    v's first safe interval the move can reach, keyed by a lower bound of its f (arrival >= max(g + d,
    interval start)); popping a candidate pushes that state if the move reaches it, and the candidate of
    the next interval of v that the move can still reach (the first one ending after the earliest clear
    departure + d: every departure before that one is blocked, so the scan of the move's conflicts goes
    on from it and never repeats). A state whose interval is long (a node no obstacle comes near) thus
    never pushes all of v's intervals at once, and intervals and conflicts are found by binary searches:
    a search does work for the states it pops, not for every window of the obstacles (candidates are
    heap entries -1 - c, c indexing cand_su / cand_m / cand_sv / cand_t)."""
    nx = free.shape[1]
    n = nx * ny
    if not (0 <= s < n and 0 <= goal < n):  # never index with a node the caller did not check
        return INF, -1
    gi, gj = goal // ny, goal % ny
    start = _first_ending(node_iv, node_ptr[s], node_ptr[s + 1], t0)
    while start + 1 < node_ptr[s + 1] and node_iv[start + 1, 0] <= t0:  # the later of two that touch
        start += 1
    if start == node_ptr[s + 1] or node_iv[start, 0] > t0:
        return INF, -1
    cand_su, cand_m, cand_sv = np.empty(64, np.int64), np.empty(64, np.int64), np.empty(64, np.int64)
    cand_t = np.empty(64)  # the earliest departure not yet known to be blocked
    n_cand = 0
    g[start], stamp[start], parent[start], pdep[start] = t0, gen, -1, t0
    size = heap_push(hf, hg, hn, 0, t0 + _h(s, gi, gj, ny, r, speed), t0, start)
    while size > 0:
        gu, su = hg[0], hn[0]
        size = heap_pop(hf, hg, hn, size)
        if su < 0:  # a candidate: (v, sv) over move m from the shut state cand_su
            c = -1 - su
            su, m, sv, t = cand_su[c], cand_m[c], cand_sv[c], cand_t[c]
            gu, u = g[su], _node_of(node_ptr, su, n)
            ui, uj = u // ny, u % ny
            vi, vj = ui + DI[m], uj + DJ[m]
            v = vi * ny + vj
            cm = m * n + u if m < 4 else (m - 4) * n + v
            d = (r * SQRT2 if (m & 3) >= 2 else r) / speed
            eu, hv = node_iv[su, 1], _h(v, gi, gj, ny, r, speed)
            t = _clear_departure(mv_ptr, mv_iv, cm, max(t, node_iv[sv, 0] - d), d)
            if t > eu:  # u is no longer safe: no later interval either
                continue
            if t + d <= node_iv[sv, 1]:
                arr = t + d
                if shut[sv] != gen and (stamp[sv] != gen or arr < g[sv]):
                    g[sv], stamp[sv], parent[sv], pdep[sv] = arr, gen, su, t
                    if size == len(hf):  # the heap is full: twice as large (a copy for this search)
                        hf, hg, hn = _grown(hf, size), _grown(hg, size), _grown(hn, size)
                    size = heap_push(hf, hg, hn, size, arr + hv, arr, sv)
                sv += 1
            else:  # blocked until t: the next interval that t + d still reaches
                sv = _first_ending(node_iv, sv + 1, node_ptr[v + 1], t + d)
            if sv < node_ptr[v + 1] and node_iv[sv, 0] <= eu + d:  # the same candidate, further on
                cand_sv[c], cand_t[c] = sv, t
                key = max(t + d, node_iv[sv, 0])
                if size == len(hf):
                    hf, hg, hn = _grown(hf, size), _grown(hg, size), _grown(hn, size)
                size = heap_push(hf, hg, hn, size, key + hv, key, -1 - c)
            continue
        if shut[su] == gen:
            continue
        shut[su] = gen
        u = _node_of(node_ptr, su, n)
        if u == goal:
            return gu, su
        eu = node_iv[su, 1]
        ui, uj = u // ny, u % ny
        for m in range(8):
            vi, vj = ui + DI[m], uj + DJ[m]
            if vi < 0 or vi >= nx or vj < 0 or vj >= ny:
                continue
            if (free[m, ui, uj] if m < 4 else free[m - 4, vi, vj]) == 0:
                continue
            v = vi * ny + vj
            d = (r * SQRT2 if (m & 3) >= 2 else r) / speed
            sv = _first_ending(node_iv, node_ptr[v], node_ptr[v + 1], gu + d)
            if sv == node_ptr[v + 1] or node_iv[sv, 0] > eu + d:
                continue
            # the first interval the move reaches at once, as its candidate's pop would (most nodes have
            # one interval: no candidate then); a candidate only for v's later intervals
            cm = m * n + u if m < 4 else (m - 4) * n + v
            t = _clear_departure(mv_ptr, mv_iv, cm, max(gu, node_iv[sv, 0] - d), d)
            if t > eu:
                continue
            if t + d <= node_iv[sv, 1]:
                arr = t + d
                if shut[sv] != gen and (stamp[sv] != gen or arr < g[sv]):
                    g[sv], stamp[sv], parent[sv], pdep[sv] = arr, gen, su, t
                    if size == len(hf):
                        hf, hg, hn = _grown(hf, size), _grown(hg, size), _grown(hn, size)
                    size = heap_push(hf, hg, hn, size, arr + _h(v, gi, gj, ny, r, speed), arr, sv)
                sv += 1
            else:
                sv = _first_ending(node_iv, sv + 1, node_ptr[v + 1], t + d)
            if sv == node_ptr[v + 1] or node_iv[sv, 0] > eu + d:
                continue
            if n_cand == len(cand_su):
                cand_su, cand_m = _grown(cand_su, n_cand), _grown(cand_m, n_cand)
                cand_sv, cand_t = _grown(cand_sv, n_cand), _grown(cand_t, n_cand)
            cand_su[n_cand], cand_m[n_cand], cand_sv[n_cand], cand_t[n_cand] = su, m, sv, t
            key = max(t + d, node_iv[sv, 0])
            if size == len(hf):
                hf, hg, hn = _grown(hf, size), _grown(hg, size), _grown(hn, size)
            size = heap_push(hf, hg, hn, size, key + _h(v, gi, gj, ny, r, speed), key, -1 - n_cand)
            n_cand += 1
    return INF, -1


@njit(cache=True)
def _grown(a, size):
    out = np.empty(2 * len(a), dtype=a.dtype)
    out[:size] = a[:size]
    return out


@njit(cache=True, inline="always")
def _node_of(node_ptr, state, n):
    lo, hi = 0, n  # node_ptr[u] <= state < node_ptr[u + 1]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if node_ptr[mid] <= state:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def _trace(node_ptr, n, goal_state, g, parent, pdep):
    """(nodes, arrive, depart) along the path found, start first."""
    k, st = 0, goal_state
    while st >= 0:
        k += 1
        st = parent[st]
    nodes = np.empty(k, np.int64)
    arrive = np.empty(k)
    depart = np.empty(k)
    st, i = goal_state, k - 1
    nxt_dep = g[goal_state]
    while st >= 0:
        nodes[i], arrive[i], depart[i] = _node_of(node_ptr, st, n), g[st], nxt_dep
        nxt_dep = pdep[st]
        st, i = parent[st], i - 1
    return nodes, arrive, depart


@njit(cache=True)
def path_moves(path, ny, r, speed, n):
    """(canonical move id, time at its end from the path's start) of each move along a node path, as
    `sipp` numbers and times the moves; the end times are sums in path order."""
    cm, end = np.empty(max(len(path) - 1, 0), np.int64), np.empty(max(len(path) - 1, 0))
    at = 0.0
    for q in range(len(path) - 1):
        u, v = path[q], path[q + 1]
        di, dj = v // ny - u // ny, v % ny - u % ny
        m = 0
        while DI[m] != di or DJ[m] != dj:
            m += 1
        cm[q] = m * n + u if m < 4 else (m - 4) * n + v
        at += (r * SQRT2 if (m & 3) >= 2 else r) / speed
        end[q] = at
    return cm, end


@njit(cache=True)
def free_flight(cm, end, p0, p1, t, mv_ptr, mv_iv):
    """The arrival flying a path's moves cm[p0:p1] (`path_moves`; move q flown from t + end[q - 1] to
    t + end[q]) from t without waiting, or inf if a move meets a conflict. When the path is a shortest
    path of the static grid and it is clear, this is A(t) exactly: no flight is shorter (no SIPP)."""
    start = t
    for q in range(p0, p1):
        finish = t + end[q]
        first = _first_ending(mv_iv, mv_ptr[cm[q]], mv_ptr[cm[q] + 1], start)  # sorted and disjoint
        for k in range(first, mv_ptr[cm[q] + 1]):
            if finish <= mv_iv[k, 0]:
                break
            if start < mv_iv[k, 1]:
                return INF
        start = finish
    return start


@njit(cache=True)
def blocked_departures(cm, end, mv_ptr, mv_iv, widen):
    """Sorted disjoint intervals (x, y) of departure times that meet a conflict along the moves: move q
    meets a conflict (lo, hi) iff t + end[q] > lo and t + end[q - 1] < hi, i.e. t in (lo - end[q],
    hi - end[q - 1]). Each is widened (`widen` = 1) or narrowed (-1) by 1e-9 relative, far more than the
    rounding of those sums: a departure outside all the widened ones is clear, one inside a narrowed one
    is blocked, and only one between the two needs the conflict tests of `free_flight`."""
    count = 0
    for q in range(len(cm)):
        count += mv_ptr[cm[q] + 1] - mv_ptr[cm[q]]
    iv = np.empty((count, 2))
    e = 0
    for q in range(len(cm)):
        start = end[q - 1] if q > 0 else 0.0
        for k in range(mv_ptr[cm[q]], mv_ptr[cm[q] + 1]):
            lo, hi = mv_iv[k, 0], mv_iv[k, 1]
            iv[e, 0] = lo - end[q] - widen * (1e-9 * (1.0 + abs(lo) + end[q]) if lo > -INF else 0.0)
            iv[e, 1] = hi - start + widen * (1e-9 * (1.0 + abs(hi) + start) if hi < INF else 0.0)
            e += iv[e, 0] < iv[e, 1]
    iv = iv[:e][np.argsort(iv[:e, 0])]
    out = np.empty((len(iv), 2))
    size = 0
    for e in range(len(iv)):
        if size and iv[e, 0] < out[size - 1, 1]:
            out[size - 1, 1] = max(out[size - 1, 1], iv[e, 1])
        else:
            out[size] = iv[e]
            size += 1
    return out[:size]


@njit(cache=True, inline="always")
def _inside(fl, lo, hi, base, t):
    """t lies in one of the sorted disjoint intervals k in [lo, hi), (fl[base + 2k], fl[base + 2k + 1])."""
    first = lo
    while lo < hi:  # the first interval starting at or after t
        mid = (lo + hi) // 2
        if fl[base + 2 * mid] < t:
            lo = mid + 1
        else:
            hi = mid
    return lo > first and t < fl[base + 2 * lo - 1]


MEMO = 1 << 22  # SIPP answers `leg_time` keeps (64 MiB), shared evenly among the legs; the rest are not kept
# Conflicts along the legs' free paths tabled as departure intervals (`blocked_departures`): at most
# LEG_TABLE for one leg and TABLE in all (2 x 32 MiB); a leg beyond them is answered by `free_flight`'s
# binary searches, the memo and SIPP, so the tables never grow with the obstacles' windows
LEG_TABLE, TABLE = 256, 1 << 21


@njit(cache=True, inline="always")
def _memo_find(fl, base, count, t):
    """The number of kept departures <= t (a binary search in fl[base : base + count])."""
    lo, hi = 0, count
    while lo < hi:
        mid = (lo + hi) // 2
        if fl[base + mid] <= t:
            lo = mid + 1
        else:
            hi = mid
    return lo


# `known`: two flat arrays fl (float64) and ix (int64) and the offsets of their parts (`TimedLegs.compiled`);
# a hot loop that touched a dozen arrays per query paid numba's atomic reference counts on each
SPAN, MAY_PTR, MAY, SURE_PTR, SURE, MEMO_N, MEMO_T, MEMO_A = range(8)


@njit(cache=True, inline="always")
def known_leg(a, b, t, known):
    """A_ab(t) when no search is needed, else -1.0 (then `leg_time`); `known` is `legs[0]` of
    `TimedLegs.compiled`. The leg's connectors and free path, by its duration alone when t lies outside
    every departure interval that may meet a conflict (`blocked_departures`), else, when t lies well
    inside one, the memo of SIPP answers. These are kept per leg: by FIFO, t' <= t <= t'' gives
    A(t') <= A(t) <= A(t''), so a t between two kept departures with equal arrivals (a stretch where the UAV
    waits for a window anyway) has that arrival, exactly."""
    fl, ix, n, per_leg, o = known
    if a == b:
        return t
    t1 = t + fl[a]  # fl[:n]: connector / speed
    q = a * n + b
    if not _inside(fl, ix[o[MAY_PTR] + q], ix[o[MAY_PTR] + q + 1], o[MAY], t1):
        return t1 + fl[o[SPAN] + q] + fl[b]  # free_flight's sum; the span is 0 between equal nodes
    if not _inside(fl, ix[o[SURE_PTR] + q], ix[o[SURE_PTR] + q + 1], o[SURE], t1):
        return -1.0  # too near an end to tell without free_flight's conflict tests
    base, arrivals, count = o[MEMO_T] + q * per_leg, o[MEMO_A] + q * per_leg, ix[o[MEMO_N] + q]
    i = _memo_find(fl, base, count, t)
    if i > 0 and (fl[base + i - 1] == t or (i < count and fl[arrivals + i - 1] == fl[arrivals + i])):
        return fl[arrivals + i - 1]
    return -1.0


@njit(cache=True)
def leg_time(a, b, t, legs, scratch):
    """A_ab(t) from compiled code: `known_leg`, else the free path if it is clear after all, the memo, or
    SIPP, whose answer joins the memo. `legs` and `scratch` are `TimedLegs.compiled`."""
    arrival = known_leg(a, b, t, legs[0])
    if arrival >= 0.0:
        return arrival
    known, free, ny, r, speed, node_ptr, node_iv, nodes, fp_ptr, fp_cm, fp_end, mv_ptr, mv_iv = legs
    fl, ix, n, per_leg, o = known
    t1, q = t + fl[a], a * n + b
    arrival = free_flight(fp_cm, fp_end, fp_ptr[q], fp_ptr[q + 1], t1, mv_ptr, mv_iv)
    if arrival < INF:
        return arrival + fl[b]
    base, arrivals, count = o[MEMO_T] + q * per_leg, o[MEMO_A] + q * per_leg, ix[o[MEMO_N] + q]
    i = _memo_find(fl, base, count, t)
    if i > 0 and (fl[base + i - 1] == t or (i < count and fl[arrivals + i - 1] == fl[arrivals + i])):
        return fl[arrivals + i - 1]
    g, stamp, shut, parent, pdep, hf, hg, hn, gen = scratch
    gen[0] += 1
    graph = (free, ny, r, speed, node_ptr, node_iv, mv_ptr, mv_iv)
    work = (g, stamp, shut, parent, pdep, hf, hg, hn, gen[0])
    arrival, _ = sipp(*graph, nodes[a], t1, nodes[b], *work)
    arrival += fl[b]
    memo_keep(fl, ix, per_leg, o, q, t, arrival)
    return arrival


@njit(cache=True)
def memo_keep(fl, ix, per_leg, o, q, t, arrival):
    """Keep A_q(t) = arrival in leg q's memo, in departure order, while it has room."""
    base, arrivals, count = o[MEMO_T] + q * per_leg, o[MEMO_A] + q * per_leg, ix[o[MEMO_N] + q]
    i = _memo_find(fl, base, count, t)
    if count >= per_leg or (i > 0 and fl[base + i - 1] == t):
        return
    fl[base + i + 1 : base + count + 1] = fl[base + i : base + count].copy()
    fl[arrivals + i + 1 : arrivals + count + 1] = fl[arrivals + i : arrivals + count].copy()
    fl[base + i], fl[arrivals + i], ix[o[MEMO_N] + q] = t, arrival, count + 1


def intervals(grid, mv: Moving):
    """(node_ptr, node_iv, mv_ptr, mv_iv): the safe intervals of every node of the grid and the conflict
    intervals of every canonical move with the dynamic obstacles `mv`, as CSR arrays (what `sipp` reads)."""
    n, r = grid.n_nodes, grid.r
    near = np.zeros(n, dtype=bool)
    for x0, y0, x1, y1 in mv.reach:
        i0, i1 = (
            max(0, math.floor((x0 - grid.x0) / r) - 2),
            min(grid.nx - 1, math.ceil((x1 - grid.x0) / r) + 2),
        )
        j0, j1 = (
            max(0, math.floor((y0 - grid.y0) / r) - 2),
            min(grid.ny - 1, math.ceil((y1 - grid.y0) / r) + 2),
        )
        if i0 <= i1 and j0 <= j1:
            ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="ij")
            near[(ii * grid.ny + jj).ravel()] = True
    nodes = np.flatnonzero(near)
    xy = grid.node_xy(nodes)
    ptr, iv = mv.conflicts_many(np.stack([xy, xy], axis=1))
    counts = np.ones(n, dtype=np.int64)
    counts[nodes] = np.diff(ptr) + 1
    node_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=node_ptr[1:])
    node_iv = np.empty((node_ptr[-1], 2))
    node_iv[:, 0], node_iv[:, 1] = -INF, INF
    _safe_intervals(nodes, ptr, iv, node_ptr, node_iv)
    ui, uj = nodes // grid.ny, nodes % grid.ny
    moves, ends = [], []
    for d in range(4):  # the canonical moves out of the near nodes that stay on the grid and are free
        vi, vj = ui + DI[d], uj + DJ[d]
        ok = (vi >= 0) & (vi < grid.nx) & (vj >= 0) & (vj < grid.ny)
        ok[ok] = grid.free[d, ui[ok], uj[ok]] == 1
        moves.append(d * n + nodes[ok])
        ends.append(np.stack([xy[ok], xy[ok] + r * np.array([DI[d], DJ[d]])], axis=1))
    moves = np.concatenate(moves)
    m_ptr, m_iv = mv.conflicts_many(np.concatenate(ends) if len(moves) else np.empty((0, 2, 2)))
    mv_counts = np.zeros(4 * n, dtype=np.int64)
    mv_counts[moves] = np.diff(m_ptr)
    mv_ptr = np.zeros(4 * n + 1, dtype=np.int64)
    np.cumsum(mv_counts, out=mv_ptr[1:])
    mv_iv = np.empty((max(mv_ptr[-1], 1), 2))
    order = np.argsort(moves, kind="stable")  # m_iv is grouped by segment; mv_iv by move id
    _scatter(moves[order], m_ptr, m_iv, order, mv_ptr, mv_iv)
    return node_ptr, node_iv, mv_ptr, mv_iv


@njit(cache=True)
def _safe_intervals(nodes, ptr, iv, node_ptr, node_iv):
    """Each near node's safe intervals: before its first conflict, between conflicts, after the last."""
    for q in range(len(nodes)):
        base, a, b = node_ptr[nodes[q]], ptr[q], ptr[q + 1]
        for k in range(b - a + 1):
            node_iv[base + k, 0] = -INF if k == 0 else iv[a + k - 1, 1]
            node_iv[base + k, 1] = INF if k == b - a else iv[a + k, 0]


@njit(cache=True)
def _scatter(sorted_moves, m_ptr, m_iv, order, mv_ptr, mv_iv):
    for q in range(len(sorted_moves)):
        src, dst = order[q], mv_ptr[sorted_moves[q]]
        for k in range(m_ptr[src + 1] - m_ptr[src]):
            mv_iv[dst + k] = m_iv[m_ptr[src] + k]


def search_space(node_ptr: np.ndarray) -> tuple[tuple, tuple]:
    """`sipp`'s work arrays for a state space: (g, stamp, shut, parent, pdep) and a heap of 8 entries per
    state (a search that needs more grows its own copy)."""
    states = int(node_ptr[-1])
    work = (np.empty(states), np.zeros(states, np.int32), np.zeros(states, np.int32),
            np.empty(states, np.int64), np.empty(states))  # fmt: skip
    cap = 8 * states + 8
    return work, (np.empty(cap), np.empty(cap), np.empty(cap, np.int64))


def no_legs() -> tuple:
    """(legs, scratch) of a static mission, typed as `TimedLegs.compiled`'s with no waypoints (n = 0,
    what `has_legs` reads): the kernels that take legs then compile once for static and dynamic missions."""
    f, i = np.zeros(0), np.zeros(0, dtype=np.int64)
    known = (f, i, 0, 0, (0,) * 8)
    ptr, iv = np.zeros(1, dtype=np.int64), np.zeros((0, 2))
    legs = (known, np.zeros((4, 0, 0), dtype=np.uint8), 0, 0.0, 1.0, ptr, iv, i, i, i, f, ptr, iv)
    work, heap = search_space(ptr)
    return legs, (*work, *heap, np.zeros(1, dtype=np.int64))


@njit(cache=True)
def has_legs(legs) -> bool:
    """Whether `legs` are a dynamic mission's (`TimedLegs.compiled`), not `no_legs()`."""
    return legs[0][2] > 0


# Bytes a SIPP state costs: its safe interval (16), the search labels g, stamp, shut, parent, pdep (32),
# 8 heap entries of 24 and 8 successor candidates of 24; per grid node also its 4 moves' conflict
# pointers (32) and its own pointer (8).
BYTES_PER_STATE, BYTES_PER_NODE = 16 + 32 + 8 * 24 + 8 * 24, 40
MAX_PASSES = 20_000_000  # (node, window) pairs near the obstacles: each costs conflict tests (~1 s per 1M)


def state_estimate(instance) -> tuple[int, int]:
    """(nodes, passes) of a dynamic grid instance, estimated before anything is built: SIPP has a state per
    node and one more per pass, a window (or a track leg within one) of an obstacle at a node near it."""
    nx, ny = grid_shape(instance.bounds, instance.resolution)
    r, c = instance.resolution, instance.clearance
    passes = 0
    for d in instance.dynamic:
        gx0, gy0, gx1, gy1 = d.geometry.bounds
        legs = list(zip(d.track, d.track[1:])) or [((0, 0.0, 0.0), (0, 0.0, 0.0))]
        for (_, ax, ay), (_, bx, by) in legs:  # the nodes near each track leg's sweep (+-2 as `intervals`)
            w, h = gx1 - gx0 + abs(bx - ax) + 2 * c, gy1 - gy0 + abs(by - ay) + 2 * c
            passes += int(min(nx, w / r + 5) * min(ny, h / r + 5)) * max(1, len(d.active))
    return nx * ny, passes


def check_state_space(instance, memory: bool = True) -> int:
    """Refuse, before the grid is built, a dynamic mission whose SIPP state space would take minutes to
    build or (with `memory`) would not fit in memory; its bytes otherwise. The passes are the work that
    grows with the obstacles' windows: building every near node's and move's conflict intervals; the
    searches, the leg tables and the validator find windows by binary search (`sipp`, `TimedLegs.compiled`,
    `solvers.validator.dynamic_hit`), so their work does not grow with the windows' count."""
    nodes, passes = state_estimate(instance)
    what = (f"the time-dependent grid of {nodes:,} nodes with {len(instance.dynamic):,} dynamic obstacles "
            f"(~{nodes + passes:,} node-interval states)")  # fmt: skip
    if passes > MAX_PASSES:
        why = f"~{passes:,} obstacle passes over nodes exceed {MAX_PASSES:,} (minutes of conflict tests)"
        raise InputError(
            instance.path, "obstacles", f"{what}: {why}; fewer windows or a coarser map.resolution"
        )
    need = (nodes + passes) * BYTES_PER_STATE + nodes * BYTES_PER_NODE + MEMO * 24 + TABLE * 32
    if memory:
        check_memory(
            need, instance.path, "obstacles", what, "a coarser map.resolution or a smaller map would fit"
        )
    return need


def _csr(chunks: dict, size: int, empty: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ptr, flat): the arrays chunks[q] (q < size) laid end to end, chunk q at flat[ptr[q] : ptr[q + 1]]."""
    ptr = np.zeros(size + 1, dtype=np.int64)
    for q, x in chunks.items():
        ptr[q + 1] = len(x)
    np.cumsum(ptr, out=ptr)
    flat = np.concatenate([empty, *(chunks[q] for q in sorted(chunks))]).astype(empty.dtype)
    return ptr, flat


class TimedLegs:
    """A_ij(t) and the timed path of each leg on a dynamic grid instance. The compiled legs (`compiled`)
    are built with the mission; their memo of SIPP answers is kept beside the cost matrix in the cache
    (`save_memo`, at the end of every solve), so a later process starts with the answers of the earlier
    ones: exact answers, so they change how many searches run, never a result. `leg` (distance flown and
    hover too, for the validator) is memoised per (i, j, t) in this process."""

    def __init__(self, instance, costs):
        self.instance, self.costs, self.grid = instance, costs, costs.grid
        self.speed = float(instance.fleet.speed)
        grid = self.grid
        self.moving = Moving(instance.dynamic, instance.clearance)
        self.nodes = np.asarray(costs.state["nodes"], dtype=np.int64)
        snapped = grid.node_xy(self.nodes)
        self.connector = np.hypot(*(instance.xy - snapped).T)
        for k in range(instance.n):
            if len(self.moving.conflicts(np.array([instance.xy[k], snapped[k]]))):
                where, why = (
                    f"waypoints[id={instance.ids[k]}]",
                    "its grid node or the way to it lies in the path",
                )
                raise InputError(instance.path, where, why + " of a dynamic obstacle")
        self.node_ptr, self.node_iv, self.mv_ptr, self.mv_iv = intervals(grid, self.moving)
        self._scratch, self._heap = search_space(self.node_ptr)
        self._gen = 0
        self._cache: dict = {}
        self._free_paths: dict = {}
        self._free_moves: dict = {}
        _ = self.compiled  # with the mission: no solve builds them (their memo loaded from the cache)
        self._check_reachable()
        self.save_memo()

    def _check_reachable(self) -> None:
        """Every task can be flown start -> task -> end at some time (waiting at waypoints is always
        allowed): else no solution exists, whatever the fleet, and the mission is refused here, where
        `check` and `solve` both see it (the static matrix alone cannot tell: an obstacle on a track may
        plug a gap that the static grid leaves open)."""
        inst = self.instance
        s, e, ids = inst.start, inst.end, inst.ids
        closed = "at any time: dynamic obstacles close every way"
        for k in range(inst.n):
            if k in (s, e):
                continue
            there = self.arrive(s, k, 0.0)
            if not there < INF:
                raise InputError(
                    inst.path, f"waypoints[id={ids[k]}]", f"unreachable from start depot {ids[s]} {closed}"
                )
            if not self.arrive(k, e, there) < INF:
                raise InputError(
                    inst.path, f"waypoints[id={ids[k]}]", f"end depot {ids[e]} unreachable from it {closed}"
                )
        if s != e and inst.n == 2 and not self.arrive(s, e, 0.0) < INF:
            raise InputError(inst.path, "depots.end", f"unreachable from start depot {ids[s]} {closed}")

    def free_path(self, a: int, b: int) -> np.ndarray:
        """A shortest node path of the static grid from a's node to b's (memoised; reversed for b -> a)."""
        key = (min(a, b), max(a, b))
        if key not in self._free_paths:
            self._free_paths[key] = astar_path(self.grid, self.nodes[key[0]], self.nodes[key[1]])
        p = self._free_paths[key]
        return p if a <= b else p[::-1].copy()

    def free_moves(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """(move ids, end times) along `free_path(a, b)` (`path_moves`, memoised)."""
        key = (a, b)
        if key not in self._free_moves:
            g = self.grid
            self._free_moves[key] = path_moves(self.free_path(a, b), g.ny, g.r, self.speed, g.n_nodes)
        return self._free_moves[key]

    @cached_property
    def compiled(self) -> tuple:
        """(legs, scratch) for `leg_time`, built once. legs[0] is `known` (what `known_leg` reads), two flat
        arrays and the offsets o of their parts, by leg q = a * n + b: fl holds each waypoint's connector /
        speed, the free paths' durations (o[SPAN] + q), the departure intervals that may meet a conflict
        (o[MAY], pairs, leg q's from ix[o[MAY_PTR] + q] to the next) and those that surely do (SURE), and
        the memo of SIPP answers (departures at o[MEMO_T] + q * per_leg, arrivals at o[MEMO_A] + ..., their
        count at ix[o[MEMO_N] + q]). The memo is kept for every solve of this mission in this process,
        like its cost matrix: A_ij(t) is the mission's, whichever solver asks."""
        n = self.instance.n
        moves = {}
        for a in range(n):
            for b in range(n):
                if a != b and self.nodes[a] != self.nodes[b]:
                    moves[a * n + b] = self.free_moves(a, b)
        fp_ptr, fp_cm = _csr({q: cm for q, (cm, _) in moves.items()}, n * n, np.empty(0, np.int64))
        fp_end = _csr({q: end for q, (_, end) in moves.items()}, n * n, np.empty(0))[1]
        span = np.zeros(n * n)
        for q, (_, end) in moves.items():
            span[q] = end[-1]
        mv = (self.mv_ptr, self.mv_iv)
        counts = {q: int((self.mv_ptr[cm + 1] - self.mv_ptr[cm]).sum()) for q, (cm, _) in moves.items()}
        kept, tabled = 0, set()
        for q in sorted(moves, key=counts.get):  # the legs with fewest conflicts first, within TABLE
            if counts[q] <= LEG_TABLE and kept + counts[q] <= TABLE:
                tabled.add(q)
                kept += counts[q]
        always = np.array([[-INF, INF]])  # a leg left out: every departure "may" and "surely" meets one
        may_ptr, may = _csr({q: blocked_departures(*m, *mv, 1) if q in tabled else always
                             for q, m in moves.items()}, n * n, np.empty((0, 2)))  # fmt: skip
        sure_ptr, sure = _csr({q: blocked_departures(*m, *mv, -1) if q in tabled else always
                               for q, m in moves.items()}, n * n, np.empty((0, 2)))  # fmt: skip
        per_leg = max(64, MEMO // n**2)
        parts = (self.connector / self.speed, span, may.ravel(), sure.ravel())
        starts = np.cumsum([0, *(len(x) for x in parts)])
        fl = np.zeros(starts[-1] + 2 * n * n * per_leg)  # the memo's part stays untouched pages until used
        for x, at in zip(parts, starts):
            fl[at : at + len(x)] = x
        ix = np.concatenate([may_ptr, sure_ptr, np.zeros(n * n, np.int64)])
        memo_t = int(starts[-1])
        # SPAN, MAY_PTR, MAY, SURE_PTR, SURE, MEMO_N, MEMO_T, MEMO_A
        o = (int(starts[1]), 0, int(starts[2]), n * n + 1, int(starts[3]), 2 * (n * n + 1), memo_t,
             memo_t + n * n * per_leg)  # fmt: skip
        known = (fl, ix, n, per_leg, o)
        self._load_memo(known)
        grid = self.grid
        graph = (grid.free, grid.ny, grid.r, self.speed, self.node_ptr, self.node_iv)
        legs = (known, *graph, self.nodes, fp_ptr, fp_cm, fp_end, *mv)
        scratch = tuple(np.zeros_like(x) for x in (*self._scratch, *self._heap))  # its own: no shared stamps
        return legs, (*scratch, np.zeros(1, dtype=np.int64))

    @property
    def _memo_file(self) -> Path | None:
        """The SIPP answers of this mission, kept beside its cost matrix (same key, same folder)."""
        file = self.costs.cache_file
        return None if file is None else file.with_name(file.stem + ".legs.npz")

    def _memo_entries(self, known) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(leg, departure, arrival) of every kept SIPP answer."""
        fl, ix, n, per_leg, o = known
        count = ix[o[MEMO_N] : o[MEMO_N] + n * n]
        q = np.repeat(np.arange(n * n), count)
        at = q * per_leg + (np.arange(len(q)) - np.repeat(np.cumsum(count) - count, count))
        return q, fl[o[MEMO_T] + at], fl[o[MEMO_A] + at]

    def _load_memo(self, known) -> None:
        """Add the kept answers of earlier processes (exact, so they change no result, only how many
        searches run): the compiled memo's, and the flights `leg` gives; a damaged file adds nothing."""
        file = self._memo_file
        if file is not None and file.exists():
            try:
                with np.load(file) as data:
                    q, t, arrival, flights = (data[k] for k in ("leg", "departure", "arrival", "flights"))
            except (OSError, ValueError, KeyError, EOFError):
                q = t = arrival = flights = np.empty(0)
            n = known[2]
            kinds = q.dtype.kind == "i" and t.dtype == arrival.dtype == flights.dtype == np.float64
            if kinds and q.ndim == 1 and q.shape == t.shape == arrival.shape and len(q):
                if 0 <= q.min() <= q.max() < n * n:
                    self._set_memo(
                        known, *(np.concatenate(x) for x in zip(self._memo_entries(known), (q, t, arrival)))
                    )
            if kinds and flights.ndim == 2 and flights.shape[1] == 6:
                ends = flights[:, :2]
                if np.all((ends >= 0) & (ends < n) & (ends == np.round(ends))):
                    for a, b, t0, *out in flights.tolist():
                        self._cache.setdefault((int(a), int(b), t0), tuple(out))
        self._kept = (self._memo_size(known), len(self._cache))

    @staticmethod
    def _memo_size(known) -> int:
        fl, ix, n, per_leg, o = known
        return int(ix[o[MEMO_N] : o[MEMO_N] + n * n].sum())

    @staticmethod
    def _set_memo(known, q, t, arrival) -> None:
        """The memo holds these answers: per leg by departure, one per departure, at most per_leg."""
        fl, ix, n, per_leg, o = known
        order = np.lexsort((t, q))
        q, t, arrival = q[order], t[order], arrival[order]
        fresh = np.r_[True, (q[1:] != q[:-1]) | (t[1:] != t[:-1])]
        q, t, arrival = q[fresh], t[fresh], arrival[fresh]
        rank = np.arange(len(q)) - np.searchsorted(q, q)  # the place of each answer among its leg's
        keep = rank < per_leg
        q, t, arrival, rank = q[keep], t[keep], arrival[keep], rank[keep]
        fl[o[MEMO_T] + q * per_leg + rank], fl[o[MEMO_A] + q * per_leg + rank] = t, arrival
        ix[o[MEMO_N] : o[MEMO_N] + n * n] = np.bincount(q, minlength=n * n)

    def save_memo(self) -> None:
        """Write the SIPP answers kept so far beside the cost matrix when this process added some, merged
        with what another process may have written meanwhile; atomically (a reader sees the old or the new
        file). The mission's load and every solve call it at their end."""
        file = self._memo_file
        if file is None or "compiled" not in self.__dict__:
            return
        known = self.compiled[0][0]
        if (self._memo_size(known), len(self._cache)) == getattr(self, "_kept", None):
            return
        self._load_memo(known)
        q, t, arrival = self._memo_entries(known)
        flights = np.array([(*key, *out) for key, out in self._cache.items()], dtype=float).reshape(-1, 6)
        tmp = file.with_name(f"{file.stem}.{os.getpid()}.tmp.npz")
        try:
            np.savez(tmp, leg=q, departure=t, arrival=arrival, flights=flights)
            os.replace(tmp, file)
        except OSError:  # a read-only or full cache: the answers stay in this process
            tmp.unlink(missing_ok=True)

    def _search(self, s: int, t0: float, goal: int):
        self._gen += 1
        if self._gen >= 2**31 - 1:
            self._gen = 1
            self._scratch[1][:] = 0
            self._scratch[2][:] = 0
        g, stamp, shut, parent, pdep = self._scratch
        graph = (self.grid.free, self.grid.ny, self.grid.r, self.speed, self.node_ptr, self.node_iv)
        work = (g, stamp, shut, parent, pdep, *self._heap, self._gen)
        return sipp(*graph, self.mv_ptr, self.mv_iv, s, t0, goal, *work)

    def leg(self, a: int, b: int, t: float) -> tuple[float, float, float]:
        """(arrival, distance flown, hover seconds) for the leg a -> b left at time t."""
        key = (a, b, t)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        if a == b:
            out = (t, 0.0, 0.0)
        else:
            out = self._timed(a, b, t)[1]
        self._cache[key] = out
        return out

    def arrive(self, a: int, b: int, t: float) -> float:
        """A_ab(t) alone, by the compiled legs and their memo (the arrival `leg` gives, to the bit)."""
        return float(leg_time(a, b, t, *self.compiled))

    def _timed(self, a, b, t):
        v, ca, cb = self.speed, self.connector[a], self.connector[b]
        na, nb = int(self.nodes[a]), int(self.nodes[b])
        t1 = t + ca / v
        if na != nb:
            cm, end = self.free_moves(a, b)
            fast = free_flight(cm, end, 0, len(cm), t1, self.mv_ptr, self.mv_iv)
        if na == nb:
            nodes, arrive, depart = np.array([na]), np.array([t1]), np.array([t1])
        elif fast < INF:  # the shortest path, flown without waiting, is clear
            nodes = self.free_path(a, b)
            arrive = t1 + np.r_[0.0, self.free_moves(a, b)[1]]  # free_flight's sums, to the last bit
            depart = arrive
        else:
            _, st = self._search(na, t1, nb)
            if st < 0:
                return None, (INF, INF, INF)
            g, _, _, parent, pdep = self._scratch
            nodes, arrive, depart = _trace(self.node_ptr, self.grid.n_nodes, st, g, parent, pdep)
        steps = self.grid.node_xy(nodes)
        moves = np.hypot(*np.diff(steps, axis=0).T).sum() if len(nodes) > 1 else 0.0
        dist = float(ca + moves + cb)
        arrival = float(arrive[-1] + cb / v)
        return (nodes, arrive, depart), (arrival, dist, max(0.0, arrival - t - dist / v))

    def path(self, a: int, b: int, t: float) -> np.ndarray:
        """(m, 3) rows (x, y, time) of the leg a -> b left at t: every grid move is its own row pair, and
        a hover is a repeated point with a later time."""
        xy = self.instance.xy
        if a == b:
            return np.array([[*xy[a], t]])
        timed, (arrival, _, _) = self._timed(a, b, t)
        if timed is None:
            return np.empty((0, 3))
        nodes, arrive, depart = timed
        pts = self.grid.node_xy(nodes)
        rows = [(*xy[a], t)]
        for p, ta, td in zip(pts, arrive, depart):
            rows.append((*p, ta))
            if td > ta:
                rows.append((*p, td))
        rows.append((*xy[b], arrival))
        out = np.array(rows, dtype=float)
        keep = np.r_[True, np.any(out[1:] != out[:-1], axis=1)]
        return out[keep]
