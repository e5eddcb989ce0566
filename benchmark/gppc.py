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

FREE, BLOCKED = set(".GS"), set("@OTW")  # Moving AI cell letters
SPAN = 1e5  # seconds a map state lasts: longer than any query's flight at 1 m/s
TOL = 1e-6
MAX_SIDE = 4096  # cells a side: the replay builds a 1 m grid of the whole map


class _Lines:
    """A file's non-blank lines, read one at a time; every failure names the file and the line."""

    def __init__(self, path: Path):
        self.path, data = path, path.read_bytes()
        try:
            text = data.decode("ascii")
        except UnicodeDecodeError:
            raise InputError(path, "file", "not a text file (non-ASCII bytes)") from None
        if "\0" in text:
            raise InputError(path, "file", "not a text file (NUL bytes)")
        self.rows = [(i, line.split()) for i, line in enumerate(text.splitlines(), 1) if line.strip()]
        self.k, self.line = 0, 1

    def more(self) -> bool:
        return self.k < len(self.rows)

    def fail(self, field: str, reason: str):
        raise InputError(f"{self.path}:{self.line}", field, reason)

    def next(self, field: str) -> list[str]:
        if not self.more():
            self.fail(field, "missing: the file ends early")
        self.line, fields = self.rows[self.k]
        self.k += 1
        return fields

    def keyed(self, key: str, n: int = 1) -> list[str]:
        """The values of the line `key v1 .. vn`."""
        f = self.next(key)
        if f[0] != key or len(f) != n + 1:
            self.fail(key, f"expected '{key}' and {n} value(s), got {' '.join(f)!r}")
        return f[1:]

    def int(self, field: str, text: str, lo: int, hi: int) -> int:
        try:
            v = int(text)
        except ValueError:
            self.fail(field, f"{text!r} is not an integer")
        if not lo <= v <= hi:
            self.fail(field, f"{v} is outside [{lo}, {hi}]")
        return v


def _map(lines: _Lines, field: str, height: int, width: int) -> np.ndarray:
    """`height` rows of `width` cell letters; True where blocked."""
    out = np.zeros((height, width), dtype=bool)  # [row y, column x]
    for y in range(height):
        f = lines.next(f"{field} row {y}")
        row = "".join(f)
        if len(f) != 1 or len(row) != width:
            lines.fail(f"{field} row {y}", f"expected {width} cells, got {len(row)}")
        if bad := set(row) - FREE - BLOCKED:
            lines.fail(f"{field} row {y}", f"unknown cell letter(s) {''.join(sorted(bad))!r}")
        out[y] = [c in BLOCKED for c in row]
    return out


def read_patches(path: Path) -> list[np.ndarray]:
    """The kit's patch file: `type patch`, `patches N`, then N times `patch i`, `height h`, `width w`,
    `map` and h rows of w cells."""
    lines = _Lines(path)
    if lines.keyed("type") != ["patch"]:
        lines.fail("type", "not a GPPC patch file (type patch)")
    n = lines.int("patches", lines.keyed("patches")[0], 0, 10**6)
    out = []
    for i in range(n):
        if lines.int("patch", lines.keyed("patch")[0], 0, n - 1) != i:
            lines.fail("patch", f"expected patch {i} (patches are numbered in order)")
        h = lines.int(f"patch {i} height", lines.keyed("height")[0], 1, MAX_SIDE)
        w = lines.int(f"patch {i} width", lines.keyed("width")[0], 1, MAX_SIDE)
        lines.keyed("map", 0)
        out.append(_map(lines, f"patch {i}", h, w))
    if lines.more():
        lines.next("file")
        lines.fail("file", f"text after the {n} patches the header announces")
    return out


def read_scenario(path: Path) -> tuple[int, int, list[np.ndarray], list[tuple]]:
    """The kit's scenario: a header (`version 2`, `height`, `width`, `cost 1 octile`, `patch FILE`),
    `commands`, then `P bucket id x y` (paste patch id with its top-left cell at column x, row y; it must
    fit the map) and `Q bucket sx sy gx gy cost` (cells of the map; cost -1 or a finite number >= 0).
    Returns (height, width, patches, commands) with commands ("P", id, x, y, line) or
    ("Q", sx, sy, gx, gy, cost, line)."""
    lines = _Lines(path)
    if lines.keyed("version") != ["2"]:
        lines.fail("version", "not a GPPC dynamic scenario (version 2)")
    h = lines.int("height", lines.keyed("height")[0], 1, MAX_SIDE)
    w = lines.int("width", lines.keyed("width")[0], 1, MAX_SIDE)
    if lines.keyed("cost", 2) != ["1", "octile"]:
        lines.fail("cost", "only 'cost 1 octile' (the kit's 8-connected unit grid) is replayed")
    name = lines.keyed("patch")[0]
    patch_file = path.parent / name
    if Path(name).name != name or not patch_file.is_file():
        lines.fail("patch", f"{name!r} is not a file beside the scenario")
    lines.keyed("commands", 0)
    patches = read_patches(patch_file)
    commands = []
    while lines.more():
        f = lines.next("command")
        text = " ".join(f)
        if f[0] in ("P", "Q") and len(f) in (5, 7):
            lines.int(f"{f[0]} bucket", f[1], 0, 10**9)
        if f[0] == "P" and len(f) == 5:
            pid = lines.int("P patch id", f[2], 0, len(patches) - 1)
            ph, pw = patches[pid].shape
            x = lines.int("P x", f[3], 0, w - pw)  # the patch lies inside the map
            y = lines.int("P y", f[4], 0, h - ph)
            commands.append(("P", pid, x, y, text))
        elif f[0] == "Q" and len(f) == 7:
            sx, gx = (lines.int(k, v, 0, w - 1) for k, v in (("Q sx", f[2]), ("Q gx", f[4])))
            sy, gy = (lines.int(k, v, 0, h - 1) for k, v in (("Q sy", f[3]), ("Q gy", f[5])))
            try:
                cost = float(f[6])
            except ValueError:
                lines.fail("Q cost", f"{f[6]!r} is not a number")
            if not (cost == -1 or 0 <= cost < np.inf):
                lines.fail("Q cost", f"{f[6]} is neither -1 (no path) nor a finite cost >= 0")
            commands.append(("Q", sx, sy, gx, gy, cost, text))
        else:
            lines.fail("command", f"expected 'P bucket id x y' or 'Q bucket sx sy gx gy cost', got {text!r}")
    return h, w, patches, commands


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
    h, w, patches, commands = read_scenario(scen_path)
    cur = np.zeros((h, w), dtype=bool)  # the kit's map starts with every cell free
    asked, state = [], 0
    since = {}  # blocked cell -> the state it was blocked from
    windows = defaultdict(list)  # cell -> [(first state, end state)] while it was blocked
    for cmd in commands:
        if queries is not None and len(asked) >= queries:
            break
        if cmd[0] == "P":
            _, pid, x, y, _ = cmd
            p = patches[pid]
            view = cur[y : y + p.shape[0], x : x + p.shape[1]]  # inside the map: read_scenario checked
            state += 1
            for dy, dx in zip(*np.nonzero(view != p)):  # only the cells that flip
                cell = (x + dx, y + dy)
                if p[dy, dx]:
                    since[cell] = state
                else:
                    windows[cell].append((since.pop(cell), state))
            view[:] = p
        else:
            _, sx, sy, gx, gy, cost, line = cmd
            asked.append((state, sx, sy, gx, gy, cost, line))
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
