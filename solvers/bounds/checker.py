"""The independent certificate checker: does a certificate prove that every solution has f2 > T (or, with
the optional field `f1` = F, that every solution with f2 <= T has f1 > F)?

It reads the problem (matrix, depots, tasks, the flight-limit distance) and the certificate's fields (as
`solvers.bounds.claims` reads and validates them, for both checkers), and shares no code with what wrote
the certificate (`solvers.bounds.pricing`, `.certificate`, `.master`) nor with the compiled second checker
(`solvers.bounds.fast_checker`, which judges the same claims from this docstring's definitions):
plain Python integers and fractions, no numba, numpy only for one table of integer minima whose range it
checks first (rule 2). Slow on purpose where it buys clarity.

The claim. Take any solution with f2 <= T. Its N_v routes (an idle UAV flies start -> end) visit every task
exactly once (eqs. 4, 5, 8), each no longer than T' = min(T, L (1 + 10^-6)), so f1 <= N_v T. L is the
flight limit as a distance (max_flight_time x speed, or the battery's range: `Problem.max_route_length`,
read from the instance), and the rule is the validator's: a route keeps the limit iff its length is at
most L (1 + 10^-6) (`solvers.problem`, re-stated here as TOLERANCE, in exact rationals). The validator
compares a float sum of the route's entries with that cap rounded to a float; the exact sum of the
entries is within a relative (legs + 2) 2^-53 of what it accepts, far inside the 10^-12 by which the
entries are shrunk below (MAX_TASKS legs), so every route the validator accepts is in the route set.
For any integer duals pi (one per task, of any sign): f1 = sum_r (c_r - pi a_r) + sum_i pi_i, as every task
is covered exactly once; so f1 >= sum_i pi_i + N_v min_r (c_r - pi a_r), the minimum over any route set that
holds the solution's routes. If that value L(pi) is > N_v T, no solution has f2 <= T. If it is > F, every
solution with f2 <= T has f1 > F (a point of a bound set on the Pareto front: min f1 s.t. f2 <= T > F).

Subset-row cuts (Jepsen, Petersen, Spoorendonk & Pisinger 2008) with limited memory (Pecin, Pessoa, Poggi &
Uchoa 2017). A cut names three distinct tasks C, a memory set M holding C, and a dual sigma <= 0. Its
coefficient alpha_r on a walk: a counter starts at 0; at each task visited in turn, it drops to 0 if the
task is outside M, else goes up by one if the task is in C, and on reaching 2 it goes back to 0 and alpha_r
goes up by one. Every unit of alpha_r takes two visits of C, so alpha_r <= floor(visits of C / 2); in a
solution the three tasks are visited once each, so sum_r alpha_r <= floor(3 / 2) = 1 over its routes. Then
sigma sum_r alpha_r >= sigma, and f1 = sum_r (c_r - pi a_r - sum_C sigma_C alpha_rC) + sum pi +
sum_C sigma_C sum_r alpha_rC >= N_v min_r (c_r - pi a_r - sigma alpha_r) + sum pi + sum sigma = L(pi, sigma).
Any cut of this form is valid: the checker re-derives this from the cut's fields, nothing else.

The route set (the relaxation the certificate declares). Costs are floored to integers of 1/`unit` m and
lengths to resource units of `delta` m, both after shrinking each matrix entry by a relative 1e-12 (the
trust put in the matrix: a computed Euclidean or shortest-path length is within that of the true one), so
neither is ever above the truth: a route of true length <= T' takes at most R = floor(T' / delta) units and
its floored cost is at most `unit` times its length. With delta = 1 / unit a step's resource is its floored
cost: lengths are then exact to 1/`unit` m (what a proof of optimality needs). The set holds every
start -> tasks -> end walk within
R units that is an ng-route without 2-cycles for the neighbourhoods `ng` (N_j holds j; a walk may come
back to task k only after k left its memory, the memory at j being (memory at i & N_j) | {j}, and never
goes i -> j -> i), or a q-route (no 2-cycle, any revisit) when `ng` is empty, which is the ng-route with
N_j = {j}; plus the idle route. Every elementary route is in it, so its minimum is at most the true one.

The labelling (`least_reduced_cost`) is exact over that set. A label is a walk from the start: its last
task j, resource used u, reduced cost v (cut penalties -sigma alpha included), memory M, predecessor p and
cut counters; its forbidden next steps are F = M | {p}. Labels are taken in order of u (a heap), each one
once. Two rules drop labels; each drops one that cannot hold a cheaper route than one kept:
1. Dominance. A label A taken before B (so u_A <= u_B) at the same task with F_A <= F_B (subset) and
   v_A + P_AB <= v_B, P_AB the sum of -sigma over the cuts whose counter is 1 at A and 0 at B (Jepsen,
   Petersen, Spoorendonk & Pisinger 2008). Every continuation of B
   is one of A at no more cost and resource. Proof: a first step k of
   B has k not in F_B, so not in F_A; after it both sit at k with predecessor j and memories (M & N_k) | {k},
   where M_A <= M_B (an element of M_A is in F_B; were it p_B and not in M_B, p_B would be in N_j and
   outside B's memory, but a predecessor in N_j is always remembered, as p is in its own memory); from
   then on the same steps keep the memories nested and the predecessors equal, by induction. The costs
   added are equal but for the cuts: on the same visits a counter at 1 pays at most once more than one
   at 0 (then they have swapped), one at 0 never pays more than one at 1, and equal counters pay the
   same, so A pays at most P_AB more; u_A <= u_B, so every closing of B within R units is one of A at no
   more cost.
2. The bound. A label whose reduced cost plus a lower bound on every completion from j within the R - u
   units left reaches the best closed value found (or the cutoff): no completion of it can be cheaper.
   The bound (`_completion_bounds`) is the least reduced cost of a walk j -> ... -> end without 2-cycles
   and without cut penalties (they are >= 0), within those units, whose first step is not p (the end
   counts as a step): every completion of the label is such a walk (it avoids F, which holds p, and
   never goes back where it just came from), its own closing j -> end included. Its table counts
   resource in grains of `grain` units (a step of r units takes floor(r / grain) grains, and a completion
   within R - u units within floor((R - u) / grain) grains); every task-to-task step must take a grain
   (checked). Both rules are also applied to a label as it is made.
The minimum also covers the idle route (start -> end), priced c(s, e).

Judged: the claim holds iff L(pi, sigma) > N_v T unit (with `f1`: > F unit), that is N_v (min reduced
cost) > N_v T unit - sum(pi) - sum(sigma).

Refusals (one line naming the file, the field and the reason; the CLI exits 2), all decided from the
certificate's fields before anything is allocated or labelled: numbers are read as digit strings (a JSON
integer of more than MAX_DIGITS + 1 digits is refused unconverted, so neither Python's int-string limit
nor a float conversion is ever reached) and ranges are checked on integers; MAX_TASKS tasks, MAX_CUTS
cuts, MAX_NODES nodes; MAX_UNITS grains per route and MAX_TABLE entries ((grains + 1) tasks) in one
completion table, MAX_TREE_TABLE over the leaves of a proof tree (the table takes 24 bytes an entry,
and up to 120 more once its layers are read as lists); MAX_MEMORIES ng memories (the sum over the tasks
of 2^(|N_j| - 1): the labelling keeps up to one label per memory, predecessor and resource, so its work
grows with it); and, while labelling, MAX_LABELS labels per leaf. Resources beyond R are never put in
an int64 table (such a step is absent), and the table is built only when every entry fits.

Proof trees (`tree`: branch-and-price's searches). Every solution with f2 <= T follows one path from the
root: at a branch on the arc (i, j) (i a task or the start, j a task or the end) it either does not fly the
arc (`without`), or flies it (`with`), and then, visiting each task once, flies no other arc out of task i
and none into task j; the checker derives these removed arcs from the arc alone. A Lagrangian leaf is
judged as a certificate above over the relaxed routes that avoid its branch's removed arcs (the cuts stay
valid: they hold for every solution). A route leaf names a route whose every arc its branch flies, so that
every solution there flies it; it holds when the route is longer than T' (its matrix entries shrunk as
above). The claim holds iff every leaf does. The nodes' list must be a tree: children after their parent,
each node but the root the child of exactly one.
"""

