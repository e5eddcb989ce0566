"""The solver contract: `Solver(**params).solve(problem, n_uavs, objective, budget, seed) -> SolveResult`.

A solver module subclasses `Solver`, implements `_solve`, and adds one line to `solvers.registry`.
`solve` seeds the one random generator of the run, times the solver and stamps `wall_time`. One-off
costs of a process (numba compiling or loading its cache, a library's first start) are paid by `setup`,
once per solver class and process, on a tiny problem, and reported apart as `setup_time`.
"""

from __future__ import annotations

import itertools
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .instance import MAX_UAVS
from .problem import Problem, Route

MAX_SECONDS = 7 * 86400.0  # a week: longer budgets are typos (and overflow timers)
OBJECTIVES = ("sum", "max")  # f1 (eq. 2) or f2 (eq. 3)
STATUSES = ("optimal", "feasible", "timeout", "infeasible", "no_solution", "error")
# infeasible: proved that no solution exists (an exact solver, or a waypoint whose round trip alone breaks
# the flight-time limit); no_solution: a heuristic found none within its budget, which proves nothing


def check_param(solver: str, field: str, value, lo: float, hi: float, integer: bool = False) -> None:
    """A solver parameter within [lo, hi] (an int if `integer`), else one line naming it: bounded above as
    well as below, so that no value reaches arithmetic that overflows or work that never ends."""
    number = isinstance(value, int) if integer else isinstance(value, int | float)
    if isinstance(value, bool) or not number or not lo <= value <= hi:
        what = "an integer" if integer else "a number"
        raise InputError(solver, field, f"must be {what} in [{lo:g}, {hi:g}], got {value!r}")


@dataclass(frozen=True)
class Budget:
    time_limit: float | None = None  # wall seconds
    iterations: int | None = None


@dataclass
class SolveResult:
    routes: list[Route]  # one per UAV, waypoint indices, start depot to end depot
    status: str
    f1: float | None = None  # what the solver claims; the validator recomputes both
    f2: float | None = None
    bound: float | None = None  # proven lower bound on the objective, if the solver has one
    history: list[tuple[float, float, float]] = field(default_factory=list)  # (seconds, f1, f2) improvements
    archive: list[list[Route]] = field(default_factory=list)  # non-dominated solutions, if any
    wall_time: float = 0.0  # seconds in the solver, setup excluded
    setup_time: float = 0.0  # one-off seconds this process paid before the solve (0 once set up)
    info: dict = field(default_factory=dict)


