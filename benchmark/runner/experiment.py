"""Experiment files: which instances x cost models x fleet sizes x objectives x solvers x seeds to run.

An experiment is a TOML file (`benchmark/experiments/*.toml`, format in README.md). It expands into
`Job`s, every one checked before anything runs: a bad file is one `InputError` naming file, field and
reason. Seeds derive from (experiment seed, instance content, solver and parameters, N_v, objective,
repetition) alone, so one job's result does not depend on which other jobs run, or where.
"""

from __future__ import annotations

import glob
import hashlib
import itertools
import json
import math
import os
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator

from solvers.costs import load_costs, model_conflict
from solvers.errors import InputError
from solvers.instance import MAX_UAVS, MODELS
from solvers.interface import MAX_SECONDS
from solvers.problem import Problem
from solvers.registry import exact_front, front_solvers, get_solver

from .. import ROOT, __version__
from ..library.readers import read_instance
from ..library.schema import load_toml

EXPERIMENTS = ROOT / "benchmark" / "experiments"
MAX_ITERATIONS = 10**9
MAX_JOBS = 100_000  # a typo such as repetitions = 10**9 fails before it fills the memory
OBJECTIVES = ("sum", "max", "pareto")  # pareto: the exact front (solvers with a `pareto` method: dp, ilp-*)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


def _non_empty(omitted: str):
    """A list that, when given, names at least one item; `omitted` says what leaving the key out means."""

    def check(items: list) -> list:
        if not items:
            raise ValueError(f"empty list: name at least one, or {omitted}")
        return items

    return AfterValidator(check)


class _SolverSpec(_Strict):
    name: str
    params: dict[str, object] = {}  # a list value expands into a grid (an empty one is an error)
    repetitions: int = Field(1, ge=1)
    iterations: int | None = Field(None, ge=1, le=MAX_ITERATIONS)
    time_limit: float | None = Field(None, gt=0, le=MAX_SECONDS)
    max_waypoints: int | None = Field(None, ge=1)  # applicability: skip larger instances
    bound: float | None = Field(None, gt=0, le=MAX_SECONDS)  # seconds for a certified f2 bound a max run
    bound_set: float | None = Field(None, gt=0, le=MAX_SECONDS)  # seconds for a bound set under its archive
    objectives: Annotated[
        list[Literal["sum", "max", "pareto"]] | None, _non_empty("omit the key for the group's objectives")
    ] = None

    @field_validator("params")
    @classmethod
    def _no_empty_grid(cls, params: dict) -> dict:
        empty = next((k for k, v in params.items() if v == []), None)
        if empty is not None:
            raise ValueError(f"{empty} = []: a list value is a grid of values; name at least one")
        return params


class _Group(_Strict):
    instances: Annotated[list[str], _non_empty("remove the group")]
    models: Annotated[
        list[Literal["grid", "visibility", "euclidean"]] | None,
        _non_empty("omit the key for each file's own model"),
    ] = None
    fleet: Annotated[
        list[Annotated[int, Field(ge=1, le=MAX_UAVS)]] | None,
        _non_empty("omit the key for each file's fleet.sizes"),
    ] = None
    objectives: Annotated[list[Literal["sum", "max", "pareto"]], _non_empty("omit the key for max")] = ["max"]
    solvers: Annotated[list[_SolverSpec], _non_empty("remove the group")]


def _plain_name(name: str) -> str:
    """The name becomes results/NAME.sqlite and reports/NAME/: it must not reach outside them."""
    if not re.fullmatch(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}", name):
        raise ValueError("must be a plain name: letters, digits, '-', '_' and '.' (not first), 1 to 100 long")
    return name


class _Experiment(_Strict):
    name: Annotated[str, AfterValidator(_plain_name)]
    description: str = ""
    seed: int = 0
    grace: float = Field(60.0, gt=0, le=MAX_SECONDS)  # seconds past a job's time limit before the hard kill
    group: Annotated[list[_Group], _non_empty("add a [[group]]")]