from __future__ import annotations

import bisect
import hashlib
import heapq
import math
from dataclasses import dataclass
from fractions import Fraction

from ..errors import InputError
from .claims import (  # noqa: F401 (the fields' reader, shared with the fast checker; re-exported)
    CUT_FIELDS,
    END,
    LEAF,
    MAX_CUTS,
    MAX_DIGITS,
    MAX_HOOD,
    MAX_NODES,
    MAX_TASKS,
    OPTIONAL,
    REQUIRED,
    START,
    TREE,
    Branch,
    Claim,
    Cut,
    Long,
    LongInteger,
    Tree,
    parse,
    read,
)

SHRINK = 1 - Fraction(1, 10**12)  # relative trust in the matrix entries
MAX_UNITS = 2_000_000  # grains of resource per route (the completion table's layers)
MAX_LABELS = 16_000_000  # labels created (the m = 2 MTSPLib certificates take 4-8 million, under 1 GB;
# eil76 m = 3's proof 14.4 million, 1.5 GB)
MAX_MEMORIES = 2**18  # sum over the tasks of 2^(|N_j| - 1) (the shipped certificates: at most 140,416)
MAX_TABLE = 5_000_000  # entries of one completion table, (grains + 1) x tasks (the shipped: <= 1.2 million)
MAX_TREE_TABLE = 50_000_000  # the same, summed over the leaves of a proof tree (the shipped: <= 2.3 million)
TOLERANCE = Fraction(1, 10**6)  # a route keeps a flight limit L iff its length is <= L (1 + TOLERANCE)
INF = 2**62  # "no walk" in the completion tables