class Solver(ABC):
    name: str = ""
    # What a solver may claim, declared by its class (exact solvers set both): `optimal` and a `bound` only
    # with proves_optimality, `infeasible` only with proves_infeasibility; `solve` demotes the rest
    proves_optimality = False
    proves_infeasibility = False
    time_dependent = False  # solves dynamic missions itself; else `solve` gives it static variants

    def solve(
        self, problem: Problem, n_uavs: int, objective: str = "sum", budget: Budget = Budget(), seed: int = 0
    ) -> SolveResult:
        if objective not in OBJECTIVES:
            raise InputError("--objective", "objective", f"unknown objective {objective!r} (known: sum, max)")
        if (
            isinstance(n_uavs, bool)
            or not isinstance(n_uavs, int | np.integer)
            or not 1 <= n_uavs <= MAX_UAVS
        ):
            raise InputError(
                "--uavs", "n_uavs", f"fleet size must be an integer in [1, {MAX_UAVS}], got {n_uavs!r}"
            )
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise InputError("--seed", "seed", f"must be an integer >= 0, got {seed!r}")
        setup_time = self.setup(problem.dynamic and self.time_dependent)
        rng = np.random.default_rng(seed)
        t0 = time.perf_counter()
        unreachable = _beyond_the_limit(problem)
        free = not problem.tasks or (not problem.dynamic and _all_at_one_point(problem))
        if unreachable is not None:  # checkable directly: no solver needs to search
            result = SolveResult([], "infeasible", info={"reason": unreachable})
        elif free:  # nothing to visit, or nothing costs: the harness answers (its own proof)
            result = _free_solution(problem, n_uavs, objective)
        elif problem.dynamic and not self.time_dependent:
            result = self._solve_static(problem, n_uavs, objective, budget, rng)
        else:
            result = self._solve(problem, n_uavs, objective, budget, rng)
        result.wall_time = time.perf_counter() - t0
        result.setup_time = setup_time
        if problem.dynamic:  # the SIPP answers found, for the next process (`TimedLegs.save_memo`)
            problem.timed.save_memo()
        if unreachable is None and not free:
            _earned_status(self, result)
        _honest_status(problem, n_uavs, result)
        return result

    def _solve_static(self, problem, n_uavs, objective, budget, rng) -> SolveResult:
        """A solver without time-dependent legs on a dynamic mission: it solves the static mission with
        every dynamic obstacle present at all times (where it is at t = 0) and with every one absent, each
        on half the budget; both answers are flown in the moving world (`Problem.fly`: re-timed by SIPP,
        hovering where needed) and the better by the objective is kept. Its status can then be at most
        `feasible`: optimal for a static variant proves nothing about the moving world."""
        half = Budget(None if budget.time_limit is None else budget.time_limit / 2, budget.iterations)
        results, flown = {}, {}
        for name, variant in static_variants(problem).items():
            r = self._solve(variant, n_uavs, objective, half, rng)
            results[name] = r
            if r.routes:
                flown[name] = problem.objectives(r.routes)
        info = {"static_variants": {k: list(v) for k, v in flown.items()}}
        if not flown:
            first = next(iter(results.values()))
            return SolveResult([], first.status, info={**first.info, **info})
        fits = {k for k in flown if not any(map(problem.violation, results[k].routes))}
        key = (
            (lambda k: (k not in fits, flown[k]))
            if objective == "sum"
            else (lambda k: (k not in fits, flown[k][::-1]))
        )
        best = min(flown, key=key)  # routes that keep the limits when flown first
        r = results[best]
        r.f1, r.f2 = flown[best]
        r.status, r.bound, r.archive = "feasible", None, [a for a in r.archive if a]
        r.history = []  # the solver's own history is in metres of a static variant
        r.info.update(info, static_variant=best)
        return r

    def data_params(self) -> dict[str, object]:
        """The parameters whose values are data about one mission (routes given as a start), by name: what
        `check_data` checks. None by default."""
        return {}

    def check_data(self, problem: Problem, n_uavs: int) -> None:
        """Check the data-valued parameters against `problem` for `n_uavs` UAVs, on each mission `_solve`
        plans on (a dynamic mission's static variants, for a solver without time-dependent legs), by the
        check its solve makes (`_check_data`): an `InputError` whose field names the parameter. An
        experiment calls it for every instance and fleet size before any job runs."""
        if not self.data_params():
            return
        if not problem.dynamic or self.time_dependent:
            self._check_data(problem, n_uavs)
            return
        for kind, variant in static_variants(problem).items():
            try:
                self._check_data(variant, n_uavs)
            except InputError as e:
                where = f"{e.reason} (in the static variant with every dynamic obstacle {kind})"
                raise InputError(e.source, e.field, where) from None

    def _check_data(self, problem: Problem, n_uavs: int) -> None:
        """`check_data` on one mission that `_solve` plans on: overridden by a solver with data-valued
        parameters."""
        return None

    def setup(self, dynamic: bool = False) -> float:
        """Pay this process's one-off costs for the solver class by solving a tiny problem once (a tiny
        dynamic mission too, when it is to solve one: numba compiles its code in time apart); the
        seconds it took, 0.0 when already done."""
        cls, t0 = type(self), time.perf_counter()
        wanted = ("static", "dynamic") if dynamic else ("static",)
        kinds = [k for k in wanted if k not in cls.__dict__.get("_set_up", ())]
        for kind in kinds:
            cls._set_up = (*cls.__dict__.get("_set_up", ()), kind)
            problem = _tiny_dynamic() if kind == "dynamic" else _tiny()
            try:
                self._solve(
                    problem, 2, "max", Budget(time_limit=0.01, iterations=2), np.random.default_rng(0)
                )
            except InputError:  # a parameter made for the user's mission (warm_start routes): compiled anyway
                pass
            if kind == "dynamic":  # a search from Python too (the flights of the results): the box is on
                for a, b in itertools.permutations(range(problem.n), 2):  # some leg when it blinks
                    problem.timed.leg(a, b, 1.0)
        return time.perf_counter() - t0 if kinds else 0.0

    @abstractmethod
    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult: ...


def idle_routes(problem: Problem, n_uavs: int) -> list[Route]:
    return [[problem.start, problem.end] for _ in range(n_uavs)]


def static_variants(problem: Problem) -> dict[str, Problem]:
    """The static missions a solver without time-dependent legs can plan on: `absent` (the free world:
    static obstacles only) and `present` (every dynamic obstacle present at all times where it is at
    t = 0; left out when it cuts a waypoint off)."""
    from dataclasses import replace

    inst = problem.instance
    out = {"absent": Problem(replace(inst, dynamic=()), problem.costs, problem.balance)}
    frozen = tuple(d.at(0.0) for d in inst.dynamic)
    try:
        out["present"] = Problem.from_instance(replace(inst, obstacles=inst.obstacles + frozen, dynamic=()),
                                               balance=problem.balance)  # fmt: skip
    except InputError:
        pass
    return out


def _all_at_one_point(problem: Problem) -> bool:
    """Every leg between the depots and the tasks costs 0 (all waypoints at one point): then every
    solution has f1 = f2 = 0."""
    nodes = [problem.start, *problem.tasks, problem.end]
    return not problem.matrix[np.ix_(nodes, nodes)].any()


