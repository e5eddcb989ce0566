"""MkDocs hooks: the reference tables generated from the code at build time.

A page asks for a generated block with an HTML comment on a line of its own:

    <!-- generated: cli -->            every `uavbench` command (benchmark.cli.build_parser)
    <!-- generated: include FILE -->   a file from the repository root, as it is (CONTRIBUTING.md, ...)
    <!-- generated: include-shifted FILE -->   the same, its headings one level down

and the other names in GENERATORS below. An unknown name, or a generator that fails, fails the build
(mkdocs aborts on a PluginError, strict or not), so a page never ships a stale or empty table.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import json
import os
import re
import sys
import types
import typing
from pathlib import Path

from mkdocs.exceptions import PluginError

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # the checkout's own code, even where uavbench is not installed
    sys.path.insert(0, str(ROOT))

MARKER = re.compile(r"^<!-- generated: ([a-z0-9-]+)(?: (\S+))? -->$", re.MULTILINE)
WIDTH = 100  # characters of a generated usage line


def on_page_markdown(markdown: str, page, config, files, **kwargs) -> str:
    def replace(match: re.Match) -> str:
        name, arg = match.groups()
        if name not in GENERATORS:
            raise PluginError(f"{page.file.src_uri}: unknown generated block {name!r} (known: "
                              f"{', '.join(sorted(GENERATORS))})")  # fmt: skip
        try:
            return GENERATORS[name](*([arg] if arg else []))
        except PluginError:
            raise
        except Exception as e:  # any failure of the code it documents fails the build
            raise PluginError(
                f"{page.file.src_uri}: generating {name!r} failed: {type(e).__name__}: {e}"
            ) from e

    return MARKER.sub(replace, markdown)


# ---------------------------------------------------------------------------------------------- helpers


def _cell(text) -> str:
    """Text for a Markdown table cell: one line, pipes escaped."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _code(text) -> str:
    """A code span for a table cell: Python-Markdown's tables do not split a row at a pipe inside one."""
    return f"`{' '.join(str(text).split())}`"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _number(x) -> str:
    """1e7, not 1e+07; 0.5 and 20, not 0.50 and 20.0."""
    if not isinstance(x, float):
        return str(x)
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + m.group(1).replace("+", "") + m.group(2), f"{x:g}")


# ------------------------------------------------------------------------------------------------- CLI


def _commands():
    """(name, one-line help, subparser) for every `uavbench` command that its --help lists."""
    os.environ["COLUMNS"] = str(WIDTH)  # argparse wraps usage lines to the terminal width
    from benchmark.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in sub._choices_actions}
    for name, command in sub.choices.items():
        help_ = helps.get(name)
        if help_ is None or help_ == argparse.SUPPRESS:  # the runner's internal `worker`
            continue
        yield name, help_, command


def _arguments(command: argparse.ArgumentParser) -> list[list[str]]:
    formatter = command._get_formatter()
    rows = []
    for action in command._actions:
        if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
            continue
        if action.option_strings:
            name = formatter._format_action_invocation(action)
        else:
            name = formatter._metavar_formatter(action, action.dest)(1)[0]
            if action.nargs in ("+", "*"):
                name += " ..."
            elif action.nargs == "?":
                name = f"[{name}]"
        meaning = formatter._expand_help(action) if action.help else ""
        if action.choices and not action.option_strings:  # an option shows its choices in its invocation
            meaning = (meaning + "; " if meaning else "") + "one of " + ", ".join(map(str, action.choices))
        if isinstance(action, argparse._AppendAction) and "repeatable" not in meaning:
            meaning = (meaning + " " if meaning else "") + "(repeatable)"
        default = action.default
        if action.required:
            shown = "required"
        elif (
            default is None
            or default is False
            or default == argparse.SUPPRESS
            or isinstance(action, argparse._StoreTrueAction)
        ):
            shown = ""
        elif isinstance(default, list | tuple):
            shown = _code(" ".join(map(_number, default)))
        else:
            shown = _code(_number(default))
        rows.append([_code(name), _cell(meaning), shown])
    return rows


