"""`pyvrp`: PyVRP's hybrid genetic search (MIT licence) on the harness's cost matrix.

The UAVs are one vehicle type with `num_available = N_v`, its own start and end depots (one depot for
closed tours), and every leg an explicit edge: the matrix in integer units of 1 / `scale` m (PyVRP needs
integers); the harness rescores the routes from the real matrix.
- `sum`: PyVRP's native objective, total distance. PyVRP counts an unused vehicle as 0, where an idle UAV
  flies start -> end. With start != end, so that the objectives agree, every vehicle must take one of N_v
  dummy clients at the start depot (vehicle capacity 1, demand 1 for a dummy, 0 for a task; start ->
  dummy costs 0, a dummy's other arcs are the start depot's): a route start -> dummy -> tasks -> end costs
  its real length and an idle UAV start -> dummy -> end costs c(start, end). (Without them PyVRP sent one
  UAV everywhere on the seed map: f1 60.5 for an optimum of 50.6.)
- `max`: bisection on the vehicles' `max_distance`. A first solve without a cap gives an upper bound; then
  each probe caps every route at the middle of [lower, upper]: a feasible probe is a new upper bound (its
  own f2), an infeasible one raises the lower value (a heuristic's failure, not a proof). The lower value
  starts at the farthest single task, max_k c(start, k) + c(k, end), which no route through k can beat.
  Each probe gets an equal share of the budget (`probes`, default 8); every improvement is in the history.
- The flight-time limit is `max_distance` in both.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from .interface import MAX_SECONDS, Budget, Solver, SolveResult, check_param
from .problem import Problem

UNLIMITED = 2**62


class PyVrpSolver(Solver):
    name = "pyvrp"

    def __init__(self, scale: float = 1000.0, probes: int = 8, default_time_limit: float = 10.0):
        check_param(self.name, "scale", scale, 1e-3, 1e9)
        check_param(self.name, "probes", probes, 1, 1000, integer=True)
        check_param(self.name, "default_time_limit", default_time_limit, 1e-3, MAX_SECONDS)
        self.scale, self.probes, self.default_time_limit = float(scale), probes, float(default_time_limit)

    def _run(
        self, problem: Problem, n_uavs: int, cap: float, seconds: float, seed: int
    ) -> list[list[int]] | None:
        """One PyVRP solve with every route capped at `cap` metres; routes (waypoint indices) or None."""
        from pyvrp import Model
        from pyvrp.stop import MaxRuntime

        unit = min(self.scale, 2.0**60 / max(float(problem.matrix.sum()), 1.0))  # `big` below fits int64
        xy, c = problem.instance.xy, np.rint(problem.matrix * unit).astype(np.int64)
        s, e = problem.start, problem.end
        ends = [s] if s == e else [s, e]  # PyVRP numbers depots first, then clients
        node = [*ends, *problem.tasks] + [-1] * (n_uavs if s != e else 0)  # -1: a dummy at the start depot
        model = Model()
        where = [
            model.add_location(float(xy[s if k < 0 else k, 0]), float(xy[s if k < 0 else k, 1])) for k in node
        ]
        depots = [model.add_depot(where[i]) for i in range(len(ends))]
        for i in range(len(ends), len(node)):
            model.add_client(where[i], delivery=[int(node[i] < 0)])
        limit = UNLIMITED if not np.isfinite(cap) else int(np.floor(cap * unit + 1e-6))
        model.add_vehicle_type(
            num_available=n_uavs,
            capacity=[1],
            start_depot=depots[0],
            end_depot=depots[-1],
            max_distance=limit,
        )
        big = int(c.sum()) + 1  # an arc no good solution takes
        for i, a in enumerate(node):
            for j, b in enumerate(node):
                if (
                    i == j
                    or (j < len(ends) and b == s and s != e)
                    or (i == len(ends) - 1 and a == e and s != e)
                ):
                    continue  # nothing enters the start depot or leaves the end depot
                if b < 0:  # a dummy: only straight from the start depot, at no cost
                    d = 0 if i == 0 else big
                else:  # a dummy leaves as the start depot would
                    d = int(c[s if a < 0 else a, b])
                model.add_edge(where[i], where[j], distance=d)
        with warnings.catch_warnings():  # "struggles to find a feasible solution": the status says so
            warnings.simplefilter("ignore")
            best = model.solve(stop=MaxRuntime(max(seconds, 0.01)), seed=seed % 2**31, display=False).best
        if not best.is_feasible() or not best.is_complete():
            return None
        routes = [
            [s, *(k for k in (node[len(ends) + a.idx] for a in route if a.is_client()) if k >= 0), e]
            for route in best.routes()
        ]
        return routes + [[s, e]] * (n_uavs - len(routes))

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        t0 = time.perf_counter()
        seconds = budget.time_limit or self.default_time_limit
        limit = problem.route_cap if problem.route_cap is not None else np.inf
        seed = int(rng.integers(2**31 - 1))
        share = seconds if objective == "sum" else seconds / (self.probes + 1)
        best = self._run(problem, n_uavs, limit, share, seed)
        if best is None:
            return SolveResult(
                [], "no_solution", info={"reason": "PyVRP found no complete feasible solution"}
            )
        history = [(time.perf_counter() - t0, *problem.objectives(best))]
        if objective == "max":
            lo = problem.round_trip
            hi = problem.objectives(best)[1]
            for _ in range(self.probes):
                if hi - lo <= 1e-6 * hi or time.perf_counter() - t0 > seconds:
                    break
                mid = (lo + hi) / 2
                routes = self._run(problem, n_uavs, mid, share, seed)
                if routes is None:
                    lo = mid
                    continue
                f1, f2 = problem.objectives(routes)
                if f2 < hi:
                    best, hi = routes, f2
                    history.append((time.perf_counter() - t0, f1, f2))
                else:
                    lo = mid
        f1, f2 = problem.objectives(best)
        return SolveResult(best, "feasible", f1=f1, f2=f2, history=history)
