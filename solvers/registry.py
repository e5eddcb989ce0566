"""Solver names -> classes. Adding a solver is adding a module and a line in SOLVERS (imported lazily).

Solvers outside the project plug in without editing this file, in either of two ways:
- an installed package's entry point in the group `uavbench.solvers` (`name = "module:Class"`);
- the environment: UAVBENCH_EXTRA_SOLVERS="name=module:Class,..." (how the suite adds a crashing and a
  hanging solver).
A plug-in cannot take a built-in name, and a malformed entry or a module that does not import is one line
naming it (`InputError`).
"""

from __future__ import annotations

import functools
import importlib
import inspect
import os
import re
import sys
import types
import typing
from importlib.metadata import entry_points

from .errors import InputError
from .interface import Solver

SOLVERS = {
    "aco": "solvers.aco.solver:AcoSolver",
    "aco-ls": "solvers.aco.solver:AcoLsSolver",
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
GROUP = "uavbench.solvers"
ENVIRONMENT = "UAVBENCH_EXTRA_SOLVERS"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
_TARGET = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*")


def registered() -> dict[str, tuple[str, str]]:
    """Every solver name -> (target "module:Class", where it was registered): the built-ins, the
    installed entry points, then the environment's entries. Read anew only when the environment's entry
    or the import path changes (scanning the installed packages takes milliseconds, and every
    `get_solver` asks); the dict is shared: read it, do not change it."""
    return _registered(os.environ.get(ENVIRONMENT, ""), tuple(sys.path))


@functools.lru_cache(maxsize=8)
def _registered(environment: str, path: tuple[str, ...]) -> dict[str, tuple[str, str]]:
    """`registered` for one environment entry; `path` (sys.path) is only part of the cache's key, as a new
    folder on it may hold new entry points."""
    out = {name: (target, "built-in") for name, target in SOLVERS.items()}
    plugins = [(ep.name, ep.value, f"entry point {GROUP}:{ep.name}") for ep in entry_points(group=GROUP)]
    for item in environment.split(","):
        if item.strip():
            name, eq, target = (part.strip() for part in item.partition("="))
            if not eq:
                raise InputError(ENVIRONMENT, repr(item.strip()), "expected NAME=MODULE:CLASS")
            plugins.append((name, target, ENVIRONMENT))
    for name, target, source in plugins:
        if not _NAME.fullmatch(name):
            raise InputError(source, repr(name), "a solver name is letters, digits, '.', '_', '-'")
        if not _TARGET.fullmatch(target):
            raise InputError(source, name, f"expected MODULE:CLASS, got {target!r}")
        if name in out and out[name][0] != target:
            raise InputError(source, name, f"the name is taken by {out[name][1]} ({out[name][0]})")
        out[name] = (target, source)
    return out


def names() -> list[str]:
    return sorted(registered())


def solver_class(name: str) -> type[Solver]:
    """The class registered under `name`, imported; a failure is one line naming the plug-in."""
    known = registered()
    if name not in known:
        raise InputError("--solver", "solver", f"unknown solver {name!r} (known: {', '.join(sorted(known))})")
    target, source = known[name]
    module, cls = target.split(":")
    try:
        found = getattr(importlib.import_module(module), cls)
    except Exception as e:  # a plug-in's import can fail in any way: say which, in one line
        raise InputError(source, name, f"cannot load {target}: {type(e).__name__}: {e}") from None
    if not (isinstance(found, type) and issubclass(found, Solver)):
        raise InputError(source, name, f"{target} is not a subclass of solvers.interface.Solver")
    return found


def get_solver(name: str, **params) -> Solver:
    cls = solver_class(name)
    check_params(name, cls, params)
    solver = cls(**params)
    solver.name = name  # the name it was asked by, in its notes and messages
    return solver


# what a parameter annotated with a type accepts (a bool is not a number here; an int is a float)
_ACCEPTS = {"float": (int, float), "int": (int,), "bool": (bool,), "str": (str,), "None": (type(None),)}
_NAMES = {
    "float": "a number",
    "int": "an integer",
    "bool": "true or false",
    "str": "a string",
    "None": "null",
}


def exact_front(name: str) -> bool:
    """Whether the solver computes an exact Pareto front (`solver.pareto(problem, n_uavs, time_limit)`):
    it has one and declares that it proves optimality."""
    cls = solver_class(name)
    return cls.proves_optimality and hasattr(cls, "pareto")


def front_solvers() -> list[str]:
    return [name for name in names() if exact_front(name)]


def check_params(name: str, solver_class: type[Solver], params: dict) -> None:
    """Unknown names and values of the wrong type, checked against the solver's __init__ signature
    (its annotations, whether written as types or, under `from __future__ import annotations`, as
    strings); ranges and richer types are the solver's own to check."""
    if solver_class.__init__ is object.__init__:  # a solver without parameters
        known = {}
    else:
        try:
            signature = inspect.signature(solver_class.__init__, eval_str=True)
        except Exception:  # an annotation that does not evaluate here: read it as written
            signature = inspect.signature(solver_class.__init__)
        if any(v.kind is v.VAR_KEYWORD for v in signature.parameters.values()):
            return
        known = {k: v.annotation for k, v in signature.parameters.items() if k != "self"}
    for key, value in params.items():
        if key not in known:
            raise InputError(name, key, f"unknown parameter (known: {', '.join(known) or 'none'})")
        kinds = _kinds(known[key])
        if not kinds:
            continue
        if not any(
            isinstance(value, _ACCEPTS[k]) and (k == "bool" or not isinstance(value, bool)) for k in kinds
        ):
            raise InputError(name, key, f"expected {' or '.join(_NAMES[k] for k in kinds)}, got {value!r}")


def _kinds(annotation) -> list[str] | None:
    """The simple types an annotation admits ("float", "int", "bool", "str", "None"); None when it
    admits anything else (no annotation, list[int], a class of the solver's), which is not checked."""
    if isinstance(annotation, str):  # an annotation that did not evaluate: "float | None" still reads
        parts = [p.strip() for p in annotation.split("|")]
    elif typing.get_origin(annotation) in (typing.Union, types.UnionType):
        parts = [_name(a) for a in typing.get_args(annotation)]
    else:
        parts = [_name(annotation)]
    return parts if all(p in _ACCEPTS for p in parts) else None


def _name(annotation) -> str | None:
    if annotation is None or annotation is type(None):
        return "None"
    return annotation.__name__ if annotation in (float, int, bool, str) else None