def _wrap_usage(usage: str) -> str:
    """The usage line wrapped between arguments, never inside a [bracketed] or {braced} group."""
    tokens, depth, word = [], 0, ""
    for ch in " ".join(usage.split()):
        depth += ch in "[{(" and 1 or 0
        depth -= ch in "]})" and 1 or 0
        if ch == " " and depth == 0:
            tokens.append(word)
            word = ""
        else:
            word += ch
    tokens.append(word)
    lines, line = [], ""
    for token in tokens:
        if line and len(line) + 1 + len(token) > WIDTH:
            lines.append(line)
            line = "    " + token
        else:
            line = f"{line} {token}" if line else token
    return "\n".join([*lines, line])


def cli() -> str:
    commands = list(_commands())
    if not commands:
        raise PluginError("benchmark.cli.build_parser() lists no commands")
    out = [
        _table(
            ["command", "what it does"],
            [[f"[`uavbench {n}`](#uavbench-{n})", _cell(h)] for n, h, _ in commands],
        ),  # fmt: skip
    ]
    for name, help_, command in commands:
        usage = command.format_usage().removeprefix("usage: ").strip()
        usage = _wrap_usage(usage)
        out.append(f"## `uavbench {name}` {{#uavbench-{name}}}\n\n{help_[0].upper()}{help_[1:]}.\n\n"
                   f"```text\n{usage}\n```\n")  # fmt: skip
        rows = _arguments(command)
        if rows:
            out.append(_table(["argument", "meaning", "default"], rows))
    return "\n\n".join(out) + "\n"


# ------------------------------------------------------------------------------------ schemas (pydantic)

# what each TOML field means, in a few words; a field the schema gains shows up with its type alone
MEANINGS = {
    "name": "the mission's name (reports, outputs)",
    "description": "free text",
    "source": "provenance",
    "map": "the map and its cost model",
    "map.model": "the cost model used by default",
    "map.bounds": "xmin, ymin, xmax, ymax in metres; required by `grid`; waypoints lie inside",
    "map.resolution": "grid step in metres",
    "map.clearance": "distance kept from every obstacle, metres",
    "map.metric": "`exact`, `nint`, `att` or `geo`; other than `exact`, `euclidean` model only",
    "depots": "the depots, by waypoint id",
    "depots.start": "start depot (a waypoint id)",
    "depots.end": "end depot; equal to `start` for closed tours",
    "waypoints": "the waypoints; top-level arrays come before the [tables]",
    "waypoints[].id": "integer, unique; the id every output uses",
    "waypoints[].x": "metres",
    "waypoints[].y": "metres",
    "waypoints[].name": "optional text (at most 200 characters, no control characters): kept into the "
    "GeoJSON and KML flight plans",
    "waypoints[].alt": "optional metres above home flown at this waypoint by the flight plans (default: "
    "`fleet.altitude`); legs, costs and the validator stay 2-D",
    "obstacles": "walls, polygons and bars, any mix (below)",
    "fleet": "the fleet",
    "fleet.sizes": "the fleet sizes N_v to study, each at least 1",
    "fleet.speed": "m/s; T_max = f2 / speed",
    "fleet.altitude": "m above home (flight plans)",
    "fleet.max_flight_time": "seconds per UAV",
    "fleet.battery_wh": "Wh per UAV, spent by the rotary-wing power model",
    "fleet.airframe": "Zeng, Xu & Zhang's rotary-wing parameters (SI)",
    "fleet.airframe.delta": "profile drag coefficient",
    "fleet.airframe.rho": "air density, kg/m³",
    "fleet.airframe.s": "rotor solidity",
    "fleet.airframe.A": "rotor disc area, m²",
    "fleet.airframe.omega": "blade angular velocity, rad/s",
    "fleet.airframe.R": "rotor radius, m",
    "fleet.airframe.k": "induced power correction",
    "fleet.airframe.W": "weight, N",
    "fleet.airframe.d0": "fuselage drag ratio",
    "reference": "best known values (repeatable `[[reference]]` tables)",
    "reference[].objective": "`sum` (f1) or `max` (f2)",
    "reference[].n_uavs": "fleet size",
    "reference[].value": "the value, metres",
    "reference[].proven": "whether the value is a proven optimum",
    "reference[].source": "where it comes from",
    "from": "a wall's first end, [x, y]",
    "to": "a wall's second end, [x, y]",
    "points": "a polygon's corners, [[x, y], ...] (3 or more, simple, positive area)",
    "x_from": "the bar's left end",
    "x_to": "the bar's right end (equal to `x_from`: a point obstacle)",
    "y": "the bar's height",
    "active": "time windows [[t_on, t_off], ...] in seconds: a dynamic obstacle",
    "track": "offsets [[t, dx, dy], ...] from where the file draws it: a moving obstacle",
}

