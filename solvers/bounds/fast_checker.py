"""The compiled certificate checker: the same judgement as the plain checker (`solvers.bounds.checker`,
the auditable reference), implemented a second time, in numba, from the certificate's definition and the
proofs in that module's docstring. It shares no code with the plain checker nor with what wrote the
certificate (`solvers.bounds.pricing`, `.certificate`, `.master`): the fields are read and validated by
`solvers.bounds.claims` (types, ranges and sizes, no judgement), everything else is its own.

What it judges (the plain checker's docstring proves why this shows the claim). With T' = min(T, L (1 +
10^-6)), L the flight limit as a distance, R = floor(T' / delta) resource units, every matrix entry x
(finite, >= 0) shrunk by the relative 10^-12 and floored to a cost floor(x (1 - 10^-12) unit) and a
resource floor(x (1 - 10^-12) / delta), the least reduced cost over the relaxed route set (every start ->
tasks -> end walk within R units that is an ng-route without 2-cycles, a q-route when `ng` is empty, plus
the idle route start -> end) of c_r - sum pi a_r - sum sigma alpha_r must exceed floor((target unit - sum
pi - sum sigma) / N_v), target = N_v T (or F with `f1`). A proof tree holds iff each leaf does: a
Lagrangian leaf over the relaxed routes that avoid the arcs its branch removes, a route leaf when its
every arc is flown on its branch and it is longer than T'.

How. The floors are computed from each float's exact ratio in Python integers. The least reduced cost is
found by labelling in order of resource (a binary heap), exact over the set: a label (last task j,
resource u, reduced cost v, memory M as a bit mask of N_j, predecessor p, one counter bit per cut) is
dropped when
1. a label taken before it at j has a forbidden set M | {p} inside its own and v_A + P_AB <= v_B (P_AB the
   charges of the cuts set at A and not at B). Kept as tables over the memories of N_j, one per task and
   class of predecessor (one inside N_j, which the memory already holds, or each one outside): each entry
   holds the least v_A + P_A (P_A >= P_AB: the charges of all cuts set at A) and the least v_A over the
   labels taken with a memory inside it, updated over the supersets as a label is taken, read in one look;
   where only the least v_A is low enough, P_AB is summed exactly over up to SCAN labels taken with the
   same predecessor class and the same memory or a subset of it (fewer looks only keep more labels);
2. its v plus a lower bound on every completion from j after p within the units left reaches the best
   closed value (or the cutoff + 1): the least reduced cost of a walk j -> ... -> end without 2-cycles and
   cut penalties, first step not p, counted in grains of `grain` units (a table of the best and second
   best first steps, layer after layer).
Both rules also drop a label as it is made.

Exact integers. Every value is an int64: before any table is built, it bounds every label's and table
entry's magnitude by (R // grain + 2) (max cost + max |pi| + sum |sigma|), from the fields, and refuses
(`OutOfRange`, one line) unless that is below 2^60, so no sum or comparison can overflow; the cutoff is
clamped to +-2^61, beyond every value. What does not fit is judged by the reference checker (`uavbench
bound --check` does that by itself). It refuses the same sizes as the plain checker before any work, and
more than MAX_LABELS labels per leaf while labelling.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from numba import njit

from ..errors import InputError
from .claims import MAX_TASKS, Branch, Claim, Long, Tree

TRUST = 10**12  # the matrix entries are trusted to a relative 1 / TRUST: shrunk by (TRUST - 1) / TRUST
TOLERANCE = Fraction(1, 10**6)  # a route keeps a flight limit L iff its length is <= L (1 + TOLERANCE)
MAX_UNITS = 2_000_000  # grains per route
MAX_TABLE = 5_000_000  # entries of one completion table
MAX_TREE_TABLE = 50_000_000  # the same over the leaves of a proof tree
MAX_MEMORIES = 2**18  # sum over the tasks of 2^(|N_j| - 1)
MAX_LABELS = 64_000_000  # labels made in one leaf (about 50 bytes each)
LIMIT = 2**60  # every value of a label or table entry lies below it in absolute value (checked first)
CLAMP = 2**61  # the cutoff, clamped: beyond every value
INF = 2**62  # no walk (a table entry), no route
SCAN = 16  # the exact check of rule 1 reads up to SCAN labels


class OutOfRange(InputError):
    """A certificate whose values do not fit this checker's int64 arithmetic (the reference takes it)."""


