"""The seed paper's multi-objective Ant Colony System (MOACS) on the A* cost matrix, compiled with numba.

Step 1. N_g ant groups; a group has one ant per UAV and builds one solution per iteration. Two pheromone
matrices tau1, tau2 (for f1 and f2), eta = 1 / c. P(0) is the greedy assignment (`solvers.greedy`);
tau0_1 = 1 / f1(P(0)), tau0_2 = 1 / (N_v f2(P(0))).
Step 2. Tasks are added one at a time. The ant to extend follows eq. 10 (eq. 11 is its partial cost):
with probability q0 the ant of least partial cost, with q1 the one of largest, otherwise a random ant.
Its next task follows eq. 12: with probability p0 the unassigned task maximising
tau1^alpha1 · tau2^alpha2 · eta^beta, otherwise one drawn in proportion to that value. Every ant ends at
the end depot. (A constant factor on a tau matrix cancels in eq. 12, so the scales of f1 and f2 do not
bias the choice.)
Step 3. Local update (eq. 13) tau_k <- (1 - rho) tau_k + rho tau0_k on each link as it is used; after all
groups, the global update (eqs. 14-15) tau_k <- (1 - rho) tau_k + rho / (n_k f_k(S)), n_1 = 1, n_2 = N_v,
on the links of the solutions S in the non-dominated set P.

Readings of what the paper leaves open (parameters where a reader may want the other one):
- alpha_k is one exponent per objective: `alpha1`, `alpha2` (both 1 in Table 3).
- P is an unbounded archive (capped at `archive_size`) merged after each iteration; a solution whose
  objective vector equals one already in P is a duplicate and rejected (as in Necula, Breaban and
  Raschip's bi-criteria mTSP ant systems). P starts with P(0).
- "se p < p0" in eq. 15 is read as "if the link belongs to a solution of P": `deposit_probability` = 1.
  Set it to p0 for the other reading (each link of P reinforced only with that probability).
- A link used by several solutions of P gets the largest of their deposits, once per iteration.
- Links out of the start depot and into the end depot are reinforced (`reinforce_depot_links`), as in
  Necula et al.; an idle UAV's start -> end link counts as one.
- Pheromone is directed (tau[j, k] for flying j -> k): routes run from start to end.
- The flight-time limit (which the paper does not have) is respected by construction where it can be: an
  ant may only take a task it can still fly to and return from to the end depot within the limit, and
  only such ants are chosen in eq. 10. When no ant can take any task, the construction is not thrown
  away: the remaining tasks go, nearest first, to the UAV whose route then ends shortest, and that
  solution is repaired by the min-max local search (relocate, swap and 2-opt moves that shorten the
  longest route, in `aco` too); it joins the archive only if the repair brings every route within the
  limit. Only feasible solutions enter the archive and deposit pheromone.

`aco-ls` is the same colony plus local search on each iteration's best constructed solution (on all 24
constructions, 1000 iterations at 200 waypoints took 84 s instead of 5.7 s): 2-opt inside routes and
relocate / swap between routes, first improvement, aimed at the active objective (f1 for `sum`; for
`max`, a move must lower the longer of the two routes it touches). It assumes a symmetric cost matrix
(all of uavbench's cost models are symmetric).

Dynamic missions (moving or blinking obstacles, `solvers.costs.sipp`): the ants construct in time. An
ant's partial cost (eq. 11) is its clock, and eta of a link i -> k in eq. 12 is 1 / (A_ik(t) - t) at the
ant's time t (the leg's flight time then, waiting included), from the compiled legs (`solvers.costs.sipp`
`known_leg`, else `leg_time`: the free path's tables, the mission's SIPP memo, SIPP); each UAV leaves
a waypoint on arrival. The archive and eqs. 14-15 use the flown f1 (sum of arrival times) and f2
(makespan); inside the colony times are kept x speed, one unit with its distances. The repair and the
descents of `aco-ls` (relocate, swap, 2-opt) work on the free-world lengths (the static obstacles only:
a lower bound of every leg's flight time x speed), and what they find is flown before it is offered to
the archive; a flown route that breaks a limit keeps its solution out (with a battery, its energy is
checked in Python, `scorer`, as it needs the distances flown). Each time the archive's best of
the active objective improves, `aco-ls` runs a descent in time (`solvers.timed_search`) from it, and it
ends with one from its best-f1 and best-f2 solutions.

The whole iteration loop runs in compiled code with its own xoshiro256+ generator, seeded from the run's
numpy Generator, so one seed gives the same archive bit for bit. The clock is read once per iteration
(through `numba.objmode`) for the wall-time budget.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit, objmode

from .costs.sipp import known_leg, leg_time
from .errors import InputError
from .greedy import greedy_routes
from .interface import Budget, Solver, SolveResult, check_param
from .problem import Problem
from .timed_search import descend

PAPER = dict(n_groups=24, q0=0.9, q1=0.05, alpha1=1.0, alpha2=1.0, beta=2.0, p0=0.9, rho=0.5)  # Table 3
PAPER_ITERATIONS = 1000
ARCHIVE_LS = 4  # aco-ls: archive members improved per iteration
CANDIDATES = 15  # candidate list length (Dorigo & Gambardella 1997 use 15)
CANDIDATES_FROM = 200  # tasks from which the lists are on by default (`make perf`'s candidate-list rows)
ARCHIVE_TOL = 1e-9  # relative: objective values this close are equal in the archive
PROGRESS_EVERY = 0.1  # seconds between progress reports, when someone listens (`progress`)
progress = None  # a callable(iterations, best f1, best f2) the colony calls while it runs (the planner's)


scorer = None  # dynamic missions with a battery: a callable(rt, cnt, length) that overwrites length
descender = None  # dynamic missions, aco-ls: a callable(rt, cnt, max_mode) improving the routes in time


def _flown(rt, cnt, length) -> None:
    scorer(rt, cnt, length)


def _descend_routes(rt, cnt, max_mode) -> None:
    descender(rt, cnt, max_mode)


@njit(cache=True)
def _descend(rt, cnt, max_mode):
    """`aco-ls` on a dynamic mission: the descent in time (`solvers.timed_search`) on rt, cnt in place."""
    with objmode():
        _descend_routes(rt, cnt, max_mode)


@njit(cache=True)
def _fly(s, e, rt, cnt, length, which, legs, scratch, t_cap, v, energy):
    """On a dynamic mission (`legs` not None), replace the free-world route lengths of the solutions g
    with which[g] (rt: solutions x UAVs x tasks; cnt, length: solutions x UAVs) by their routes flown in
    time from t = 0 (A_ij(t) by `known_leg` / `leg_time`, compiled), x speed; inf past the flight-time cap
    t_cap. One call for a whole iteration's groups. With a battery (`energy`), the flights' energy needs
    their distances: `scorer` flies them in Python."""
    if legs is None:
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


_progress_scale = 1.0  # reported f1, f2 per colony unit: 1 / speed on a dynamic mission (seconds)


def _emit(iterations, f1, f2) -> None:
    if progress is not None:
        progress(int(iterations), float(f1) * _progress_scale, float(f2) * _progress_scale)


@njit(cache=True)
def _clock():
    with objmode(t="float64"):
        t = time.perf_counter()
    return t


@njit(cache=True)
def _report(iterations, f1, f2):
    with objmode():
        _emit(iterations, f1, f2)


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
    if new_a > cap + 1e-9 or new_b > cap + 1e-9:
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
                if add < best and tmp_len[b] + add <= cap + 1e-9:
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


@njit(cache=True, inline="always")
def _archive_insert(f1, f2, rt, cnt, arch_f, arch_rt, arch_cnt, size):
    """Add (f1, f2) to the non-dominated archive, comparing within the relative ARCHIVE_TOL (two sums of
    the same legs in another order differ by ~1e-15: equal there); equal vectors are duplicates. Returns
    the new size."""
    g1, g2 = f1 * (1 + ARCHIVE_TOL), f2 * (1 + ARCHIVE_TOL)
    for k in range(size):
        if arch_f[k, 0] <= g1 and arch_f[k, 1] <= g2:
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


@njit(cache=True)
def _global_update(
    ph, a1, a2, d1, d2, s, t, m, rho, deposit_p, depot_links, arch_f, arch_rt, arch_cnt, size, rs
):
    """Eqs. 14-15 on the links of the archive's solutions (the largest deposit of a link, once)."""
    eta_b, w, tau1, tau2 = ph
    for phase in range(3):  # 0: collect deposits, 1: apply, 2: reset
        for k in range(size):
            g1, g2 = 1.0 / arch_f[k, 0], 1.0 / (m * arch_f[k, 1])
            for a in range(m):
                n = arch_cnt[k, a]
                for p in range(-1, n):
                    i, j = _node(arch_rt[k], a, n, p, s, t), _node(arch_rt[k], a, n, p + 1, s, t)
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
    timed = legs is not None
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
    ph = (eta_b, w, tau1, tau2)
    prm = (q0, q1, a1, a2, p0, rho, tau0_1, tau0_2, limit)
    work = (
        np.empty(max(nt, 1), dtype=np.int64),
        np.empty(max(nt, 1)),
        np.empty(m, dtype=np.int64),
        np.empty(m, dtype=np.bool_),
        np.empty(max(nt, 1)),
        np.empty(max(cand.shape[1], 1), dtype=np.int64),
        np.empty(n, dtype=np.int64),
    )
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
        for g in range(n_groups):
            ok[g] = _construct(
                c,
                tasks,
                s,
                t,
                m,
                ph,
                prm,
                g_rt[g],
                g_cnt[g],
                g_len[g],
                work,
                cand,
                rs,
                legs,
                scratch,
                speed,
                beta,
            )
            if not ok[g]:  # repair: min-max descent (moves out of the longest route) on the completed one
                if timed:  # the descent works on free-world lengths
                    for a in range(m):
                        g_len[g, a] = _route_len(c, s, t, g_rt[g], a, g_cnt[g, a])
                _local_search(c, s, t, m, g_rt[g], g_cnt[g], g_len[g], True, np.inf, np.inf, *tmp)
                ok[g] = g_len[g].max() <= limit + 1e-9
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
                size = _archive_insert(
                    g_len[g].sum(), g_len[g].max(), g_rt[g], g_cnt[g], arch_f, arch_rt, arch_cnt, size
                )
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
                fits = x_len.max() <= limit + 1e-9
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
            ph, a1, a2, d1, d2, s, t, m, rho, deposit_p, depot_links, arch_f, arch_rt, arch_cnt, size, rs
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