EXPERIMENT_MEANINGS = {
    "name": "names the store `results/NAME.sqlite`, its log and `reports/NAME/`",
    "description": "free text",
    "seed": "the experiment seed; every job's seed derives from it",
    "grace": "seconds past a job's time limit (× 1.25) before its worker is killed",
    "group": "repeatable `[[group]]`: instances × models × fleet sizes × objectives × solvers",
    "group[].instances": "paths or globs, relative to the experiment file's folder",
    "group[].models": "cost models; default: each file's own",
    "group[].fleet": "fleet sizes; default: each file's `fleet.sizes`",
    "group[].objectives": "`sum` (f1), `max` (f2), `pareto` (the exact front: dp, bnp, ilp-*)",
    "group[].solvers": "the solver specs, below",
    "name@solver": "a registered solver name",
    "params": "solver parameters; a list value expands into a grid",
    "repetitions": "runs per case, each with its own seed",
    "iterations": "iteration budget",
    "time_limit": "seconds a run",
    "max_waypoints": "skip instances with more waypoints",
    "bound": "after each `max` run, seconds to certify a lower bound on f2",
    "bound_set": "after each `max` run, seconds for a certified bound set below its archive",
    "objectives@solver": "this solver's objectives, in place of the group's",
}


def _limits(metadata) -> tuple[list[str], tuple]:
    """Bounds in words (≥ 0, ≤ 1e9) and the (least, most) item count of a list, from Field metadata."""
    from pydantic.fields import FieldInfo

    words, lengths = [], (None, None)
    for m in metadata:
        if isinstance(m, FieldInfo):  # Annotated[float, Field(ge=...)]
            more, inner = _limits(m.metadata)
            words += more
            lengths = tuple(a if a is not None else b for a, b in zip(inner, lengths))
            continue
        for attr, sign in (("ge", "≥"), ("gt", ">"), ("le", "≤"), ("lt", "<")):
            value = getattr(m, attr, None)
            if value is not None:
                words.append(f"{sign} {_number(value)}")
        lengths = (getattr(m, "min_length", None) or lengths[0], getattr(m, "max_length", None) or lengths[1])
    return words, lengths


def _constraints(metadata) -> str:
    return ", ".join(_limits(metadata)[0])


def _type(annotation, count: tuple = (None, None)) -> str:
    """A type annotation in words: number, integer, string, list of 2 numbers, `a` | `b`, table."""
    from pydantic import BaseModel

    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        words, lengths = _limits(args[1:])
        inner = _type(args[0], lengths)
        return f"{inner} ({', '.join(words)})" if words else inner
    if origin is typing.Literal:
        return " \\| ".join(f"`{a}`" for a in args)
    if origin in (typing.Union, types.UnionType):
        kept = [a for a in args if a is not type(None)]
        if len(kept) > 1 and all(
            isinstance(_strip(a), type) and issubclass(_strip(a), BaseModel) for a in kept
        ):
            return "obstacle"
        return " or ".join(_type(a) for a in kept)
    if origin is list:
        least, most = count
        n = f"{least} " if least is not None and least == most else ""
        item = re.sub(r"^(number|integer|string|table|obstacle|list)\b", r"\1s", _type(args[0]))
        return f"list of {n}{item}"
    if origin is dict:
        return "table"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "table"
    return {float: "number", int: "integer", str: "string", bool: "true or false", object: "any"}.get(
        annotation, getattr(annotation, "__name__", str(annotation))
    )