@dataclass(frozen=True)
class Verdict:
    proved: bool
    reason: str  # what was shown, or what failed (the plain checker's wording)
    witness: tuple[int, ...] | None = None  # a relaxed route (task positions) too cheap for the claim
    value: int | None = None  # L(pi, sigma) in cost integers, when the claim fails on it (exact)
    labels: int = 0  # labels made, over every leaf


def digest(matrix) -> str:
    """sha256 of the matrix as little-endian float64, row after row (the certificate's `matrix` field)."""
    return hashlib.sha256(np.ascontiguousarray(matrix, dtype="<f8").tobytes()).hexdigest()


def route_limit(problem, bound: Fraction) -> Fraction:
    """T' = min(T, L (1 + TOLERANCE)), exactly."""
    cap = problem.max_route_length
    return bound if cap is None else min(bound, Fraction(cap) * (1 + TOLERANCE))


def _target(claim: Claim) -> Fraction:
    """What L(pi, sigma) must exceed, in metres: F, or N_v T (a solution with f2 <= T has f1 <= N_v T)."""
    return claim.n_uavs * claim.bound if claim.f1 is None else claim.f1


def verify(problem, claim: Claim | Tree, source="certificate", n_uavs=None, max_labels=None) -> Verdict:
    """Judge the claim (or every leaf of the proof tree) on this problem. InputError when it does not fit
    the problem or is beyond this checker (OutOfRange: beyond its int64 arithmetic); a Verdict otherwise."""
    if n_uavs is not None and claim.n_uavs != n_uavs:
        raise InputError(source, "n_uavs", f"the certificate is for N_v = {claim.n_uavs}, not {n_uavs}")
    if getattr(problem, "dynamic", False):
        raise InputError(source, "", "bound certificates are for static missions (f2 in metres)")
    if claim.matrix != digest(problem.matrix):
        raise InputError(source, "matrix", "computed on another cost matrix (another instance or model)")
    if len(problem.tasks) > MAX_TASKS:
        raise InputError(source, "pi", f"{len(problem.tasks)} tasks: this checker takes at most {MAX_TASKS}")
    judge = _Judge(problem, source, MAX_LABELS if max_labels is None else max_labels)
    if isinstance(claim, Claim):
        return judge.leaf(claim, None, source)
    total = sum(judge.size(node, f"{source} tree[{k}]") for k, node in enumerate(claim.nodes)
                if isinstance(node, Claim))  # fmt: skip
    if total > MAX_TREE_TABLE:
        raise InputError(source, "tree", f"completion tables of {total} entries over its leaves: this "
                         f"checker takes at most {MAX_TREE_TABLE}")  # fmt: skip
    return judge.tree(claim)


def least_reduced_cost(problem, claim: Claim, removed=None, cutoff=None):
    """(the least reduced cost over the claim's relaxed routes that avoid `removed` (a (m + 1, m + 1) bool
    array, row 0 the start, column 0 the end, else None) and the idle route, exact when <= `cutoff` (None:
    always; math.inf when there is no route), else some value > it; the cheapest route found as task
    positions, None for the idle route; (None, None) when delta is too coarse). Raises InputError or
    OutOfRange like `verify`."""
    judge = _Judge(problem, "certificate", MAX_LABELS)
    judge.size(claim, "certificate")
    best, route, coarse = judge.minimum(claim, removed, "certificate", cutoff)
    if coarse is not None:  # a task-to-task step of less than a grain: no table (the verdict says so)
        return None, None
    return (math.inf if best >= CLAMP else best), route


