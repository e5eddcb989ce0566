"""Subset-row cuts on triples with limited memory, for the bound's master (Jepsen, Petersen, Spoorendonk &
Pisinger 2008; Pecin, Pessoa, Poggi & Uchoa 2017).

A cut on three tasks C with memory M (holding C) reads sum_r alpha_r lambda_r <= 1, alpha_r counting the
visits of C along route r in pairs, a pair broken by a visit outside M (`solvers.bounds.checker` says why
it holds for every solution). Separation enumerates every triple on the restricted master's solution with
full memory (alpha = floor(visits / 2)) and keeps the most violated; each cut's memory is then the tasks
that the solution's routes visit between their visits of C, so the solution violates it just as much.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MIN_VIOLATION = 1e-3


def flat(routes) -> tuple[np.ndarray, np.ndarray]:
    """The routes' tasks end to end, and where each route starts (len(routes) + 1 offsets)."""
    sizes = np.fromiter(map(len, routes), np.int64, len(routes))
    tasks = np.fromiter((t for r in routes for t in r), np.int64, int(sizes.sum()))
    return tasks, np.r_[0, np.cumsum(sizes)]


def masks(cuts, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(in_cut, in_memory): (cuts, m) membership tables of the cuts' tasks and memories."""
    in_cut, in_memory = np.zeros((len(cuts), m), dtype=np.bool_), np.zeros((len(cuts), m), dtype=np.bool_)
    for c, (tasks, memory) in enumerate(cuts):
        in_cut[c, list(tasks)], in_memory[c, list(memory)] = True, True
    return in_cut, in_memory


@njit(cache=True)
def coefficients(tasks, starts, in_cut, in_memory):
    """alpha (routes, cuts) of each cut (`masks`) on each route (`flat`)."""
    out = np.zeros((len(starts) - 1, in_cut.shape[0]), dtype=np.int64)
    for r in range(len(starts) - 1):
        for c in range(in_cut.shape[0]):
            count = 0
            for q in range(starts[r], starts[r + 1]):
                k = tasks[q]
                if not in_memory[c, k]:
                    count = 0
                elif in_cut[c, k]:
                    count += 1
                    if count == 2:
                        out[r, c] += 1
                        count = 0
    return out


@njit(cache=True)
def _violations(visits, values, most):
    """The `most` triples i < j < k with the largest sum_r floor((v_ri + v_rj + v_rk) / 2) x_r - 1 > 0."""
    n, m = visits.shape
    found = np.zeros((most, 3), dtype=np.int64)
    score = np.full(most, -1.0)
    for i in range(m):
        for j in range(i + 1, m):
            pair = visits[:, i] + visits[:, j]
            for k in range(j + 1, m):
                total = 0.0
                for r in range(n):
                    total += ((pair[r] + visits[r, k]) // 2) * values[r]
                excess = total - 1.0
                if excess > MIN_VIOLATION and excess > score[most - 1]:
                    t = most - 1
                    while t > 0 and score[t - 1] < excess:
                        score[t], found[t] = score[t - 1], found[t - 1]
                        t -= 1
                    score[t] = excess
                    found[t, 0], found[t, 1], found[t, 2] = i, j, k
    return found[score > 0]


def separate(routes, values, m: int, most: int) -> list[tuple[tuple[int, ...], tuple[int, ...]]]:
    """The most violated triples of the solution (`routes` with `values`), up to `most`, each with its
    memory: (tasks, memory) as sorted task tuples."""
    support = [(r, v) for r, v in zip(routes, values) if v > 1e-9 and len(r) > 1]
    if not support or m < 3:
        return []
    visits = np.zeros((len(support), m), dtype=np.int64)
    for row, (r, _) in enumerate(support):
        np.add.at(visits[row], np.asarray(r), 1)
    out = []
    for triple in _violations(visits, np.array([v for _, v in support]), most):
        tasks = tuple(int(t) for t in triple)
        memory = set(tasks)
        for r, _ in support:
            at = [q for q, t in enumerate(r) if t in tasks]
            if len(at) >= 2:
                memory.update(r[at[0] : at[-1] + 1])
        out.append((tasks, tuple(sorted(memory))))
    return out