def _default(info) -> str:
    from pydantic import BaseModel
    from pydantic_core import PydanticUndefined

    if info.is_required():
        return "required"
    value = info.default
    if value is PydanticUndefined or value is None or isinstance(value, BaseModel) or value in ([], {}, ""):
        return ""
    if isinstance(value, bool):
        return _code(str(value).lower())
    if isinstance(value, str):
        return _code(f'"{value}"')
    return _code(_number(value) if not isinstance(value, list) else value)


def _fields(model, prefix: str = "", meanings: dict | None = None, seen: tuple = ()) -> list[list[str]]:
    """One row per field of a pydantic model, nested tables and lists of tables walked."""
    from pydantic import BaseModel

    meanings = MEANINGS if meanings is None else meanings
    rows = []
    for name, info in model.model_fields.items():
        key = info.alias or name
        path = f"{prefix}{key}"
        annotation = info.annotation
        rows.append([_code(path), _type(_with_metadata(annotation, info)), _default(info),
                     _cell(meanings.get(path, meanings.get(key, "")))])  # fmt: skip
        inner = annotation
        while typing.get_origin(inner) in (list, typing.Annotated, typing.Union, types.UnionType):
            kept = [a for a in typing.get_args(inner) if a is not type(None)]
            if typing.get_origin(inner) in (typing.Union, types.UnionType) and len(kept) > 1:
                break  # a union of tables (the obstacle kinds): each is shown on its own
            inner = kept[0]
        if isinstance(inner, type) and issubclass(inner, BaseModel) and inner not in seen:
            sep = "[]." if typing.get_origin(_strip(annotation)) is list else "."
            rows += _fields(inner, path + sep, meanings, seen + (model,))
    return rows


def _strip(annotation):
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    kept = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(kept) == 1:
        return _strip(kept[0])
    return annotation


def _with_metadata(annotation, info):
    """The annotation with the field's own constraints (Field(ge=...)) folded in."""
    return typing.Annotated[annotation, *info.metadata] if info.metadata else annotation


def schema() -> str:
    from benchmark.library import schema

    out = [_table(["field", "type", "default", "meaning"], _fields(schema._InstanceFile))]
    for title, model in (("a wall (line segment)", schema._Segment), ("a polygon", schema._Polygon),
                         ("a bar (the seed paper's horizontal bars)", schema._Bar)):  # fmt: skip
        out.append(f"**Obstacle: {title}**\n\n" + _table(["field", "type", "default", "meaning"],
                                                          _fields(model)))  # fmt: skip
    return "\n\n".join(out) + "\n"


def ranges() -> str:
    from benchmark.library import schema

    rows = [[_code(field), _number(lo), _number(hi), _cell(unit.strip("()"))]
            for field, (lo, hi, unit) in schema.RANGES.items()]  # fmt: skip
    seconds = _constraints(typing.get_args(schema.Seconds)[1:])
    rows.append(["coordinates, `map.bounds`, obstacle points", _number(-schema.MAX_COORDINATE),
                 _number(schema.MAX_COORDINATE), "m"])  # fmt: skip
    rows.append(["`active` windows, track times", *_bounds(seconds), "s"])
    from solvers.instance import MAX_UAVS

    rows.append(["`fleet.sizes`, `reference[].n_uavs`", "1", str(MAX_UAVS), "UAVs"])
    return _table(["field", "least", "most", "unit"], rows) + "\n"


def _bounds(words: str) -> list[str]:
    low = re.search(r"≥ ([^,\s]+)", words)
    high = re.search(r"≤ ([^,\s]+)", words)
    return [low.group(1) if low else "", high.group(1) if high else ""]


