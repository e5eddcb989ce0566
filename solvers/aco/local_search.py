"""Routes as (rt, cnt) arrays: the moves of the local search (2-opt, relocate, swap, idling a UAV), the
min-max repair and the random kick of `aco-ls`, and the non-dominated archive P."""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import _random

ARCHIVE_TOL = 1e-9  # relative: objective values this close are equal in the archive


@njit(cache=True)
def _route_len(c, s, t, rt, a, n):
    if n == 0:
        return c[s, t]
    x = c[s, rt[a, 0]] + c[rt[a, n - 1], t]
    for p in range(n - 1):
        x += c[rt[a, p], rt[a, p + 1]]
    return x


@njit(cache=True)
def _node(rt, a, n, p, s, t):
    """Node at position p of route a, where -1 is the start depot and n the end depot."""
    return s if p < 0 else (t if p >= n else rt[a, p])


@njit(cache=True, inline="always")
def _insert_cost(c, rt, b, n, j, x, s, t):
    """Extra length of route b (n tasks) when task x goes in before its position j."""
    pb, qb = _node(rt, b, n, j - 1, s, t), _node(rt, b, n, j, s, t)
    return c[pb, x] + c[x, qb] - c[pb, qb]


@njit(cache=True, inline="always")
def _take(rt, cnt, a, i):
    """Remove and return the task at position i of route a."""
    x = rt[a, i]
    for q in range(i, cnt[a] - 1):
        rt[a, q] = rt[a, q + 1]
    cnt[a] -= 1
    return x


@njit(cache=True, inline="always")
def _put(rt, cnt, b, j, x):
    """Insert task x before position j of route b."""
    for q in range(cnt[b], j, -1):
        rt[b, q] = rt[b, q - 1]
    rt[b, j] = x
    cnt[b] += 1


@njit(cache=True)
def _better(old_a, old_b, new_a, new_b, max_mode, cap, room):
    """Is a move that changes two routes' lengths an improvement? Sum mode: f1 drops and no route
    exceeds `cap` (the flight-time limit, or an f2 bound: f1 descent under an epsilon on f2).
    Max mode: the longer of the two routes shortens (or stays, with a lower sum), and f1 grows by at
    most `room` (f2 descent under an epsilon on f1)."""
    if new_a > cap or new_b > cap:
        return False
    if max_mode:
        if new_a + new_b - old_a - old_b > room:
            return False
        oa, na = max(old_a, old_b), max(new_a, new_b)
        return na < oa - 1e-9 or (na <= oa + 1e-12 and new_a + new_b < old_a + old_b - 1e-9)
    return new_a + new_b < old_a + old_b - 1e-9


@njit(cache=True)
def _empty_route(c, s, t, m, rt, cnt, length, cap, a, tmp_rt, tmp_cnt, tmp_len):
    """Idle UAV a: insert each of its tasks at the cheapest place in the other routes (within `cap`).
    Applied, and True, if that lowers f1."""
    tmp_rt[:] = rt
    tmp_cnt[:] = cnt
    tmp_len[:] = length
    tmp_cnt[a] = 0
    tmp_len[a] = c[s, t]
    for p in range(cnt[a]):
        x = rt[a, p]
        best, bb, bj = np.inf, -1, -1
        for b in range(m):
            if b == a:
                continue
            for j in range(tmp_cnt[b] + 1):
                add = _insert_cost(c, tmp_rt, b, tmp_cnt[b], j, x, s, t)
                if add < best and tmp_len[b] + add <= cap:
                    best, bb, bj = add, b, j
        if bb < 0:
            return False
        _put(tmp_rt, tmp_cnt, bb, bj, x)
        tmp_len[bb] += best
    if tmp_len.sum() >= length.sum() - 1e-9:
        return False
    rt[:] = tmp_rt
    cnt[:] = tmp_cnt
    length[:] = tmp_len
    return True


@njit(cache=True)
def _kick(m, rt, cnt, rs):
    """Two random relocations (a task to a random place in another route): the perturbation of an
    iterated local search, so that descents from one archive member do not all end in one optimum."""
    for _ in range(2):
        a, b = int(_random(rs) * m), int(_random(rs) * m)
        if a == b or cnt[a] == 0:
            continue
        i, j = int(_random(rs) * cnt[a]), int(_random(rs) * (cnt[b] + 1))
        _put(rt, cnt, b, j, _take(rt, cnt, a, i))


