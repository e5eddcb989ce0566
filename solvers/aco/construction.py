"""Steps 1-2 of the colony (eqs. 10-13): one group's construction, and the fill that finishes a
construction no ant can extend within the flight-time limit, before its repair."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..costs.sipp import known_leg, leg_time
from .kernels import _power, _random, _weight

# numba caches each kernel here with the sipp kernels it calls, keyed on this file: change it with them


@njit(cache=True, inline="always")  # a call per group would cost more than its work
def _construct(c, tasks, s, t, m, ph, prm, rt, cnt, length, work, cand, rs, legs, scratch, v, beta):
    """One group's solution (Step 2, eqs. 10-13). Fills rt/cnt/length; False if the limit made it stuck.
    ph = (eta^beta, weights, tau1, tau2); prm = (q0, q1, alpha1, alpha2, p0, rho, tau0_1, tau0_2, limit);
    `work` holds scratch arrays (free task list, values, positions, able ants, arrivals, options, each
    task's place in the free list); rs the generator's state. cand[i]: the candidate list of node i, its
    nearest tasks (Dorigo & Gambardella's ACS): eq. 12 runs over the free ones among them, over every free
    task when none is left (or none fits the limit); with no columns, over every free task (kept in index
    order, first on ties). On a dynamic mission (`legs`, `scratch` of `leg_time`, not None): length is
    each ant's clock x speed v and eta of a link i -> k is 1 / (v (A_ik(t) - t)) at the ant's time t."""
    eta_b, w, tau1, tau2 = ph
    q0, q1, a1, a2, p0, rho, tau0_1, tau0_2, limit = prm
    if legs is not None:
        known = legs[0]  # once: `known_leg` answers most queries, `leg_time` the rest
    nt, lists = len(tasks), cand.shape[1] > 0
    free, values, pos, can, arr, near, where = work
    free[:nt] = tasks  # the unassigned tasks, in index order
    n_free = nt
    if lists:
        where[:] = -1
        where[tasks] = np.arange(nt)
    pos[:] = s
    length[:] = 0.0
    cnt[:] = 0
    can[:] = True
    for _ in range(nt):
        if limit < np.inf:  # which ants can still take some task and make it to the end depot
            for a in range(m):
                can[a] = False
                for f in range(n_free):
                    j = free[f]
                    if length[a] + c[pos[a], j] + c[j, t] <= limit:
                        can[a] = True
                        break
            if not can.any():  # stuck: keep the partial solution, finish it with a measured violation
                _finish(c, t, m, free, n_free, rt, cnt, length, pos)
                return False
        r = _random(rs)  # eq. 10
        if r < q0:  # the ant of least partial cost (eq. 11)
            a = -1
            for b in range(m):
                if can[b] and (a < 0 or length[b] < length[a]):
                    a = b
        elif r < q0 + q1:  # the ant of largest partial cost
            a = -1
            for b in range(m):
                if can[b] and (a < 0 or length[b] > length[a]):
                    a = b
        else:
            k = min(int(_random(rs) * can.sum()), can.sum() - 1)
            for a in range(m):
                if can[a]:
                    if k == 0:
                        break
                    k -= 1
        i = pos[a]
        arg = -1
        opts, n_opt, narrowed = free, n_free, False  # the tasks eq. 12 chooses from
        if lists:
            n_near = 0
            for j in range(cand.shape[1]):
                k = cand[i, j]
                if where[k] >= 0:
                    near[n_near] = k
                    n_near += 1
            if n_near:
                opts, n_opt, narrowed = near, n_near, True
        for _ in range(2):  # a second pass over every free task if no candidate fits the limit
            if legs is not None:  # the links' values at this ant's time: tau part of w times eta(t)^beta
                at = length[a] / v
                for f in range(n_opt):
                    k = opts[f]
                    arr[f] = known_leg(i, k, at, known)
                    if arr[f] < 0.0:
                        arr[f] = leg_time(i, k, at, legs, scratch)
                    dt = max((arr[f] - at) * v, 1e-9)
                    values[f] = w[i, k] / eta_b[i, k] * _power(1.0 / dt, beta) if arr[f] < np.inf else 0.0
            else:
                for f in range(n_opt):
                    values[f] = w[i, opts[f]]
            if _random(rs) < p0:  # eq. 12: the option of largest tau1^a1 tau2^a2 eta^beta (first on ties)
                vmax = -1.0
                for f in range(n_opt):
                    k = opts[f]
                    if (limit == np.inf or length[a] + c[i, k] + c[k, t] <= limit) and values[f] > vmax:
                        vmax, arg = values[f], f
            else:  # eq. 12: one drawn in proportion to that value
                total = 0.0
                for f in range(n_opt):
                    k = opts[f]
                    if not (limit == np.inf or length[a] + c[i, k] + c[k, t] <= limit):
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
            opts, n_opt, narrowed = free, n_free, False
        k = opts[arg]
        tau1[i, k] = (1 - rho) * tau1[i, k] + rho * tau0_1  # eq. 13
        tau2[i, k] = (1 - rho) * tau2[i, k] + rho * tau0_2
        w[i, k] = _weight(eta_b, tau1, tau2, i, k, a1, a2)
        rt[a, cnt[a]] = k
        cnt[a] += 1
        if legs is not None:
            length[a] = arr[arg] * v
        else:
            length[a] += c[i, k]
        pos[a] = k
        n_free -= 1
        if lists:  # the last free task takes k's place
            f = where[k]
            free[f], where[free[n_free]], where[k] = free[n_free], f, -1
        else:
            for f in range(arg, n_free):
                free[f] = free[f + 1]
    for a in range(m):
        i = pos[a]
        if legs is not None:
            arrival = known_leg(i, t, length[a] / v, known)
            length[a] = (arrival if arrival >= 0.0 else leg_time(i, t, length[a] / v, legs, scratch)) * v
        else:
            length[a] += c[i, t]
        tau1[i, t] = (1 - rho) * tau1[i, t] + rho * tau0_1
        tau2[i, t] = (1 - rho) * tau2[i, t] + rho * tau0_2
        w[i, t] = _weight(eta_b, tau1, tau2, i, t, a1, a2)
    return True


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