def experiment_schema() -> str:
    from benchmark.runner import experiment

    top = _fields(experiment._Experiment, meanings=EXPERIMENT_MEANINGS, seen=(experiment._Group,))
    group = _fields(experiment._Group, "group[].", EXPERIMENT_MEANINGS, seen=(experiment._SolverSpec,))
    spec_meanings = {**EXPERIMENT_MEANINGS, "name": EXPERIMENT_MEANINGS["name@solver"],
                     "objectives": EXPERIMENT_MEANINGS["objectives@solver"]}  # fmt: skip
    spec = _fields(experiment._SolverSpec, meanings=spec_meanings)
    header = ["key", "type", "default", "meaning"]
    return (f"**The file**\n\n{_table(header, top + group)}\n\n**A solver spec** (one item of `solvers`)\n\n"
            f"{_table(header, spec)}\n")  # fmt: skip


COLUMN_MEANINGS = {
    "key": "the job key: a hash of instance content, cost model, solver, parameters, N_v, objective, seed, "
    "budgets and uavbench version",
    "run_id": "the invocation that stored it (table `runs`)",
    "experiment": "experiment name",
    "instance": "instance path",
    "instance_name": "the instance's name",
    "instance_hash": "hash of the instance content",
    "n_waypoints": "waypoints, depots included",
    "model": "cost model",
    "solver": "solver name",
    "params": "solver parameters (JSON)",
    "n_uavs": "fleet size N_v",
    "objective": "`sum`, `max` or `pareto`",
    "repetition": "repetition number",
    "seed": "the job's seed",
    "iterations": "iteration budget",
    "time_limit": "time budget, seconds",
    "status": "one of the statuses (see Solvers and statuses)",
    "f1": "total distance, recomputed by the validator",
    "f2": "longest route, recomputed by the validator",
    "t_max": "f2 / speed, seconds",
    "wall_time": "seconds inside the solver",
    "cpu_time": "CPU seconds of the job",
    "bound": "the solver's own lower bound (a claim; only solvers that prove optimality keep one)",
    "gap": "the solver's own gap to its bound",
    "setup_time": "one-off seconds the worker paid first (numba, a library's first start)",
    "certified_bound": "a certified lower bound on f2 (the spec's `bound = SECONDS`)",
    "distance": "metres flown",
    "hover": "seconds hovered (dynamic missions)",
    "energy": "Wh spent by the power model",
    "valid": "1 when the validator accepts the routes",
    "violations": "the validator's violations, by name (JSON)",
    "message": "a failure's one-line reason",
    "routes": "one route per UAV, waypoint ids (JSON)",
    "history": "anytime history: (seconds, f1, f2) improvements (JSON)",
    "archive": "the Pareto archive (JSON)",
    "finished": "when the job finished (UTC)",
    "bound_set": "a certified bound set below the archive (the spec's `bound_set = SECONDS`, JSON)",
    "started": "when the invocation started",
    "metadata": "machine, core count, package versions, git commit and experiment text (JSON)",
}


def store_columns() -> str:
    from benchmark.runner import store

    out = []
    for table, columns in store.COLUMNS.items():
        rows = [[_code(c), _cell(COLUMN_MEANINGS.get(c, ""))] for c in columns]
        out.append(f"**Table `{table}`**\n\n" + _table(["column", "meaning"], rows))
    return "\n\n".join(out) + "\n"


# --------------------------------------------------------------------------------------------- solvers

STATUS_MEANINGS = {
    "optimal": "proven optimal for the objective. Only a solver whose class declares "
    "`proves_optimality = True` may say it; another solver's claim is stored as `feasible`.",
    "feasible": "valid routes, not proven optimal (a heuristic's answer, or an exact solver stopped "
    "before its proof).",
    "timeout": "an exact solver's budget ran out before it found a solution, or the runner killed the job "
    "at its hard limit; without `proves_infeasibility` an empty timeout is stored as `no_solution`.",
    "infeasible": "proven: no solution exists. Said by a solver whose class declares "
    "`proves_infeasibility = True`, or by `Solver.solve` for every solver when one waypoint's round trip "
    "alone breaks the flight-time limit (the reason names it).",
    "no_solution": "the solver found none within its budget: a failure of the solver, not of the "
    "instance; it proves nothing. Also routes that break the flight-time limit or eq. 9.",
    "error": "the solver or its worker failed (an exception, a crash or signal, an unknown status); the "
    "message says why.",
}