@dataclass(frozen=True)
class Verdict:
    proved: bool
    reason: str  # what was shown, or what failed
    witness: tuple[int, ...] | None = None  # a relaxed route (task positions) too cheap for the claim


def matrix_digest(matrix) -> str:
    """sha256 of the matrix as little-endian float64, row after row (the certificate's `matrix`)."""
    import numpy as np  # only to lay the matrix out as bytes

    return hashlib.sha256(np.ascontiguousarray(matrix, dtype="<f8").tobytes()).hexdigest()


def verify(
    problem,
    claim: Claim | Tree,
    source="certificate",
    n_uavs: int | None = None,
    max_labels: int | None = None,
) -> Verdict:
    """Judge the claim (or every leaf of the proof tree) on this problem. InputError when it does not fit
    the problem (another matrix, fleet or task count) or is beyond this checker (more than `max_labels`
    labels in a leaf, default MAX_LABELS); a Verdict otherwise."""
    if n_uavs is not None and claim.n_uavs != n_uavs:
        raise InputError(source, "n_uavs", f"the certificate is for N_v = {claim.n_uavs}, not {n_uavs}")
    if getattr(problem, "dynamic", False):
        raise InputError(source, "", "bound certificates are for static missions (f2 in metres)")
    if claim.matrix != matrix_digest(problem.matrix):
        raise InputError(source, "matrix", "computed on another cost matrix (another instance or model)")
    if len(problem.tasks) > MAX_TASKS:
        raise InputError(source, "pi", f"{len(problem.tasks)} tasks: this checker takes at most {MAX_TASKS}")
    if isinstance(claim, Claim):
        return _lagrangian(problem, claim, frozenset(), source, max_labels)
    total = 0  # every leaf's size, before any leaf is judged
    for k, node in enumerate(claim.nodes):
        if isinstance(node, Claim):
            total += _size(problem, node, f"{source} tree[{k}]")
    if total > MAX_TREE_TABLE:
        raise InputError(source, "tree", f"completion tables of {total} entries over its leaves: this "
                         f"checker takes at most {MAX_TREE_TABLE}")  # fmt: skip
    return _walk(problem, claim, source, max_labels)


def route_limit(problem, bound: Fraction) -> Fraction:
    """T' = min(T, L (1 + TOLERANCE)) exactly, L the flight limit as a distance (module docstring)."""
    cap = problem.max_route_length
    return bound if cap is None else min(bound, Fraction(cap) * (1 + TOLERANCE))


