"""Exact pricing over relaxed routes: the least reduced cost c_r - sum_i pi_i a_ir over q-routes with
2-cycle elimination (Christofides, Mingozzi & Toth 1981) whose discretised length is at most L, and over
ng-routes whose floored length is at most T' (`ng_label`, below; by default from both ends, joined in the
middle: `ng_join`).

A q-route runs start -> tasks -> end and may visit a task more than once (a_ir counts the visits), but never
i -> j -> i. Every elementary route is a q-route, so the minimum here is at most the minimum over true
routes: the relaxation keeps the bound valid. Everything is integer (costs and duals in the same integer
unit, lengths in resource units), so the minimum is exact: no float rounding can certify a wrong bound.

Labels: for each resource value u and last task j, the two cheapest partial routes whose predecessors
differ (the second is needed when the best one's predecessor is the task to extend to). Every edge uses at
least one resource unit, so the layers u = 0, 1, ... are final when they are extended. A label is dropped
when labels at j with less resource already cover every extension it has at no greater value (one with the
same predecessor, or the two best, whose predecessors differ): dropping it changes no minimum.
"""

from __future__ import annotations

import numpy as np
from numba import njit

INF = np.iinfo(np.int64).max // 4
TO_END = -3  # a completion's first step when it goes straight to the end (a label's start is -1)
FREE = -1  # the dominance code of a label whose predecessor it remembers anyway (or the start)
CAPACITY = 8_000_000  # ng labels a pricing may store (24 bytes each); a fixed number, so a check is
# reproducible on any machine


@njit(cache=True)
def _insert(val, pred, rank, u, j, v, p, k):
    if v < val[u, j, 0]:
        if p != pred[u, j, 0]:  # the old best becomes the second (distinct predecessors)
            val[u, j, 1], pred[u, j, 1], rank[u, j, 1] = val[u, j, 0], pred[u, j, 0], rank[u, j, 0]
        val[u, j, 0], pred[u, j, 0], rank[u, j, 0] = v, p, k
    elif p != pred[u, j, 0] and v < val[u, j, 1]:
        val[u, j, 1], pred[u, j, 1], rank[u, j, 1] = v, p, k


@njit(cache=True)
def label(cost, res, cs, rs, ce, re, pi, limit):
    """cost/res (m, m): task-to-task cost and resource; cs/rs, ce/re (m): start -> task, task -> end;
    pi (m): duals in cost units. Returns the labels (value, predecessor task or -1 for the start, the
    predecessor's label rank) over (u, j, rank), and the closed value of each label (INF if it cannot
    reach the end within `limit`)."""
    m = len(pi)
    val = np.full((limit + 1, m, 2), INF, dtype=np.int64)
    pred = np.full((limit + 1, m, 2), -2, dtype=np.int64)
    rank = np.zeros((limit + 1, m, 2), dtype=np.int64)
    for j in range(m):
        if rs[j] <= limit:
            _insert(val, pred, rank, rs[j], j, cs[j] - pi[j], -1, 0)
    closed = np.full((limit + 1, m, 2), INF, dtype=np.int64)
    best = np.full((1, m, 2), INF, dtype=np.int64)  # the two best labels at each task over lower layers
    best_pred = np.full((1, m, 2), -2, dtype=np.int64)
    best_rank = np.zeros((1, m, 2), dtype=np.int64)
    for u in range(limit + 1):
        for i in range(m):
            for k in range(2):
                v = val[u, i, k]
                if v >= INF:
                    continue
                p = pred[u, i, k]
                if best[0, i, 0] <= v and (best_pred[0, i, 0] == p or best[0, i, 1] <= v):
                    val[u, i, k] = INF  # dominated
                    continue
                if u + re[i] <= limit:
                    closed[u, i, k] = v + ce[i]
                for j in range(m):
                    if j == i or j == p:  # 2-cycle elimination
                        continue
                    u2 = u + res[i, j]
                    if u2 <= limit:
                        _insert(val, pred, rank, u2, j, v + cost[i, j] - pi[j], i, k)
            for k in range(2):  # this layer's survivors join the best over lower layers
                if val[u, i, k] < INF:
                    _insert(best, best_pred, best_rank, 0, i, val[u, i, k], pred[u, i, k], 0)
    return val, pred, rank, closed


