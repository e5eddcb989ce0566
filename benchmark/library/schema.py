"""The mission schema: the fields of a uavbench TOML file (pydantic models), their physical ranges, and the
one way an Instance is built from such data (`instance_from_dict`), with one-line errors. The TOML reader,
the geographic readers (GeoJSON, KML) and the planner all build through it."""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import shapely
from pydantic import BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Tag, ValidationError

from solvers.costs.geometry import Obstacles
from solvers.costs.metrics import METRICS
from solvers.costs.moving import swept
from solvers.energy import Airframe
from solvers.errors import InputError
from solvers.instance import MAX_UAVS, Fleet, Instance, Reference, Schedule

MAX_COORDINATE = 1e7  # metres: 10,000 km, beyond any mission; keeps the geometry's arithmetic exact enough


Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]


Pair = Annotated[list[Coordinate], Field(min_length=2, max_length=2)]


class Strict(BaseModel):
    """No unknown keys, no type coercion, no NaN or infinity in any number."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class _Map(Strict):
    model: Literal["grid", "visibility", "euclidean"]
    bounds: Annotated[list[Coordinate], Field(min_length=4, max_length=4)] | None = None
    resolution: float = 1.0
    clearance: float = 0.0
    metric: Literal[tuple(METRICS)] = "exact"  # solvers.costs.metrics


class _Depots(Strict):
    start: int
    end: int


MAX_NAME = 200  # characters of a waypoint's name


def _plain_name(value):
    """A waypoint's name: text of at most MAX_NAME characters, without control characters."""
    if isinstance(value, str) and any(ord(c) < 32 or 0x7F <= ord(c) < 0xA0 for c in value):
        raise ValueError("a name has no control characters (newlines, tabs, NUL)")
    return value


class _Waypoint(Strict):
    id: int
    x: Coordinate
    y: Coordinate
    name: Annotated[str | None, Field(max_length=MAX_NAME), BeforeValidator(_plain_name)] = None
    alt: float | None = None  # metres above home; None: fleet.altitude


Seconds = Annotated[float, Field(ge=0, le=1e9)]


Window = Annotated[list[Seconds], Field(min_length=2, max_length=2)]


def _one_window(value):
    """`active = [t_on, t_off]` (numbers, not lists) is one window: [[t_on, t_off]]."""
    if isinstance(value, list) and value and not any(isinstance(v, list | dict) for v in value):
        return [value]
    return value


class _Timed(Strict):
    """What makes an obstacle dynamic: time windows and a track (README, "Dynamic obstacles")."""

    active: Annotated[list[Window] | None, BeforeValidator(_one_window)] = None
    track: list[Annotated[list[float], Field(min_length=3, max_length=3)]] | None = None


class _Segment(_Timed):
    start: Pair = Field(alias="from")
    to: Pair


class _Polygon(_Timed):
    points: list[Pair]


class _Bar(_Timed):  # the paper's horizontal bars
    x_from: Coordinate
    x_to: Coordinate
    y: Coordinate


def _obstacle_kind(v) -> str | None:
    if isinstance(v, dict):
        for key, kind in (("x_from", "bar"), ("points", "polygon"), ("from", "segment")):
            if key in v:
                return kind
    return None


_Obstacle = Annotated[
    Annotated[_Segment, Tag("segment")] | Annotated[_Polygon, Tag("polygon")] | Annotated[_Bar, Tag("bar")],
    Discriminator(
        _obstacle_kind,
        custom_error_type="obstacle_kind",
        custom_error_message="an obstacle needs `from`/`to`, `points`, or `x_from`/`x_to`/`y`",
    ),
]


class _Airframe(Strict):  # Zeng, Xu & Zhang 2019 (solvers.energy); their Table I by default
    delta: float = Airframe.delta
    rho: float = Airframe.rho
    s: float = Airframe.s
    A: float = Airframe.A
    omega: float = Airframe.omega
    R: float = Airframe.R
    k: float = Airframe.k
    W: float = Airframe.W
    d0: float = Airframe.d0


class _Fleet(Strict):
    sizes: list[int]
    speed: float = 20.0
    altitude: float = 0.0
    max_flight_time: float | None = None
    battery_wh: float | None = None
    airframe: _Airframe = _Airframe()


