"""`uavbench plan`: the mission planner, a FastAPI app served by uvicorn on 127.0.0.1.

The server holds the mission being edited (every edit is kept, valid or not, so nothing is lost) and runs
every solve in the runner's isolated worker process (`benchmark.runner.worker`: a hard time limit, a
crash or a kill costs only that job). One job runs at a time; a new one or a cancel
(`/api/jobs/{id}/cancel`) kills the running one, and a job outlives the page that started it (a reload
reattaches). Results come back with the real obstacle-avoiding path of every leg.

The mission is versioned: every accepted write (PUT /api/mission with the version it was made from)
bumps it, and a write made from an older version is refused (409), so two tabs never overwrite each
other; each page polls GET /api/state (the version and the current job) and reloads what another tab
changed, reattaches to a running job after a reload, and marks results solved for an older version stale.
A cancelled or killed worker is replaced by a warm spare at once. Every number a result carries is the
validator's (`solvers.validator`) for the routes drawn, in the mission's unit (m, or s on a dynamic one).

API (JSON): GET /api/state, GET/PUT /api/mission, POST /api/solve -> {job}, GET /api/jobs/{id}, POST
/api/jobs/{id}/cancel, POST /api/front, POST /api/fleet, POST /api/save, POST /api/export, POST
/api/experiment, POST /api/project. Errors are {"error": {"field", "reason"}} with status 422 (409 for a
stale mission write), the CLI's one-line errors.

Threat model: any page the user visits can send requests to 127.0.0.1. `Guard` answers only the
planner's own page: the Host must be this server (127.0.0.1, localhost or [::1] at its port: a DNS
rebinding name is refused), an Origin header must be that too, every /api/ request carries the per-run
token that only the served page holds (a foreign page cannot read it, nor set the header without a CORS
preflight, which is never granted), bodies are JSON (application/json: no "simple" cross-site POST) of
at most MAX_BODY bytes with a Content-Length. Writes stay inside the planner's folder (`--workdir`),
named by relative paths without "..", and never replace a file unless the page confirmed it.
"""

from __future__ import annotations

import contextlib
import copy
import json
import re
import secrets
import tempfile
import threading
import time
import uuid
from pathlib import Path

import numpy as np
from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool

from solvers.errors import InputError
from solvers.interface import OBJECTIVES
from solvers.problem import Problem
from solvers.registry import names as solver_names
from solvers.validator import validate

from ..geo.plans import export_plans
from ..library.readers import read_instance
from ..runner.worker import WorkerProcess
from . import mission as missions

STATIC = Path(__file__).parent / "static"
FRONT_TASKS = 16  # the exact dp front up to this many tasks (well under a second), else the aco-ls archive
MAX_BUDGET = 600.0
GRACE = 10.0  # seconds past a job's budget before its worker is killed
MAX_BODY = 8 * 2**20  # bytes of one request body (a 100,000-waypoint mission is ~5 MB)
TOKEN_HEADER = "x-uavbench-token"
LOCAL = ("127.0.0.1", "localhost", "[::1]")
OSM_TILES = "https://tile.openstreetmap.org/{z}/{x}/{y}.png"  # the default base map (`--tiles`)
OSM_ATTRIBUTION = '&copy; <a href="https://www.openstreetmap.org/copyright">OpenStreetMap</a> contributors'


class Guard:
    """ASGI middleware: refuse every request that is not from the planner's own page (the module's
    threat model), before the app sees it: 403 (Host, Origin, token), 415 (not JSON), 411 (no
    Content-Length), 413 (too large)."""

    def __init__(self, app, token: str, port: int | None):
        self.app, self.token = app, token
        self.hosts = {f"{h}:{port}" if port else h for h in LOCAL}

    def refusal(self, scope) -> tuple[int, str] | None:
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        if headers.get("host", "").lower() not in self.hosts:
            return 403, "this server answers only as " + " or ".join(sorted(self.hosts))
        origin = headers.get("origin")
        if origin is not None and origin.lower() not in {f"http://{h}" for h in self.hosts}:
            return 403, f"requests from {origin[:80]} are refused"
        if scope["path"].startswith("/api/") and not secrets.compare_digest(
            headers.get(TOKEN_HEADER, "").encode(), self.token.encode()
        ):
            return 403, "the planner's token is missing or wrong (open the page the server printed)"
        if scope["method"] in ("POST", "PUT", "PATCH", "DELETE"):
            kind = headers.get("content-type", "").split(";")[0].strip().lower()
            if kind != "application/json" and (headers.get("content-length", "0") != "0" or kind):
                return 415, "request bodies are application/json"
            length = headers.get("content-length")
            if length is None or not re.fullmatch(r"[0-9]{1,12}", length):  # what int() reads, bounded
                return 411, "a Content-Length is needed"
            if int(length) > MAX_BODY:
                return 413, f"bodies of at most {MAX_BODY} bytes"
        return None

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and (refused := self.refusal(scope)) is not None:
            status, reason = refused
            body = json.dumps({"error": {"source": "request", "field": "", "reason": reason,
                                         "message": f"request: {reason}"}}).encode()  # fmt: skip
            await send({"type": "http.response.start", "status": status,
                        "headers": [(b"content-type", b"application/json"),
                                    (b"content-length", str(len(body)).encode())]})  # fmt: skip
            await send({"type": "http.response.body", "body": body})
            return
        await self.app(scope, receive, send)