@njit(cache=True)
def _local_search(c, s, t, m, rt, cnt, length, max_mode, cap, f1cap, tmp_rt, tmp_cnt, tmp_len):
    """2-opt inside routes, relocate and swap between routes, and (sum mode) emptying a route; first
    improvement until none is left. Every move keeps each task exactly once and never worsens the
    objective of its mode (see `_better`)."""
    improved, passes = True, 0
    while improved and passes < 100:
        improved, passes = False, passes + 1
        if not max_mode:  # an idle UAV can be cheaper than a spread (eq. 10 puts every UAV to work)
            for a in range(m):
                if cnt[a] and _empty_route(c, s, t, m, rt, cnt, length, cap, a, tmp_rt, tmp_cnt, tmp_len):
                    improved = True
        room = f1cap - length.sum()  # how much f1 may still grow (f2 descent)
        for a in range(m):  # 2-opt: reverse rt[a, i..j]
            n = cnt[a]
            for i in range(n - 1):
                for j in range(i + 1, n):
                    p, q = _node(rt, a, n, i - 1, s, t), _node(rt, a, n, j + 1, s, t)
                    d = c[p, rt[a, j]] + c[rt[a, i], q] - c[p, rt[a, i]] - c[rt[a, j], q]
                    if d < -1e-9:
                        rt[a, i : j + 1] = rt[a, i : j + 1][::-1].copy()
                        length[a] += d
                        room -= d
                        improved = True
        for a in range(m):  # relocate rt[a, i] into route b before position j
            i = 0
            while i < cnt[a]:
                x = rt[a, i]
                pa, na = _node(rt, a, cnt[a], i - 1, s, t), _node(rt, a, cnt[a], i + 1, s, t)
                drop = c[pa, na] - c[pa, x] - c[x, na]
                done = False
                for b in range(m):
                    if b == a:
                        continue
                    for j in range(cnt[b] + 1):
                        add = _insert_cost(c, rt, b, cnt[b], j, x, s, t)
                        if _better(
                            length[a], length[b], length[a] + drop, length[b] + add, max_mode, cap, room
                        ):
                            _put(rt, cnt, b, j, _take(rt, cnt, a, i))
                            length[a] += drop
                            length[b] += add
                            room -= drop + add
                            done = improved = True
                            break
                    if done:
                        break
                if not done:
                    i += 1
        for a in range(m):  # swap rt[a, i] and rt[b, j]
            for b in range(a + 1, m):
                for i in range(cnt[a]):
                    for j in range(cnt[b]):
                        x, y = rt[a, i], rt[b, j]
                        pa, na = _node(rt, a, cnt[a], i - 1, s, t), _node(rt, a, cnt[a], i + 1, s, t)
                        pb, nb = _node(rt, b, cnt[b], j - 1, s, t), _node(rt, b, cnt[b], j + 1, s, t)
                        da = c[pa, y] + c[y, na] - c[pa, x] - c[x, na]
                        db = c[pb, x] + c[x, nb] - c[pb, y] - c[y, nb]
                        if _better(length[a], length[b], length[a] + da, length[b] + db, max_mode, cap, room):
                            rt[a, i], rt[b, j] = y, x
                            length[a] += da
                            length[b] += db
                            room -= da + db
                            improved = True
    for a in range(m):  # drop accumulated rounding
        length[a] = _route_len(c, s, t, rt, a, cnt[a])


@njit(cache=True)
def _dominated(f1, f2, arch_f, size):
    """(f1, f2) is weakly dominated by a member of the archive, within ARCHIVE_TOL."""
    g1, g2 = f1 * (1 + ARCHIVE_TOL), f2 * (1 + ARCHIVE_TOL)
    for k in range(size):
        if arch_f[k, 0] <= g1 and arch_f[k, 1] <= g2:
            return True
    return False


@njit(cache=True)
def _archive_insert(f1, f2, rt, cnt, arch_f, arch_rt, arch_cnt, size):
    """Add (f1, f2) to the non-dominated archive, comparing within the relative ARCHIVE_TOL (two sums of
    the same legs in another order differ by ~1e-15: equal there); equal vectors are duplicates. Returns
    the new size."""
    if _dominated(f1, f2, arch_f, size):
        return size
    keep = 0
    for k in range(size):
        if not (f1 <= arch_f[k, 0] * (1 + ARCHIVE_TOL) and f2 <= arch_f[k, 1] * (1 + ARCHIVE_TOL)):
            if keep != k:
                arch_f[keep] = arch_f[k]
                arch_rt[keep] = arch_rt[k]
                arch_cnt[keep] = arch_cnt[k]
            keep += 1
    if keep < arch_f.shape[0]:
        arch_f[keep, 0], arch_f[keep, 1] = f1, f2
        arch_rt[keep] = rt
        arch_cnt[keep] = cnt
        keep += 1
    return keep
