"""A bound certificate's fields, read and validated: the one reader that both certificate checkers
(`solvers.bounds.checker`, the plain reference, and `solvers.bounds.fast_checker`, the compiled one) call.
It judges nothing: it checks each field's type, range and size and returns the claim as frozen dataclasses
(`Claim`, `Tree` of `Branch`, `Long` and `Claim` leaves, `Cut`), or raises one InputError naming the file,
the field and the reason.

Numbers are read as digit strings: a JSON integer of more than MAX_DIGITS + 1 digits is kept as its digit
count (`LongInteger`) and refused unconverted, so neither Python's int-string limit nor a float conversion
is ever reached, and ranges are compared as integers. T, delta and F are exact fractions "p/q" (digits
only). A certificate holds at most MAX_CUTS cuts, neighbourhoods of at most MAX_HOOD tasks, and a proof
tree at most MAX_NODES nodes, each node but the root the child of exactly one, children after their parent.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

from ..errors import InputError

MAX_TASKS = 1000
MAX_CUTS = 2000
MAX_HOOD = 16  # tasks in one ng neighbourhood
MAX_DIGITS = 60  # of a numerator or denominator, and of a dual
MAX_NODES = 100_000  # of a proof tree
START = END = -1  # in an arc: the start depot as its tail, the end depot as its head

REQUIRED = ("n_uavs", "bound", "unit", "delta", "pi", "matrix")
OPTIONAL = ("instance", "model", "ng", "grain", "cuts", "f1")
LEAF = ("pi", "delta", "ng", "grain", "cuts")  # a Lagrangian leaf's own fields in a proof tree
TREE = tuple(k for k in REQUIRED + OPTIONAL if k not in LEAF) + ("tree",)
CUT_FIELDS = ("tasks", "memory", "dual")
_FRACTION = re.compile(r"(\d{1,60})(?:/(\d{1,60}))?")


@dataclass(frozen=True)
class Claim:
    """A certificate's fields, validated: every solution with `n_uavs` UAVs has f2 > `bound` (with `f1`:
    every one with f2 <= `bound` has f1 > `f1`)."""

    n_uavs: int
    bound: Fraction
    unit: int
    delta: Fraction
    pi: tuple[int, ...]
    matrix: str
    ng: tuple[tuple[int, ...], ...]  # () = q-routes
    instance: str = ""
    model: str = ""
    grain: int = 1  # resource units per layer of the completion table
    cuts: tuple[Cut, ...] = ()
    f1: Fraction | None = None

    @property
    def target(self) -> Fraction:
        """What L(pi, sigma) must exceed, in metres: F, or N_v T (a solution with f2 <= T has f1 <= N_v T)."""
        return self.n_uavs * self.bound if self.f1 is None else self.f1


@dataclass(frozen=True)
class Cut:
    """A limited-memory subset-row cut on three tasks (positions), with its dual sigma <= 0."""

    tasks: tuple[int, int, int]
    memory: tuple[int, ...]
    dual: int


@dataclass(frozen=True)
class Branch:
    """A node of a proof tree that splits its solutions on the arc (tail, head): node `without` holds
    those that do not fly it, node `with_` those that do."""

    arc: tuple[int, int]
    without: int
    with_: int


@dataclass(frozen=True)
class Long:
    """A leaf of a proof tree closed by a route (task positions) whose every arc is flown on its branch,
    so that each of its solutions flies it, and which is longer than T'."""

    route: tuple[int, ...]


@dataclass(frozen=True)
class Tree:
    """A proof tree: `nodes[0]` is the root; a leaf is a Claim (its L(pi, sigma) over the relaxed routes
    that avoid the arcs its branch removes) or a Long route."""

    n_uavs: int
    bound: Fraction
    matrix: str
    nodes: tuple[Claim | Branch | Long, ...]
    f1: Fraction | None = None


@dataclass(frozen=True)
class LongInteger:
    """A JSON integer of more than MAX_DIGITS + 1 digits, kept as its digit count: never converted."""

    digits: int


def _json_integer(text: str) -> int | LongInteger:
    digits = len(text.lstrip("-"))
    return LongInteger(digits) if digits > MAX_DIGITS + 1 else int(text)


