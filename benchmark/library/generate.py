"""`uavbench generate`: seeded random missions with walls and polygons, every waypoint reachable.

With `dynamic` = K, K more obstacles are dynamic: squares that appear for a time window or move along
a track while their window lasts (README, "Dynamic obstacles"). Each is kept only if it never comes near
a waypoint, and every window closes, so the world ends as the static map: every waypoint is reachable
at some time and a UAV can always hover at a waypoint (FIFO legs). With `gates` = G, G walls cross the
map from side to side (vertical, evenly spaced), each with a 3 m door that a dynamic square shuts during
two windows: a UAV that must pass waits at the door or is already through, so hovering pays, and a
planner that ignores time is caught out.

Waypoints sit on free nodes of a 1 m grid inside the largest connected free region, so every one is
reachable from the start depot under the grid model (and so under visibility too). The same arguments
give the same file, byte for byte.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import shapely

from solvers.costs.geometry import Obstacles
from solvers.costs.grid import Grid
from solvers.costs.moving import swept
from solvers.errors import InputError
from solvers.instance import Schedule
from solvers.problem import Problem

from .readers import read_instance

LAYOUTS = ("uniform", "clustered")


def _obstacles(rng: np.random.Generator, k: int, w: float, h: float) -> list[tuple[str, list]]:
    """Alternating walls (segments) and convex polygons, each well inside the map."""
    out, size = [], min(w, h)
    for i in range(k):
        cx, cy = rng.uniform(0.1 * w, 0.9 * w), rng.uniform(0.1 * h, 0.9 * h)
        if i % 2 == 0:
            a, half = rng.uniform(0, math.pi), rng.uniform(0.03, 0.1) * size
            dx, dy = half * math.cos(a), half * math.sin(a)
            out.append(
                ("wall", [[round(cx - dx, 2), round(cy - dy, 2)], [round(cx + dx, 2), round(cy + dy, 2)]])
            )
        else:
            r = rng.uniform(0.015, 0.05) * size
            angles = np.sort(rng.uniform(0, 2 * math.pi, rng.integers(3, 7)))
            pts = [[round(cx + r * math.cos(t), 2), round(cy + r * math.sin(t), 2)] for t in angles]
            if shapely.Polygon(pts).area < 0.2 * r * r:  # nearly flat: use a square instead
                pts = [
                    [round(cx - r, 2), round(cy - r, 2)],
                    [round(cx + r, 2), round(cy - r, 2)],
                    [round(cx + r, 2), round(cy + r, 2)],
                    [round(cx - r, 2), round(cy + r, 2)],
                ]
            out.append(("polygon", pts))
    return out


def _dynamic(rng: np.random.Generator, k: int, w: float, h: float, waypoints: np.ndarray, speed: float):
    """K dynamic squares (module docstring) as TOML inline tables; at most 50 draws each."""
    out, size = [], min(w, h)
    crossing = math.hypot(w, h) / speed  # the time a UAV takes to cross the map
    for i in range(k):
        for _ in range(50):
            cx, cy = rng.uniform(0.15 * w, 0.85 * w), rng.uniform(0.15 * h, 0.85 * h)
            r = rng.uniform(0.08, 0.16) * size
            pts = [[round(cx - r, 2), round(cy - r, 2)], [round(cx + r, 2), round(cy - r, 2)],
                   [round(cx + r, 2), round(cy + r, 2)], [round(cx - r, 2), round(cy + r, 2)]]  # fmt: skip
            on = round(float(rng.uniform(0, crossing)), 2)
            off = round(on + float(rng.uniform(0.5, 1.5)) * crossing, 2)
            track = []
            if i % 2 == 1:  # a mover: two legs, out and partly back, during its window
                a, dist = rng.uniform(0, 2 * math.pi), rng.uniform(0.15, 0.3) * size
                mid = round((on + off) / 2, 2)
                dx, dy = round(dist * math.cos(a), 2), round(dist * math.sin(a), 2)
                track = [[on, 0.0, 0.0], [mid, dx, dy], [off, round(dx / 2, 2), round(dy / 2, 2)]]
            d = Schedule(shapely.Polygon(pts), ((on, off),), tuple(map(tuple, track)))
            if (
                Obstacles([swept(d)], 0.0).point_blocked(waypoints).any()
                or shapely.distance(swept(d), shapely.MultiPoint(waypoints)) < 2.0
            ):  # keep 2 m (two grid steps) from every waypoint and its connector
                continue
            entry = f"points = {pts}, active = [[{on:g}, {off:g}]]"
            if track:
                entry += ", track = [" + ", ".join(f"[{t:g}, {x:g}, {y:g}]" for t, x, y in track) + "]"
            out.append(f"  {{ {entry} }},")
            break
    return out


def _gates(rng: np.random.Generator, g: int, w: float, h: float, speed: float):
    """G crossing walls with a door each (module docstring): the walls as (kind, points) and the doors'
    blockers as TOML inline tables."""
    walls, doors, crossing = [], [], math.hypot(w, h) / speed
    for i in range(g):
        x = round(w * (i + 1) / (g + 1), 2)
        y = round(float(rng.uniform(0.2 * h, 0.8 * h)), 2)
        walls += [("wall", [[x, 0.0], [x, round(y - 1.5, 2)]]), ("wall", [[x, round(y + 1.5, 2)], [x, h]])]
        t = np.round(np.cumsum(rng.uniform(0.1, 0.5, 4)) * crossing, 2)  # shut, open, shut, open
        pts = [[round(x - 1.5, 2), round(y - 1.5, 2)], [round(x + 1.5, 2), round(y - 1.5, 2)],
               [round(x + 1.5, 2), round(y + 1.5, 2)], [round(x - 1.5, 2), round(y + 1.5, 2)]]  # fmt: skip
        doors.append(f"  {{ points = {pts}, active = [[{t[0]:g}, {t[1]:g}], [{t[2]:g}, {t[3]:g}]] }},")
    return walls, doors


def generate(
    n_waypoints: int,
    n_obstacles: int,
    seed: int,
    layout: str = "uniform",
    width: float = 100.0,
    height: float = 100.0,
    closed: bool = False,
    fleet: tuple[int, ...] = (2, 4),
    dynamic: int = 0,
    gates: int = 0,
) -> str:
    if n_waypoints < 2:
        raise InputError("--waypoints", "waypoints", f"need at least 2, got {n_waypoints}")
    if n_obstacles < 0:
        raise InputError("--obstacles", "obstacles", f"must not be negative, got {n_obstacles}")
    if dynamic < 0:
        raise InputError("--dynamic", "dynamic", f"must not be negative, got {dynamic}")
    most = max(0, int((width - 2) // 4))  # walls at least 4 m apart
    if not 0 <= gates <= most:
        why = f"must lie in [0, {most}] on a {width:g} m wide map, got {gates}"
        raise InputError("--gates", "gates", why)
    if layout not in LAYOUTS:
        raise InputError("--layout", "layout", f"unknown layout {layout!r} (known: {', '.join(LAYOUTS)})")
    rng = np.random.default_rng(seed)
    obstacles = _obstacles(rng, n_obstacles, width, height)
    speed = 5.0 if dynamic or gates else 20.0  # dynamic: slow enough that the obstacles' windows matter
    walls, doors = _gates(rng, gates, width, height, speed) if gates else ([], [])
    obstacles += walls
    geoms = [shapely.LineString(p) if kind == "wall" else shapely.Polygon(p) for kind, p in obstacles]
    try:
        obs = Obstacles(geoms)
        grid = Grid.build((0, 0, width, height), 1.0, obs)
    except shapely.errors.GEOSException as e:  # obstacles of centimetres, crowded on a tiny map
        why = f"{n_obstacles} obstacles on a {width:g} x {height:g} m map break the geometry ({e})"
        raise InputError("--obstacles", "obstacles", f"{why}: fewer obstacles or a larger map") from None
    labels = grid.components()
    nodes = np.arange(grid.n_nodes)
    xy = grid.node_xy(nodes)
    free = ~obs.point_blocked(xy) if geoms else np.ones(len(nodes), bool)
    for _, (foot, top) in walls[::2]:  # waypoints 2.5 m clear of every door's blocker
        free &= np.maximum(np.abs(xy[:, 0] - foot[0]), np.abs(xy[:, 1] - top[1] - 1.5)) > 4.0
    main = np.bincount(labels[free]).argmax()
    candidates = nodes[free & (labels == main)]
    if len(candidates) < n_waypoints:
        raise InputError(
            "--waypoints", "waypoints", f"only {len(candidates)} free grid nodes for {n_waypoints}"
        )
    if layout == "uniform":
        chosen = rng.choice(candidates, n_waypoints, replace=False)
    else:  # clusters around a few centres, drawn among free nodes by distance
        centres = xy[rng.choice(candidates, max(2, n_waypoints // 10), replace=False)]
        pts = xy[candidates]
        step = max(1, 2**22 // len(centres))  # rows of the distance table at a time: ~32 MB, whatever n
        d = np.concatenate([
            np.min(np.hypot(p[:, None, 0] - centres[None, :, 0], p[:, None, 1] - centres[None, :, 1]), axis=1)
            for p in (pts[a : a + step] for a in range(0, len(pts), step))
        ])  # fmt: skip
        weight = np.exp(-((d / (0.06 * min(width, height))) ** 2)) + 1e-12
        chosen = rng.choice(candidates, n_waypoints, replace=False, p=weight / weight.sum())
    wp = xy[chosen]
    moving = doors + (_dynamic(rng, dynamic, width, height, wp, speed) if dynamic else [])
    tag = (f"-g{gates}" if gates else "") + (f"-d{dynamic}" if dynamic else "")
    lines = [
        f'name = "gen-n{n_waypoints}-k{n_obstacles}{tag}-{layout}-s{seed}"',
        f'description = "generated: {n_waypoints} waypoints, {n_obstacles} obstacles'
        + (f", {gates} gates" if gates else "")
        + (f" and {len(moving)} dynamic ones" if moving else "")
        + f', {layout} layout, {width:g} x {height:g} m"',
        f'source = "uavbench generate --waypoints {n_waypoints} --obstacles {n_obstacles} --seed {seed} '
        f"--layout {layout} --map {width:g}x{height:g}{' --closed' if closed else ''} "
        f"--fleet {' '.join(map(str, fleet))}{f' --dynamic {dynamic}' if dynamic else ''}"
        f'{f" --gates {gates}" if gates else ""}"',
        "",
        "waypoints = [",
        *(f"  {{ id = {i + 1}, x = {x:g}, y = {y:g} }}," for i, (x, y) in enumerate(wp)),
        "]",
        "",
        "obstacles = [",
        *(
            f"  {{ from = {p[0]}, to = {p[1]} }}," if kind == "wall" else f"  {{ points = {p} }},"
            for kind, p in obstacles
        ),
        *moving,
        "]",
        "",
        "[map]",
        'model = "grid"',
        f"bounds = [0, 0, {width:g}, {height:g}]",
        "resolution = 1.0",
        "",
        "[depots]",
        "start = 1",
        f"end = {1 if closed else n_waypoints}",
        "",
        "[fleet]",
        f"sizes = {list(fleet)}",
        f"speed = {speed!r}",
        "altitude = 15.0",
        "",
    ]
    return "\n".join(lines)


def generated_problem(n_waypoints: int, seed: int, closed: bool, dynamic: int = 0) -> Problem:
    """A small generated obstacle map (60 x 40 m, 6 obstacles, fleet 2 and 3) as a Problem under its
    grid model: the maps of the `fronts` and `exact` quality suites and of the exact-oracle tests."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "map.toml"
        path.write_text(generate(n_waypoints, 6, seed, "uniform", 60.0, 40.0, closed, (2, 3), dynamic))
        return Problem.from_instance(read_instance(path))
