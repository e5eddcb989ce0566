"""`lkh`: LKH-3 (Helsgaun) through LKHpy, on the harness's cost matrix, min-sum or min-max mTSP.

Licences: the LKHpy wrapper is MIT; LKH-3 itself is free for academic and non-commercial use only. It is
an optional extra (`pip install 'uavbench[lkh]'`, which `make setup` installs).

LKH-3 has one depot, and LKHpy reads a cost matrix as symmetric. Distinct start and end depots (and any
asymmetric matrix) go in through the Jonker-Volgenant transformation, solved as a symmetric mTSP:
- every task k becomes two nodes k- and k+ joined by a fixed edge of cost 0 (in -> out); the edge
  {i+, j-} costs c(i, j) (leave i, enter j); same-sign edges cost `FORBIDDEN`. The depot D is one node:
  {D, k-} costs c(start, k) - c(start, end), {D, k+} costs c(k, end).
- a route D - a- a+ - b- b+ ... - z+ - D is start -> a -> b ... -> z -> end, read in either direction
  (the signs give the direction), and LKH counts it as its length minus c(start, end); an idle UAV is an
  empty tour, 0 to LKH and c(start, end) in f1. So LKH's min-sum is f1 - N_v c(start, end) and its
  min-max is f2 - c(start, end) (when no route through a task is shorter than c(start, end), as under
  the triangle inequality of shortest-path costs): both objectives are exact up to a constant.
- a closed, symmetric instance is given to LKH as it is (depot + tasks), where an idle UAV costs 0 = c(s, s).
Costs go in as integers (scaled; the harness rescores the routes from the real matrix).

`special` (default on) is LKH's SPECIAL parameter set, the one its guide gives for constrained
problems (special 5-opt moves, simple kicks): berlin52 m = 2 min-max reached the best known 4110.21 in
2.2 s with it and stalled at 4127.90 for 10 s without. Stopping: LKH's own rule, `runs` runs (default
10) of `max_trials` trials (default: the node count), or the time limit, whichever comes first. LKH's
time limit counts the process's user CPU seconds, checked between trials, so it is soft: on tiny
problems system time can make the wall time several times longer (a forced 1 s run on the seed map took
4.4 s); the default rule ends those in milliseconds. LKH calls `exit()` on input it rejects and keeps
state between calls, so each solve runs in a forked child process, killed at 2 x the budget + 10 s
(status `timeout`). LKHpy returns only the final tour: the history has one point. Not modelled: the
flight-time limit and eq. 9 (both refused with one line).
"""

from __future__ import annotations

import importlib.util
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from .errors import InputError
from .interface import MAX_SECONDS, Budget, Solver, SolveResult, check_param
from .problem import Problem

FORBIDDEN = 20_000_000  # an edge no tour takes; times LKH's PRECISION (100) it still fits an int32


class LkhSolver(Solver):
    name = "lkh"

    def __init__(
        self,
        scale: float = 1000.0,
        runs: int = 10,
        max_trials: int | None = None,
        special: bool = True,
        default_time_limit: float = 10.0,
    ):
        check_param(self.name, "scale", scale, 1e-3, 1e9)
        check_param(self.name, "runs", runs, 1, 10**6, integer=True)
        if max_trials is not None:
            check_param(self.name, "max_trials", max_trials, 1, 10**9, integer=True)
        check_param(self.name, "default_time_limit", default_time_limit, 1e-3, MAX_SECONDS)
        self.scale, self.runs, self.max_trials, self.special = float(scale), runs, max_trials, special
        self.default_time_limit = float(default_time_limit)

    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult:
        if importlib.util.find_spec("LKHpy") is None:
            raise InputError(
                self.name,
                "",
                "LKHpy is not installed: pip install 'uavbench[lkh]' (LKH-3 is for academic use)",
            )
        if problem.max_route_length is not None:
            raise InputError(
                self.name, "max_flight_time", "LKH-3's mTSP has no route-length limit: use pyvrp or ilp-*"
            )
        if problem.balance:
            raise InputError(self.name, "balance", "LKH-3 does not model eq. 9: use an ilp-* solver")
        t0 = time.perf_counter()
        seconds = budget.time_limit or self.default_time_limit
        weights, fixed, nodes = encode(problem, self.scale)
        params = {
            "SALESMEN": n_uavs,
            "MTSP_OBJECTIVE": "MINSUM" if objective == "sum" else "MINMAX",
            "MTSP_MIN_SIZE": 0,
            "RUNS": self.runs,
            **({"MAX_TRIALS": self.max_trials} if self.max_trials else {}),
            "TIME_LIMIT": seconds,
            "TOTAL_TIME_LIMIT": seconds,
            "SEED": int(rng.integers(1, 2**31 - 1)),  # 0 would mean "from the clock"
            "TRACE_LEVEL": 0,
            **({"SPECIAL": ""} if self.special else {}),
        }
        tour, reason = run_lkh(weights, fixed, params, hard_limit=2 * seconds + 10.0)
        if tour is None:
            status = "timeout" if reason.startswith("killed") else "error"
            return SolveResult([], status, info={"reason": reason})
        routes = decode(tour, nodes, problem, n_uavs)
        if routes is None:
            return SolveResult([], "error", info={"reason": "LKH-3 returned a tour that breaks a fixed edge"})
        f1, f2 = problem.objectives(routes)
        return SolveResult(routes, "feasible", f1=f1, f2=f2, history=[(time.perf_counter() - t0, f1, f2)])