def free_front(problem: Problem, n_uavs: int) -> list[tuple[float, float, list[Route]]] | None:
    """The exact front where no search is needed (nothing to visit, or every leg costs 0 on a static
    mission): its one point (f1, f2, routes); None otherwise."""
    if problem.tasks and (problem.dynamic or not _all_at_one_point(problem)):
        return None
    r = _free_solution(problem, n_uavs, "sum")
    return [(r.f1, r.f2, r.routes)]


def _free_solution(problem: Problem, n_uavs: int, objective: str) -> SolveResult:
    """The optimum where no solver needs to search: with nothing to visit every UAV flies start -> end (the
    only solution there is); where every leg costs 0, UAV 1 takes every task and the others stay idle
    (f1 = f2 = 0, as no cost is negative)."""
    routes = idle_routes(problem, n_uavs)
    if problem.tasks:
        routes[0] = [problem.start, *problem.tasks, problem.end]
    f1, f2 = problem.objectives(routes)
    return SolveResult(routes, "optimal", f1, f2, bound=f1 if objective == "sum" else f2, archive=[routes])


def _beyond_the_limit(problem: Problem) -> str | None:
    """Why no solution can exist, when one waypoint's round trip start -> k -> end alone breaks the
    flight-time limit (`Problem.route_cap`); None otherwise."""
    limit, c = problem.max_route_length, problem.matrix
    if limit is None:
        return None
    for k in problem.tasks:
        trip = c[problem.start, k] + c[k, problem.end]
        if trip > problem.route_cap:
            return (f"waypoint {problem.ids[k]}: its round trip alone ({trip:.6g} m) exceeds the flight-time "
                    f"limit ({limit:.6g} m)")  # fmt: skip
    return None


def _earned_status(solver: Solver, result: SolveResult) -> None:
    """A solver's claims count only as far as its class declares that it proves them: an unearned
    `optimal` is stored as `feasible`, an unearned bound is dropped, an unearned `infeasible` is
    `no_solution` (or `feasible` with routes), and so is a `timeout` without routes (a search that found
    nothing proves nothing); `info["status_note"]` says what was demoted and why. A status outside
    STATUSES is an error of the solver."""
    name = solver.name or type(solver).__name__
    notes = []
    if result.status not in STATUSES:
        notes.append(f"{name} returned the unknown status {result.status!r}")
        result.status, result.routes = "error", []
    if not solver.proves_optimality:
        if result.status == "optimal":
            notes.append(f"{name} claimed optimal, but does not declare proves_optimality")
            result.status = "feasible"
        if result.bound is not None:
            notes.append(f"{name} claimed a bound, but does not declare proves_optimality")
            result.bound = None
    if not solver.proves_infeasibility:
        if result.status == "infeasible":
            notes.append(f"{name} claimed infeasible, but does not declare proves_infeasibility")
            result.status = "feasible" if result.routes else "no_solution"
        elif result.status == "timeout" and not result.routes:  # a search that found nothing
            result.status = "no_solution"
    if notes:
        result.info["status_note"] = "; ".join(notes)


def _honest_status(problem: Problem, n_uavs: int, result: SolveResult) -> None:
    """No solver may call routes feasible that break the flight-time limit or eq. 9: such routes are no
    solution (and prove nothing)."""
    if result.status not in ("optimal", "feasible") or not result.routes:
        return
    lengths = [problem.route_length(r) for r in result.routes]
    broken = next(filter(None, map(problem.violation, result.routes)), None)
    if broken is not None:  # the validator's tolerance
        reason = f"a route breaks a limit: {broken}"
    elif problem.balance and sum(lengths) < n_uavs / 2 * max(lengths) * (1 - 1e-6):
        reason = "the routes break eq. 9 (f1 >= N_v / 2 * f2)"
    else:
        return
    result.status = "no_solution"
    result.info["reason"] = "; ".join(filter(None, [result.info.get("reason"), reason]))


_TINY_XY = np.array([[0.0, 0.0], [1.0, 2.0], [2.0, 0.0], [3.0, 2.0], [4.0, 0.0]])


def _tiny() -> Problem:
    """Five waypoints in a zigzag, start != end: the warm-up problem of `Solver.setup`."""
    from .instance import Fleet, Instance

    inst = Instance(name="setup", ids=(1, 2, 3, 4, 5), xy=_TINY_XY, start=0, end=4, fleet=Fleet((2,)))
    return Problem.from_instance(inst, cache=False)


def _tiny_dynamic() -> Problem:
    """The same waypoints on a 1-m grid with one blinking box between them: the dynamic warm-up."""
    import shapely

    from .instance import Fleet, Instance, Schedule

    box = Schedule(shapely.box(1.8, 0.8, 2.2, 1.2), active=((0.5, 1.5),))
    inst = Instance(name="setup-dynamic", ids=(1, 2, 3, 4, 5), xy=_TINY_XY, start=0, end=4, fleet=Fleet((2,)),
                    model="grid", bounds=(0.0, 0.0, 4.0, 2.0), dynamic=(box,))  # fmt: skip
    return Problem.from_instance(inst, cache=False)