@dataclass(frozen=True)
class Job:
    experiment: str
    instance: str  # path, relative to the project root when inside it
    instance_hash: str
    instance_name: str
    n_waypoints: int
    model: str
    n_uavs: int
    objective: str
    solver: str
    params: dict = field(default_factory=dict)
    repetition: int = 0
    iterations: int | None = None
    time_limit: float | None = None
    seed: int = 0
    hard_limit: float = 60.0
    bound_time: float | None = None  # `bound`: seconds to certify a lower bound on f2 after a max run
    bound_set_time: float | None = None  # `bound_set`: seconds for a certified bound set under its archive

    @property
    def key(self) -> str:
        """Identity of a result: what it was computed from, and the project version."""
        ident = [
            self.instance_hash,
            self.model,
            self.solver,
            self.params,
            self.n_uavs,
            self.objective,
            self.seed,
            self.iterations,
            self.time_limit,
            __version__,
        ]
        if self.bound_time is not None:  # (keys of jobs without it stay as they were)
            ident.append(self.bound_time)
        if self.bound_set_time is not None:
            ident.append({"bound_set": self.bound_set_time})
        return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:24]

    def to_dict(self) -> dict:
        return asdict(self)


def derive_seed(*parts) -> int:
    return int.from_bytes(hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).digest()[:4], "little")


def _grid_size(params: dict) -> int:
    return math.prod(len(v) if isinstance(v, list) else 1 for v in params.values())


def _grid(params: dict) -> list[dict]:
    keys = sorted(params)
    values = [v if isinstance(v, list) else [v] for v in (params[k] for k in keys)]
    return [dict(zip(keys, combo)) for combo in itertools.product(*values)]


def resolve_path(text: str | Path) -> Path:
    """An experiment name (`quick`), a path, or a file in benchmark/experiments/."""
    p = Path(text)
    if p.exists():
        return p
    named = EXPERIMENTS / f"{text}.toml"
    return named if named.is_file() else p


def _grid_hint(sol: _SolverSpec, grid: dict, key: str) -> str:
    """Where the list that expanded into a grid at `key` is a good value as a whole (routes, a list of
    strategies): a hint that a list value is a grid, so that one list value is written inside another."""
    values = sol.params.get(key)
    if not isinstance(values, list) or len(values) < 2:
        return ""
    try:
        get_solver(sol.name, **{**grid, key: values})
    except InputError:
        return ""
    one = json.dumps(values)
    return f" (a list value is a grid of values: write {key} = [{one}] for the list as one value)"


def _check_data(src: str, g: int, rel: str, inst, model: str, fleets, with_data) -> None:
    """Every data-valued solver parameter (`Solver.data_params`: routes given as a start) of group `g`,
    checked against the instance `rel` under `model` for every fleet size by the solver's own check
    (`Solver.check_data`, what its solve checks): one `InputError` naming the experiment file, the
    parameter's field, the instance and the reason."""
    with_data = [w for w in with_data if w[1].max_waypoints is None or inst.n <= w[1].max_waypoints]
    if not with_data:
        return
    problem = Problem(inst, load_costs(inst, model))  # cached on disk for the jobs (no legs in time)
    for m, (s, sol, grid, solver) in itertools.product(fleets, with_data):
        try:
            solver.check_data(problem, m)
        except InputError as e:
            where = f"group[{g}].solvers[{s}].params.{e.field}"
            values = sol.params.get(e.field)
            if isinstance(values, list) and len(values) > 1:  # a grid of values: which one
                where += f"[{values.index(grid[e.field])}]"
            raise InputError(src, where, f"{rel} ({model} model, N_v = {m}): {e.reason}") from None


