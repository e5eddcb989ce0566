"""Steps 1-2 of the colony (eqs. 10-13): every group's construction in one call, and the fill that
finishes a construction no ant can extend within the flight-time limit, before its repair."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..costs.sipp import has_legs, known_leg, leg_time
from .kernels import _power, _random, _weight

# numba caches each kernel here with the sipp kernels it calls, keyed on this file: change it with them


@njit(cache=True)
def _construct(
    c, tasks, s, t, m, eta_b, w, tau1, tau2, prm, g_rt, g_cnt, g_len, ok, free, values, pos, can, arr, near,
    where, cand, rs, legs, scratch, v, beta
):  # fmt: skip
    """Every group's solution (Step 2, eqs. 10-13) into g_rt/g_cnt/g_len[g]; ok[g] False where the limit
    made it stuck (the fill finished it).
    eta_b = eta^beta, w the weights, tau1, tau2; prm = (q0, q1, alpha1, alpha2, p0, rho, tau0_1, tau0_2,
    limit); scratch arrays: the free task list, values, positions, able ants, arrivals, options, each task's
    place in the free list; rs the generator's state. cand[i]: the candidate list of node i, its nearest
    tasks (Dorigo & Gambardella's ACS): eq. 12 runs over the free ones among them, over every free
    task when none is left (or none fits the limit); with no columns, over every free task (kept in index
    order, first on ties). On a dynamic mission (`legs`, `scratch` of `leg_time`; a static one passes
    `no_legs()`): length is each ant's clock x speed v and eta of a link i -> k is 1 / (v (A_ik(t) - t))
    at the ant's time t."""
    q0, q1, a1, a2, p0, rho, tau0_1, tau0_2, limit = prm
    timed, known = has_legs(legs), legs[0]  # `known_leg` answers most queries, `leg_time` the rest
    nt, lists = len(tasks), cand.shape[1] > 0
    for g in range(len(ok)):
        ok[g] = True
        free[:nt] = tasks  # the unassigned tasks, in index order
        n_free = nt
        if lists:
            where[:] = -1
            where[tasks] = np.arange(nt)
        for a in range(m):
            pos[a], can[a], g_len[g, a], g_cnt[g, a] = s, True, 0.0, 0
        for _ in range(nt):
            if limit < np.inf:  # which ants can still take some task and make it to the end depot
                n_can = 0
                for a in range(m):
                    can[a] = False
                    for f in range(n_free):
                        j = free[f]
                        if g_len[g, a] + c[pos[a], j] + c[j, t] <= limit:
                            can[a] = True
                            n_can += 1
                            break
                if n_can == 0:  # stuck: keep the partial solution, finish it with a measured violation
                    _finish(c, t, m, free, n_free, g_rt[g], g_cnt[g], g_len[g], pos)
                    ok[g] = False
                    break
            r = _random(rs)  # eq. 10
            if r < q0:  # the ant of least partial cost (eq. 11)
                a = -1
                for b in range(m):
                    if can[b] and (a < 0 or g_len[g, b] < g_len[g, a]):
                        a = b
            elif r < q0 + q1:  # the ant of largest partial cost
                a = -1
                for b in range(m):
                    if can[b] and (a < 0 or g_len[g, b] > g_len[g, a]):
                        a = b
            else:
                n_can = 0
                for b in range(m):
                    n_can += can[b]
                k = min(int(_random(rs) * n_can), n_can - 1)
                for a in range(m):
                    if can[a]:
                        if k == 0:
                            break
                        k -= 1
            i = pos[a]
            arg = -1
            # the tasks eq. 12 chooses from: near[:n_opt] if narrowed, else free[:n_opt]
            n_opt, narrowed = n_free, False
            if lists:
                n_near = 0
                for j in range(cand.shape[1]):
                    k = cand[i, j]
                    if where[k] >= 0:
                        near[n_near] = k
                        n_near += 1
                if n_near:
                    n_opt, narrowed = n_near, True
            for _ in range(2):  # a second pass over every free task if no candidate fits the limit
                best = (
                    _random(rs) < p0
                )  # eq. 12: the best option with probability p0, else a proportional draw
                if timed:  # the links' values at this ant's time: tau part of w times eta(t)^beta
                    at = g_len[g, a] / v
                    for f in range(n_opt):
                        k = near[f] if narrowed else free[f]
                        arr[f] = known_leg(i, k, at, known)
                        if arr[f] < 0.0:
                            arr[f] = leg_time(i, k, at, legs, scratch)
                        dt = max((arr[f] - at) * v, 1e-9)
                        values[f] = w[i, k] / eta_b[i, k] * _power(1.0 / dt, beta) if arr[f] < np.inf else 0.0
                elif not best:  # the draw needs them in an array; the best option is read off the table
                    for f in range(n_opt):
                        values[f] = w[i, near[f] if narrowed else free[f]]
                if best:  # the option of largest tau1^a1 tau2^a2 eta^beta (first on ties)
                    vmax = -1.0
                    for f in range(n_opt):
                        k = near[f] if narrowed else free[f]
                        value = values[f] if timed else w[i, k]
                        if value > vmax and (limit == np.inf or g_len[g, a] + c[i, k] + c[k, t] <= limit):
                            vmax, arg = value, f
                else:  # one drawn in proportion to that value
                    total = 0.0
                    for f in range(n_opt):
                        k = near[f] if narrowed else free[f]
                        if not (limit == np.inf or g_len[g, a] + c[i, k] + c[k, t] <= limit):
                            values[f] = 0.0
                        total += values[f]
                    x = _random(rs) * total
                    for f in range(n_opt):
                        if values[f] > 0.0:
                            arg = f
                            x -= values[f]
                            if x <= 0.0:
                                break
                if arg >= 0 or not narrowed:
                    break
                n_opt, narrowed = n_free, False
            k = near[arg] if narrowed else free[arg]
            tau1[i, k] = (1 - rho) * tau1[i, k] + rho * tau0_1  # eq. 13
            tau2[i, k] = (1 - rho) * tau2[i, k] + rho * tau0_2
            w[i, k] = _weight(eta_b, tau1, tau2, i, k, a1, a2)
            g_rt[g, a, g_cnt[g, a]] = k
            g_cnt[g, a] += 1
            if timed:
                g_len[g, a] = arr[arg] * v
            else:
                g_len[g, a] += c[i, k]
            pos[a] = k
            n_free -= 1
            if lists:  # the last free task takes k's place
                f = where[k]
                free[f], where[free[n_free]], where[k] = free[n_free], f, -1
            else:
                for f in range(arg, n_free):
                    free[f] = free[f + 1]
        if not ok[g]:  # finished by the fill
            continue
        for a in range(m):
            i = pos[a]
            if timed:
                arrival = known_leg(i, t, g_len[g, a] / v, known)
                g_len[g, a] = (
                    arrival if arrival >= 0.0 else leg_time(i, t, g_len[g, a] / v, legs, scratch)
                ) * v
            else:
                g_len[g, a] += c[i, t]
            tau1[i, t] = (1 - rho) * tau1[i, t] + rho * tau0_1
            tau2[i, t] = (1 - rho) * tau2[i, t] + rho * tau0_2
            w[i, t] = _weight(eta_b, tau1, tau2, i, t, a1, a2)


@njit(cache=True)
def _finish(c, t, m, free, n_free, rt, cnt, length, pos):
    """Complete a construction the flight-time limit made stuck: each remaining task, nearest first,
    goes to the UAV whose route then ends shortest (the violation grows least); lengths end at the depot."""
    while n_free > 0:
        best, ba, bf = np.inf, 0, 0
        for f in range(n_free):
            k = free[f]
            for a in range(m):
                v = length[a] + c[pos[a], k] + c[k, t]
                if v < best:
                    best, ba, bf = v, a, f
        k = free[bf]
        rt[ba, cnt[ba]] = k
        cnt[ba] += 1
        length[ba] += c[pos[ba], k]
        pos[ba] = k
        n_free -= 1
        for f in range(bf, n_free):
            free[f] = free[f + 1]
    for a in range(m):
        length[a] += c[pos[a], t]