def _size(problem, claim: Claim, source) -> int:
    """The entries of the claim's completion table, once its grains, its table and its ng memories are
    within this checker's limits (InputError otherwise): computed from the fields alone."""
    m = len(problem.tasks)
    grains = math.floor(route_limit(problem, claim.bound) / claim.delta) // claim.grain
    if grains > MAX_UNITS:
        raise InputError(source, "grain", f"{grains} grains per route: this checker takes at most "
                         f"{MAX_UNITS} (a coarser delta or grain)")  # fmt: skip
    entries = (grains + 1) * m
    if entries > MAX_TABLE:
        raise InputError(source, "grain", f"a completion table of {entries} entries ({grains + 1} layers x "
                         f"{m} tasks, {24 * entries / 2**30:.1f} GiB and more): this checker takes at most "
                         f"{MAX_TABLE} (a coarser delta or grain)")  # fmt: skip
    memories = sum(1 << (len(row) - 1) for row in claim.ng) if claim.ng else m
    if memories > MAX_MEMORIES:
        raise InputError(source, "ng", f"{memories} ng memories (the sum of 2^(|N_j| - 1) over the tasks): "
                         f"this checker takes at most {MAX_MEMORIES} (narrower neighbourhoods)")  # fmt: skip
    return entries


def _lagrangian(problem, claim: Claim, removed: frozenset, source, max_labels) -> Verdict:
    """L(pi, sigma) > the claim's target over the relaxed routes that fly no arc in `removed`."""
    tasks = list(problem.tasks)
    if len(claim.pi) != len(tasks):
        raise InputError(source, "pi", f"{len(claim.pi)} duals for a mission of {len(tasks)} tasks")
    _size(problem, claim, source)  # refused here if beyond the checker
    units = math.floor(route_limit(problem, claim.bound) / claim.delta)
    d = _Floored(problem.matrix.tolist(), problem.start, problem.end, tasks, claim.unit, claim.delta, units,
                 claim.grain, removed)  # fmt: skip
    if d.zero_step is not None:
        a, b = d.zero_step
        return Verdict(False, f"delta is too coarse: task {a} -> task {b} takes less than one grain of "
                       f"{claim.grain} resource units")  # fmt: skip
    hoods = claim.ng or tuple((j,) for j in range(len(tasks)))
    duals = sum(claim.pi) + sum(cut.dual for cut in claim.cuts)
    target = claim.target * claim.unit - duals  # claim: N_v min > target
    cutoff = math.floor(target / claim.n_uavs)  # a route of reduced cost <= cutoff refutes the claim
    best, witness = least_reduced_cost(d, claim.pi, hoods, cutoff, source, claim.cuts, max_labels)
    kind = "ng-routes" if claim.ng else "q-routes"
    what = "N_v T" if claim.f1 is None else "F"
    if best <= cutoff:
        value = duals + claim.n_uavs * best
        return Verdict(False, f"L(pi) = {value} <= {what} unit = {claim.target * claim.unit}"
                       f" (a {kind[:-1]} of reduced cost {best})", witness)  # fmt: skip
    cuts = f", with {len(claim.cuts)} subset-row cuts" if claim.cuts else ""
    return Verdict(True, f"L(pi) > {what} over the {kind} within {units} units of {claim.delta} m{cuts}")


def _walk(problem, tree: Tree, source, max_labels) -> Verdict:
    """Every solution with f2 <= T (with f1 <= N_v T) follows one path from the root: at a branch on the
    arc (i, j) it either does not fly it, or flies it and then no other arc out of task i nor into task
    j, as it visits each task once (eqs. 4, 5). Each leaf shows that no solution on its path exists."""
    m, c = len(problem.tasks), problem.matrix.tolist()
    limit = route_limit(problem, tree.bound)
    places = [problem.start, *problem.tasks]  # tail -1 (START) is the start, head -1 (END) the end
    ends = [problem.end, *problem.tasks]
    stack, leaves = [(0, frozenset(), frozenset())], 0  # node, removed arcs, flown arcs
    while stack:
        k, removed, flown = stack.pop()
        node = tree.nodes[k]
        field = f"tree[{k}]"
        if isinstance(node, Branch):
            i, j = node.arc
            if max(i, j) >= m:
                raise InputError(source, f"{field}.arc", f"task positions 0..{m - 1} are needed")
            others = set()
            if i != START:
                others |= {(i, b) for b in range(END, m) if b != j}
            if j != END:
                others |= {(a, j) for a in range(START, m) if a != i}
            stack.append((node.without, removed | {node.arc}, flown))
            stack.append((node.with_, removed | others, flown | {node.arc}))
            continue
        leaves += 1
        if isinstance(node, Long):
            if max(node.route, default=-1) >= m:
                raise InputError(source, f"{field}.route", f"task positions 0..{m - 1} are needed")
            arcs = list(zip((START, *node.route), (*node.route, END)))
            for a, b in arcs:
                if (a, b) not in flown:
                    return Verdict(False, f"{field}: the route's arc ({a}, {b}) is not flown on its branch")
            legs = [c[places[a + 1]][ends[b + 1]] for a, b in arcs]
            if all(math.isfinite(x) for x in legs) and not sum(Fraction(x) for x in legs) * SHRINK > limit:
                return Verdict(False, f"{field}: the route is not longer than T' = {limit}")
            continue
        verdict = _lagrangian(problem, node, removed, f"{source} {field}", max_labels)
        if not verdict.proved:
            return Verdict(False, f"{field}: {verdict.reason}", verdict.witness)
    what = "N_v T" if tree.f1 is None else "F"
    return Verdict(True, f"each of the {leaves} leaves of the proof tree holds (L(pi) > {what} or a route "
                   "longer than T')")  # fmt: skip


