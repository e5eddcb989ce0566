"""Solver names -> classes. Adding a solver is adding a module and a line here (imported lazily).

Solvers outside the project plug in without editing this file: UAVBENCH_EXTRA_SOLVERS="name=module:Class,..."
(the test suite registers a crashing and a hanging solver this way).
"""

from __future__ import annotations

import importlib
import inspect
import os

from .errors import InputError
from .interface import Solver

SOLVERS = {
    "aco": "solvers.aco:AcoSolver",
    "aco-ls": "solvers.aco:AcoLsSolver",
    "bnp": "solvers.bnp:BnpSolver",
    "dp": "solvers.dp:DpSolver",
    "greedy": "solvers.greedy:GreedySolver",
    "ilp-cbc": "solvers.ilp.solver:CbcSolver",
    "ilp-cvxpy": "solvers.ilp.solver:CvxpySolver",
    "ilp-highs": "solvers.ilp.solver:IlpSolver",
    "lkh": "solvers.lkh_routing:LkhSolver",
    "ortools": "solvers.ortools_routing:OrToolsSolver",
    "pyvrp": "solvers.pyvrp_routing:PyVrpSolver",
}


SOLVERS.update(
    item.split("=", 1) for item in os.environ.get("UAVBENCH_EXTRA_SOLVERS", "").split(",") if "=" in item
)


# what a parameter annotated with a type accepts (a bool is not a number here; an int is a float)
_ACCEPTS = {"float": (int, float), "int": (int,), "bool": (bool,), "str": (str,), "None": (type(None),)}
_NAMES = {
    "float": "a number",
    "int": "an integer",
    "bool": "true or false",
    "str": "a string",
    "None": "null",
}


def get_solver(name: str, **params) -> Solver:
    if name not in SOLVERS:
        raise InputError(
            "--solver", "solver", f"unknown solver {name!r} (known: {', '.join(sorted(SOLVERS))})"
        )
    module, cls = SOLVERS[name].split(":")
    solver_class = getattr(importlib.import_module(module), cls)
    check_params(name, solver_class, params)
    return solver_class(**params)


def front_solvers() -> list[str]:
    """The solvers that compute an exact Pareto front (`solver.pareto(problem, n_uavs, time_limit)`)."""
    return [name for name in sorted(SOLVERS) if hasattr(get_solver(name), "pareto")]


def check_params(name: str, solver_class: type[Solver], params: dict) -> None:
    """Unknown names and values of the wrong type, checked against the solver's __init__ signature
    (its annotations); ranges and richer types are the solver's own to check."""
    if solver_class.__init__ is object.__init__:  # a solver without parameters
        known = {}
    else:
        signature = inspect.signature(solver_class.__init__)
        if any(v.kind is v.VAR_KEYWORD for v in signature.parameters.values()):
            return
        known = {k: v.annotation for k, v in signature.parameters.items() if k != "self"}
    for key, value in params.items():
        if key not in known:
            raise InputError(name, key, f"unknown parameter (known: {', '.join(known) or 'none'})")
        kinds = [k.strip() for k in known[key].split("|")] if isinstance(known[key], str) else []
        if not kinds or not all(k in _ACCEPTS for k in kinds):
            continue
        if not any(
            isinstance(value, _ACCEPTS[k]) and (k == "bool" or not isinstance(value, bool)) for k in kinds
        ):
            raise InputError(name, key, f"expected {' or '.join(_NAMES[k] for k in kinds)}, got {value!r}")