def inside(folder: Path, name, field: str, suffix: str | None = None) -> Path:
    """`name` (from the page) as a path inside `folder`: relative, no "..", optionally with `suffix`."""
    if not isinstance(name, str) or not name.strip():
        raise InputError("request", field, "a relative path inside the planner's folder is needed")
    path = Path(name)
    if path.is_absolute() or name.startswith(("/", "\\")) or ".." in path.parts or ":" in name:
        raise InputError("request", field, f"{name!r}: only relative paths inside {folder}, without ..")
    if suffix is not None and path.suffix != suffix:
        raise InputError("request", field, f"{name!r}: a {suffix} file is needed")
    full = (folder / path).resolve()
    if not full.is_relative_to(folder.resolve()):
        raise InputError("request", field, f"{name!r} leads outside {folder}")
    return full


def _fresh(path: Path, body: dict) -> Path:
    """Refuse to replace an existing file (or fill a non-empty folder) unless the page confirmed it."""
    if body.get("overwrite") is not True and path.exists() and (path.is_file() or any(path.iterdir())):
        raise InputError("request", "overwrite", f"{path} exists: confirm to replace it")
    return path


class _Job:
    def __init__(self, kind: str, version: int):
        self.id, self.kind, self.state, self.started = uuid.uuid4().hex[:12], kind, "running", time.time()
        self.version = version  # the mission version it solves
        self.result: dict | None = None
        self.error: dict | None = None
        self.progress: dict = {}
        self.reason = ""  # why it was cancelled

    def view(self) -> dict:
        return {"job": self.id, "kind": self.kind, "state": self.state, "elapsed": time.time() - self.started,
                "version": self.version, "reason": self.reason, "progress": self.progress,
                "result": self.result, "error": self.error}  # fmt: skip