class _Floored:
    """The matrix floored for one (unit, delta): costs c and resources r between task positions
    0..m-1, from the start (cs, rs) and to the end (ce, re); None where the matrix has no finite entry or
    the arc is `removed` (pairs of task positions, START as the tail, END as the head).
    R = `units`; the completion table counts whole grains of `grain` units."""

    def __init__(self, c, s, e, tasks, unit, delta, units, grain=1, removed=frozenset()):
        def floors(x, arc=None):
            if not math.isfinite(x) or x < 0 or arc in removed:
                return None, None
            y = Fraction(x) * SHRINK
            return math.floor(y * unit), math.floor(y / delta)

        self.m, self.units, self.grain = len(tasks), units, grain
        self.c, self.r, self.zero_step = [], [], None
        for j, a in enumerate(tasks):
            row = [floors(c[a][b], (j, k)) for k, b in enumerate(tasks)]
            self.c.append([x[0] for x in row])
            self.r.append([x[1] for x in row])
        for j in range(self.m):
            for k in range(self.m):
                if j != k and self.r[j][k] is not None and self.r[j][k] < grain and self.zero_step is None:
                    self.zero_step = (j, k)
        self.cs, self.rs = zip(*(floors(c[s][b], (START, k)) for k, b in enumerate(tasks)))
        self.ce, self.re = zip(*(floors(c[a][e], (j, END)) for j, a in enumerate(tasks)))
        self.idle = floors(c[s][e], (START, END))[0]


class _Layers:
    """A table's layers as Python lists, each converted when first read: the labels read few of them."""

    def __init__(self, table):
        self.table, self.rows = table, {}

    def __getitem__(self, layer: int) -> list:
        row = self.rows.get(layer)
        if row is None:
            row = self.rows[layer] = self.table[layer].tolist()
        return row