class _Reference(Strict):
    objective: Literal["sum", "max"]
    n_uavs: int
    value: float
    proven: bool = False
    source: str = ""


class _InstanceFile(Strict):
    name: str
    description: str = ""
    source: str = ""
    map: _Map
    depots: _Depots
    waypoints: list[_Waypoint]
    obstacles: list[_Obstacle] = []
    fleet: _Fleet
    reference: list[_Reference] = []


def field_path(loc) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part not in ("segment", "polygon", "bar"):
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def schema_error(src: str, e: ValidationError) -> InputError:
    """The first schema violation as one `FILE: field: reason` error."""
    err = e.errors()[0]
    reason = {"missing": "missing field", "extra_forbidden": "unknown field"}.get(err["type"], err["msg"])
    reason = reason.removeprefix("Value error, ")  # a validator's own message
    return InputError(src, field_path(err["loc"]), reason[0].lower() + reason[1:])


MAX_FILE_BYTES = 256 * 2**20  # far above any mission (10^5 waypoints in TSPLIB take ~3 MB); read whole


def check_file(path: Path) -> None:
    """A file to read: present, a regular file (not a folder, a FIFO or a device), readable, and of a
    size worth reading whole; else one line saying which."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(path, "", "no such file") from None
    except OSError as e:
        raise InputError(path, "", f"cannot read: {e.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = (
            "a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device"
        )
        raise InputError(path, "", f"not a regular file ({kind})")
    if st.st_size > MAX_FILE_BYTES:
        raise InputError(
            path, "", f"{st.st_size:,} bytes, more than the {MAX_FILE_BYTES:,} a file of this tool may have"
        )
    try:
        path.open("rb").close()
    except OSError as e:
        raise InputError(path, "", f"cannot read: {e.strerror}") from None


def load_toml(path: Path, schema: type[BaseModel]) -> BaseModel:
    """A TOML file validated against a schema (instance or experiment files), or a one-line error."""
    src = str(path)
    check_file(Path(path))
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise InputError(src, "", f"malformed TOML: {e}") from None
    except UnicodeDecodeError:
        raise InputError(src, "", "not UTF-8 text") from None
    except RecursionError:
        raise InputError(src, "", "malformed TOML: values nested too deeply") from None
    try:
        return schema.model_validate(raw)
    except ValidationError as e:
        raise schema_error(src, e) from None
    except RecursionError:
        raise InputError(src, "", "values nested too deeply") from None


def read_toml(path: Path) -> Instance:
    """A uavbench TOML file's Instance."""
    return _build(load_toml(path, _InstanceFile), str(path))


def instance_from_dict(raw: dict, src: str) -> Instance:
    """An instance from the TOML schema's data (a geographic mission projected, the planner's edit), with
    the same checks and one-line errors as a TOML file."""
    try:
        spec = _InstanceFile.model_validate(raw)
    except ValidationError as e:
        raise schema_error(src, e) from None
    return _build(spec, src)


def _fail(src: str, field: str, reason: str):
    raise InputError(src, field, reason)


# Physical ranges (inclusive; None: may be left out): wide enough for any aircraft, narrow enough that the
# arithmetic downstream (grids, exact fractions, the power model, int64 scalings) stays finite and exact.
RANGES = {
    "map.resolution": (1e-3, 1e5, "m"),
    "map.clearance": (0.0, 1e5, "m"),
    "fleet.speed": (0.01, 300.0, "m/s"),
    "fleet.altitude": (-1e3, 1e5, "m"),
    "fleet.max_flight_time": (1e-3, 1e7, "s"),
    "fleet.battery_wh": (1e-3, 1e7, "Wh"),
    "fleet.airframe.delta": (1e-6, 1.0, "(profile drag coefficient)"),
    "fleet.airframe.rho": (1e-3, 10.0, "kg/m^3"),
    "fleet.airframe.s": (1e-4, 1.0, "(rotor solidity)"),
    "fleet.airframe.A": (1e-4, 1e4, "m^2"),
    "fleet.airframe.omega": (1e-2, 1e5, "rad/s"),
    "fleet.airframe.R": (1e-3, 100.0, "m"),
    "fleet.airframe.k": (0.0, 10.0, "(induced power correction)"),
    "fleet.airframe.W": (1e-2, 1e7, "N"),
    "fleet.airframe.d0": (0.0, 100.0, "(fuselage drag ratio)"),
}