class Planner:
    """The state behind the app: the mission, its origin, the worker and the jobs."""

    def __init__(self, mission=None, origin=None, folder: Path | None = None, tiles: str | None = OSM_TILES):
        self.mission = mission or missions.empty()
        self.version = 1  # bumped by every accepted write of the mission
        self.origin = origin
        self.tiles = tiles  # base-map tile URL for a geographic mission, or None (a blank grid)
        self.folder = Path(folder or Path.cwd())  # where save, export and experiments write by default
        self.worker = WorkerProcess()
        self.spare: WorkerProcess | None = None  # warm, to take over from a cancelled or killed worker
        self.spare_lock = threading.Lock()
        self.closed = False
        self.lock = threading.Lock()  # one job at a time in the worker
        self.jobs: dict[str, _Job] = {}
        self.current: _Job | None = None
        self.tmp = tempfile.TemporaryDirectory(prefix="uavbench-plan-")
        self.token = secrets.token_urlsafe(32)  # only the served page holds it

    def write(self, version, mission: dict) -> int:
        """Keep `mission` (valid or not: nothing drawn is lost) if it was made from the current version;
        the new version."""
        if version != self.version:
            raise InputError(
                "request",
                "version",
                f"the mission was changed elsewhere (now version {self.version}, this edit was made on "
                f"version {version!r}): the page reloads it",
            )
        self.mission, self.version = copy.deepcopy(mission), self.version + 1
        return self.version

    # ------------------------------------------------------------ jobs in the worker

    def _instance_file(self) -> Path:
        path = Path(self.tmp.name) / f"{uuid.uuid4().hex[:8]}.toml"
        path.write_text(missions.to_toml(self.mission))
        return path

    def start(self, kind: str, jobs: list[dict]) -> _Job:
        """Run `jobs` (runner job dicts without the instance) one after the other in the worker."""
        missions.check(self.mission)  # a one-line error before anything starts
        self.cancel(reason=f"replaced by a new {kind} (from this or another tab)")
        job = _Job(kind, self.version)
        self.jobs[job.id], self.current = job, job
        path = self._instance_file()
        threading.Thread(target=self._run, args=(job, path, jobs), daemon=True).start()
        return job

    def _run(self, job: _Job, path: Path, specs: list[dict]) -> None:
        results = []
        with self.lock:
            for k, spec in enumerate(specs):
                if job.state != "running":
                    return
                job.progress = {"step": k + 1, "steps": len(specs), "n_uavs": spec["n_uavs"]}
                full = {
                    "instance": str(path),
                    "model": None,
                    "params": {},
                    "seed": 0,
                    "iterations": None,
                    "time_limit": None,
                    "bound_time": None,
                    **spec,
                }
                full["hard_limit"] = (full["time_limit"] or 60.0) + GRACE
                full["progress"] = True
                out = self.worker.run(full, job.progress.update)
                if self.worker.proc is None:  # killed at its hard limit, or it died: the spare takes over
                    self._replace_worker()
                if job.state != "running":
                    return
                results.append(out)
        try:
            job.result = {"runs": _scored_runs(path, specs, results), "version": job.version}
            job.state = "done"
        except InputError as e:
            job.error, job.state = {"field": e.field, "reason": e.reason}, "error"

    def cancel(self, job_id: str | None = None, reason: str = "cancelled") -> None:
        job = self.current if job_id is None else self.jobs.get(job_id)
        if job is not None and job.state == "running":
            job.state, job.reason = "cancelled", reason
            self._replace_worker()  # kills the child at once; the job thread sees the state and returns

    def _replace_worker(self) -> None:
        """Put the warm spare (else a fresh worker) in place of the current one, stop that one, and warm
        the next spare."""
        with self.spare_lock:
            old, self.worker, self.spare = self.worker, self.spare or WorkerProcess(), None
        old.stop()
        if not self.closed:
            threading.Thread(target=self._make_spare, daemon=True).start()

    def _make_spare(self) -> None:
        spare = WorkerProcess()
        self._warm(spare)
        with self.spare_lock:
            if self.closed or self.spare is not None:
                spare.stop()
            else:
                self.spare = spare

    def _warm(self, worker: WorkerProcess) -> None:
        """Start `worker` and load the solvers' compiled code in it (a tiny mission, aco, dp and aco-ls),
        so that its first job is as fast as the next."""
        tiny = missions.empty() | {
            "waypoints": [{"id": k, "x": 10.0 * k, "y": 5.0 * (k % 2)} for k in range(1, 6)],
            "map": {"model": "euclidean", "bounds": [0.0, 0.0, 100.0, 100.0]},
        }
        path = Path(self.tmp.name) / "warm.toml"
        path.write_text(missions.to_toml(tiny))
        for solver, objective in (("aco", "max"), ("dp", "pareto"), ("aco-ls", "max")):
            job = {"instance": str(path), "model": None, "params": {}, "seed": 0, "n_uavs": 2,
                   "iterations": 5, "time_limit": 5.0, "bound_time": None, "solver": solver,
                   "objective": objective, "hard_limit": 60.0}  # fmt: skip
            worker.run(job)

    def warm(self) -> None:
        """Warm the worker, then a spare, in the background."""

        def run():
            with self.lock:
                self._warm(self.worker)
            self._make_spare()

        threading.Thread(target=run, daemon=True).start()

    def close(self) -> None:
        self.closed = True
        self.cancel()
        with self.spare_lock:
            for worker in (self.worker, self.spare):
                if worker is not None:
                    worker.stop()
        self.tmp.cleanup()