def _completion_bounds(d: _Floored, pi):
    """(b1, s1, b2): for every number of grains rho <= R // grain and task j, the least reduced cost b1
    of a walk j -> ... -> end without 2-cycles within rho grains (pi_j not counted), its first step s1
    (a task, or m for the end), and the least b2 of those whose first step is not s1 (INF: none). Then
    the least completion of a label at j whose predecessor is p is b1 if s1 != p, else b2. By the recurrence
    b(rho, j | not q) = min(c(j, end) if r(j, end) <= rho, min over k != j, q of
    c(j, k) - pi_k + b(rho - r(j, k), k | not j)), layer after layer (every step takes >= 1 unit). numpy
    int64 tables: the only place numpy computes, on integers bounded beforehand (every entry lies within
    (R + 2) (max |c| + max |pi|) < INF / 4 in absolute value, checked with Python integers)."""
    import numpy as np

    m, units, g = d.m, d.units // d.grain, d.grain
    big = max([abs(p) for p in pi] + [abs(x) for row in d.c for x in row if x is not None]
              + [abs(x) for x in d.ce if x is not None])  # fmt: skip
    if (units + 2) * 2 * big >= INF // 4:
        return None
    # a step of more than R units is in no walk: absent, so no resource beyond R reaches an int64 table
    absent = np.array([[x is None or x > d.units for x in row] for row in d.r]) | np.eye(m, dtype=bool)
    r = np.array([[0 if x is None or x > d.units else x // g for x in row] for row in d.r], dtype=np.int64)
    w = np.array([[0 if x is None else x for x in row] for row in d.c], dtype=np.int64)
    w = w - np.array(pi, dtype=np.int64)[None, :]  # step j -> k: c(j, k) - pi_k
    ce = np.array([INF if x is None else x for x in d.ce], dtype=np.int64)
    re = np.array([units + 1 if x is None or x > d.units else x // g for x in d.re], dtype=np.int64)
    b1 = np.full((units + 1, m), INF, dtype=np.int64)
    s1 = np.full((units + 1, m), -2, dtype=np.int64)
    b2 = np.full((units + 1, m), INF, dtype=np.int64)
    step = int(r[~absent].min(initial=units + 1))  # every layer needs only layers >= step below it
    size = max(1, min(step, 2_000_000 // (m * m + 1)))  # layers computed at once
    cols = np.arange(m)[None, None, :]
    rows = np.arange(m)[None, :, None]
    for lo in range(0, units + 1, size):
        rho = np.arange(lo, min(lo + size, units + 1))[:, None, None]
        back = rho - r[None]  # (layers, j, k): below lo, so already final
        ok = ~absent[None] & (back >= 0)
        back = np.where(ok, back, 0)
        after = np.where(s1[back, cols] != rows, b1[back, cols], b2[back, cols])  # at k, not back to j
        cand = np.where(ok & (after < INF), w[None] + after, INF)
        end = np.where(re[None, :] <= rho[:, :, 0], ce[None, :], INF)  # column m: the end
        cand = np.concatenate([cand, end[:, :, None]], axis=2)
        first = np.argmin(cand, axis=2)
        best = np.take_along_axis(cand, first[:, :, None], axis=2)[:, :, 0]
        np.put_along_axis(cand, first[:, :, None], INF, axis=2)
        layers = slice(lo, lo + len(rho))
        b1[layers], s1[layers], b2[layers] = best, np.where(best < INF, first, -2), cand.min(axis=2)
    return b1, s1, b2


def least_reduced_cost(
    d: _Floored, pi, hoods, cutoff=None, source="certificate", cuts=(), max_labels: int | None = None
):
    """(the least reduced cost c_r - sum pi a_r - sum sigma alpha_r over the relaxed routes and the idle
    route, exact when it is <= `cutoff` (None: always), else some value > `cutoff`; the cheapest route
    found as task positions, None for the idle route). Raises InputError past `max_labels` labels (None:
    MAX_LABELS)."""
    m, units, max_labels = d.m, d.units, MAX_LABELS if max_labels is None else max_labels
    tables = _completion_bounds(d, pi)
    hood = [0] * m  # N_j as a bit mask of task positions
    for j, row in enumerate(hoods):
        for t in row:
            hood[j] |= 1 << t
    remembers = [0] * m  # at task k: the cuts whose memory holds k (a bit mask of cuts)
    counts = [[] for _ in range(m)]  # at task k: the cuts whose tasks hold k
    for c, cut in enumerate(cuts):
        for t in cut.memory:
            remembers[t] |= 1 << c
        for t in cut.tasks:
            counts[t].append(c)

    def visit(counters, k):
        """(counters, penalty) on visiting task k: a counter drops to 0 outside its memory, goes up at
        its tasks, and pays -sigma on reaching 2 (then back to 0)."""
        counters &= remembers[k]
        paid = 0
        for c in counts[k]:
            if (counters >> c) & 1:
                paid -= cuts[c].dual
            counters ^= 1 << c
        return counters, paid

    charge = [-cut.dual for cut in cuts]

    def owed(counters):
        """What the cuts whose counter is set in `counters` may still charge (rule 1's P)."""
        total = 0
        while counters:
            low = counters & -counters
            total += charge[low.bit_length() - 1]
            counters ^= low
        return total

    bar = d.idle if d.idle is not None else math.inf  # the best closed value so far
    best_route = None
    if cutoff is not None:
        bar = min(bar, cutoff + 1)

    # rule 2's bound on every completion from task j after `pred` within the units left: b1 if s1 != pred
    # else b2 at the layer (units - u) // grain; Python lists, cheaper to index one entry of than numpy
    none = [[-math.inf] * m]  # no table (values too large for it): one layer of -inf, rule 2 is off
    b1, s1, b2 = (none, [[-1] * m], none) if tables is None else (_Layers(t) for t in tables)
    grain = d.grain if tables is not None else units + 1

    # from task j: (resource, k, c(j, k) - pi_k) for every step, least resource first
    steps = [sorted((d.r[j][k], k, d.c[j][k] - pi[k]) for k in range(m) if k != j and d.r[j][k] is not None)
             for j in range(m)]  # fmt: skip
    heap = []  # labels (u, number, v, j, memory, predecessor, counters, parent), least u first
    for j in range(m):
        if d.rs[j] is not None and d.rs[j] <= units:
            counters, paid = visit(0, j)
            heap.append((d.rs[j], len(heap), d.cs[j] - pi[j] + paid, j, 1 << j, -1, counters, None))
    heapq.heapify(heap)
    created = len(heap)
    kept = [{} for _ in range(m)]  # at task j: forbidden set -> least v + P_A taken (rule 1, every cut set)
    # with cuts: at task j, forbidden set -> the labels taken, as (v, counters) in order of v (rule 1 exactly)
    taken = [{} for _ in range(m)]
    while heap:
        label = heapq.heappop(heap)
        u, _, v, j, memory, pred, counters, _ = label
        forbidden = memory | (1 << pred if pred >= 0 else 0)
        if _dominated(kept[j], forbidden, v) or (
            cuts and _dominated_by_cuts(taken[j], forbidden, v, counters, owed)
        ):
            continue
        kept[j][forbidden] = min(kept[j].get(forbidden, math.inf), v + owed(counters))
        if cuts:
            bisect.insort(taken[j].setdefault(forbidden, []), (v, counters))
        rho = (units - u) // grain
        rest = b1[rho][j] if s1[rho][j] != pred else b2[rho][j]
        if rest >= INF or v + rest >= bar:
            continue  # rule 2
        if d.re[j] is not None and u + d.re[j] <= units and v + d.ce[j] < bar:
            bar, best_route = v + d.ce[j], label
        for r, k, w in steps[j]:
            u2 = u + r
            if u2 > units:
                break  # the steps after it take no fewer units
            if (forbidden >> k) & 1:
                continue
            rho = (units - u2) // grain
            rest = b1[rho][k] if s1[rho][k] != j else b2[rho][k]
            if rest >= INF or v + w + rest >= bar:
                continue  # rule 2 before the cuts' penalty, which is >= 0 and only raises v
            counters2, paid = visit(counters, k)
            v2, memory2 = v + w + paid, (memory & hood[k]) | (1 << k)
            forbidden2 = memory2 | 1 << j
            if (
                v2 + rest >= bar
                or _dominated(kept[k], forbidden2, v2)
                or (cuts and _dominated_by_cuts(taken[k], forbidden2, v2, counters2, owed))
            ):
                continue  # the same two rules, applied early
            created += 1
            if created > max_labels:
                raise InputError(source, "", f"too big for the checker: more than {max_labels} labels")
            heapq.heappush(heap, (u2, created, v2, k, memory2, j, counters2, label))
    route = []
    while best_route is not None:
        route.append(best_route[3])
        best_route = best_route[7]
    return bar, tuple(route[::-1]) or None


def _dominated(seen: dict, forbidden: int, v: int) -> bool:
    """Rule 1 with every cut set in a label charged: a label taken before at this task with a subset of
    `forbidden` and v_A + P_A <= v (P_A >= P_AB)."""
    if len(seen) < 1 << forbidden.bit_count():
        return any(s & ~forbidden == 0 and w <= v for s, w in seen.items())
    sub = forbidden
    while True:
        if seen.get(sub, math.inf) <= v:
            return True
        if sub == 0:
            return False
        sub = (sub - 1) & forbidden


def _dominated_by_cuts(seen: dict, forbidden: int, v: int, counters: int, owed) -> bool:
    """Rule 1 exactly: a label taken before at this task with a subset of `forbidden` and v_A + P_AB <= v,
    P_AB over the cuts set in its counters and not in `counters`."""

    def below(labels) -> bool:  # labels in order of v: the first dearer than v ends the look
        for w, c in labels:
            if w > v:
                return False
            if w + owed(c & ~counters) <= v:
                return True
        return False

    if len(seen) < 1 << forbidden.bit_count():
        return any(s & ~forbidden == 0 and below(labels) for s, labels in seen.items())
    sub = forbidden
    while True:
        if sub in seen and below(seen[sub]):
            return True
        if sub == 0:
            return False
        sub = (sub - 1) & forbidden