class _Judge:
    def __init__(self, problem, source, max_labels):
        self.problem, self.source, self.max_labels = problem, source, max_labels
        self.m = len(problem.tasks)
        self.floors = {}  # (unit, delta) -> floored arrays
        self.labels = 0

    def size(self, claim: Claim, source) -> int:
        """The entries of the claim's completion table, once within this checker's sizes (InputError
        otherwise), from the fields alone."""
        m = self.m
        grains = math.floor(route_limit(self.problem, claim.bound) / claim.delta) // claim.grain
        if grains > MAX_UNITS:
            raise InputError(source, "grain", f"{grains} grains per route: this checker takes at most "
                             f"{MAX_UNITS} (a coarser delta or grain)")  # fmt: skip
        entries = (grains + 1) * m
        if entries > MAX_TABLE:
            raise InputError(source, "grain", f"a completion table of {entries} entries ({grains + 1} layers"
                             f" x {m} tasks, {24 * entries / 2**30:.1f} GiB and more): this checker takes at "
                             f"most {MAX_TABLE} (a coarser delta or grain)")  # fmt: skip
        memories = sum(1 << (len(row) - 1) for row in claim.ng) if claim.ng else m
        if memories > MAX_MEMORIES:
            raise InputError(source, "ng", f"{memories} ng memories (the sum of 2^(|N_j| - 1) over the "
                             f"tasks): this checker takes at most {MAX_MEMORIES} (narrower "
                             "neighbourhoods)")  # fmt: skip
        return entries

    def floored(self, unit: int, delta: Fraction):
        """(cost, resource, present) over (m + 1) x (m + 1): row 0 the start as a tail, column 0 the end
        as a head, tasks at 1..m; each clipped to INF (then beyond every limit), present where the entry is
        finite and >= 0. Exact: from each float's integer ratio."""
        key = (unit, delta)
        if key not in self.floors:
            p = self.problem
            rows, cols = [p.start, *p.tasks], [p.end, *p.tasks]
            c = p.matrix.tolist()
            n = self.m + 1
            cost = np.zeros((n, n), dtype=np.int64)
            res = np.zeros((n, n), dtype=np.int64)
            present = np.zeros((n, n), dtype=bool)
            a, b = delta.numerator, delta.denominator
            shrink, trust = TRUST - 1, TRUST
            for i, x in enumerate(rows):
                row = c[x]
                for j, y in enumerate(cols):
                    e = row[y]
                    if not math.isfinite(e) or e < 0:
                        continue
                    num, den = e.as_integer_ratio()
                    cost[i, j] = min((num * shrink * unit) // (den * trust), INF)
                    res[i, j] = min((num * shrink * b) // (den * trust * a), INF)
                    present[i, j] = True
            self.floors[key] = cost, res, present
        return self.floors[key]

    def leaf(self, claim: Claim, removed, source) -> Verdict:
        """L(pi, sigma) > the claim's target over the relaxed routes that fly no arc in `removed`."""
        if len(claim.pi) != self.m:
            raise InputError(source, "pi", f"{len(claim.pi)} duals for a mission of {self.m} tasks")
        self.size(claim, source)
        duals = sum(claim.pi) + sum(cut.dual for cut in claim.cuts)
        target = _target(claim) * claim.unit - duals
        cutoff = math.floor(target / claim.n_uavs)
        units = math.floor(route_limit(self.problem, claim.bound) / claim.delta)
        best, route, coarse = self.minimum(claim, removed, source, cutoff)
        if coarse is not None:
            a, b = coarse
            return Verdict(False, f"delta is too coarse: task {a} -> task {b} takes less than one grain of "
                           f"{claim.grain} resource units", labels=self.labels)  # fmt: skip
        kind = "ng-routes" if claim.ng else "q-routes"
        what = "N_v T" if claim.f1 is None else "F"
        if best <= cutoff:
            value = duals + claim.n_uavs * best
            return Verdict(False, f"L(pi) = {value} <= {what} unit = {_target(claim) * claim.unit}"
                           f" (a {kind[:-1]} of reduced cost {best})", route, value, self.labels)  # fmt: skip
        cuts = f", with {len(claim.cuts)} subset-row cuts" if claim.cuts else ""
        return Verdict(True, f"L(pi) > {what} over the {kind} within {units} units of {claim.delta} m{cuts}",
                       labels=self.labels)  # fmt: skip

    def minimum(self, claim: Claim, removed, source, cutoff):
        """(least reduced cost, exact when <= cutoff (None: always), else > it, CLAMP or more when there is
        no route; the route; a task-to-task step of less than a grain, or None)."""
        m, grain = self.m, claim.grain
        units = math.floor(route_limit(self.problem, claim.bound) / claim.delta)
        cost, res, present = self.floored(claim.unit, claim.delta)
        if removed is not None:
            present = present & ~removed
        inner = present[1:, 1:] & ~np.eye(m, dtype=bool)
        small = np.argwhere(inner & (res[1:, 1:] < grain))
        if len(small):
            return None, None, (int(small[0][0]), int(small[0][1]))
        usable = present & (res <= units)  # a step beyond R units is in no relaxed route
        usable[0, 0] = False
        usable[1:, 1:] &= ~np.eye(m, dtype=bool)
        has_idle = bool(present[0, 0])
        largest = max([int(cost[usable].max(initial=0)), int(cost[0, 0]) if has_idle else 0])
        pi = claim.pi
        sigma = sum(-cut.dual for cut in claim.cuts)
        bound = (units // grain + 2) * (largest + max(abs(x) for x in pi) + sigma)
        if units >= CLAMP or bound >= LIMIT:
            raise OutOfRange(source, "pi", "values beyond the fast checker's int64 arithmetic (routes of up "
                             f"to {_digits(bound)} in cost integers); the reference checker judges them "
                             "(uavbench bound --check FILE --reference)")  # fmt: skip
        cut = CLAMP if cutoff is None else min(max(cutoff, -CLAMP), CLAMP)
        r = np.where(usable, res, -1)
        w = np.where(usable, cost, 0)
        pis = np.asarray(pi, dtype=np.int64)
        bounds = _completions(w[1:, 1:], r[1:, 1:], w[1:, 0], r[1:, 0], pis, units // grain, grain)
        nb, size, where = _hoods(claim, m)
        words = max(1, -(-len(claim.cuts) // 64))
        remembers = np.zeros((m, words), dtype=np.int64)
        starts = np.zeros(m + 1, dtype=np.int64)
        owners = [[] for _ in range(m)]
        charge = np.zeros(max(1, len(claim.cuts)), dtype=np.int64)
        for k, c in enumerate(claim.cuts):
            charge[k] = -c.dual
            bit = (1 << (k & 63)) - (1 << 64 if k & 63 == 63 else 0)  # bit k & 63 of an int64
            for t in c.memory:
                remembers[t, k >> 6] |= bit
            for t in c.tasks:
                owners[t].append(k)
        for t in range(m):
            starts[t + 1] = starts[t] + len(owners[t])
        listed = np.asarray([k for row in owners for k in row] or [0], dtype=np.int64)
        table = _charges(charge, words, len(claim.cuts))
        order = np.argsort(np.where(r[1:, 1:] >= 0, r[1:, 1:], INF), axis=1, kind="stable")
        steps = (r[1:, 1:] >= 0).sum(axis=1)
        idle = int(cost[0, 0]) if has_idle else INF
        best, last, made, parents, tasks = _label(
            w[1:, 1:], r[1:, 1:], w[0, 1:], r[0, 1:], w[1:, 0], r[1:, 0], idle, pis, units, grain,
            bounds, order, steps, nb, size, where, remembers, starts, listed, table, words,
            bool(claim.cuts), cut, self.max_labels,
        )  # fmt: skip
        self.labels += abs(made)
        if made < 0:
            raise InputError(source, "", f"too big for the checker: more than {self.max_labels} labels")
        route = []
        while last >= 0:
            route.append(int(tasks[last]))
            last = parents[last]
        return int(best), tuple(route[::-1]) or None, None

    def tree(self, tree: Tree) -> Verdict:
        """Every solution with f2 <= T follows one path from the root: at a branch on (i, j) it does not fly
        the arc, or flies it and then no other arc out of task i nor into task j (each task visited once).
        Depth first, the `with` side first; each leaf shows that no solution on its path exists."""
        p, m, source = self.problem, self.m, self.source
        limit = route_limit(p, tree.bound)
        n = m + 1
        root = (0, np.zeros((n, n), dtype=bool), np.zeros((n, n), dtype=bool))  # node, removed, flown
        stack, leaves = [root], 0
        while stack:
            k, removed, flown = stack.pop()
            node, field = tree.nodes[k], f"tree[{k}]"
            if isinstance(node, Branch):
                i, j = node.arc
                if max(i, j) >= m:
                    raise InputError(source, f"{field}.arc", f"task positions 0..{m - 1} are needed")
                tail, head = i + 1, j + 1  # the start (-1) is row 0, the end (-1) column 0
                without = removed.copy()
                without[tail, head] = True
                taken = removed.copy()
                if tail > 0:
                    taken[tail, :] = True
                if head > 0:
                    taken[:, head] = True
                taken[tail, head] = removed[tail, head]
                flies = flown.copy()
                flies[tail, head] = True
                stack.append((node.without, without, flown))
                stack.append((node.with_, taken, flies))
                continue
            leaves += 1
            if isinstance(node, Long):
                if max(node.route, default=-1) >= m:
                    raise InputError(source, f"{field}.route", f"task positions 0..{m - 1} are needed")
                hops = list(zip((-1, *node.route), (*node.route, -1)))
                for a, b in hops:
                    if not flown[a + 1, b + 1]:
                        return Verdict(False, f"{field}: the route's arc ({a}, {b}) is not flown on its "
                                       "branch", labels=self.labels)  # fmt: skip
                rows, cols = [p.start, *p.tasks], [p.end, *p.tasks]
                legs = [float(p.matrix[rows[a + 1], cols[b + 1]]) for a, b in hops]
                if all(math.isfinite(x) for x in legs):
                    length = sum(Fraction(x) for x in legs) * Fraction(TRUST - 1, TRUST)
                    if not length > limit:
                        return Verdict(False, f"{field}: the route is not longer than T' = {limit}",
                                       labels=self.labels)  # fmt: skip
                continue
            verdict = self.leaf(node, removed, f"{source} {field}")
            if not verdict.proved:
                return Verdict(False, f"{field}: {verdict.reason}", verdict.witness, verdict.value,
                               self.labels)  # fmt: skip
        what = "N_v T" if tree.f1 is None else "F"
        return Verdict(True, f"each of the {leaves} leaves of the proof tree holds (L(pi) > {what} or a "
                       "route longer than T')", labels=self.labels)  # fmt: skip


def _digits(x: int) -> str:
    return f"{x}" if x < 10**15 else f"an integer of {len(str(x))} digits"


def _hoods(claim: Claim, m: int):
    """(members, sizes, where): N_j's tasks (N_j's own task first), their count, and the position of task
    t in N_j (-1: outside); q-routes: N_j = {j}."""
    rows = claim.ng or tuple((j,) for j in range(m))
    width = max(len(row) for row in rows)
    nb = np.full((m, width), -1, dtype=np.int64)
    size = np.zeros(m, dtype=np.int64)
    where = np.full((m, m), -1, dtype=np.int64)
    for j, row in enumerate(rows):
        size[j] = len(row)
        for b, t in enumerate(row):
            nb[j, b] = t
            where[j, t] = b
    return nb, size, where


def _charges(charge, words: int, n: int):
    """table[w, byte, value]: the charges (-sigma) of the cuts whose bits are set in `value`, the byte-th
    byte of word w of a label's counters."""
    table = np.zeros((words, 8, 256), dtype=np.int64)
    for k in range(n):
        w, bit = k >> 6, k & 63
        byte, within = bit >> 3, bit & 7
        for v in range(256):
            if v >> within & 1:
                table[w, byte, v] += charge[k]
    return table


@njit(cache=True)
def _completions(c, r, ce, re, pi, layers, grain):
    """For every layer rho <= `layers` grains and task j: b1, the least reduced cost of a walk j -> ... ->
    end without 2-cycles (pi_j not counted, cut penalties left out) whose steps take floor(r / grain)
    grains, rho in all; s1 its first step (a task, m for the end, -2 none); b2 the least over the other
    first steps (INF: none), as out[rho, j] = (b1, s1, b2). A completion after p costs at least b1 if
    s1 != p, else b2."""
    m = c.shape[0]
    d = np.where(r >= 0, r // grain, -1)  # >= 1 grain a task step (minimum refuses less)
    size = max(1, d.max() + 1)
    for j in range(m):
        for k in range(m):
            if d[j, k] >= 0:
                size = min(size, d[j, k])
    # layers in blocks of `size`, the least step: a block reads only the blocks below it, so each step
    # j -> k is one run through k's layers (work[k, field, rho]) for the whole block
    work = np.empty((m, 3, layers + 1), dtype=np.int64)
    for lo in range(0, layers + 1, size):
        hi = min(lo + size, layers + 1)
        for j in range(m):
            best, first, second = work[j, 0, lo:hi], work[j, 1, lo:hi], work[j, 2, lo:hi]
            best[:], first[:], second[:] = INF, -2, INF
            if re[j] >= 0:
                for rho in range(max(lo, re[j] // grain), hi):
                    best[rho - lo], first[rho - lo] = ce[j], m
            for k in range(m):
                if d[j, k] < 0:
                    continue
                step = c[j, k] - pi[k]
                b1, s1, b2 = work[k, 0], work[k, 1], work[k, 2]
                for rho in range(max(lo, d[j, k]), hi):
                    back = rho - d[j, k]
                    after = b1[back] if s1[back] != j else b2[back]
                    if after >= INF:
                        continue
                    value = step + after
                    x = rho - lo
                    if value < best[x]:
                        second[x], best[x], first[x] = best[x], value, k
                    elif value < second[x]:
                        second[x] = value
    out = np.empty((layers + 1, m, 3), dtype=np.int64)  # b1, s1, b2 side by side: one look a label
    for j in range(m):
        for field in range(3):
            out[:, j, field] = work[j, field]
    return out


@njit(cache=True)
def _grow(a, n):
    out = np.empty((n,) + a.shape[1:], dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


@njit(cache=True)
def _grown(cap, lu, lv, lj, lp, lm, lparent, lnext, lc, hu, hl):
    """The label store and the heap at `cap` entries (when full: the rare path)."""
    store = (_grow(lu, cap), _grow(lv, cap), _grow(lj, cap), _grow(lp, cap), _grow(lm, cap))
    return (*store, _grow(lparent, cap), _grow(lnext, cap), _grow(lc, cap), _grow(hu, cap), _grow(hl, cap))


@njit(cache=True)
def _owed(table, words, x, y):
    """The charges of the cuts set in x and not in y (counter words)."""
    total = 0
    for w in range(words):
        z = x[w] & ~y[w]
        b = 0
        while z != 0 and b < 8:
            total += table[w, b, z & 255]
            z = (z >> 8) & 0x00FFFFFFFFFFFFFF
            b += 1
    return total


@njit(cache=True)
def _label(c, r, cs, rs, ce, re, idle, pi, units, grain, bounds, order, steps, nb, size, where,
           remembers, starts, listed, table, words, with_cuts, cutoff, max_labels):  # fmt: skip
    """(least reduced cost, exact when <= cutoff, else > cutoff; its last label (-1: the idle route or
    none); labels made (negative: past max_labels); parents; tasks) by labelling in order of resource."""
    m = c.shape[0]
    zero = np.zeros(words, dtype=np.int64)
    cap = 1024
    lu = np.empty(cap, dtype=np.int64)  # resource
    lv = np.empty(cap, dtype=np.int64)  # reduced cost
    lj = np.empty(cap, dtype=np.int64)  # last task
    lp = np.empty(cap, dtype=np.int64)  # predecessor (-1: the start)
    lm = np.empty(cap, dtype=np.int64)  # memory: bit b for task nb[j, b]
    lparent = np.empty(cap, dtype=np.int64)
    lnext = np.empty(cap, dtype=np.int64)  # the next label taken with the same memory and class
    lc = np.empty((cap, words), dtype=np.int64)  # cut counters
    hu = np.empty(cap, dtype=np.int64)  # the heap: resource, label
    hl = np.empty(cap, dtype=np.int64)
    heap = 0
    # rule 1's tables: one per task and class of predecessor (column 0: inside N_j, or the start)
    slot = np.full((m, m + 1), -1, dtype=np.int64)
    offsets = np.empty(64, dtype=np.int64)
    slots = 0
    pool = 1 << 16
    least_owed = np.full(pool, INF, dtype=np.int64)
    least_v = np.full(pool, INF, dtype=np.int64)
    first = np.full(pool, -1, dtype=np.int64)
    used = 0
    bar = min(idle, cutoff + 1)
    best = -1
    n = 0
    counters = np.zeros(words, dtype=np.int64)
    for j in range(m):
        if rs[j] < 0:
            continue
        lu[n], lv[n], lj[n], lp[n], lm[n], lparent[n] = rs[j], cs[j] - pi[j], j, -1, 1, -1
        lc[n] = zero
        for q in range(starts[j], starts[j + 1]):
            k = listed[q]
            lc[n, k >> 6] ^= np.int64(1) << (k & 63)
        n = _push(hu, hl, heap, rs[j], n, n)
        heap += 1
        if n == cap:
            cap *= 2
            lu, lv, lj, lp, lm, lparent, lnext, lc, hu, hl = _grown(
                cap, lu, lv, lj, lp, lm, lparent, lnext, lc, hu, hl
            )
    while heap > 0:
        a = hl[0]
        heap = _pop(hu, hl, heap)
        u, v, j, p, mem = lu[a], lv[a], lj[a], lp[a], lm[a]
        cls = 0 if p < 0 or where[j, p] >= 0 else p + 1
        key = mem >> 1
        if _dominated(slot, offsets, least_owed, least_v, first, lv, lc, lnext, table, words, with_cuts,
                      j, cls, key, v, lc[a]):  # fmt: skip
            continue
        s = slot[j, cls]
        if s < 0:  # a new table: 2^(|N_j| - 1) memories
            if slots == offsets.shape[0]:
                offsets = _grow(offsets, 2 * slots)
            width = 1 << (size[j] - 1)
            if used + width > least_owed.shape[0]:
                pool = max(2 * least_owed.shape[0], used + width)
                grown = np.full(pool, INF, dtype=np.int64)
                grown[:used] = least_owed[:used]
                least_owed = grown
                grown = np.full(pool, INF, dtype=np.int64)
                grown[:used] = least_v[:used]
                least_v = grown
                links = np.full(pool, -1, dtype=np.int64)
                links[:used] = first[:used]
                first = links
            offsets[slots] = used
            s = slot[j, cls] = slots
            slots += 1
            used += width
        base = offsets[s]
        owed = _owed(table, words, lc[a], zero) if with_cuts else 0
        if with_cuts:
            lnext[a] = first[base + key]
            first[base + key] = a
        if least_owed[base + key] > v + owed or (with_cuts and least_v[base + key] > v):
            free = ((1 << (size[j] - 1)) - 1) & ~key  # every memory holding this one
            sub = free
            while True:
                e = base + (key | sub)
                if least_owed[e] > v + owed:
                    least_owed[e] = v + owed
                if with_cuts and least_v[e] > v:
                    least_v[e] = v
                if sub == 0:
                    break
                sub = (sub - 1) & free
        layer = (units - u) // grain
        rest = bounds[layer, j, 0] if bounds[layer, j, 1] != p else bounds[layer, j, 2]
        if rest >= INF or v + rest >= bar:
            continue  # rule 2
        if re[j] >= 0 and u + re[j] <= units and v + ce[j] < bar:
            bar, best = v + ce[j], a
        for t in range(steps[j]):
            k = order[j, t]
            u2 = u + r[j, k]
            if u2 > units:
                break  # the steps after it take no fewer units
            if k == p:
                continue
            inside = where[j, k]
            if inside >= 0 and (mem >> inside) & 1:
                continue  # in the memory
            layer = (units - u2) // grain
            rest = bounds[layer, k, 0] if bounds[layer, k, 1] != j else bounds[layer, k, 2]
            step = c[j, k] - pi[k]
            if rest >= INF or v + step + rest >= bar:
                continue  # rule 2 before the cuts' penalty (>= 0)
            paid = 0
            if with_cuts:
                for w in range(words):
                    counters[w] = lc[a, w] & remembers[k, w]
                for q in range(starts[k], starts[k + 1]):
                    cut = listed[q]
                    bit = np.int64(1) << (cut & 63)
                    if counters[cut >> 6] & bit:
                        paid += table[cut >> 6, (cut & 63) >> 3, 1 << (cut & 7)]
                    counters[cut >> 6] ^= bit
            v2 = v + step + paid
            if v2 + rest >= bar:
                continue
            mem2 = 1
            for b in range(size[j]):
                if (mem >> b) & 1:
                    there = where[k, nb[j, b]]
                    if there >= 0:
                        mem2 |= 1 << there
            cls2 = 0 if where[k, j] >= 0 else j + 1
            if _dominated(slot, offsets, least_owed, least_v, first, lv, lc, lnext, table, words, with_cuts,
                          k, cls2, mem2 >> 1, v2, counters):  # fmt: skip
                continue
            if n >= max_labels:
                return bar, best, -(n + 1), lparent, lj
            lu[n], lv[n], lj[n], lp[n], lm[n], lparent[n] = u2, v2, k, j, mem2, a
            for w in range(words):
                lc[n, w] = counters[w]
            _push(hu, hl, heap, u2, n, n)
            heap += 1
            n += 1
            if n == cap:
                cap *= 2
                lu, lv, lj, lp, lm, lparent, lnext, lc, hu, hl = _grown(
                    cap, lu, lv, lj, lp, lm, lparent, lnext, lc, hu, hl
                )
    return bar, best, n, lparent, lj


@njit(cache=True)
def _dominated(slot, offsets, least_owed, least_v, first, lv, lc, lnext, table, words, with_cuts, j, cls,
               key, v, counters):  # fmt: skip
    """Rule 1: a label taken at j whose predecessor class is 0 (inside N_j, or the start) or `cls`, whose
    memory lies inside `key`, and whose v_A + P_AB <= v."""
    if _dominated_in(slot[j, 0], offsets, least_owed, least_v, first, lv, lc, lnext, table, words,
                     with_cuts, key, v, counters):  # fmt: skip
        return True
    return cls != 0 and _dominated_in(slot[j, cls], offsets, least_owed, least_v, first, lv, lc, lnext,
                                      table, words, with_cuts, key, v, counters)  # fmt: skip


@njit(cache=True)
def _dominated_in(s, offsets, least_owed, least_v, first, lv, lc, lnext, table, words, with_cuts, key, v,
                  counters):  # fmt: skip
    if s < 0:
        return False
    base = offsets[s]
    if least_owed[base + key] <= v:  # v_A + P_A <= v, and P_A >= P_AB
        return True
    if not with_cuts or least_v[base + key] > v:  # every v_A > v: none dominates (P_AB >= 0)
        return False
    sub, seen = key, 0  # P_AB summed exactly over up to SCAN labels taken with `key` or its subsets
    while True:
        a = first[base + sub]
        while a >= 0:
            if lv[a] <= v and lv[a] + _owed(table, words, lc[a], counters) <= v:
                return True
            seen += 1
            if seen >= SCAN:
                return False
            a = lnext[a]
        if sub == 0:
            return False
        sub = (sub - 1) & key


@njit(cache=True)
def _push(hu, hl, size, u, label, ret):
    """Put (u, label) in the heap of `size` entries (least u, then least label, on top); returns `ret` + 1."""
    i = size
    hu[i], hl[i] = u, label
    while i > 0:
        parent = (i - 1) >> 1
        if hu[parent] < u or (hu[parent] == u and hl[parent] < label):
            break
        hu[i], hl[i] = hu[parent], hl[parent]
        i = parent
    hu[i], hl[i] = u, label
    return ret + 1


@njit(cache=True)
def _pop(hu, hl, size):
    """Remove the top of the heap of `size` entries; returns the new size."""
    size -= 1
    u, label = hu[size], hl[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and (
            hu[child + 1] < hu[child] or (hu[child + 1] == hu[child] and hl[child + 1] < hl[child])
        ):
            child += 1
        if hu[child] > u or (hu[child] == u and hl[child] > label):
            break
        hu[i], hl[i] = hu[child], hl[child]
        i = child
    if size > 0:
        hu[i], hl[i] = u, label
    return size