@njit(cache=True)
def route_of(pred, rank, res, u, j, k):
    """The tasks of label (u, j, k), in order from the start."""
    out = []
    while True:
        out.append(j)
        p, r = pred[u, j, k], rank[u, j, k]
        if p < 0:
            break
        u, j, k = u - res[p, j], p, r
    return out[::-1]


def min_reduced_cost(cost, res, cs, rs, ce, re, pi, limit, idle_cost, n_routes: int = 0):
    """(least reduced cost over the relaxed routes and the idle route, the `n_routes` cheapest routes as
    task lists with their reduced costs)."""
    _, pred, rank, closed = label(cost, res, cs, rs, ce, re, pi, limit)
    best = min(int(closed.min()), int(idle_cost))
    routes = []
    if n_routes:
        flat = np.argsort(closed, axis=None)[: 4 * n_routes]
        seen = set()
        for f in flat:
            u, j, k = np.unravel_index(f, closed.shape)
            if closed[u, j, k] >= INF:
                break
            r = tuple(route_of(pred, rank, res, u, j, k))
            if r not in seen:
                seen.add(r)
                routes.append((r, int(closed[u, j, k])))
            if len(routes) == n_routes:
                break
    return best, routes


# ---------------------------------------------------------------- ng-routes


def ng_neighbourhoods(cost: np.ndarray, size: int) -> np.ndarray:
    """N_j: task j and its `size` - 1 nearest tasks (by cost), as an (m, size) array, j first."""
    m = len(cost)
    size = min(size, m)
    order = np.argsort(cost + np.diag(np.full(m, -1)), axis=1, kind="stable")  # j itself first
    return np.ascontiguousarray(order[:, :size]).astype(np.int64)


def hood_array(hoods) -> np.ndarray:
    """Neighbourhoods of any sizes (rows of tasks, j first) as the (m, largest) array the labelling reads,
    short rows padded with -1."""
    out = np.full((len(hoods), max(map(len, hoods))), -1, dtype=np.int64)
    for j, row in enumerate(hoods):
        out[j, : len(row)] = row
    return out


def grow(hoods: list[list[int]], routes, largest: int) -> bool:
    """Dynamic ng neighbourhoods (Roberti & Mingozzi 2014): for every cycle k -> j_1 .. j_q -> k of the
    `routes`, k joins N_{j_1}, ..., N_{j_q} (those not yet of `largest` tasks), so that no ng-route makes
    that cycle again. True if any neighbourhood grew."""
    grown = False
    for route in routes:
        last = {}
        for q, k in enumerate(route):
            if k in last:
                for j in route[last[k] + 1 : q]:
                    if k not in hoods[j] and len(hoods[j]) < largest:
                        hoods[j].append(k)
                        grown = True
            last[k] = q
    return grown


@njit(cache=True)
def _positions(ng):
    """pos[j, k]: k's place in N_j, or -1 (rows of `ng` padded with -1)."""
    m, size = ng.shape
    pos = np.full((m, m), -1, dtype=np.int64)
    for j in range(m):
        for b in range(size):
            if ng[j, b] >= 0:
                pos[j, ng[j, b]] = b
    return pos


@njit(cache=True)
def _memory(pos, ng, j, mk, k):
    """The memory at k after j (memory `mk` over N_j's places): (memory & N_k) | {k}."""
    new = 1
    for b in range(ng.shape[1]):
        if (mk >> b) & 1:
            t = pos[k, ng[j, b]]
            if t >= 0:
                new |= 1 << t
    return new


