"""Instance files by suffix: uavbench TOML (`.toml`, through `schema`), TSPLIB (`.tsp`), min-max mTSP text
(`.txt`), and geographic missions (`.geojson`, `.kml`, QGroundControl's `.plan`: `benchmark.geo.missions`).
Every reader returns a validated `solvers.instance.Instance` or raises `InputError` naming the file, the
field and the reason."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
from vrplib.parse import parse_vrplib

from solvers.costs.metrics import TSPLIB_METRICS
from solvers.errors import InputError
from solvers.instance import MAX_UAVS, Fleet, Instance

from .schema import _fail, check_file, read_toml

MTSPLIB_FLEETS = (2, 3, 5, 7)  # the MTSPLib convention, for a bare .tsp file


def read_instance(path: str | Path) -> Instance:
    """Read any supported instance file, by its suffix."""
    from ..geo.missions import read_geojson, read_kml, read_plan

    path = Path(path)
    readers = {
        ".toml": read_toml,
        ".tsp": read_tsplib,
        ".txt": read_mtsp_txt,
        ".geojson": read_geojson,
        ".kml": read_kml,
        ".plan": read_plan,
    }
    if path.suffix not in readers:
        known = ", ".join(readers)
        raise InputError(path, "", f"unsupported file type {path.suffix!r} (known: {known})")
    check_file(path)
    return readers[path.suffix](path)


def _coordinate_instance(
    name: str, src: str, xy: np.ndarray, metric: str, sizes, description: str
) -> Instance:
    """An obstacle-free instance with closed tours from node 1 (TSPLIB and mTSP conventions)."""
    if len(xy) < 2:
        _fail(src, "nodes", f"need at least 2 nodes, got {len(xy)}")
    bad = ~np.isfinite(xy).all(axis=1)
    if bad.any():
        _fail(src, f"nodes[{int(np.argmax(bad)) + 1}]", "coordinates must be finite numbers")
    bounds = (*xy.min(axis=0), *xy.max(axis=0))
    return Instance(
        name=name,
        ids=tuple(range(1, len(xy) + 1)),
        xy=xy,
        start=0,
        end=0,
        fleet=Fleet(tuple(sizes), speed=1.0),
        model="euclidean",
        bounds=tuple(map(float, bounds)),
        metric=metric,
        description=description,
        path=src,
    )


def read_tsplib(path: Path) -> Instance:
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(src, "", "not UTF-8 text") from None
    try:
        data = parse_vrplib(text, compute_edge_weights=False)
    except Exception as e:  # vrplib raises assorted errors on malformed files
        raise InputError(src, "", f"malformed TSPLIB file: {e}") from None
    kind = data.get("edge_weight_type")
    if kind is None:
        _fail(src, "EDGE_WEIGHT_TYPE", f"missing (supported: {', '.join(TSPLIB_METRICS)})")
    if kind not in TSPLIB_METRICS:
        _fail(src, "EDGE_WEIGHT_TYPE", f"{kind!r} not supported (supported: {', '.join(TSPLIB_METRICS)})")
    sections = _tsplib_sections(text)
    if "NODE_COORD_SECTION" not in sections:
        _fail(src, "NODE_COORD_SECTION", "missing")
    lines = sections["NODE_COORD_SECTION"]
    if any(len(tokens) != 3 for _, tokens in lines):
        no = next(no for no, tokens in lines if len(tokens) != 3)
        _fail(src, "NODE_COORD_SECTION", f"line {no}: every node line needs `id x y`")
    dimension = data.get("dimension")
    if dimension is None:
        _fail(src, "DIMENSION", "missing")
    if not isinstance(dimension, int) or dimension < 1:
        _fail(src, "DIMENSION", f"must be a positive integer, got {dimension!r}")
    if len(lines) != dimension:
        _fail(src, "NODE_COORD_SECTION", f"{len(lines)} node lines, but DIMENSION says {dimension}")
    order = _node_order(src, "NODE_COORD_SECTION", lines)
    try:
        xy = np.array([[float(t) for t in lines[k][1][1:]] for k in order])
    except ValueError:
        raise InputError(src, "NODE_COORD_SECTION", "every coordinate must be a number") from None
    depot = _depot(src, sections.get("DEPOT_SECTION"), dimension)
    if depot != 1:  # the depot leads: node ids stay the file's
        order = [depot - 1] + [k for k in range(dimension) if k != depot - 1]
        xy = xy[order]
    inst = _coordinate_instance(
        str(data.get("name", path.stem)),
        src,
        xy,
        TSPLIB_METRICS[kind],
        MTSPLIB_FLEETS,
        str(data.get("comment", "")),
    )
    return dataclasses.replace(inst, ids=tuple(k + 1 for k in order)) if depot != 1 else inst


def _tsplib_sections(text: str) -> dict[str, list[tuple[int, list[str]]]]:
    """Each `*_SECTION` of a TSPLIB file: its data lines as (line number, tokens)."""
    sections: dict[str, list] = {}
    current = None
    for no, line in enumerate(text.splitlines(), 1):
        tokens = line.replace(":", " : ", 1).split() if re.match(r"\s*[A-Z_]+\s*:", line) else line.split()
        if not tokens:
            continue
        if tokens[0] == "EOF":
            break
        if tokens[0].endswith("_SECTION"):
            current = sections.setdefault(tokens[0], [])
        elif len(tokens) > 1 and tokens[1] == ":":  # a specification line ends any section
            current = None
        elif current is not None:
            current.append((no, tokens))
    return sections


def _node_order(src: str, section: str, lines: list[tuple[int, list[str]]]) -> list[int]:
    """Node ids are identities 1..n, each once: the line index of node 1, 2, ..., n."""
    n, first = len(lines), {}
    for k, (no, tokens) in enumerate(lines):
        if not re.fullmatch(r"\d+", tokens[0]):
            _fail(src, section, f"line {no}: node id {tokens[0]!r} is not a positive integer")
        node = int(tokens[0])
        if node in first:
            _fail(src, section, f"node id {node} repeats: lines {lines[first[node]][0]} and {no}")
        if not 1 <= node <= n:
            _fail(
                src, section, f"line {no}: node id {node} outside 1..{n} (ids must run 1 to the node count)"
            )
        first[node] = k
    return [first[node] for node in range(1, n + 1)]


def _depot(src: str, lines, dimension: int) -> int:
    """The one depot of a DEPOT_SECTION (node ids, ended by -1); node 1 without one."""
    if lines is None:
        return 1
    ids = [t for _, tokens in lines for t in tokens]
    if "-1" not in ids:
        _fail(src, "DEPOT_SECTION", "not terminated by -1")
    ids = ids[: ids.index("-1")]
    if len(ids) != 1:
        _fail(src, "DEPOT_SECTION", f"needs exactly one depot (closed tours from one depot), got {len(ids)}")
    if not re.fullmatch(r"\d+", ids[0]) or not 1 <= int(ids[0]) <= dimension:
        _fail(src, "DEPOT_SECTION", f"depot {ids[0]!r} is not a node (ids run 1..{dimension})")
    return int(ids[0])


def read_mtsp_txt(path: Path) -> Instance:
    """`name DIST [n] m`, then `id x y` lines; depot = node 1. The shipped files disagree on n (some count
    the depot, some do not, some omit it), so the node lines are authoritative and m is the last number."""
    src = str(path)
    try:
        numbered = [
            (no, ln.split()) for no, ln in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        ]
    except UnicodeDecodeError:
        raise InputError(src, "", "not UTF-8 text") from None
    lines = [(no, t) for no, t in numbered if t and t != ["EOF"]]  # some files end with a TSPLIB-style EOF
    if not lines:
        _fail(src, "header", "empty file")
    head = lines[0][1]
    if len(head) < 3 or not all(re.fullmatch(r"\d+", t) for t in head[2:]):
        _fail(src, "header", f"expected `name DIST [n] m`, got {' '.join(head)!r}")
    if head[1] not in TSPLIB_METRICS:
        _fail(src, "header", f"DIST {head[1]!r} not supported (supported: {', '.join(TSPLIB_METRICS)})")
    m = int(head[-1])
    if not 1 <= m <= MAX_UAVS:
        _fail(src, "header", f"fleet size must lie in [1, {MAX_UAVS}], got {m}")
    nodes = lines[1:]
    bad = next((no for no, t in nodes if len(t) != 3), None)
    if bad is not None:
        _fail(src, "nodes", f"line {bad}: every node line needs `id x y`")
    order = _node_order(src, "nodes", nodes)
    try:
        xy = np.array([[float(t) for t in nodes[k][1][1:]] for k in order]).reshape(-1, 2)
    except ValueError as e:
        raise InputError(src, "nodes", f"not a number: {e}") from None
    return _coordinate_instance(path.stem, src, xy, TSPLIB_METRICS[head[1]], (m,), f"{head[0]} with m = {m}")
