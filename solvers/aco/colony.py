"""The iteration loop of the colony, all in compiled code (Steps 1-3): constructions, the local search of
`aco-ls`, the archive, and the global update (eqs. 14-15).

Arrays go to the kernels one by one and are indexed in place: a tuple of arrays unpacked, a slice, or an
array variable reassigned in a loop costs two atomic reference-count operations each time, and in the
construction loop those took more than half of the colony's time."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..costs.sipp import has_legs
from .construction import _construct
from .hooks import _clock, _descend, _report
from .kernels import _fly, _fly_one, _random, _seed_state, _weight
from .local_search import _archive_insert, _dominated, _kick, _local_search, _route_len

# numba caches each kernel here with the sipp kernels it calls, keyed on this file: change it with them

ARCHIVE_LS = 4  # aco-ls: archive members improved per iteration
PROGRESS_EVERY = 0.1  # seconds between progress reports, when someone listens (`progress`)


@njit(cache=True)
def _global_update(
    eta_b, w, tau1, tau2, a1, a2, d1, d2, s, t, m, rho, deposit_p, depot_links, arch_f, arch_rt, arch_cnt,
    size, rs
):  # fmt: skip
    """Eqs. 14-15 on the links of the archive's solutions (the largest deposit of a link, once)."""
    for phase in range(3):  # 0: collect deposits, 1: apply, 2: reset
        for k in range(size):
            g1, g2 = 1.0 / arch_f[k, 0], 1.0 / (m * arch_f[k, 1])
            for a in range(m):
                n = arch_cnt[k, a]
                for p in range(-1, n):
                    i = s if p < 0 else arch_rt[k, a, p]
                    j = t if p + 1 >= n else arch_rt[k, a, p + 1]
                    if not depot_links and (p == -1 or p == n - 1):
                        continue
                    if phase == 0:
                        d1[i, j], d2[i, j] = max(d1[i, j], g1), max(d2[i, j], g2)
                    elif phase == 1:
                        if d1[i, j] > 0.0 and (deposit_p >= 1.0 or _random(rs) < deposit_p):
                            tau1[i, j] = (1 - rho) * tau1[i, j] + rho * d1[i, j]
                            tau2[i, j] = (1 - rho) * tau2[i, j] + rho * d2[i, j]
                            w[i, j] = _weight(eta_b, tau1, tau2, i, j, a1, a2)
                        d1[i, j] = 0.0  # applied once
                    else:
                        d1[i, j], d2[i, j] = 0.0, 0.0


