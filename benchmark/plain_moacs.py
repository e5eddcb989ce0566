"""A plain MOACS kernel, the yardstick of `make perf`'s colony ratio: the seed paper's Steps 1-3
(eqs. 10-15) written as a reader of the paper would write them in numba, without anything `aco` adds
(flight limits, candidate lists, dynamic legs, the weight table, the clock, progress). It runs the same
parameters on the same matrix from the same P(0), so `aco`'s time over this kernel's is the price of
`aco`'s machinery. Its results are not `aco`'s (its own generator); a test checks they are valid routes."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _pow(x, a):
    return x if a == 1.0 else x**a


@njit(cache=True)
def plain_moacs(c, s, t, tasks, m, n_groups, iterations, q0, q1, a1, a2, beta, p0, rho, f1_0, f2_0, seed):
    """The archive (f1, f2 per solution) and its routes (solutions x UAVs x tasks, -1 padded) after
    `iterations` iterations; f1_0, f2_0: P(0)'s objectives (tau0, Step 1)."""
    np.random.seed(seed)
    n, nt = c.shape[0], len(tasks)
    eta_b = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if c[i, j] > 0:
                eta_b[i, j] = (1.0 / c[i, j]) ** beta
    tau0_1, tau0_2 = 1.0 / f1_0, 1.0 / (m * f2_0)
    tau1, tau2 = np.full((n, n), tau0_1), np.full((n, n), tau0_2)
    cap = 1000
    arch_f = np.empty((cap, 2))
    arch_rt = np.full((cap, m, nt), -1)
    size = 0
    rt = np.full((m, nt), -1)
    cnt, pos, length = np.zeros(m, np.int64), np.zeros(m, np.int64), np.zeros(m)
    free, value = np.zeros(n, np.bool_), np.zeros(n)
    for _ in range(iterations):
        for _ in range(n_groups):
            rt[:], cnt[:], pos[:], length[:], free[:] = -1, 0, s, 0.0, False
            for j in tasks:
                free[j] = True
            for _ in range(nt):
                r = np.random.random()  # eq. 10 (eq. 11: the ant's partial cost)
                if r < q0 + q1:  # the ant of least (q0) or of largest (q1) partial cost
                    a = 0
                    for b in range(1, m):
                        if (length[b] < length[a]) if r < q0 else (length[b] > length[a]):
                            a = b
                else:
                    a = np.random.randint(m)
                i = pos[a]
                total, best, arg = 0.0, -1.0, -1
                for k in range(n):  # eq. 12
                    value[k] = _pow(tau1[i, k], a1) * _pow(tau2[i, k], a2) * eta_b[i, k] if free[k] else 0.0
                    total += value[k]
                    if free[k] and value[k] > best:
                        best, arg = value[k], k
                if np.random.random() >= p0:
                    x = np.random.random() * total
                    for k in range(n):
                        if free[k]:
                            arg = k
                            x -= value[k]
                            if x <= 0.0:
                                break
                tau1[i, arg] = (1 - rho) * tau1[i, arg] + rho * tau0_1  # eq. 13
                tau2[i, arg] = (1 - rho) * tau2[i, arg] + rho * tau0_2
                rt[a, cnt[a]] = arg
                cnt[a] += 1
                length[a] += c[i, arg]
                pos[a] = arg
                free[arg] = False
            for a in range(m):
                length[a] += c[pos[a], t]
                tau1[pos[a], t] = (1 - rho) * tau1[pos[a], t] + rho * tau0_1
                tau2[pos[a], t] = (1 - rho) * tau2[pos[a], t] + rho * tau0_2
            f1, f2 = 0.0, 0.0
            for a in range(m):
                f1, f2 = f1 + length[a], max(f2, length[a])
            dominated = False  # the non-dominated archive P, one solution per objective vector
            for q in range(size):
                if arch_f[q, 0] <= f1 and arch_f[q, 1] <= f2:
                    dominated = True
                    break
            if not dominated:
                kept = 0
                for q in range(size):
                    if not (f1 <= arch_f[q, 0] and f2 <= arch_f[q, 1]):
                        arch_f[kept], arch_rt[kept] = arch_f[q], arch_rt[q]
                        kept += 1
                size = kept
                if size < cap:
                    arch_f[size, 0], arch_f[size, 1] = f1, f2
                    arch_rt[size] = rt
                    size += 1
        for q in range(size):  # eqs. 14-15 on the links of P, depot links included
            g1, g2 = 1.0 / arch_f[q, 0], 1.0 / (m * arch_f[q, 1])
            for a in range(m):
                i = s
                for p in range(nt + 1):
                    j = arch_rt[q, a, p] if p < nt and arch_rt[q, a, p] >= 0 else t
                    tau1[i, j] = (1 - rho) * tau1[i, j] + rho * g1
                    tau2[i, j] = (1 - rho) * tau2[i, j] + rho * g2
                    if j == t:
                        break
                    i = j
    return arch_f[:size].copy(), arch_rt[:size].copy()
