"""The solver contract: `Solver(**params).solve(problem, n_uavs, objective, budget, seed) -> SolveResult`.

A solver module subclasses `Solver`, implements `_solve`, and adds one line to `solvers.registry`.
`solve` seeds the one random generator of the run, times the solver and stamps `wall_time`.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .problem import Problem, Route

OBJECTIVES = ("sum", "max")  # f1 (eq. 2) or f2 (eq. 3)
STATUSES = ("optimal", "feasible", "timeout", "infeasible", "error")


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
    wall_time: float = 0.0
    info: dict = field(default_factory=dict)


class Solver(ABC):
    name: str = ""

    def __init__(self, **params):
        self.params = params

    def solve(
        self, problem: Problem, n_uavs: int, objective: str = "sum", budget: Budget = Budget(), seed: int = 0
    ) -> SolveResult:
        if objective not in OBJECTIVES:
            raise InputError("--objective", "objective", f"unknown objective {objective!r} (known: sum, max)")
        if n_uavs < 1:
            raise InputError("--uavs", "n_uavs", f"fleet size must be at least 1, got {n_uavs}")
        rng = np.random.default_rng(seed)
        t0 = time.perf_counter()
        result = self._solve(problem, n_uavs, objective, budget, rng)
        result.wall_time = time.perf_counter() - t0
        return result

    @abstractmethod
    def _solve(
        self, problem: Problem, n_uavs: int, objective: str, budget: Budget, rng: np.random.Generator
    ) -> SolveResult: ...
