"""Solver names -> classes. Adding a solver is adding a module and a line here (imported lazily).

Solvers outside the project plug in without editing this file: UAVBENCH_EXTRA_SOLVERS="name=module:Class,..."
(the test suite registers a crashing and a hanging solver this way).
"""

from __future__ import annotations

import importlib
import os

from .errors import InputError
from .interface import Solver

SOLVERS = {
    "aco": "solvers.aco:AcoSolver",
    "aco-ls": "solvers.aco:AcoLsSolver",
    "bruteforce": "solvers.bruteforce:BruteForceSolver",
    "greedy": "solvers.greedy:GreedySolver",
    "ilp-cbc": "solvers.ilp.solver:CbcSolver",
    "ilp-cvxpy": "solvers.ilp.solver:CvxpySolver",
    "ilp-highs": "solvers.ilp.solver:IlpSolver",
    "ortools": "solvers.ortools_routing:OrToolsSolver",
}


SOLVERS.update(
    item.split("=", 1) for item in os.environ.get("UAVBENCH_EXTRA_SOLVERS", "").split(",") if "=" in item
)


def get_solver(name: str, **params) -> Solver:
    if name not in SOLVERS:
        raise InputError(
            "--solver", "solver", f"unknown solver {name!r} (known: {', '.join(sorted(SOLVERS))})"
        )
    module, cls = SOLVERS[name].split(":")
    return getattr(importlib.import_module(module), cls)(**params)