def candidate_lists(problem: Problem, length: int) -> np.ndarray:
    """(n, length) array: row i lists the `length` tasks nearest to node i (by the cost matrix, nearest
    first, ties by index), never i itself; (n, 0) for no lists."""
    tasks = np.asarray(problem.tasks, dtype=np.int64)
    length = min(length, len(tasks) - 1) if length > 0 else 0
    if length <= 0:
        return np.zeros((problem.n, 0), dtype=np.int64)
    d = np.asarray(problem.matrix, dtype=float)[:, tasks].copy()
    d[tasks, np.arange(len(tasks))] = np.inf  # a task is not its own candidate
    order = np.argsort(d, axis=1, kind="stable")[:, :length]
    return np.ascontiguousarray(tasks[order])


def _descend_in_time(problem: Problem, archive, deadline):
    """The archive plus the descents in time (both objectives) from its best-f1 and best-f2 members, with
    the dominated solutions dropped."""
    by_f = [problem.objectives(r) for r in archive]
    starts = {
        min(range(len(archive)), key=lambda k: by_f[k]),
        min(range(len(archive)), key=lambda k: by_f[k][::-1]),
    }
    found = [descend(problem, archive[k], obj, deadline) for k in sorted(starts) for obj in ("sum", "max")]
    pool = archive + found
    values = [problem.objectives(r) for r in pool]
    keep: list = []
    for k in np.lexsort(np.array(values).T[::-1]):  # by f1, then f2: each kept point dominates what follows
        f1, f2 = values[k]
        if not any(values[j][1] <= f2 * (1 + ARCHIVE_TOL) for j in keep):
            keep.append(k)
    return [pool[k] for k in keep]