SOLVER_WHAT = {
    "aco": "the seed paper's multi-objective ant colony system (MOACS; two pheromone matrices, ant groups, "
    "eqs. 10–15), numba; the paper's Table 3 defaults and 1000 iterations",
    "aco-ls": "the same colony with local search (2-opt, relocate, swap, idling a UAV) on each iteration's "
    "best and on the archive",
    "bnp": "branch-and-price for proven min-max optima (f2), on the certified bound's master",
    "dp": "exact dynamic programming over task subsets (Held–Karp, then the split among N_v UAVs); "
    "whole exact fronts; up to 20 tasks",
    "greedy": "the paper's initial assignment P(0): a random UAV takes its nearest free waypoint",
    "ilp-cbc": "the integer program on CBC (PuLP); lexicographic optima, exact fronts by ε-constraint",
    "ilp-cvxpy": "the integer program through cvxpy (its HiGHS backend)",
    "ilp-highs": "the integer program on HiGHS (highspy): compact two-index model or the paper's (1)–(9) "
    "with MTZ",
    "lkh": "LKH-3 (Helsgaun) through LKHpy, min-sum or min-max mTSP; academic and non-commercial use only",
    "ortools": "Google OR-Tools routing: a multi-start over first-solution strategies, guided local search",
    "pyvrp": "PyVRP's hybrid genetic search; min-max by bisection on the route length limit",
}


def _solver_class(spec: str):
    module, name = spec.split(":")
    return getattr(importlib.import_module(module), name)


def _options(cls) -> str:
    if cls.__init__ is object.__init__:
        return "none"
    params = [p for p in inspect.signature(cls.__init__).parameters.values() if p.name != "self"]
    shown = [
        p.name if p.default is inspect.Parameter.empty else f"{p.name}={_json(p.default)}" for p in params
    ]
    return ", ".join(f"`{text}`" for text in shown) or "none"


def _json(value) -> str:
    """A default as `--param` takes it: JSON (true, null, "text"), numbers without trailing zeros."""
    return _number(value) if isinstance(value, float) else json.dumps(value)


def _statuses(cls) -> str:
    says = []
    if getattr(cls, "proves_optimality", False):
        says.append("optimal")
    says.append("feasible")
    if cls.proves_infeasibility:
        says += ["timeout", "infeasible"]
    says.append("no_solution")
    return ", ".join(f"`{s}`" for s in says)


def solver_table() -> str:
    from solvers.registry import SOLVERS

    rows = []
    for name in sorted(SOLVERS):
        cls = _solver_class(SOLVERS[name])
        what = SOLVER_WHAT.get(name) or (inspect.getdoc(cls) or "").split("\n\n")[0]
        extra = []
        if hasattr(cls, "pareto"):
            extra.append("exact Pareto front")
        if cls.time_dependent:
            extra.append("plans in time on dynamic missions")
        rows.append([_code(name), _cell(what), _options(cls), _statuses(cls), _cell(", ".join(extra))])
    return _table(["solver", "what it is", "options (defaults)", "statuses it reports", "also"], rows) + "\n"


def statuses() -> str:
    from solvers.interface import STATUSES

    missing = [s for s in STATUSES if s not in STATUS_MEANINGS]
    if missing:
        raise PluginError(f"docs/hooks.py: STATUS_MEANINGS lacks {', '.join(missing)}")
    return "\n".join(
        f"`{s}`\n:   {STATUS_MEANINGS[s][0].upper()}{STATUS_MEANINGS[s][1:]}\n" for s in STATUSES
    )


# -------------------------------------------------------------------------------------------- certificates