@njit(cache=True)
def ng_routes(tasks, starts, ng):
    """Which routes (`cuts.flat`) are ng-routes without 2-cycles for the neighbourhoods `ng`."""
    pos = _positions(ng)
    out = np.ones(len(starts) - 1, dtype=np.bool_)
    for r in range(len(starts) - 1):
        mk = 1
        for q in range(starts[r] + 1, starts[r + 1]):
            j, k = tasks[q - 1], tasks[q]
            back = q >= starts[r] + 2 and tasks[q - 2] == k
            if back or k == j or (pos[j, k] >= 0 and (mk >> pos[j, k]) & 1):
                out[r] = False
                break
            mk = _memory(pos, ng, j, mk, k)
    return out


@njit(cache=True)
def completion_bounds(cost, res, cs, rs, ce, re, pi, limit):
    """For each remaining resource r and task j: the two least reduced costs of q-route completions
    j -> ... -> end within r (pi_j included) whose first steps differ, with those first steps (TO_END: the
    end; the reversed labelling calls it -1, the start's code, which a label from the start must not
    match). Computed by the labelling itself on the reversed graph, then as minima over r' <= r."""
    val, pred, _, _ = label(cost.T.copy(), res.T.copy(), ce, re, cs, rs, pi, limit)
    m = len(pi)
    out = np.full((limit + 1, m, 2), INF, dtype=np.int64)
    nxt = np.full((limit + 1, m, 2), -2, dtype=np.int64)
    rank = np.zeros((limit + 1, m, 2), dtype=np.int64)
    for r in range(limit + 1):
        for j in range(m):
            if r > 0:
                out[r, j], nxt[r, j] = out[r - 1, j], nxt[r - 1, j]
            for k in range(2):
                if val[r, j, k] < INF:
                    first = pred[r, j, k] if pred[r, j, k] >= 0 else TO_END
                    _insert(out, nxt, rank, r, j, val[r, j, k], first, 0)
    return out, nxt


@njit(cache=True)
def _completion(comp, comp_next, r, j, p):
    """The least completion from j within r whose first step is not back to p."""
    if comp_next[r, j, 0] != p:
        return comp[r, j, 0]
    return comp[r, j, 1]


@njit(cache=True)
def _dominated(best, code, j, mask, v, cd):
    """Is a label at j (memory `mask`, value v, code `cd`) dominated by labels taken before it? A label's
    code is FREE when its predecessor is the start or in N_j (then it is in the memory), else the
    predecessor, the one task it may not step to beyond its memory. One label of no greater value whose
    memory is a subset dominates when its code is FREE or the same; two of distinct codes always do (each
    step one of them cannot take, the other can). `best`/`code` (m, 2^size, 2): per task and memory, the
    two least values of distinct codes (`_insert`; with cuts, each value with all its counters' charge),
    looked over for every submask of `mask` that holds j (bit 0). Entering each label at every superset
    of its memory instead, for one look, cost more: 8e7 entries against 6e6 looks on a proof root with
    neighbourhoods grown to 12, 4.5 times the time."""
    rest = mask ^ 1
    sub, seen = rest, -3  # seen: the one code among labels of value <= v so far (-3: none yet)
    while True:
        s = sub | 1
        if best[j, s, 0] <= v:
            c0 = code[j, s, 0]
            if best[j, s, 1] <= v or c0 == FREE or c0 == cd or (seen != -3 and seen != c0):
                return True
            seen = c0
        if sub == 0:
            return False
        sub = (sub - 1) & rest


@njit(cache=True)
def _dominated_by_cuts(best, code, who, value, counters, pay, j, mask, v, cd, mine):
    """`_dominated` once more, for a label with cut counters `mine`, each entry's value counting only what
    the cuts at 1 in its label (`who`) and at 0 in `mine` may still charge (Jepsen et al. 2008; a cut at 1
    in both charges both alike). Called only when `_dominated` says no: a second function keeps those
    arrays out of the calls without cuts (passing them cost 70 % more time on eil76 m = 2's pricings)."""
    rest = mask ^ 1
    sub, seen = rest, -3
    while True:
        s = sub | 1
        for q in range(2):
            a = who[j, s, q]
            if a >= 0 and value[a] <= v and value[a] + _owed_beyond(counters[a], mine, pay) <= v:
                c = code[j, s, q]
                if c == FREE or c == cd or (seen != -3 and seen != c):
                    return True
                seen = c
        if sub == 0:
            return False
        sub = (sub - 1) & rest


