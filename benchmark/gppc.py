"""`uavbench gppc SCEN`: the leg planner checked against the GPPC dynamic start kit.

The kit (github.com/gppc-dev/startkit-dynamic, MIT) replays a scenario on an 8-connected grid (no corner
cutting, octile costs) that starts all free: `P bucket id x y` pastes patch `id` (a small grid of the
scenario's patch file, Moving AI cells: '.', 'G', 'S' free; '@', 'O', 'T', 'W' blocked) with its top-left
cell at column x, row y, and `Q bucket sx sy gx gy cost` asks for a shortest path of the map as it is then,
with its optimal cost.

The replay uses uavbench's own model, not the kit's: every cell is a grid node (resolution 1 m), every
blocked cell a unit square (the strict reading with clearance 0 forbids touching a square's corner, which
is the kit's no-corner-cutting rule), the cells that never change are static obstacles, and each group of
cells that the patches block and free at the same moments is one dynamic obstacle whose windows are the
map states in which it is blocked (state j lasts [j SPAN, (j + 1) SPAN]). Each query is an SIPP search at
speed 1 m/s leaving at its state's start: its arrival minus its departure must be the kit's cost (a
search that can only arrive by waiting for a later map state answers "no path", as the kit's -1 does).
"""

from __future__ import annotations

from bisect import bisect_left
from collections import defaultdict
from pathlib import Path

import numpy as np
import shapely

from solvers.costs.geometry import Obstacles
from solvers.costs.grid import Grid
from solvers.costs.moving import Moving
from solvers.costs.sipp import intervals, search_space, sipp
from solvers.errors import InputError
from solvers.instance import Schedule

FREE = set(".GS")
SPAN = 1e5  # seconds a map state lasts: longer than any query's flight at 1 m/s
TOL = 1e-6


def _grid(src: str, rows: list[str], height: int, width: int) -> np.ndarray:
    if len(rows) != height or any(len(r) != width for r in rows):
        raise InputError(src, "map", f"expected {height} rows of {width} cells")
    return np.array([[c not in FREE for c in row] for row in rows], dtype=bool)  # [row y, column x]


def read_patches(path: Path) -> list[np.ndarray]:
    tokens = path.read_text().split()
    if tokens[:2] != ["type", "patch"] or tokens[2] != "patches":
        raise InputError(path, "header", "not a GPPC patch file (type patch, patches N)")
    out, k = [], 4
    for _ in range(int(tokens[3])):
        h, w = int(tokens[k + 3]), int(tokens[k + 5])  # patch i height h width w map rows...
        out.append(_grid(str(path), tokens[k + 7 : k + 7 + h], h, w))
        k += 7 + h
    return out


def _cells(cells) -> shapely.Geometry:
    """The union of unit squares around cells (x, y), built from each row's runs of cells."""
    by_row = defaultdict(list)
    for x, y in cells:
        by_row[y].append(x)
    boxes = []
    for y, xs in by_row.items():
        xs = np.sort(xs)
        for run in np.split(xs, np.flatnonzero(np.diff(xs) > 1) + 1):
            boxes.append(shapely.box(run[0] - 0.5, y - 0.5, run[-1] + 0.5, y + 0.5))
    return shapely.union_all(boxes)