def _timeline(problem: Problem, route) -> tuple[list[list[float]], list[float]]:
    """The route as flown from t = 0: (x, y, t) rows (a hover repeats its point) and the arrival time at
    each of its waypoints. A dynamic mission's rows are its timed path; on a static one the time along
    each leg's path is its share of the leg's cost over the speed, so arrivals are the validator's."""
    xy = problem.instance.xy
    rows, arrivals, t = [[*map(float, xy[route[0]]), 0.0]], [0.0], 0.0
    for a, b in zip(route, route[1:]):
        if problem.dynamic:
            leg = problem.timed.path(a, b, t)
            rows += leg[1:].tolist()
            t = float(leg[-1, 2])
        else:
            pts = problem.costs.path(a, b)
            steps = np.hypot(*np.diff(pts, axis=0).T)
            total = float(steps.sum())
            cum = np.cumsum(steps) / total if total > 0 else np.ones(len(steps))
            leg_time = float(problem.costs.matrix[a, b]) / problem.speed
            rows += [[float(x), float(y), t + leg_time * float(c)] for (x, y), c in zip(pts[1:], cum)]
            t += leg_time
        arrivals.append(t)
    return rows, arrivals


def _holds(rows) -> list[list[float]]:
    """Where the timed path hovers: [x, y, from t, seconds]."""
    out = []
    for (x0, y0, t0), (x1, y1, t1) in zip(rows[:-1], rows[1:]):
        if (x0, y0) == (x1, y1) and t1 > t0:
            if out and out[-1][:2] == [x0, y0] and abs(out[-1][2] + out[-1][3] - t0) < 1e-9:
                out[-1][3] += t1 - t0
            else:
                out.append([x0, y0, t0, t1 - t0])
    return out


def scored(problem: Problem, routes, n_uavs: int, check_paths: bool = True) -> dict:
    """One solution as the page shows it, every number from the validator for exactly these routes: f1,
    f2 (m, or s on a dynamic mission), T_max, validity, and per UAV its length (m), time (s), hover (s),
    energy (Wh), the flown polyline, the timed path, its holds and its waypoint arrival times."""
    rep = validate(problem, routes, n_uavs, check_paths=check_paths)
    uavs, paths = [], []
    for k, route in enumerate(routes):
        rows, arrivals = _timeline(problem, route) if len(route) else ([], [])
        # the polyline drawn: the timed path's points, a hover's repeats dropped
        paths.append([[x, y] for j, (x, y, _) in enumerate(rows) if j == 0 or rows[j - 1][:2] != [x, y]])
        uavs.append({
            "length": rep.route_lengths[k], "time": rep.arrivals[k], "hover": rep.hovers[k],
            "energy": rep.energies[k] / 3600, "timed": rows, "holds": _holds(rows),
            "stops": [[int(problem.instance.ids[w]), t] for w, t in zip(route, arrivals)],
        })  # fmt: skip
    return {
        "f1": rep.f1, "f2": rep.f2, "t_max": rep.t_max, "valid": rep.valid, "violations": rep.violations,
        "routes": problem.to_ids(routes), "uavs": uavs, "paths": paths,
    }  # fmt: skip


def _scored_runs(path: Path, specs: list[dict], results: list[dict]) -> list[dict]:
    """Each worker result rescored for the page (`scored`) on the mission as it was solved; a run without
    routes keeps its status and message (a solve stopped at its hard limit says so)."""
    problem = Problem.from_instance(read_instance(path))
    unit = "s" if problem.dynamic else "m"
    runs = []
    for spec, res in zip(specs, results):
        routes = problem.from_ids(res.get("routes") or [])
        run = {"status": res.get("status"), "message": res.get("message", ""), "unit": unit,
               "n_uavs": spec["n_uavs"], "wall_time": res.get("wall_time"), "history": res.get("history"),
               "f1": None, "f2": None, "t_max": None, "valid": None, "violations": [], "routes": [],
               "uavs": [], "paths": []}  # fmt: skip
        if routes:
            run |= scored(problem, routes, spec["n_uavs"])
        run["archive"] = [
            scored(problem, problem.from_ids(a["routes"]), spec["n_uavs"], check_paths=False)
            for a in res.get("archive") or []
        ]
        runs.append(run)
    return runs


def _number(body: dict, key: str, default, kind=float, low=None, high=None):
    value = body.get(key, default)
    if value is None:
        return None
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or (kind is int and not isinstance(value, int))
    ):
        raise InputError(
            "request", key, f"expected {'an integer' if kind is int else 'a number'}, got {value!r}"
        )
    if (low is not None and value < low) or (high is not None and value > high):
        raise InputError("request", key, f"must lie in [{low}, {high}], got {value!r}")
    return kind(value)