@njit(cache=True)
def _units(length, width, per_unit):
    """Resource units that every path whose key is <= `length` fits in. Keys in resource units
    (`per_unit` = 0): `length` itself. Keys in floored costs: an edge of floored cost c takes at most
    (c + 1) `per_unit` units (`per_unit` >= 1 / (unit delta)), and the path has at most length // width + 1
    edges (every task-to-task edge is at least `width` long, the last may not be)."""
    if per_unit == 0:
        return length
    return int((length + length // width + 2) * per_unit) + 1


class CutTables:
    """Limited-memory subset-row cuts (Jepsen et al. 2008; Pecin et al. 2017) as the labelling reads
    them: `remember` (m, words) bit masks of the cuts whose memory holds each task, the cuts whose tasks
    hold each task (`start`/`index`, by task), and `pay` = -sigma >= 0 per cut (cost integers). A label's
    counters are one bit per cut: it drops to 0 outside the cut's memory, flips at the cut's tasks, and
    pays on flipping from 1 (the second visit). See `solvers.bounds.checker` for why the cuts are valid."""

    def __init__(self, m: int, cuts=(), pay=()):
        words = (len(cuts) + 63) // 64
        self.remember = np.zeros((m, words), dtype=np.uint64)
        members = [[] for _ in range(m)]
        for c, (tasks, memory) in enumerate(cuts):
            for t in memory:
                self.remember[t, c // 64] |= np.uint64(1) << np.uint64(c % 64)
            for t in tasks:
                members[t].append(c)
        self.start = np.cumsum([0] + [len(x) for x in members]).astype(np.int64)
        self.index = np.asarray([c for x in members for c in x], dtype=np.int64)
        self.pay = np.asarray(pay, dtype=np.int64).reshape(len(cuts))

    def args(self):
        return self.remember, self.start, self.index, self.pay


@njit(cache=True)
def _visit(counters, out, remember, start, index, pay, k):
    """The counters after visiting task k (into `out`) and the penalty paid on the way."""
    for w in range(len(out)):
        out[w] = counters[w] & remember[k, w]
    paid = 0
    for q in range(start[k], start[k + 1]):
        c = index[q]
        bit = np.uint64(1) << np.uint64(c % 64)
        if out[c // 64] & bit:
            paid += pay[c]
        out[c // 64] ^= bit
    return paid


@njit(cache=True)
def _owed(counters, pay):
    """What the cuts whose counter is 1 may still charge: a label's handicap as a dominator."""
    total = 0
    for w in range(len(counters)):
        total += _charge(counters[w], w, pay)
    return total


@njit(cache=True)
def _owed_beyond(counters, other, pay):
    """What the cuts whose counter is 1 in `counters` and 0 in `other` may still charge: a label's
    handicap as a dominator of a label with counters `other`."""
    total = 0
    for w in range(len(counters)):
        total += _charge(counters[w] & ~other[w], w, pay)
    return total


@njit(cache=True)
def _charge(x, w, pay):
    """The pay of the cuts whose bits are set in x, the counters' word w."""
    total, b = 0, 0
    while x:
        if x & np.uint64(1):
            total += pay[w * 64 + b]
        x >>= np.uint64(1)
        b += 1
    return total


@njit(cache=True)
def ng_label(
    cost,
    res,
    cs,
    rs,
    ce,
    re,
    pi,
    limit,
    ng,
    n_routes,
    capacity,
    idle,
    key,
    kcs,
    kce,
    length_limit,
    width,
    per_unit,
    remember,
    cut_start,
    cut_index,
    pay,
    extend,
):
    """The least reduced cost over ng-routes (Baldacci, Mingozzi & Roberti 2011) without 2-cycles whose
    length, measured by the edge keys `key` (task to task), `kcs` (from the start), `kce` (to the end), is
    at most `length_limit`, or `idle` if nothing is cheaper. The keys are either the discretised resource
    (`res`, `rs`, `re`; `width` 1, `per_unit` 0) or the floored costs themselves (exact lengths: no route
    longer than T' gets in; `per_unit` > 0). A route is an ng-route when it revisits task k only after k
    has left its memory (the memory of a label at j: the tasks of N_j it remembers, (memory at i) & N_j,
    plus j), and never right after leaving it. Labels are kept sparse in buckets of `width` key units
    (every edge is at least that long, so a bucket is complete when it is reached), sorted inside, and
    popped in order of length. A label is dropped when labels at the same task with no
    more length, no greater value and a memory that is a subset of its own dominate it, its predecessor
    counted (`_dominated`: 2-cycles are forbidden, so a label that may not step back to its predecessor
    cannot stand for one that may; a dominator's value counts what the cuts at 1 in it and at 0 in the
    other may still charge, `_owed_beyond`), or when even its cheapest q-route completion
    (`completion_bounds` on the discretised resource, `_units`) cannot beat the least closed value so
    far. Labels longer than `extend` are not made (`extend` = `length_limit`: every route is found here;
    less: the labels are one half for `ng_join`). Returns (minimum, status: -1 if `capacity` labels did not
    suffice, the best routes' label indices and values, and the labels: node, parent, value, length,
    memory, cut counters, alive (taken and kept), count)."""
    m, size = ng.shape
    full = 1 << size
    room = _units(length_limit, width, per_unit)  # completion layers: every completion within the limit
    comp, comp_next = completion_bounds(cost, res, cs, rs, ce, re, pi, room)
    pos = _positions(ng)
    node = np.empty(capacity, dtype=np.int32)
    value = np.empty(capacity, dtype=np.int64)
    length = np.empty(capacity, dtype=np.int64)
    mask = np.empty(capacity, dtype=np.int32)
    parent = np.empty(capacity, dtype=np.int32)
    nxt = np.empty(capacity, dtype=np.int32)
    words = remember.shape[1]
    counters = np.zeros((capacity if words else 1, words), dtype=np.uint64)  # subset-row cut counters
    fresh = np.zeros(words, dtype=np.uint64)  # a new label's counters, before it is stored
    n_buckets = extend // width + 1
    alive = np.zeros(capacity, dtype=np.bool_)
    head = np.full(n_buckets, -1, dtype=np.int64)
    best = np.full((m, full, 2), INF, dtype=np.int64)  # the two least values with distinct codes
    code = np.full((m, full, 2), -2, dtype=np.int32)
    who = np.full((m, full, 2), -1, dtype=np.int64)  # the label of each of `best`'s entries
    top_val = np.full(n_routes, INF, dtype=np.int64)
    top_idx = np.full(n_routes, -1, dtype=np.int64)
    incumbent = idle
    count = 0
    for j in range(m):
        r = _units(length_limit - kcs[j], width, per_unit)
        if kcs[j] <= extend and cs[j] + _completion(comp, comp_next, r, j, -1) < incumbent:
            if words:  # a first visit pays nothing
                _visit(
                    np.zeros(words, dtype=np.uint64), counters[count], remember, cut_start, cut_index, pay, j
                )
            node[count], value[count], length[count], mask[count], parent[count] = (
                j,
                cs[j] - pi[j],
                kcs[j],
                1,
                -1,
            )
            nxt[count] = head[kcs[j] // width]
            head[kcs[j] // width] = count
            count += 1
    for bucket in range(n_buckets):
        n_in = 0
        a = head[bucket]
        while a >= 0:
            n_in += 1
            a = nxt[a]
        members = np.empty(n_in, dtype=np.int64)
        a, q = head[bucket], 0
        while a >= 0:
            members[q] = a
            q += 1
            a = nxt[a]
        order = np.argsort(length[members], kind="mergesort")
        for q in range(n_in):
            a = members[order[q]]
            j, v, mk, ln = node[a], value[a], mask[a], length[a]
            p = node[parent[a]] if parent[a] >= 0 else -1
            cd = FREE if p < 0 or pos[j, p] >= 0 else p
            r = _units(length_limit - ln, width, per_unit)
            if _dominated(best, code, j, mk, v, cd) or (
                words and _dominated_by_cuts(best, code, who, value, counters, pay, j, mk, v, cd, counters[a])
            ):
                continue
            if v + _completion(comp, comp_next, r, j, p) + pi[j] >= incumbent:
                continue
            alive[a] = True
            _insert(best, code, who, j, mk, v + _owed(counters[a], pay) if words else v, cd, a)
            if ln + kce[j] <= length_limit:
                c = v + ce[j]
                incumbent = min(incumbent, c)
                if c < top_val[n_routes - 1]:  # keep the n_routes best closed labels, sorted
                    t = n_routes - 1
                    while t > 0 and top_val[t - 1] > c:
                        top_val[t], top_idx[t] = top_val[t - 1], top_idx[t - 1]
                        t -= 1
                    top_val[t], top_idx[t] = c, a
            for k in range(m):
                pk = pos[j, k]
                if k == p or (pk >= 0 and (mk >> pk) & 1):
                    continue  # no 2-cycle, and k is remembered: no revisit yet
                ln2 = ln + key[j, k]
                if ln2 > extend:
                    continue
                v2 = v + cost[j, k] - pi[k]
                if words:
                    v2 += _visit(counters[a], fresh, remember, cut_start, cut_index, pay, k)
                r2 = _units(length_limit - ln2, width, per_unit)
                if v2 + _completion(comp, comp_next, r2, k, j) + pi[k] >= incumbent:
                    continue
                new = _memory(pos, ng, j, mk, k)
                ck = FREE if pos[k, j] >= 0 else j
                if _dominated(best, code, k, new, v2, ck) or (
                    words and _dominated_by_cuts(best, code, who, value, counters, pay, k, new, v2, ck, fresh)
                ):
                    continue
                if count == capacity:
                    return (
                        INF,
                        -1,
                        top_idx,
                        top_val,
                        node,
                        parent,
                        value,
                        length,
                        mask,
                        counters,
                        alive,
                        count,
                    )
                node[count], value[count], length[count], mask[count], parent[count] = k, v2, ln2, new, a
                if words:
                    counters[count] = fresh
                nxt[count] = head[ln2 // width]
                head[ln2 // width] = count
                count += 1
    return incumbent, 0, top_idx, top_val, node, parent, value, length, mask, counters, alive, count


@njit(cache=True)
def ng_join(key, cost, ng, pay, length_limit, incumbent, cap, n_routes, forward, backward):
    """Bidirectional ng labelling's join (Righini & Salani 2006 for the halves): a forward label at i
    (start -> i, length <= H) and a backward label at j (j -> end, made by `ng_label` on the reversed
    graph) make the route start -> .. i -> j .. -> end when its length is within `length_limit`, i -> j is
    allowed after the forward memory M_i (j not in M_i, j not i's predecessor, i not j's successor) and
    (M_i & N_j | {j}) meets the backward memory only in j. That is exactly an ng-route: task k may not come
    back while every task between its two visits has k in its neighbourhood, a rule the same read either
    way, so the backward labels' memories are the tasks that the rest of the route forbids at entry. Every
    route longer than H splits once so (its last task within H forward), so the minimum over the joins,
    the forward labels' and the backward labels' own closings is the unidirectional one. The backward
    labels at each task are sorted by length under a tree of least values (`_least_tree`), so a forward
    label visits only those short enough and cheap enough to join (sorted by value alone, 99 % of those
    visited were too long, on a 50-waypoint proof's root). Returns (min(`incumbent`, least joined value),
    the `n_routes` best joins below `cap` as label pairs, values)."""
    f_node, f_parent, f_value, f_length, f_mask, f_counters, f_alive, f_count = forward
    b_node, b_parent, b_value, b_length, b_mask, b_counters, b_alive, b_count = backward
    m = ng.shape[0]
    words = len(pay) and f_counters.shape[1]
    pos = _positions(ng)
    first, order, lengths, least, base, span = _least_tree(m, b_node, b_value, b_length, b_alive, b_count)
    top_val = np.full(n_routes, INF, dtype=np.int64)
    top_f = np.full(n_routes, -1, dtype=np.int64)
    top_b = np.full(n_routes, -1, dtype=np.int64)
    best = incumbent
    stack = np.empty((128, 3), dtype=np.int64)  # (tree node, first leaf, leaves) still to visit
    for a in range(f_count):
        if not f_alive[a]:
            continue
        i, va, la, ma = f_node[a], f_value[a], f_length[a], f_mask[a]
        p = f_node[f_parent[a]] if f_parent[a] >= 0 else -1
        for j in range(m):
            pj = pos[i, j]
            if j == i or j == p or (pj >= 0 and (ma >> pj) & 1) or first[j] == first[j + 1]:
                continue
            l2, v2 = la + key[i, j], va + cost[i, j]
            if l2 > length_limit or v2 + least[base[j] + 1] >= min(cap, top_val[n_routes - 1]):
                continue  # no join at j is short or cheap enough
            new = _memory(pos, ng, i, ma, j)
            short = np.searchsorted(lengths[first[j] : first[j + 1]], length_limit - l2, side="right")
            stack[0, 0], stack[0, 1], stack[0, 2], depth = 1, 0, span[j], 1
            while depth:  # the leaves below `short` whose value may beat the bar, shortest first
                depth -= 1
                node, lo, width = stack[depth, 0], stack[depth, 1], stack[depth, 2]
                bar = min(cap, top_val[n_routes - 1])  # >= best: every join below it is kept
                if lo >= short or v2 + least[base[j] + node] >= bar:
                    continue
                if width > 1:
                    half = width // 2
                    stack[depth, 0], stack[depth, 1], stack[depth, 2] = 2 * node + 1, lo + half, half
                    stack[depth + 1, 0], stack[depth + 1, 1], stack[depth + 1, 2] = 2 * node, lo, half
                    depth += 2
                    continue
                b = order[first[j] + lo]
                if (new & b_mask[b]) != 1:
                    continue
                if b_parent[b] >= 0 and b_node[b_parent[b]] == i:
                    continue  # i -> j -> i
                total = v2 + b_value[b]
                if words:  # once more for each cut whose counter is 1 in both halves (the backward
                    # half's is 1 when its visits of the cut's tasks before it first leaves the memory are
                    # odd; entered at 1 instead of 0, the half then pays exactly once more)
                    total += _owed(f_counters[a] & b_counters[b], pay)
                if total < bar:
                    t = n_routes - 1
                    while t > 0 and top_val[t - 1] > total:
                        top_val[t], top_f[t], top_b[t] = top_val[t - 1], top_f[t - 1], top_b[t - 1]
                        t -= 1
                    top_val[t], top_f[t], top_b[t] = total, a, b
                best = min(best, total)
    return best, top_f, top_b, top_val


@njit(cache=True)
def _least_tree(m, node, value, length, alive, count):
    """The alive labels grouped by task (`order`, task j's from `first[j]`), sorted by `length` inside
    (`lengths`), and over each group a complete binary tree of least values: task j's node k (root 1,
    children 2k and 2k + 1, leaves `span[j]` + q for the group's q-th label, padded with INF) is at
    `least[base[j] + k]`."""
    size = np.zeros(m + 1, dtype=np.int64)
    for b in range(count):
        if alive[b]:
            size[node[b] + 1] += 1
    first = np.cumsum(size)
    order = np.empty(first[m], dtype=np.int64)
    fill = first[:m].copy()
    for b in range(count):
        if alive[b]:
            order[fill[node[b]]] = b
            fill[node[b]] += 1
    span = np.ones(m, dtype=np.int64)
    base = np.zeros(m + 1, dtype=np.int64)
    for j in range(m):
        part = order[first[j] : first[j + 1]]
        order[first[j] : first[j + 1]] = part[np.argsort(length[part], kind="mergesort")]
        while span[j] < first[j + 1] - first[j]:
            span[j] *= 2
        base[j + 1] = base[j] + 2 * span[j]
    lengths = length[order]
    least = np.full(base[m], INF, dtype=np.int64)
    for j in range(m):
        for q in range(first[j + 1] - first[j]):
            least[base[j] + span[j] + q] = value[order[first[j] + q]]
        for k in range(span[j] - 1, 0, -1):
            least[base[j] + k] = min(least[base[j] + 2 * k], least[base[j] + 2 * k + 1])
    return first, order, lengths, least, base, span


def ng_min_reduced_cost(
    cost, res, cs, rs, ce, re, pi, limit, idle_cost, ng, exact=None, n_routes=0, cuts: CutTables = None,
    bidirectional: bool = True,
):  # fmt: skip
    """As `min_reduced_cost`, over ng-routes with neighbourhoods `ng` whose discretised length is at most
    `limit`, or, given `exact` = (length limit, bucket width, resource units per length unit), whose
    floored length is at most that limit, with the penalties of `cuts`; (None, []) when the labels exceed
    CAPACITY (measured: letting the store grow bought berlin52 m = 2 a better bound but cost the other
    m = 2 and 3 cases more than it gave within 120 s). `bidirectional`: labels from both ends to half
    the length, joined (`ng_join`); the same minimum."""
    tables = (cuts or CutTables(len(pi))).args()
    key, kcs, kce, length_limit, width, per_unit = (
        (cost, cs, ce, *exact) if exact else (res, rs, re, limit, 1, 0.0)
    )
    n, half = max(n_routes, 1), (length_limit + 1) // 2 if bidirectional else length_limit
    forward = ng_label(cost, res, cs, rs, ce, re, pi, limit, ng, n, CAPACITY, idle_cost, key, kcs, kce,
                       length_limit, width, per_unit, *tables, half)  # fmt: skip
    if forward[1] < 0:
        return None, []
    best = forward[0]
    found = [(int(v), _chain(forward, a)[::-1]) for a, v in zip(*forward[2:4]) if a >= 0]
    if bidirectional:
        backward = forward  # a symmetric mission: the reversed graph's labels are the same
        if not all(map(np.array_equal, (cost, res, cs, rs), (cost.T, res.T, ce, re))):  # keys among them
            t = np.ascontiguousarray
            rest = length_limit - half  # every route's part after its last task within `half`
            backward = ng_label(t(cost.T), t(res.T), ce, re, cs, rs, pi, limit, ng, n, CAPACITY, best,
                                t(key.T), kce, kcs, length_limit, width, per_unit, *tables, rest)  # fmt: skip
            if backward[1] < 0:
                return None, []
            found += [(int(v), _chain(backward, b)) for b, v in zip(*backward[2:4]) if b >= 0]
            best = backward[0]
        best, top_f, top_b, top_val = ng_join(key, cost, ng, tables[3], length_limit, best, idle_cost, n,
                                              forward[4:], backward[4:])  # fmt: skip
        found += [(int(v), _chain(forward, a)[::-1] + _chain(backward, b))
                  for a, b, v in zip(top_f, top_b, top_val) if a >= 0]  # fmt: skip
    routes, seen = [], set()
    for v, r in sorted(found):
        if len(routes) < n_routes and tuple(r) not in seen:
            seen.add(tuple(r))
            routes.append((tuple(r), v))
    return int(best), routes


def _chain(labels, a) -> list[int]:
    """The tasks from label `a` back to its first, as `ng_label`'s parents link them."""
    node, parent = labels[4], labels[5]
    out = []
    while a >= 0:
        out.append(int(node[a]))
        a = parent[a]
    return out