def encode(problem: Problem, scale: float) -> tuple[np.ndarray, list[tuple[int, int]], np.ndarray]:
    """(symmetric integer weights, fixed edges (0-based), node -> (task or -1 for the depot, sign)).

    Sign +1 marks a k- node (entered from the previous waypoint), -1 a k+ node, 0 the depot or, in the
    direct form, a task that is both."""
    c, s, e, tasks = problem.matrix, problem.start, problem.end, problem.tasks
    direct = s == e and len(tasks) >= 2 and np.allclose(c, c.T)
    if direct:
        nodes = np.array([(-1, 0)] + [(k, 0) for k in tasks])
        real = c[np.ix_([s, *tasks], [s, *tasks])]
    else:
        nodes = np.array([(-1, 0)] + [(k, sign) for k in tasks for sign in (1, -1)])
    # integer units: as fine as `scale` allows while an edge stays below FORBIDDEN (direct form) or a
    # whole tour does (the pairs, so that no tour through a FORBIDDEN edge can win)
    top = max(float(c.max()), 1e-9)
    if direct:
        return np.rint(real * min(scale, FORBIDDEN / (2 * top))).astype(np.int64), [], nodes
    unit = min(scale, FORBIDDEN / (2 * (len(nodes) + 1) * top))
    n = len(nodes)
    w = np.full((n, n), float(FORBIDDEN))
    ins, outs = np.arange(1, n, 2), np.arange(2, n, 2)  # k- and k+ of tasks[i] at 1 + 2i, 2 + 2i
    t = np.array(tasks)
    w[np.ix_(outs, ins)] = c[np.ix_(t, t)] * unit  # {i+, j-}: leave i for j
    w[np.ix_(ins, outs)] = w[np.ix_(outs, ins)].T
    w[0, ins] = w[ins, 0] = (c[s, t] - c[s, e]) * unit
    w[0, outs] = w[outs, 0] = c[t, e] * unit
    w[ins, outs] = w[outs, ins] = 0.0  # the fixed task edges
    np.fill_diagonal(w, 0.0)
    return np.rint(w).astype(np.int64), [(int(a), int(a) + 1) for a in ins], nodes


def decode(tour: list[int], nodes: np.ndarray, problem: Problem, n_uavs: int) -> list[list[int]] | None:
    """LKHpy's tour (0-based nodes, the depot 0 between routes) as routes; None if a fixed edge is broken."""
    routes, part = [], []
    for x in [*tour, 0]:
        if x != 0:
            part.append(int(x))
            continue
        if part:
            task, sign = nodes[part, 0], nodes[part, 1]
            if sign[0] < 0:  # read from the end: the route was printed backwards
                task, sign = task[::-1], sign[::-1]
            if sign.any():
                if len(part) % 2 or (sign[0::2] != 1).any() or (task[0::2] != task[1::2]).any():
                    return None
                task = task[0::2]
            routes.append([problem.start, *map(int, task), problem.end])
        part = []
    if len(routes) > n_uavs or sorted(k for r in routes for k in r[1:-1]) != problem.tasks:
        return None
    return routes + [[problem.start, problem.end]] * (n_uavs - len(routes))


def run_lkh(
    weights: np.ndarray, fixed: list[tuple[int, int]], params: dict, hard_limit: float
) -> tuple[list[int] | None, str]:
    """LKH-3 on a problem file in a forked child process: (tour, "") or (None, why)."""
    with tempfile.TemporaryDirectory(prefix="uavbench-lkh-") as tmp:
        problem_file, par_file, log = Path(tmp, "mtsp.tsp"), Path(tmp, "mtsp.par"), Path(tmp, "lkh.log")
        with problem_file.open("w") as f:
            f.write(f"TYPE : TSP\nDIMENSION : {len(weights)}\nEDGE_WEIGHT_TYPE : EXPLICIT\n")
            f.write("EDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n")
            np.savetxt(f, weights, fmt="%d")
            if fixed:
                f.write("FIXED_EDGES_SECTION\n" + "".join(f"{a + 1} {b + 1}\n" for a, b in fixed) + "-1\n")
            f.write("DEPOT_SECTION\n1\n-1\nEOF\n")
        par_file.write_text(
            f"PROBLEM_FILE = {problem_file}\n" + "".join(f"{k} = {v}\n" for k, v in params.items())
        )
        context = multiprocessing.get_context("fork")
        receive, send = context.Pipe(duplex=False)
        child = context.Process(target=_child, args=(str(par_file), str(log), send), daemon=True)
        child.start()
        send.close()
        if not receive.poll(hard_limit):  # still working at the hard limit
            child.kill()
            child.join()
            return None, f"killed after the hard limit of {hard_limit:g} s"
        try:
            tour = receive.recv()
        except EOFError:  # the child ended without an answer
            tour = None
        child.join()
        if tour is None:
            lines = log.read_text(errors="replace").strip().splitlines() if log.exists() else []
            why = lines[-1] if lines else "LKHpy silences its reasons"
            return None, f"LKH-3 stopped (exit code {child.exitcode}): {why}"
        return tour, ""


def _child(par_file: str, log: str, send) -> None:
    """In the child: LKH's output to the log (fd 1 and 2), the tour back through the pipe."""
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    import LKHpy

    send.send([int(x) for x in LKHpy.par_file(par_file)])
