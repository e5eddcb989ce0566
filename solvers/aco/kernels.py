"""The colony's small compiled kernels: its xoshiro256+ generator, the eq. 12 weights, and the flights in
time of constructed routes on a dynamic mission."""

from __future__ import annotations

import numpy as np
from numba import njit, objmode

from ..costs.sipp import has_legs, known_leg, leg_time
from .hooks import _flown

# numba caches each kernel here with the sipp kernels it calls, keyed on this file: change it with them

# xoshiro256+ (Blackman and Vigna): four uint64 words of state, a double in [0, 1) per call; cheaper than
# numba's np.random in the construction loop, where two draws a step are a large part of the work.
_U = np.uint64


@njit(cache=True)
def _seed_state(seed):
    """splitmix64 expands one seed into the generator's four words."""
    state = np.empty(4, dtype=np.uint64)
    x = _U(seed)
    for k in range(4):
        x += _U(0x9E3779B97F4A7C15)
        z = x
        z = (z ^ (z >> _U(30))) * _U(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> _U(27))) * _U(0x94D049BB133111EB)
        state[k] = z ^ (z >> _U(31))
    return state


@njit(cache=True, inline="always")
def _random(s):
    result = s[0] + s[3]
    t = s[1] << _U(17)
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = (s[3] << _U(45)) | (s[3] >> _U(19))
    return (result >> _U(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _weight(eta_b, tau1, tau2, i, k, a1, a2):
    """tau1^alpha1 · tau2^alpha2 · eta^beta of link i -> k (eq. 12), kept in a table and refreshed
    whenever a pheromone on the link changes (eqs. 13-15)."""
    return max(
        eta_b[i, k]
        * (tau1[i, k] if a1 == 1.0 else tau1[i, k] ** a1)
        * (tau2[i, k] if a2 == 1.0 else tau2[i, k] ** a2),
        1e-300,
    )


@njit(cache=True, inline="always")
def _power(x, beta):
    """x^beta, by one product for the paper's beta = 2 (the same double as pow, a fifth of its time)."""
    return x * x if beta == 2.0 else x**beta


@njit(cache=True)
def _fly(s, e, rt, cnt, length, which, legs, scratch, t_cap, v, energy):
    """On a dynamic mission (`has_legs(legs)`), replace the free-world route lengths of the solutions g
    with which[g] (rt: solutions x UAVs x tasks; cnt, length: solutions x UAVs) by their routes flown in
    time from t = 0 (A_ij(t) by `known_leg` / `leg_time`, compiled), x speed; inf past the flight-time cap
    t_cap. One call for a whole iteration's groups. With a battery (`energy`), the flights' energy needs
    their distances: `scorer` flies them in Python."""
    if not has_legs(legs):
        return
    known = legs[0]
    for g in range(len(which)):
        if not which[g]:
            continue
        if energy:
            with objmode():
                _flown(rt[g], cnt[g], length[g])
            continue
        for a in range(cnt.shape[1]):
            at, i = 0.0, s
            for q in range(cnt[g, a] + 1):
                j = rt[g, a, q] if q < cnt[g, a] else e
                arrival = known_leg(i, j, at, known)
                at = arrival if arrival >= 0.0 else leg_time(i, j, at, legs, scratch)
                i = j
            length[g, a] = at * v if at <= t_cap else np.inf


@njit(cache=True)
def _fly_one(s, e, rt, cnt, length, legs, scratch, t_cap, v, energy):
    """`_fly` for one solution (rt: UAVs x tasks)."""
    m, width = rt.shape
    one = np.ones(1, dtype=np.bool_)
    _fly(s, e, rt.reshape((1, m, width)), cnt.reshape((1, m)), length.reshape((1, m)), one, legs, scratch,
         t_cap, v, energy)  # fmt: skip