def load_experiment(path: str | Path) -> tuple[_Experiment, list[Job]]:
    path = resolve_path(path)
    src = str(path)
    if not path.exists():
        raise InputError(src, "", "no such experiment file")
    spec = load_toml(path, _Experiment)
    jobs: list[Job] = []
    for g, group in enumerate(spec.group):
        files, with_data = [], []  # with_data: (index, spec, grid point, solver) with data-valued params
        for i, pattern in enumerate(group.instances):
            here = glob.escape(str(path.parent.resolve()))  # a relative pattern: from the file's folder
            hits = sorted(glob.glob(pattern if Path(pattern).is_absolute() else os.path.join(here, pattern)))
            if not hits:
                raise InputError(src, f"group[{g}].instances[{i}]", f"{pattern!r} matches no file")
            files += hits
        for s, sol in enumerate(group.solvers):
            if _grid_size(sol.params) * sol.repetitions > MAX_JOBS:  # before a solver is built per point
                too_many = f"the experiment expands to over {MAX_JOBS} jobs"
                raise InputError(src, f"group[{g}].solvers[{s}]", too_many)
            for grid in _grid(sol.params):
                try:
                    solver = get_solver(sol.name, **grid)
                except InputError as e:
                    why = f"{e.field}: {e.reason}{_grid_hint(sol, grid, e.field)}"
                    raise InputError(src, f"group[{g}].solvers[{s}]", why) from None
                if solver.data_params():  # checked against each instance and fleet size below
                    with_data.append((s, sol, grid, solver))
            if "pareto" in (sol.objectives or group.objectives) and not exact_front(sol.name):
                raise InputError(
                    src,
                    f"group[{g}].solvers[{s}].objectives" if sol.objectives else f"group[{g}].objectives",
                    f"pareto needs a solver with an exact front ({', '.join(front_solvers())}), "
                    f"not {sol.name}",
                )
        for file in files:
            inst = read_instance(file)
            digest = inst.content_hash()
            rel = (
                str(Path(file).resolve().relative_to(ROOT))
                if Path(file).resolve().is_relative_to(ROOT)
                else file
            )
            for model in group.models or [inst.model]:
                if model not in MODELS:
                    raise InputError(src, f"group[{g}].models", f"unknown model {model!r}")
                conflict = model_conflict(inst, model)
                if conflict:
                    raise InputError(src, f"group[{g}].models", f"{rel}: {conflict[0]}: {conflict[1]}")
                if inst.is_dynamic:  # SIPP's work, estimated from the file: refused here, not per job
                    from solvers.costs.sipp import check_state_space

                    check_state_space(inst, memory=False)
                fleets = group.fleet or inst.fleet.sizes
                _check_data(src, g, rel, inst, model, fleets, with_data)
                for m, (s, sol) in itertools.product(fleets, enumerate(group.solvers)):
                    if sol.max_waypoints is not None and inst.n > sol.max_waypoints:
                        continue
                    for objective, grid in itertools.product(
                        sol.objectives or group.objectives, _grid(sol.params)
                    ):
                        if len(jobs) + sol.repetitions > MAX_JOBS:
                            raise InputError(
                                src,
                                f"group[{g}].solvers[{s}]",
                                f"the experiment expands to over {MAX_JOBS} jobs",
                            )
                        for rep in range(sol.repetitions):
                            seed = derive_seed(spec.seed, digest, sol.name, grid, m, objective, rep)
                            extra = (sol.bound or 0.0) + (sol.bound_set or 0.0)
                            hard = ((sol.time_limit or 0.0) + extra) * 1.25 + spec.grace
                            jobs.append(
                                Job(
                                    spec.name,
                                    rel,
                                    digest,
                                    inst.name,
                                    inst.n,
                                    model,
                                    m,
                                    objective,
                                    sol.name,
                                    grid,
                                    rep,
                                    sol.iterations,
                                    sol.time_limit,
                                    seed,
                                    hard,
                                    sol.bound if objective == "max" else None,
                                    sol.bound_set if objective == "max" else None,
                                )
                            )
    unique = list({job.key: job for job in jobs}.values())  # the same job named twice is one job, one row
    return spec, unique