def _check_ranges(src: str, spec: _InstanceFile) -> None:
    """Every physical number of the file within its range, named with its unit."""
    lo, hi, unit = RANGES["fleet.altitude"]
    for w in spec.waypoints:  # a waypoint's own altitude: the fleet altitude's range
        if w.alt is not None and not lo <= w.alt <= hi:
            _fail(
                src,
                f"waypoints[id={w.id}].alt",
                f"{w.alt:g} is outside the physical range [{lo:g}, {hi:g}] {unit}",
            )
    for field, (lo, hi, unit) in RANGES.items():
        value = spec
        for part in field.split("."):
            value = getattr(value, part)
        if value is not None and not lo <= value <= hi:
            _fail(src, field, f"{value:g} is outside the physical range [{lo:g}, {hi:g}] {unit}")


def _build(spec: _InstanceFile, src: str) -> Instance:
    m, f = spec.map, spec.fleet
    if not spec.waypoints:
        _fail(src, "waypoints", "empty waypoint list")
    ids = [w.id for w in spec.waypoints]
    seen = set()
    for wid in ids:
        if wid in seen:
            _fail(src, f"waypoints[id={wid}]", "duplicate waypoint id")
        seen.add(wid)
    for key in ("start", "end"):
        if getattr(spec.depots, key) not in seen:
            _fail(src, f"depots.{key}", f"waypoint {getattr(spec.depots, key)} is not among the waypoints")
    _check_ranges(src, spec)
    if m.metric != "exact" and m.model != "euclidean":
        why = f"{m.metric!r} is a metric of the euclidean model; {m.model} measures real lengths"
        _fail(src, "map.metric", why)
    if m.model == "grid" and m.bounds is None:
        _fail(src, "map.bounds", "required by the grid model")
    if m.bounds is not None and not (m.bounds[0] < m.bounds[2] and m.bounds[1] < m.bounds[3]):
        _fail(src, "map.bounds", "need xmin < xmax and ymin < ymax")
    if not f.sizes:
        _fail(src, "fleet.sizes", "empty list")
    if min(f.sizes) < 1:
        _fail(src, "fleet.sizes", f"fleet size must be at least 1, got {min(f.sizes)}")
    if max(f.sizes) > MAX_UAVS:
        _fail(src, "fleet.sizes", f"fleet size must be at most {MAX_UAVS}, got {max(f.sizes)}")
    for i, r in enumerate(spec.reference):
        if not 1 <= r.n_uavs <= MAX_UAVS:
            _fail(src, f"reference[{i}].n_uavs", f"fleet size must lie in [1, {MAX_UAVS}], got {r.n_uavs}")
    xy = np.array([[w.x, w.y] for w in spec.waypoints], dtype=float)
    geoms = [_geometry(o, i, src) for i, o in enumerate(spec.obstacles)]
    timed = {i: _schedule(o, g, i, src) for i, (o, g) in enumerate(zip(spec.obstacles, geoms))}
    timed = {i: d for i, d in timed.items() if d is not None}
    if timed and m.model != "grid":
        first = min(timed)
        field = "active" if spec.obstacles[first].active is not None else "track"  # what made it dynamic
        _fail(src, f"obstacles[{first}].{field}", "dynamic obstacles need the grid model (map.model)")
    geoms_static = [g for i, g in enumerate(geoms) if i not in timed]
    _check_waypoints(src, ids, xy, m.bounds, geoms_static, m.clearance)
    for i, d in timed.items():  # a waypoint must be clear at all times: a UAV can always hover there
        hit = Obstacles([swept(d)], m.clearance).point_blocked(xy)
        if hit.any():
            k = int(np.argmax(hit))
            _fail(src, f"waypoints[id={ids[k]}]", f"lies in the path of dynamic obstacles[{i}] at some time")
    return Instance(
        name=spec.name,
        ids=tuple(ids),
        xy=xy,
        start=ids.index(spec.depots.start),
        end=ids.index(spec.depots.end),
        fleet=Fleet(
            tuple(f.sizes),
            f.speed,
            f.altitude,
            f.max_flight_time,
            f.battery_wh,
            Airframe(**f.airframe.model_dump()),
        ),
        model=m.model,
        bounds=tuple(m.bounds) if m.bounds else None,
        resolution=m.resolution,
        clearance=m.clearance,
        metric=m.metric,
        obstacles=tuple(geoms_static),
        dynamic=tuple(timed.values()),
        description=spec.description,
        source=spec.source,
        references=tuple(
            Reference(r.objective, r.n_uavs, r.value, r.proven, r.source, f"{r.value!r}")
            for r in spec.reference
        ),
        path=src,
        names=tuple(w.name or "" for w in spec.waypoints) if any(w.name for w in spec.waypoints) else (),
        altitudes=tuple(w.alt for w in spec.waypoints)
        if any(w.alt is not None for w in spec.waypoints)
        else (),
    )