def replay(scen_path: Path, queries: int | None = None) -> list[tuple]:
    """(query line, the kit's cost, ours) for the first `queries` queries (all by default); inf where
    there is no path (the kit writes -1)."""
    tokens = scen_path.read_text().split()
    if tokens[:2] != ["version", "2"] or "commands" not in tokens:
        raise InputError(scen_path, "header", "not a GPPC dynamic scenario (version 2)")
    h, w = int(tokens[tokens.index("height") + 1]), int(tokens[tokens.index("width") + 1])
    grid0 = np.zeros((h, w), dtype=bool)  # the kit's map starts with every cell free
    patches = read_patches(scen_path.parent / tokens[tokens.index("patch") + 1])
    asked, cur, state = [], grid0.copy(), 0
    since = {(x, y): 0 for y, x in zip(*np.nonzero(grid0))}  # blocked cell -> the state it was blocked from
    windows = defaultdict(list)  # cell -> [(first state, end state)] while it was blocked
    k = tokens.index("commands") + 1
    while k < len(tokens) and (queries is None or len(asked) < queries):
        if tokens[k] == "P":
            pid, x, y = map(int, tokens[k + 2 : k + 5])
            p = patches[pid]
            view = cur[y : y + p.shape[0], x : x + p.shape[1]]
            state += 1
            for dy, dx in zip(*np.nonzero(view != p)):  # only the cells that flip
                cell = (x + dx, y + dy)
                if p[dy, dx]:
                    since[cell] = state
                else:
                    windows[cell].append((since.pop(cell), state))
            view[:] = p
            k += 5
        else:
            sx, sy, gx, gy = map(int, tokens[k + 2 : k + 6])
            asked.append((state, sx, sy, gx, gy, float(tokens[k + 6]), " ".join(tokens[k : k + 7])))
            k += 7
    for cell, first in since.items():
        windows[cell].append((first, None))  # blocked to the end
    asked_states = sorted({a[0] for a in asked})

    def end(b):  # the positions of the queried states before state b (all, for None)
        return len(asked_states) if b is None else bisect_left(asked_states, b)

    groups = defaultdict(list)  # cells blocked in the same queried states (by position) form one obstacle
    for cell, spans in windows.items():
        seen = tuple(
            i for i, q in enumerate(asked_states) if any(a <= q and (b is None or q < b) for a, b in spans)
        )
        if seen:  # a cell blocked only between queries never matters
            groups[seen].append(cell)
    schedules, static = [], []
    for seen, cells in groups.items():
        shape = _cells(cells)
        if len(seen) == len(asked_states):  # blocked in every queried state: a static obstacle
            static.append(shape)
            continue
        runs = np.split(np.array(seen), np.flatnonzero(np.diff(seen) > 1) + 1)  # runs of queried states
        wins = tuple((asked_states[r[0]] * SPAN, (asked_states[r[-1]] + 1) * SPAN) for r in runs)
        schedules += [Schedule(part, wins) for part in shapely.get_parts(shape)]
    static = list(shapely.get_parts(shapely.union_all(static))) if static else []
    grid = Grid.build((0, 0, w - 1, h - 1), 1.0, Obstacles(static))
    node_ptr, node_iv, mv_ptr, mv_iv = intervals(grid, Moving(schedules, 0.0))
    work, heap = search_space(node_ptr)
    out = []
    for gen, (state, sx, sy, gx, gy, cost, line) in enumerate(asked, 1):
        t0 = state * SPAN
        graph = (grid.free, grid.ny, 1.0, 1.0, node_ptr, node_iv, mv_ptr, mv_iv)
        arrival, _ = sipp(*graph, sx * grid.ny + sy, t0, gx * grid.ny + gy, *work, *heap, gen)
        took = arrival - t0  # a path that waits past its state's span is one the map as it was lacks
        out.append((line, np.inf if cost < 0 else cost, took if took < SPAN else np.inf))
    return out


def main(args) -> int:
    rows = replay(Path(args.scenario), args.queries)
    bad = [
        (line, want, got)
        for line, want, got in rows
        if not (want == got or abs(want - got) <= TOL * max(1.0, want))
    ]
    for line, _, got in bad[:10]:
        print(f"  differs: {line}: ours {got:.11g}")
    worst = max((abs(want - got) for _, want, got in rows if want < np.inf), default=0.0)
    print(f"{args.scenario}: {len(rows)} queries, {len(rows) - len(bad)} equal to the kit's optimum "
          f"(largest difference {worst:.2e})")  # fmt: skip
    return 0 if not bad else 1