CERT_MEANINGS = {
    "n_uavs": "the fleet size N_v the claim is for",
    "bound": 'T as an exact fraction `"p/q"`: every solution has f2 > T',
    "unit": "cost integers per metre (costs are floored to 1/`unit` m)",
    "delta": 'the resource unit in metres, `"p/q"`; `1/unit` makes lengths exact to 1/`unit` m',
    "pi": "integer duals, one per task in file order",
    "matrix": "sha256 of the cost matrix as little-endian float64, row after row",
    "instance": "provenance: the instance",
    "model": "provenance: the cost model",
    "ng": "one neighbourhood per task (task positions, its own first); `[]` = q-routes",
    "grain": "resource units per layer of the checker's completion table (default 1)",
    "cuts": 'subset-row cuts: `{"tasks": [3 positions], "memory": [positions], "dual": integer ≤ 0}`',
    "f1": "a bound-set step: every solution with f2 ≤ T has f1 > F (an exact fraction)",
    "tree": "a proof tree: a list of nodes (branches, route leaves, Lagrangian leaves)",
}


def certificate_fields() -> str:
    from solvers.bounds import checker

    rows = [[_code(k), "required", _cell(CERT_MEANINGS.get(k, ""))] for k in checker.REQUIRED]
    rows += [[_code(k), "optional", _cell(CERT_MEANINGS.get(k, ""))] for k in checker.OPTIONAL]
    tree = [[_code(k), _cell(CERT_MEANINGS.get(k, ""))] for k in checker.TREE]
    leaf = ", ".join(f"`{k}`" for k in checker.LEAF)
    cut = ", ".join(f"`{k}`" for k in checker.CUT_FIELDS)
    return (f"{_table(['field', '', 'meaning'], rows)}\n\nA cut has exactly the fields {cut}. A proof tree "
            f"has the fields below; the duals go in its Lagrangian leaves, each with the fields {leaf}.\n\n"
            f"{_table(['field', 'meaning'], tree)}\n")  # fmt: skip


def checker_limits() -> str:
    from solvers.bounds import checker

    limits = [("MAX_LABELS", "labels created in one labelling"), ("MAX_UNITS", "grains of resource a route"),
              ("MAX_TABLE", "entries of one completion table, (grains + 1) × tasks"),
              ("MAX_TREE_TABLE", "completion-table entries summed over a proof tree's leaves"),
              ("MAX_MEMORIES", _cell("ng memories, the sum over the tasks of 2^(|N_j| − 1)")),
              ("MAX_TASKS", "tasks"), ("MAX_CUTS", "cuts"), ("MAX_HOOD", "tasks in one ng neighbourhood"),
              ("MAX_DIGITS", "digits of a numerator, denominator or dual"),
              ("MAX_NODES", "nodes of a proof tree")]  # fmt: skip
    from solvers.bounds import fast_checker

    def value(module, name):
        return f"{getattr(module, name):,}" if hasattr(module, name) else "(the fields' reader's)"

    rows = [[_code(name), value(checker, name), value(fast_checker, name) if name[4:] not in
             ("TASKS", "CUTS", "HOOD", "DIGITS", "NODES") else "the same", what]
            for name, what in limits if hasattr(checker, name)]  # fmt: skip
    return _table(["limit", "plain", "compiled", "of"], rows) + "\n"


def include(path: str) -> str:
    file = (ROOT / path).resolve()
    if ROOT not in file.parents or not file.is_file():
        raise PluginError(f"include {path}: no such file in the repository")
    return file.read_text(encoding="utf-8")


def include_shifted(path: str) -> str:
    """A Markdown file from the repository root with its headings one level down (under the page's)."""
    out, fenced = [], False
    for line in include(path).splitlines():
        fenced ^= line.startswith("```")
        out.append("#" + line if line.startswith("#") and not fenced else line)
    return "\n".join(out) + "\n"


GENERATORS = {
    "cli": cli,
    "schema": schema,
    "ranges": ranges,
    "experiment-schema": experiment_schema,
    "store-columns": store_columns,
    "solver-table": solver_table,
    "statuses": statuses,
    "certificate-fields": certificate_fields,
    "checker-limits": checker_limits,
    "include": include,
    "include-shifted": include_shifted,
}