@njit(cache=True)
def _colony(
    c,
    s,
    t,
    tasks,
    m,
    n_groups,
    iterations,
    time_limit,
    q0,
    q1,
    a1,
    a2,
    beta,
    p0,
    rho,
    deposit_p,
    depot_links,
    limit,
    ls_mode,
    seed,
    init_rt,
    init_cnt,
    archive_size,
    cand,
    legs,
    scratch,
    speed,
    t_cap,
    energy,
):
    rs = _seed_state(seed)
    timed = has_legs(legs)
    n, nt = c.shape[0], len(tasks)
    eta_b = np.empty_like(c)
    for i in range(n):
        for j in range(n):
            eta_b[i, j] = (1.0 / max(c[i, j], 1e-9)) ** beta
    keep = np.inf if timed else limit  # flown routes that break a limit are scored inf
    init_len = np.empty(m)
    for a in range(m):
        init_len[a] = _route_len(c, s, t, init_rt, a, init_cnt[a])
    f2_static = init_len.max()
    _fly_one(s, t, init_rt, init_cnt, init_len, legs, scratch, t_cap, speed, energy)
    f1_0, f2_0 = init_len.sum(), init_len.max()
    if f2_0 == np.inf:  # tau0 needs a finite scale
        f1_0, f2_0 = m * f2_static, f2_static
    tau0_1, tau0_2 = 1.0 / f1_0, 1.0 / (m * f2_0)
    tau1, tau2 = np.full((n, n), tau0_1), np.full((n, n), tau0_2)
    w = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            w[i, j] = _weight(eta_b, tau1, tau2, i, j, a1, a2)
    prm = (q0, q1, a1, a2, p0, rho, tau0_1, tau0_2, limit)
    free, values, arr = np.empty(max(nt, 1), dtype=np.int64), np.empty(max(nt, 1)), np.empty(max(nt, 1))
    pos, can = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.bool_)
    near, where = np.empty(max(cand.shape[1], 1), dtype=np.int64), np.empty(n, dtype=np.int64)
    d1, d2 = np.zeros((n, n)), np.zeros((n, n))
    arch_f = np.empty((archive_size, 2))
    arch_rt = np.zeros((archive_size, m, max(nt, 1)), dtype=np.int64)
    arch_cnt = np.zeros((archive_size, m), dtype=np.int64)
    size = 0
    if init_len.max() <= keep and f2_static <= limit:  # P(0) joins the archive only if it keeps the limits
        size = _archive_insert(f1_0, f2_0, init_rt, init_cnt, arch_f, arch_rt, arch_cnt, 0)
    period = 1 + nt // 4
    x_rt = np.zeros((m, max(nt, 1)), dtype=np.int64)  # local search scratch
    x_cnt = np.zeros(m, dtype=np.int64)
    x_len = np.zeros(m)
    tmp = (np.zeros((m, max(nt, 1)), dtype=np.int64), np.zeros(m, dtype=np.int64), np.zeros(m))
    g_rt = np.zeros((n_groups, m, max(nt, 1)), dtype=np.int64)
    g_cnt = np.zeros((n_groups, m), dtype=np.int64)
    g_len = np.zeros((n_groups, m))
    ok = np.zeros(n_groups, dtype=np.bool_)
    hist = np.empty((min(iterations, 4096), 3))  # grows: a time budget leaves the count open
    t0 = _clock()
    done, reported, descended = 0, 0.0, np.inf
    for it in range(iterations):
        _construct(c, tasks, s, t, m, eta_b, w, tau1, tau2, prm, g_rt, g_cnt, g_len, ok, free, values, pos,
                   can, arr, near, where, cand, rs, legs, scratch, speed, beta)  # fmt: skip
        for g in range(n_groups):
            if not ok[g]:  # repair: min-max descent (moves out of the longest route) on the completed one
                if timed:  # the descent works on free-world lengths
                    for a in range(m):
                        g_len[g, a] = _route_len(c, s, t, g_rt[g], a, g_cnt[g, a])
                _local_search(c, s, t, m, g_rt[g], g_cnt[g], g_len[g], True, np.inf, np.inf, *tmp)
                ok[g] = g_len[g].max() <= limit
        if ls_mode > 0:  # the iteration's best construction, towards the active objective
            best, best_v = -1, np.inf
            for g in range(n_groups):
                v = g_len[g].max() if ls_mode == 2 else g_len[g].sum()
                if ok[g] and v < best_v:
                    best, best_v = g, v
            if best >= 0 and timed:  # a descent on free-world lengths of a copy, flown, then offered
                x_rt[:], x_cnt[:] = g_rt[best], g_cnt[best]
                for a in range(m):
                    x_len[a] = _route_len(c, s, t, x_rt, a, x_cnt[a])
                _local_search(c, s, t, m, x_rt, x_cnt, x_len, ls_mode == 2, limit, np.inf, *tmp)
                _fly_one(s, t, x_rt, x_cnt, x_len, legs, scratch, t_cap, speed, energy)
                if x_len.max() <= keep:
                    size = _archive_insert(
                        x_len.sum(), x_len.max(), x_rt, x_cnt, arch_f, arch_rt, arch_cnt, size
                    )
            elif best >= 0:
                _local_search(
                    c, s, t, m, g_rt[best], g_cnt[best], g_len[best], ls_mode == 2, limit, np.inf, *tmp
                )
        if timed:
            _fly(s, t, g_rt, g_cnt, g_len, ok, legs, scratch, t_cap, speed, energy)
        for g in range(n_groups):
            if ok[g] and timed:
                ok[g] = g_len[g].max() <= keep
            if ok[g]:
                f1, f2 = 0.0, 0.0
                for a in range(m):
                    f1, f2 = f1 + g_len[g, a], max(f2, g_len[g, a])
                if not _dominated(f1, f2, arch_f, size):  # mostly: slices of g's arrays only for a newcomer
                    size = _archive_insert(f1, f2, g_rt[g], g_cnt[g], arch_f, arch_rt, arch_cnt, size)
        # archive members, in turn, every `period` iterations (a descent costs ~ n^2: rarer on large maps)
        for r in range(min(size, ARCHIVE_LS) if ls_mode > 0 and it % period == 0 else 0):
            k = (it // period * ARCHIVE_LS + r) % size
            # f1 descent that lets f2 rise to just below the f2 of the member's left neighbour on the
            # front (the next smaller f1): what it finds lies between the two, or dominates the member
            # and f2 descent that lets f1 rise to just below the f1 of its right neighbour
            cap, f1cap, left, right = limit, np.inf, -1, -1
            for q in range(size):
                if arch_f[q, 0] < arch_f[k, 0] and (left < 0 or arch_f[q, 0] > arch_f[left, 0]):
                    left = q
                if arch_f[q, 0] > arch_f[k, 0] and (right < 0 or arch_f[q, 0] < arch_f[right, 0]):
                    right = q
            if timed:  # the archive holds flown values, the descent free-world lengths: no caps from it
                left, right = -1, -1
            if left >= 0:
                cap = min(limit, arch_f[left, 1] - 1e-9 * (1.0 + arch_f[left, 1]))
            if right >= 0:
                f1cap = arch_f[right, 0] - 1e-9 * (1.0 + arch_f[right, 0])
            for mode in range(4):  # f1 descent, f2 descent, then each again after a random kick
                x_rt[:] = arch_rt[k]
                x_cnt[:] = arch_cnt[k]
                if mode >= 2:
                    _kick(m, x_rt, x_cnt, rs)
                for a in range(m):
                    x_len[a] = _route_len(c, s, t, x_rt, a, x_cnt[a])
                max_mode = mode % 2 == 1
                _local_search(
                    c, s, t, m, x_rt, x_cnt, x_len, max_mode, limit if max_mode else cap, f1cap, *tmp
                )
                fits = x_len.max() <= limit
                if fits and timed:
                    _fly_one(s, t, x_rt, x_cnt, x_len, legs, scratch, t_cap, speed, energy)
                    fits = x_len.max() <= keep
                if fits:
                    size = _archive_insert(
                        x_len.sum(), x_len.max(), x_rt, x_cnt, arch_f, arch_rt, arch_cnt, size
                    )
                k = min(k, size - 1)
        if timed and ls_mode > 0 and size:  # a descent in time from a new best of the active objective
            k = 0
            for q in range(1, size):
                if arch_f[q, ls_mode - 1] < arch_f[k, ls_mode - 1]:
                    k = q
            if arch_f[k, ls_mode - 1] < descended:
                descended = arch_f[k, ls_mode - 1]
                x_rt[:], x_cnt[:] = arch_rt[k], arch_cnt[k]
                _descend(x_rt, x_cnt, ls_mode == 2)
                _fly_one(s, t, x_rt, x_cnt, x_len, legs, scratch, t_cap, speed, energy)
                if x_len.max() <= keep:
                    size = _archive_insert(
                        x_len.sum(), x_len.max(), x_rt, x_cnt, arch_f, arch_rt, arch_cnt, size
                    )
        _global_update(
            eta_b,
            w,
            tau1,
            tau2,
            a1,
            a2,
            d1,
            d2,
            s,
            t,
            m,
            rho,
            deposit_p,
            depot_links,
            arch_f,
            arch_rt,
            arch_cnt,
            size,
            rs,
        )
        elapsed = _clock() - t0
        if it == len(hist):
            grown = np.empty((2 * len(hist), 3))
            grown[: len(hist)] = hist
            hist = grown
        hist[it, 0] = elapsed
        hist[it, 1] = arch_f[:size, 0].min() if size else np.inf
        hist[it, 2] = arch_f[:size, 1].min() if size else np.inf
        if it > 0:  # best so far: a replacement within ARCHIVE_TOL may raise an archive minimum by ~1e-15
            hist[it, 1] = min(hist[it, 1], hist[it - 1, 1])
            hist[it, 2] = min(hist[it, 2], hist[it - 1, 2])
        done = it + 1
        if elapsed - reported >= PROGRESS_EVERY:
            _report(done, hist[it, 1], hist[it, 2])
            reported = elapsed
        if time_limit > 0 and elapsed >= time_limit:
            break
    return arch_f[:size].copy(), arch_rt[:size].copy(), arch_cnt[:size].copy(), hist[:done].copy()