def read(path: str | Path) -> Claim:
    """The certificate in the JSON file `path`, validated (InputError naming the field otherwise)."""
    try:
        raw = json.loads(Path(path).read_bytes().decode("utf-8"), parse_int=_json_integer)
    except UnicodeDecodeError:
        raise InputError(path, "", "not a bound certificate: not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise InputError(path, "", f"not a bound certificate: not JSON ({e.msg}, line {e.lineno})") from None
    except RecursionError:
        raise InputError(path, "", "not a bound certificate: nested too deep") from None
    return parse(raw, path)


def parse(raw, source) -> Claim | Tree:
    """Validate the fields of a certificate (a JSON object): types, ranges, sizes."""

    def bad(field, reason):
        return InputError(source, field, reason)

    if not isinstance(raw, dict):
        raise bad("", f"not a bound certificate: a JSON object is needed, got {type(raw).__name__}")
    if "tree" in raw:
        return _tree(raw, source)
    for key in raw:
        if key not in REQUIRED + OPTIONAL:
            raise bad(key, f"unknown field (fields: {', '.join(REQUIRED + OPTIONAL)})")
    for key in REQUIRED:
        if key not in raw:
            raise bad(key, "missing")
    n_uavs = _integer(raw["n_uavs"], "n_uavs", source, 1, 1000)
    bound = _fraction(raw["bound"], "bound", source)
    delta = _fraction(raw["delta"], "delta", source)
    if bound <= 0 or delta <= 0:
        raise bad("bound" if bound <= 0 else "delta", "must be > 0")
    unit = _integer(raw["unit"], "unit", source, 1, 10**12)
    pi = raw["pi"]
    if not isinstance(pi, list) or not pi:
        raise bad("pi", "a non-empty list of integer duals is needed")
    limit = 10**MAX_DIGITS
    pi = tuple(_integer(p, f"pi[{k}]", source, -limit, limit) for k, p in enumerate(pi))
    matrix = raw["matrix"]
    if not isinstance(matrix, str) or not re.fullmatch(r"[0-9a-f]{64}", matrix):
        raise bad("matrix", "a sha256 hex digest (64 characters 0-9a-f) is needed")
    hoods = raw.get("ng", [])
    if not isinstance(hoods, list) or (hoods and len(hoods) != len(pi)):
        raise bad(
            "ng", f"a list of one neighbourhood per task ({len(pi)}, one per dual in pi) is needed, or []"
        )
    ng = []
    for j, row in enumerate(hoods):
        field = f"ng[{j}]"
        if not isinstance(row, list) or not 1 <= len(row) <= MAX_HOOD:
            raise bad(field, f"a list of 1 to {MAX_HOOD} task positions is needed")
        row = tuple(_integer(t, field, source, 0, len(pi) - 1) for t in row)
        if row[0] != j or len(set(row)) != len(row):
            raise bad(field, f"must start with its own task {j} and name each task once")
        ng.append(row)
    for key in ("instance", "model"):
        if not isinstance(raw.get(key, ""), str):
            raise bad(key, "a string is needed")
    grain = _integer(raw.get("grain", 1), "grain", source, 1, 10**12)
    cuts = _cuts(raw.get("cuts", []), len(pi), source)
    f1 = None if raw.get("f1", "") == "" else _fraction(raw["f1"], "f1", source)
    return Claim(n_uavs, bound, unit, delta, pi, matrix, tuple(ng), raw.get("instance", ""),
                 raw.get("model", ""), grain, cuts, f1)  # fmt: skip


def _tree(raw: dict, source) -> Tree:
    """A proof tree's fields: the claim's (no duals of its own) and `tree`, a list of nodes, each one of
    {"arc": [tail, head], "without": node, "with": node} (tail a task position or "start", head a task
    position or "end"; children after their parent, each node but the root a child of exactly one),
    {"route": [task positions]}, or a Lagrangian leaf {"pi", "delta" and optionally "ng", "grain",
    "cuts"}, read as a certificate with the claim's fields."""
    for key in raw:
        if key not in TREE:
            raise InputError(source, key, f"not a field of a proof tree (fields: {', '.join(TREE)}; duals "
                             "go in its leaves)")  # fmt: skip
    for key in ("n_uavs", "bound", "unit", "matrix"):
        if key not in raw:
            raise InputError(source, key, "missing")
    nodes = raw["tree"]
    if not isinstance(nodes, list) or not 1 <= len(nodes) <= MAX_NODES:
        raise InputError(source, "tree", f"a list of 1 to {MAX_NODES} nodes is needed")
    claim = {k: v for k, v in raw.items() if k != "tree"}
    parents, out = [0] * len(nodes), []
    for k, node in enumerate(nodes):
        field = f"tree[{k}]"
        if not isinstance(node, dict):
            raise InputError(source, field, "a node (a JSON object) is needed")
        if "arc" in node:
            if sorted(node) != ["arc", "with", "without"]:
                raise InputError(source, field, "a branch has the fields arc, without, with")
            arc = node["arc"]
            if not isinstance(arc, list) or len(arc) != 2:
                raise InputError(source, f"{field}.arc", "[tail, head] is needed")
            tail = START if arc[0] == "start" else _integer(arc[0], f"{field}.arc", source, 0, MAX_TASKS)
            head = END if arc[1] == "end" else _integer(arc[1], f"{field}.arc", source, 0, MAX_TASKS)
            if tail == head != START:
                raise InputError(source, f"{field}.arc", "a task to itself is no arc")
            children = [_integer(node[key], f"{field}.{key}", source, k + 1, len(nodes) - 1)
                        for key in ("without", "with")]  # fmt: skip
            for child in children:
                parents[child] += 1
            out.append(Branch((tail, head), *children))
        elif "route" in node:
            route = node["route"]
            if sorted(node) != ["route"] or not isinstance(route, list):
                raise InputError(
                    source, field, "a route leaf has the one field route, a list of task positions"
                )
            out.append(Long(tuple(_integer(t, f"{field}.route", source, 0, MAX_TASKS) for t in route)))
        else:
            for key in node:
                if key not in LEAF:
                    raise InputError(
                        source, f"{field}.{key}", f"not a field of a leaf (fields: {', '.join(LEAF)})"
                    )
            try:
                out.append(parse({**claim, **node}, source))
            except InputError as e:
                raise InputError(source, f"{field}.{e.field}", e.reason) from None
    for k, count in enumerate(parents[1:], 1):
        if count != 1:
            raise InputError(source, "tree", f"not a tree: node {k} is the child of {count} nodes, not 1")
    root = parse({**claim, "pi": [0], "delta": 1}, source)  # the claim's own fields, validated
    return Tree(root.n_uavs, root.bound, root.matrix, tuple(out), root.f1)


def _cuts(raw, m: int, source) -> tuple[Cut, ...]:
    """The `cuts` field: a list of {"tasks": 3 distinct task positions, "memory": distinct positions that
    hold them, "dual": an integer <= 0}."""
    if not isinstance(raw, list) or len(raw) > MAX_CUTS:
        raise InputError(source, "cuts", f"a list of at most {MAX_CUTS} cuts is needed")
    out = []
    for c, cut in enumerate(raw):
        field = f"cuts[{c}]"
        if not isinstance(cut, dict) or sorted(cut) != sorted(CUT_FIELDS):
            raise InputError(source, field, f"an object with the fields {', '.join(CUT_FIELDS)} is needed")
        for key in ("tasks", "memory"):
            if not isinstance(cut[key], list) or not 1 <= len(cut[key]) <= m:
                raise InputError(source, f"{field}.{key}", f"a list of 1 to {m} task positions (one per dual "
                                 "in pi) is needed")  # fmt: skip
        tasks, memory = (tuple(_position(t, f"{field}.{key}", source, m) for t in cut[key]) for key in
                         ("tasks", "memory"))  # fmt: skip
        if len(tasks) != 3 or len(set(tasks)) != 3:
            raise InputError(source, f"{field}.tasks", "three distinct task positions are needed")
        if len(set(memory)) != len(memory) or not set(tasks) <= set(memory):
            raise InputError(source, f"{field}.memory", "distinct task positions that hold the cut's tasks")
        dual = _integer(cut["dual"], f"{field}.dual", source, -(10**MAX_DIGITS), 0)
        out.append(Cut(tasks, memory, dual))
    return tuple(out)


def _show(x) -> str:
    """A field's value for a message, short and without converting a long integer or a float."""
    if isinstance(x, LongInteger):
        return f"an integer of {x.digits} digits"
    if isinstance(x, int) and not isinstance(x, bool):
        if -(10**15) < x < 10**15:
            return str(x)
        k = int(abs(x).bit_length() * 0.30103)  # the digit count, or one less
        digits = k + (abs(x) >= 10**k) + (abs(x) >= 10 ** (k + 1))
        power = abs(x) == 10 ** (digits - 1)
        return ("-" if x < 0 else "") + f"10^{digits - 1}" if power else f"an integer of {digits} digits"
    if isinstance(x, str):
        return json.dumps(x[:40])
    if isinstance(x, list | dict):
        return f"a {'list' if isinstance(x, list) else 'JSON object'} of {len(x)} items"
    return json.dumps(x)  # a float, bool or null: always short


def _position(x, field, source, m: int) -> int:
    """A task position: one of the m duals' tasks."""
    if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x < m:
        raise InputError(source, field, f"a task position 0..{m - 1} (one per dual in pi) is needed, "
                         f"got {_show(x)}")  # fmt: skip
    return x


def _integer(x, field, source, lo: int, hi: int) -> int:
    """An integer in [lo, hi], compared as an integer (never as a float)."""
    if isinstance(x, LongInteger):
        raise InputError(source, field, f"an integer of at most {MAX_DIGITS + 1} digits is needed, got "
                         f"{_show(x)}")  # fmt: skip
    if isinstance(x, bool) or not isinstance(x, int):
        raise InputError(source, field, f"an integer is needed, got {_show(x)}")
    if not lo <= x <= hi:
        raise InputError(source, field, f"must lie in [{_show(lo)}, {_show(hi)}], got {_show(x)}")
    return x


def _fraction(x, field, source) -> Fraction:
    """An exact non-negative fraction written "p/q" or "p" (digits only), or a JSON integer."""
    if isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 10**MAX_DIGITS:
        return Fraction(x)
    match = _FRACTION.fullmatch(x) if isinstance(x, str) else None
    if match is None or match.group(2) is not None and int(match.group(2)) == 0:
        raise InputError(source, field, f'an exact fraction "p/q" (digits, q > 0, at most {MAX_DIGITS} each) '
                         f"is needed, got {_show(x)}")  # fmt: skip
    return Fraction(int(match.group(1)), int(match.group(2) or 1))
