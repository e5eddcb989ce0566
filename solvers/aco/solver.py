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

from ..costs.sipp import no_legs
from ..errors import InputError
from ..greedy import greedy_routes
from ..interface import Budget, Solver, SolveResult, check_param
from ..problem import Problem
from ..timed_search import descend
from . import hooks
from .colony import _colony
from .local_search import ARCHIVE_TOL

PAPER = dict(n_groups=24, q0=0.9, q1=0.05, alpha1=1.0, alpha2=1.0, beta=2.0, p0=0.9, rho=0.5)  # Table 3

PAPER_ITERATIONS = 1000


CANDIDATES = 15  # candidate list length (Dorigo & Gambardella 1997 use 15)

CANDIDATES_FROM = 200  # tasks from which the lists are on by default (`make perf`'s candidate-list rows)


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
        fleet, dynamic = problem.instance.fleet, problem.dynamic
        hooks.progress_scale = 1 / problem.speed if dynamic else 1.0
        energy = dynamic and fleet.battery is not None
        hooks.scorer = _flown_scorer(problem) if energy else None
        hooks.descender = _descender(problem) if dynamic else None
        legs, scratch = problem.timed.compiled if dynamic else no_legs()
        tasks = np.asarray(problem.tasks, dtype=np.int64)
        init_rt = np.zeros((n_uavs, max(len(tasks), 1)), dtype=np.int64)
        init_cnt = np.array([len(r) - 2 for r in init], dtype=np.int64)
        for a, r in enumerate(init):
            init_rt[a, : len(r) - 2] = r[1:-1]
        limit = problem.route_cap  # the limit rule of `solvers.problem`, the validator's reading
        t_max = problem.time_cap
        if dynamic:  # an ant's clock x speed bounds its flight time, not its energy (the scorer's)
            limit = None if t_max is None else t_max * problem.speed
        t_cap = np.inf if t_max is None else t_max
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