def _solver_spec(body: dict, mission: dict) -> dict:
    solver = body.get("solver", "aco")
    if solver not in solver_names():
        raise InputError(
            "request", "solver", f"unknown solver {solver!r} (known: {', '.join(solver_names())})"
        )
    objective = body.get("objective", "max")
    if objective not in OBJECTIVES:
        raise InputError("request", "objective", f"unknown objective {objective!r} (known: sum, max)")
    return {
        "solver": solver,
        "objective": objective,
        "n_uavs": _number(
            body, "n_uavs", mission["fleet"]["sizes"][0] if mission["fleet"].get("sizes") else 2, int, 1, 1000
        ),
        "time_limit": _number(body, "time_limit", None, float, 0.01, MAX_BUDGET),
        "iterations": _number(body, "iterations", None, int, 1, 10**7),
        "seed": _number(body, "seed", 0, int, 0, 2**31),
    }


def create_app(planner: Planner | None = None, port: int | None = None) -> FastAPI:
    """The app behind `Guard`: Host must be 127.0.0.1, localhost or [::1] at `port` (None: without a
    port, as a test client sends it)."""
    planner = planner or Planner()

    @contextlib.asynccontextmanager
    async def lifespan(app):
        yield
        planner.close()

    app = FastAPI(title="uavbench planner", lifespan=lifespan)
    app.state.planner = planner
    app.add_middleware(Guard, token=planner.token, port=port)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.exception_handler(InputError)
    async def input_error(request: Request, e: InputError):
        return JSONResponse({"error": _error(e)}, status_code=422)

    @app.exception_handler(OSError)
    async def os_error(request: Request, e: OSError):  # a file the user named cannot be written
        return JSONResponse({"error": _error(InputError(e.filename or "request", "", e.strerror or str(e)))},
                            status_code=422)  # fmt: skip

    page = (STATIC / "index.html").read_text().replace("@TOKEN@", planner.token)

    @app.get("/")
    def index():
        return HTMLResponse(page, headers={"Cache-Control": "no-store"})

    @app.get("/favicon.ico")
    def favicon():
        return FileResponse(STATIC / "favicon.svg", media_type="image/svg+xml")

    @app.get("/api/mission")
    async def get_mission():
        mission, version = planner.mission, planner.version
        try:
            problem = await run_in_threadpool(missions.check, mission)
            check = {"ok": True, "summary": _summary(problem)}
        except InputError as e:
            check = {"ok": False, "error": _error(e)}
        return {"mission": mission, "version": version, "check": check, "origin": planner.origin,
                "solvers": solver_names(), "tiles": planner.tiles,
                "attribution": OSM_ATTRIBUTION if planner.tiles == OSM_TILES else ""}  # fmt: skip

    @app.get("/api/state")
    def state():
        """What a page polls: the mission's version and the current job (to reattach to it)."""
        j = planner.current
        return {"version": planner.version, "job": None if j is None else {
            "job": j.id, "kind": j.kind, "state": j.state, "version": j.version}}  # fmt: skip

    @app.put("/api/mission")
    async def put_mission(request: Request):
        body = await _json(request)
        if not isinstance(body, dict) or not isinstance(body.get("mission"), dict):
            raise InputError("request", "mission", 'expected {"version": N, "mission": {...}}')
        try:
            version = planner.write(body.get("version"), body["mission"])
        except InputError as e:
            return JSONResponse({"error": _error(e), "version": planner.version}, status_code=409)
        try:
            problem = await run_in_threadpool(missions.check, planner.mission)  # off the event loop
        except InputError as e:
            return JSONResponse({"error": _error(e), "version": version}, status_code=422)
        return {"ok": True, "version": version, "summary": _summary(problem)}

    @app.post("/api/solve")
    async def solve(request: Request):
        spec = _solver_spec(await _json(request), planner.mission)
        return {"job": (await run_in_threadpool(planner.start, "solve", [spec])).id}

    @app.post("/api/front")
    async def front(request: Request):
        body = await _json(request)
        problem = await run_in_threadpool(missions.check, planner.mission)
        n_uavs = _solver_spec(body, planner.mission)["n_uavs"]
        if len(problem.tasks) <= FRONT_TASKS:
            spec = {"solver": "dp", "objective": "pareto", "n_uavs": n_uavs, "time_limit": 30.0}
        else:
            spec = {"solver": "aco-ls", "objective": "max", "n_uavs": n_uavs, "time_limit": 5.0}
        job = await run_in_threadpool(planner.start, "front", [spec])
        return {"job": job.id, "exact": spec["solver"] == "dp"}

    @app.post("/api/fleet")
    async def fleet(request: Request):
        body = await _json(request)
        spec = _solver_spec(body, planner.mission)
        top = _number(body, "max_uavs", 6, int, 1, 50)
        specs = [{**spec, "n_uavs": k} for k in range(1, top + 1)]
        return {"job": (await run_in_threadpool(planner.start, "fleet", specs)).id}

    @app.get("/api/jobs/{job_id}")
    def job(job_id: str):
        j = planner.jobs.get(job_id)
        if j is None:
            raise InputError("request", "job", f"no job {job_id!r}")
        return j.view()

    @app.post("/api/jobs/{job_id}/cancel")
    def cancel(job_id: str):
        planner.cancel(job_id, "cancelled on the page")
        return {"job": job_id, "state": planner.jobs[job_id].state if job_id in planner.jobs else "unknown"}

    @app.post("/api/project")
    async def project(request: Request):
        """lon/lat <-> the mission's metres, for a geographic mission's display (pyproj, exact)."""
        from ..geo.projection import Projection

        body = await _json(request)
        if planner.origin is None:
            raise InputError("request", "origin", "this mission is in local metres: nothing to project")
        points = body.get("points")
        if not isinstance(points, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(v, int | float) for v in p) for p in points
        ):
            raise InputError("request", "points", "expected a list of [a, b] number pairs")
        proj = Projection(*planner.origin)
        if body.get("to") == "geo":
            out = proj.to_geo(points) if points else []
        elif body.get("to") == "local":
            out = proj.to_local(points) if points else []
        else:
            raise InputError("request", "to", "geo or local")
        return {"points": [[float(a), float(b)] for a, b in out]}

    @app.post("/api/save")
    async def save(request: Request):
        body = await _json(request)
        name = body.get("path") or f"{planner.mission.get('name') or 'mission'}.toml"
        path = _fresh(inside(planner.folder, name, "path", ".toml"), body)
        saved = await run_in_threadpool(missions.save, planner.mission, path)
        return {"path": str(saved), "toml": missions.to_toml(planner.mission)}

    @app.post("/api/export")
    async def export(request: Request):
        body = await _json(request)
        if body.get("version") != planner.version:  # routes solved before an edit fly another mission
            raise InputError(
                "request",
                "version",
                f"these routes were solved for mission version {body.get('version')!r}, the mission is "
                f"now version {planner.version}: solve again before exporting",
            )
        problem = await run_in_threadpool(missions.check, planner.mission)
        try:
            routes = problem.from_ids(body.get("routes") or [])
        except (KeyError, TypeError):
            raise InputError("request", "routes", "routes of the mission's waypoint ids expected") from None
        folder = _fresh(inside(planner.folder, body.get("folder") or "plans", "folder"), body)
        origin = tuple(body["origin"]) if body.get("origin") else planner.origin
        files = await run_in_threadpool(export_plans, problem, routes, folder, origin)
        return {"files": [str(f) for f in files]}

    @app.post("/api/experiment")
    async def experiment(request: Request):
        body = await _json(request)
        name = body.get("name") or planner.mission.get("name") or "mission"
        if not isinstance(name, str) or not name.replace("-", "").replace("_", "").isalnum():
            raise InputError("request", "name", f"{name!r}: letters, digits, - and _ only")
        inst = _fresh(inside(planner.folder, f"{name}.toml", "name"), body)
        exp = _fresh(inside(planner.folder, f"{name}-experiment.toml", "name"), body)
        await run_in_threadpool(missions.save, planner.mission, inst)
        exp.write_text(
            f'name = "{name}"\n[[group]]\ninstances = [{json.dumps(str(inst))}]\n'
            'solvers = [{ name = "aco" }, { name = "aco-ls" }, { name = "ortools", time_limit = 5.0 }]\n'
        )
        return {"instance": str(inst), "experiment": str(exp), "run": f"uavbench bench {exp}"}

    return app


def _summary(problem: Problem) -> str:
    return f"{problem.n} waypoints, {len(problem.instance.obstacles)} obstacles, {problem.costs.name} model"


def _error(e: InputError) -> dict:
    return {"source": e.source, "field": e.field, "reason": e.reason, "message": str(e)}


async def _json(request: Request):
    try:
        return await request.json()
    except (ValueError, RecursionError):
        raise InputError("request", "body", "not JSON (or nested too deep)") from None