def _geometry(o, i: int, src: str) -> shapely.Geometry:
    if isinstance(o, _Bar):
        if o.x_from > o.x_to:
            _fail(src, f"obstacles[{i}].x_from", f"must not exceed x_to ({o.x_from:g} > {o.x_to:g})")
        a, b = (o.x_from, o.y), (o.x_to, o.y)
    elif isinstance(o, _Segment):
        a, b = tuple(o.start), tuple(o.to)
    else:
        poly = shapely.Polygon(o.points) if len(o.points) >= 3 else None
        if poly is None or not poly.is_valid or poly.area <= 0:
            _fail(
                src,
                f"obstacles[{i}].points",
                "degenerate polygon (needs 3 or more points enclosing a positive area, "
                "not self-intersecting)",
            )
        return poly
    return shapely.Point(a) if a == b else shapely.LineString([a, b])


def _schedule(o, geometry, i: int, src: str) -> Schedule | None:
    """The obstacle's time windows and track, checked; None for a static obstacle."""
    if o.active is None and o.track is None:
        return None
    windows = sorted(tuple(w) for w in o.active or [])
    if o.active is not None and not windows:
        _fail(src, f"obstacles[{i}].active", "empty list (leave it out for an obstacle present at all times)")
    for k, (a, b) in enumerate(windows):
        if not a < b:
            _fail(src, f"obstacles[{i}].active", f"window [{a:g}, {b:g}] needs t_on < t_off")
        if k and a <= windows[k - 1][1]:
            _fail(src, f"obstacles[{i}].active", "windows overlap or touch: merge them")
    track = [tuple(p) for p in o.track or []]
    if o.track is not None and not track:
        _fail(src, f"obstacles[{i}].track", "empty list (leave it out for an obstacle that stays)")
    for k, (t, dx, dy) in enumerate(track):
        if not (0 <= t <= 1e9 and abs(dx) <= MAX_COORDINATE and abs(dy) <= MAX_COORDINATE):
            _fail(src, f"obstacles[{i}].track[{k}]", "needs 0 <= t <= 1e9 and offsets within 1e7 m")
        if k and t <= track[k - 1][0]:
            _fail(src, f"obstacles[{i}].track[{k}]", "times must increase strictly")
    return Schedule(geometry, tuple(windows), tuple(track))


def _check_waypoints(src, ids, xy, bounds, geoms, clearance) -> None:
    if bounds is not None:
        x0, y0, x1, y1 = bounds
        out = (xy[:, 0] < x0) | (xy[:, 0] > x1) | (xy[:, 1] < y0) | (xy[:, 1] > y1)
        if out.any():
            k = int(np.argmax(out))
            _fail(src, f"waypoints[id={ids[k]}]", f"({xy[k, 0]:g}, {xy[k, 1]:g}) lies outside map.bounds")
    if geoms:
        hit = Obstacles(geoms, clearance).point_blocked(xy)
        if hit.any():
            k = int(np.argmax(hit))
            where = f"within clearance {clearance:g} m of" if clearance > 0 else "on"
            _fail(src, f"waypoints[id={ids[k]}]", f"({xy[k, 0]:g}, {xy[k, 1]:g}) lies {where} an obstacle")