def _descender(problem: Problem):
    """`descender` for a dynamic mission: `descend` on the routes held in (rt, cnt), written back."""
    s, e = problem.start, problem.end

    def improve(rt, cnt, max_mode):
        routes = [[s, *rt[a, : cnt[a]].tolist(), e] for a in range(len(cnt))]
        for a, r in enumerate(descend(problem, routes, "max" if max_mode else "sum")):
            cnt[a] = len(r) - 2
            rt[a, : cnt[a]] = r[1:-1]

    return improve


def _flown_scorer(problem: Problem):
    """`scorer` for a dynamic mission with a battery: each route's arrival time x speed, inf when it breaks
    a limit."""
    s, e, v = problem.start, problem.end, problem.speed

    def score(rt, cnt, length):
        for a in range(len(cnt)):
            route = [s, *rt[a, : cnt[a]].tolist(), e]
            flight = problem.fly(route)
            length[a] = np.inf if problem.violation(route, flight) else flight.arrival * v

    return score


class AcoSolver(Solver):
    """Registry names `aco` (the paper's algorithm) and `aco-ls` (with local search)."""

    name = "aco"
    time_dependent = True
    local_search = False

    def __init__(
        self,
        n_groups: int = PAPER["n_groups"],
        q0: float = PAPER["q0"],
        q1: float = PAPER["q1"],
        alpha1: float = PAPER["alpha1"],
        alpha2: float = PAPER["alpha2"],
        beta: float = PAPER["beta"],
        p0: float = PAPER["p0"],
        rho: float = PAPER["rho"],
        deposit_probability: float = 1.0,
        reinforce_depot_links: bool = True,
        archive_size: int = 1000,
        candidates: int | None = None,
    ):
        self.params = {k: v for k, v in locals().items() if k != "self"}  # the arguments, by name
        check_param(self.name, "n_groups", n_groups, 1, 10_000, integer=True)
        for field in ("q0", "q1", "p0", "rho", "deposit_probability"):
            check_param(self.name, field, self.params[field], 0.0, 1.0)
        if q0 + q1 > 1:
            raise InputError(self.name, "q0", f"q0 + q1 must not exceed 1 (got {q0 + q1:g})")
        for field in ("alpha1", "alpha2", "beta"):  # exponents of pheromone and heuristic
            check_param(self.name, field, self.params[field], 0.0, 100.0)
        check_param(self.name, "archive_size", archive_size, 1, 10**6, integer=True)
        if candidates is not None:
            check_param(self.name, "candidates", candidates, 0, 10**6, integer=True)

    def _list_length(self, n_tasks: int) -> int:
        """Candidate list length: the `candidates` parameter, else CANDIDATES past CANDIDATES_FROM tasks."""
        k = self.params["candidates"]
        return k if k is not None else (CANDIDATES if n_tasks >= CANDIDATES_FROM else 0)

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        p = self.params
        iterations = budget.iterations or (PAPER_ITERATIONS if budget.time_limit is None else 10**9)
        init = greedy_routes(problem, n_uavs, rng)  # P(0)
        global scorer, descender, _progress_scale
        fleet, dynamic = problem.instance.fleet, problem.dynamic
        _progress_scale = 1 / problem.speed if dynamic else 1.0
        energy = dynamic and fleet.battery is not None
        scorer = _flown_scorer(problem) if energy else None
        descender = _descender(problem) if dynamic else None
        legs = scratch = None
        if dynamic:
            legs, scratch = problem.timed.compiled
        tasks = np.asarray(problem.tasks, dtype=np.int64)
        init_rt = np.zeros((n_uavs, max(len(tasks), 1)), dtype=np.int64)
        init_cnt = np.array([len(r) - 2 for r in init], dtype=np.int64)
        for a, r in enumerate(init):
            init_rt[a, : len(r) - 2] = r[1:-1]
        limit = problem.max_route_length
        t_max = fleet.max_flight_time
        if dynamic:  # an ant's clock x speed bounds its flight time, not its energy (the scorer's)
            limit = None if t_max is None else t_max * problem.speed
        t_cap = np.inf if t_max is None else t_max * (1 + 1e-6)  # `Problem.violation`'s tolerance
        deadline = None
        time_limit = float(budget.time_limit or 0.0)
        if problem.dynamic and self.local_search and time_limit:  # a tenth for the descent in time
            deadline, time_limit = time.perf_counter() + time_limit, 0.9 * time_limit
        arch_f, arch_rt, arch_cnt, hist = _colony(
            np.ascontiguousarray(problem.matrix, dtype=np.float64),
            problem.start,
            problem.end,
            tasks,
            n_uavs,
            p["n_groups"],
            iterations,
            time_limit,
            p["q0"],
            p["q1"],
            p["alpha1"],
            p["alpha2"],
            p["beta"],
            p["p0"],
            p["rho"],
            p["deposit_probability"],
            p["reinforce_depot_links"],
            np.inf if limit is None else float(limit),
            0 if not self.local_search else (2 if objective == "max" else 1),
            int(rng.integers(2**31 - 1)),
            init_rt,
            init_cnt,
            p["archive_size"],
            candidate_lists(problem, self._list_length(len(tasks))),
            legs,
            scratch,
            problem.speed,
            t_cap,
            energy,
        )
        if problem.dynamic:  # the colony ran on flown times x speed (one unit with its distances)
            arch_f, hist = (
                arch_f / problem.speed,
                hist * np.array([1.0, 1 / problem.speed, 1 / problem.speed]),
            )
        history = [tuple(h) for h in hist.tolist()]
        if not len(arch_f):
            return SolveResult(
                [],
                "no_solution",
                history=history,
                info={"iterations": len(hist), "reason": "no ant found routes within max_flight_time"},
            )
        order = np.lexsort((arch_f[:, 0], arch_f[:, 1]))  # by f2, then f1: the best-f2 solution first
        archive = [self._routes(problem, arch_rt[k], arch_cnt[k]) for k in order]
        if problem.dynamic and self.local_search:
            archive = _descend_in_time(problem, archive, deadline)
            arch_f = np.array([problem.objectives(r) for r in archive])
            order = np.lexsort((arch_f[:, 0], arch_f[:, 1]))
            archive = [archive[k] for k in order]
            arch_f = arch_f[order]
            order = np.arange(len(archive))
        best_f1 = archive[int(np.lexsort((arch_f[order, 1], arch_f[order, 0]))[0])]
        best = best_f1 if objective == "sum" else archive[0]
        f1, f2 = problem.objectives(best)
        return SolveResult(
            best,
            "feasible",
            f1=f1,
            f2=f2,
            archive=archive,
            history=history,
            info={"iterations": len(hist), "best_f1_routes": best_f1, "best_f2_routes": archive[0]},
        )

    @staticmethod
    def _routes(problem: Problem, rt: np.ndarray, cnt: np.ndarray) -> list[list[int]]:
        return [[problem.start, *map(int, rt[a, : cnt[a]]), problem.end] for a in range(len(cnt))]


class AcoLsSolver(AcoSolver):
    name = "aco-ls"
    local_search = True
