"""`uavbench plan`: the mission planner, a FastAPI app served by uvicorn on 127.0.0.1.

The server holds the mission being edited and runs every solve in the runner's isolated worker process
(`benchmark.runner.worker`: a hard time limit, a crash or a kill costs only that job). One job runs at a
time; a new one or a cancel (`/api/jobs/{id}/cancel`) kills the running one, and a job outlives the page
that started it (a reload reattaches). Results come back with the real obstacle-avoiding path of every leg.

The mission is versioned: a write (PUT /api/mission with the version it was made from) is checked as
`uavbench check` checks a file and kept only if it passes (validate, then swap: a refused mission never
replaces the one held), which bumps the version; a write made from an older version is refused (409), so
two tabs never overwrite each other. The check of the mission held runs once per version. Each page polls
GET /api/state (the version and the current job), reloads what another tab changed, reattaches to a
running job after a reload, and marks results solved for another mission stale: each version has a content
key (a digest of the mission), so routes solved for version 3 are current again at version 5 when an undo
made it the same mission, and can be exported. A cancelled or killed
worker is replaced by the warm spare; there is one worker and at most one spare process. Every number a
result carries is the validator's (`solvers.validator`) for the routes drawn, in the mission's unit (m,
or s on a dynamic one).

API (JSON): GET /api/state, GET/PUT /api/mission, POST /api/open (a mission file's text, read as the CLI
reads the file), POST /api/solve -> {job}, GET /api/jobs/{id}, POST /api/jobs/{id}/cancel, POST /api/front,
POST /api/fleet, POST /api/score (routes edited on the page, scored by the validator), POST /api/save, POST
/api/export, POST /api/experiment, POST /api/project. Errors are {"error": {"field", "reason"}} with status
422 (409 for a stale mission write), the CLI's one-line errors.

Threat model: any page the user visits can send requests to 127.0.0.1, and any other local user can
connect to the port. `Guard` answers only the planner's own page, in its user's browser:
- the Host must be this server (127.0.0.1, localhost or [::1] at its port: a DNS rebinding name is
  refused), an Origin header must be that too;
- every request but the favicon carries the per-run cookie (HttpOnly, SameSite=Strict). A browser gets
  it by opening the one-time link that `uavbench plan` prints (and opens): GET /?token=T is exchanged for
  the cookie once, and the next one-time link is printed. Without the cookie: 401, and nothing else;
- every /api/ request also carries the header token that only the page served with the cookie holds (a
  foreign page cannot read it, nor set the header without a CORS preflight, which is never granted);
- bodies are JSON (application/json: no "simple" cross-site POST) of at most MAX_BODY bytes however they
  are framed (Content-Length or chunked), read before the app sees them;
- every response forbids framing and carries a strict Content-Security-Policy (no inline script);
- connections are bounded (`_Bounded`): MAX_CONNECTIONS at once, the headers of a request within
  HEADER_TIMEOUT.
Writes stay inside the planner's folder (`--workdir`), named by relative paths without "..", control
characters or drive letters, and never replace a file unless the page confirmed it.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import json
import re
import secrets
import tempfile
import threading
import time
import unicodedata
import uuid
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import numpy as np
import uvicorn
from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool
from uvicorn.protocols.http.h11_impl import H11Protocol

from solvers.errors import InputError
from solvers.interface import OBJECTIVES
from solvers.problem import Problem
from solvers.registry import names as solver_names
from solvers.validator import validate

from ..geo.plans import export_plans
from ..library.readers import read_instance
from ..library.schema import check_file
from ..runner.worker import WorkerProcess
from . import mission as missions

STATIC = Path(__file__).parent / "static"
FRONT_TASKS = 16  # the exact dp front up to this many tasks (well under a second), else the aco-ls archive
MAX_BUDGET = 600.0
MAX_KEYS = 1000  # mission versions whose content keys are kept (routes of older ones count as stale)
GRACE = 10.0  # seconds past a job's budget before its worker is killed
MAX_BODY = 8 * 2**20  # bytes of one request body (a 100,000-waypoint mission is ~5 MB)
MAX_CONNECTIONS = 64  # open connections at once (a browser opens ~6 per server)
HEADER_TIMEOUT = 10.0  # seconds for a request's headers, from the connection or the previous response
MAX_HEADERS = 16 * 2**10  # bytes of a request's headers (h11)
TOKEN_HEADER = "x-uavbench-token"
LOCAL = ("127.0.0.1", "localhost", "[::1]")
PUBLIC = ("/favicon.ico",)  # the one path answered without the cookie
OSM_TILES = "https://tile.openstreetmap.org/{z}/{x}/{y}.png"  # the default base map (`--tiles`)
OSM_ATTRIBUTION = '&copy; <a href="https://www.openstreetmap.org/copyright">OpenStreetMap</a> contributors'
SINGLE = ("host", "origin", "cookie", "content-length", "transfer-encoding", "content-type", TOKEN_HEADER)


def cookie_name(port: int | None) -> str:
    """The cookie's name: one per port, as browsers send a host's cookies to each of its ports."""
    return f"uavbench-planner-{port}" if port else "uavbench-planner"


def _tile_source(url: str | None) -> str:
    """The CSP source that admits the base map's tiles: its origin, `*.` for a {s} subdomain."""
    if not url:
        return ""
    parts = urlsplit(url)
    host = re.sub(r"^\{[a-z]+\}\.", "*.", parts.netloc)
    return f"{parts.scheme}://{host}" if re.fullmatch(r"(\*\.)?[A-Za-z0-9.-]+(:[0-9]+)?", host) else ""


def security_headers(tiles: str | None) -> list[tuple[bytes, bytes]]:
    """Headers of every response: no framing, no inline or foreign script, no sniffing, no referrer."""
    csp = (
        "default-src 'self'; script-src 'self'; style-src 'self'; "
        f"img-src 'self' data: {_tile_source(tiles)}".rstrip()
        + "; connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'none'; "
        "frame-ancestors 'none'"
    )
    return [
        (b"content-security-policy", csp.encode()),
        (b"x-frame-options", b"DENY"),
        (b"x-content-type-options", b"nosniff"),
        (b"referrer-policy", b"no-referrer"),
        (b"cross-origin-opener-policy", b"same-origin"),
        (b"cross-origin-resource-policy", b"same-origin"),
    ]


class Guard:
    """ASGI middleware: refuse every request that is not from the planner's own page in its user's
    browser (the module's threat model) before the app sees it, and add `security_headers` to every
    response: 400 (a malformed request), 401 (no cookie), 403 (Host, Origin, header token), 415 (not
    JSON), 413 (too large); GET /?token=T exchanges the one-time token for the cookie."""

    def __init__(self, app, planner: Planner, port: int | None):
        self.app, self.planner = app, planner
        self.hosts = {f"{h}:{port}" if port else h for h in LOCAL}
        self.cookie = cookie_name(port)
        self.headers = security_headers(planner.tiles)

    def _authenticated(self, headers: dict) -> bool:
        for part in headers.get("cookie", "").split(";"):
            name, _, value = part.strip().partition("=")
            if name == self.cookie and secrets.compare_digest(value.encode(), self.planner.cookie.encode()):
                return True
        return False

    def refusal(self, scope, headers: dict) -> tuple[int, str] | None:
        if headers.get("host", "").lower() not in self.hosts:
            return 403, "this server answers only as " + " or ".join(sorted(self.hosts))
        origin = headers.get("origin")
        if origin is not None and origin.lower() not in {f"http://{h}" for h in self.hosts}:
            return 403, f"requests from {origin[:80]} are refused"
        path = scope["path"]
        if path not in PUBLIC and not self._authenticated(headers):
            return 401, "open the planner through the link that `uavbench plan` printed"
        if path.startswith("/api/") and not secrets.compare_digest(
            headers.get(TOKEN_HEADER, "").encode(), self.planner.token.encode()
        ):
            return 403, "the page's token is missing or wrong: reload the page"
        length, framing = headers.get("content-length"), headers.get("transfer-encoding")
        if length is not None and not re.fullmatch(r"[0-9]{1,12}", length):  # what int() reads, bounded
            return 400, "a malformed Content-Length"
        if framing is not None or int(length or 0) > 0:
            if scope["method"] not in ("POST", "PUT"):
                return 400, f"a {scope['method']} request has no body"
            if headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
                return 415, "request bodies are application/json"
            if int(length or 0) > MAX_BODY:
                return 413, f"bodies of at most {MAX_BODY} bytes"
        return None

    async def _respond(self, send, status: int, reason: str, api: bool, extra=()) -> None:
        """A refusal (or the login's answer), and the connection closed after it (its body unread)."""
        if api:
            body = json.dumps({"error": {"source": "request", "field": "", "reason": reason,
                                         "message": f"request: {reason}"}}).encode()  # fmt: skip
            kind = b"application/json"
        else:
            body = (
                '<!doctype html><meta charset="utf-8"><title>uavbench planner</title>'
                f"<p>{reason.replace('&', '&amp;').replace('<', '&lt;')}</p>\n"
            ).encode()
            kind = b"text/html; charset=utf-8"
        headers = [(b"content-type", kind), (b"content-length", str(len(body)).encode()),
                   (b"cache-control", b"no-store"), (b"connection", b"close"),
                   *extra, *self.headers]  # fmt: skip
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})

    async def _login(self, scope, headers, send) -> bool:
        """GET /?token=T: the one-time token for the cookie (a browser that has it keeps it), then on to
        the page at the clean URL (a page of our own that moves on, so that the SameSite=Strict cookie
        goes with that request however the link was opened). False: not a login request."""
        if scope["method"] != "GET" or scope["path"] != "/" or headers.get("content-length", "0") != "0":
            return False
        if "transfer-encoding" in headers:
            return False
        tokens = parse_qs(scope["query_string"].decode("latin-1")).get("token")
        if not tokens:
            return False
        if self._authenticated(headers):
            extra = []
        elif len(tokens) == 1 and self.planner.redeem(tokens[0]):
            cookie = f"{self.cookie}={self.planner.cookie}; HttpOnly; SameSite=Strict; Path=/"
            extra = [(b"set-cookie", cookie.encode())]
        else:
            await self._respond(send, 401, "this link was used already or is wrong: open the newest link "
                                "that `uavbench plan` printed", api=False)  # fmt: skip
            return True
        body = (
            b'<!doctype html><meta charset="utf-8"><meta http-equiv="refresh" content="0; url=/">'
            b'<title>uavbench planner</title><p><a href="/">Open the planner</a></p>\n'
        )
        await send({"type": "http.response.start", "status": 200, "headers": [
            (b"content-type", b"text/html; charset=utf-8"), (b"content-length", str(len(body)).encode()),
            (b"cache-control", b"no-store"), *extra, *self.headers]})  # fmt: skip
        await send({"type": "http.response.body", "body": body})
        return True

    async def __call__(self, scope, receive, send):
        if scope["type"] == "lifespan":
            return await self.app(scope, receive, send)
        if scope["type"] != "http":  # no websockets (uvicorn runs without them)
            return
        raw: dict[str, list[str]] = {}
        for k, v in scope["headers"]:
            raw.setdefault(k.decode("latin-1").lower(), []).append(v.decode("latin-1"))
        headers = {k: v[0] for k, v in raw.items()}
        api = scope["path"].startswith("/api/")
        if any(len(raw.get(k, ())) > 1 for k in SINGLE):
            return await self._respond(send, 400, "a header that may be sent once was sent twice", api)
        refused = self.refusal(scope, headers)
        if (refused is None or refused[0] == 401) and await self._login(scope, headers, send):
            return
        if refused is not None:
            return await self._respond(send, *refused, api)
        if "transfer-encoding" in headers or int(headers.get("content-length") or 0) > 0:
            body = await _read_body(receive)
            if body is None:
                return await self._respond(send, 413, f"bodies of at most {MAX_BODY} bytes", api)
            receive = _replay(body, receive)

        async def secured(message):
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), *self.headers]}
            await send(message)

        await self.app(scope, receive, secured)


async def _read_body(receive) -> bytes | None:
    """The whole request body, or None once it passes MAX_BODY (the rest is never read) or the client
    went away."""
    chunks, size = [], 0
    while True:
        message = await receive()
        if message["type"] != "http.request":
            return None
        chunks.append(message.get("body", b""))
        size += len(chunks[-1])
        if size > MAX_BODY:
            return None
        if not message.get("more_body"):
            return b"".join(chunks)


def _replay(body: bytes, receive):
    """A `receive` that hands the app the body read already, then waits as the original one does."""
    done = False

    async def replay():
        nonlocal done
        if done:
            return await receive()
        done = True
        return {"type": "http.request", "body": body, "more_body": False}

    return replay


class _Bounded(H11Protocol):
    """uvicorn's h11 protocol with bounded connections: at most MAX_CONNECTIONS open (a new one closes the
    oldest that has no request in progress, so half-sent requests cannot lock the page out, nor use up
    the process's file descriptors), and a request's headers within HEADER_TIMEOUT of the connection or
    of the previous response (uvicorn's keep-alive timeout restarts on every byte received)."""

    header_timer: asyncio.TimerHandle | None = None

    def _waiting(self) -> bool:  # no request in progress: connected, between requests, or half-sent
        return self.cycle is None or self.cycle.response_complete

    def _arm(self) -> None:
        if self.header_timer is not None:
            self.header_timer.cancel()
        self.idle_since = time.monotonic()
        self.header_timer = self.loop.call_later(HEADER_TIMEOUT, self._too_slow)

    def _too_slow(self) -> None:
        self.header_timer = None
        if self._waiting() and not self.transport.is_closing():
            self.transport.close()

    def connection_made(self, transport):
        super().connection_made(transport)
        self._arm()
        live = [c for c in self.connections if c.transport is not None and not c.transport.is_closing()]
        if len(live) <= MAX_CONNECTIONS:
            return
        idle = sorted((c for c in live if c is not self and c._waiting()), key=lambda c: c.idle_since)
        for c in idle[: len(live) - MAX_CONNECTIONS]:
            c.transport.close()
        if len(live) - len(idle) > MAX_CONNECTIONS:  # every other one is busy: this one waits its turn
            transport.close()

    def handle_events(self) -> None:
        super().handle_events()
        if not self._waiting() and self.header_timer is not None:  # a request's headers are in
            self.header_timer.cancel()
            self.header_timer = None

    def on_response_complete(self) -> None:
        self._arm()  # before the next (pipelined) request, which cancels it
        super().on_response_complete()

    def connection_lost(self, exc) -> None:
        if self.header_timer is not None:
            self.header_timer.cancel()
        super().connection_lost(exc)


def server(planner: Planner, port: int) -> uvicorn.Server:
    """The uvicorn server of `uavbench plan` (and of the tests): the app behind `Guard`, bounded."""
    config = uvicorn.Config(
        create_app(planner, port),
        log_level="warning",
        http=_Bounded,
        ws="none",
        limit_concurrency=2 * MAX_CONNECTIONS,  # 503 beyond: a backstop, `_Bounded` keeps fewer
        timeout_keep_alive=5,
        h11_max_incomplete_event_size=MAX_HEADERS,
    )
    return uvicorn.Server(config)


def plain_name(name: str, field: str) -> None:
    """A file name from the page has no control character (NUL, newline, bidi overrides)."""
    if any(unicodedata.category(c) in ("Cc", "Cf") for c in name):
        raise InputError("request", field, f"{name!r}: no control characters in a file name")


def inside(folder: Path, name, field: str, suffix: str | None = None) -> Path:
    """`name` (from the page) as a path inside `folder`: relative, no "..", optionally with `suffix`."""
    if not isinstance(name, str) or not name.strip():
        raise InputError("request", field, "a relative path inside the planner's folder is needed")
    plain_name(name, field)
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
        self.key: str | None = None  # that version's content key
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
        self.making = False  # a spare is being started and warmed (never two at once)
        self.spare_lock = threading.Lock()
        self.closed = False
        self.lock = threading.Lock()  # one job at a time in the worker
        self.jobs: dict[str, _Job] = {}
        self.current: _Job | None = None
        self.tmp = tempfile.TemporaryDirectory(prefix="uavbench-plan-")
        self.token = secrets.token_urlsafe(32)  # the API's header token: only the served page holds it
        self.cookie = secrets.token_urlsafe(32)  # what a browser holds once it opened a one-time link
        self.login = secrets.token_urlsafe(32)  # the one-time link's token, replaced when it is used
        self.on_link = None  # called with each new one-time token (`uavbench plan` prints its link)
        self.login_lock = threading.Lock()
        self.check_lock = threading.Lock()  # one mission check at a time; writes swap under it
        self._verdict: tuple[int, dict] | None = None  # (version, the check of that version)
        self.keys = {self.version: mission_key(self.mission)}  # version -> content key (the last MAX_KEYS)

    def redeem(self, token: str) -> bool:
        """Use up the one-time token (True if it was the current one) and make the next one."""
        with self.login_lock:
            if not secrets.compare_digest(token.encode("utf-8", "replace"), self.login.encode()):
                return False
            self.login = fresh = secrets.token_urlsafe(32)
        if self.on_link is not None:
            self.on_link(fresh)
        return True

    def verdict(self) -> dict:
        """The check of the mission held (what `uavbench check` says of it), run once per version:
        {"ok": True, "summary", "tasks"} or {"ok": False, "error": InputError}."""
        return self.held()[2]

    def held(self) -> tuple[int, dict, dict]:
        """(version, mission, verdict) of the mission held, together."""
        with self.check_lock:
            if self._verdict is None or self._verdict[0] != self.version:
                self._verdict = (self.version, _check(self.mission))
            return self.version, self.mission, self._verdict[1]

    def problem(self) -> Problem:
        """The mission held as a problem (its check's one-line error if it fails), one at a time."""
        with self.check_lock:
            return missions.check(self.mission)

    def write(self, version, mission: dict) -> tuple[int, dict]:
        """Check `mission` and keep it if it was made from the current version and passes (validate, then
        swap: a refused mission never replaces the one held); the new version and the check. Raises
        `Stale` for an older version, the check's `InputError` for a mission that fails."""
        with self.check_lock:
            if version != self.version:
                raise Stale(
                    "request",
                    "version",
                    f"the mission was changed elsewhere (now version {self.version}, this edit was made "
                    f"on version {version!r}): the page reloads it",
                )
            verdict = _check(mission)
            if not verdict["ok"]:
                raise verdict["error"]
            self._swap(mission, verdict)
            return self.version, verdict

    def _swap(self, mission: dict, verdict: dict, origin=False) -> None:
        self.mission, self.version = mission, self.version + 1
        if origin is not False:
            self.origin = origin
        self._verdict = (self.version, verdict)
        self.keys[self.version] = mission_key(mission)
        for old in [v for v in self.keys if v <= self.version - MAX_KEYS]:
            del self.keys[old]

    def key(self, version=None) -> str | None:
        """The content key of `version` (the one held by default), None if unknown."""
        return self.keys.get(self.version if version is None else version)

    def same_mission(self, version) -> bool:
        """Whether `version` was the same mission as the one held now (an undo makes it so)."""
        return isinstance(version, int) and self.key(version) == self.key()

    def open(self, version, name: str, text: str) -> tuple[int, dict]:
        """A mission file's text, read as `uavbench plan FILE` reads the file (its reader, then the
        check), replaces the mission and its origin if made from the current version (validate, then
        swap); errors name the file."""
        folder = Path(self.tmp.name) / f"open-{uuid.uuid4().hex[:8]}"  # the file under its own name: a
        folder.mkdir()  # reader names the mission after it
        path = folder / (Path(name).stem + Path(name).suffix.lower())
        path.write_text(text, encoding="utf-8")
        try:
            check_file(path)
            inst = read_instance(path)
            mission = missions.from_instance(inst)
        except InputError as e:
            raise InputError(name, e.field, e.reason) from None
        finally:
            path.unlink(missing_ok=True)
            folder.rmdir()
        with self.check_lock:
            if version != self.version:
                raise Stale("request", "version", f"the mission was changed elsewhere (now version "
                            f"{self.version}): the page reloads it; open the file again")  # fmt: skip
            verdict = _check(mission)
            if not verdict["ok"]:
                e = verdict["error"]
                raise InputError(name, e.field, e.reason)
            self._swap(mission, verdict, inst.origin)
            return self.version, verdict

    # ------------------------------------------------------------ jobs in the worker

    def _instance_file(self) -> Path:
        path = Path(self.tmp.name) / f"{uuid.uuid4().hex[:8]}.toml"
        path.write_text(missions.to_toml(self.mission))
        return path

    def start(self, kind: str, jobs: list[dict]) -> _Job:
        """Run `jobs` (runner job dicts without the instance) one after the other in the worker."""
        verdict = self.verdict()
        if not verdict["ok"]:
            raise verdict["error"]  # a one-line error before anything starts
        self.cancel(reason=f"replaced by a new {kind} (from this or another tab)")
        job = _Job(kind, self.version)
        job.key = self.key()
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
                with self.spare_lock:  # a cancel from here on retires this worker, and the job with it
                    if job.state != "running":
                        return
                    worker = self.worker
                out = worker.run(full, job.progress.update)
                if worker.proc is None and job.state == "running":  # killed at its hard limit, or it died
                    self._replace_worker(worker)  # the spare takes over
                if job.state != "running":
                    return
                results.append(out)
        try:
            job.result = {"runs": _scored_runs(path, specs, results), "version": job.version,
                          "key": job.key}  # fmt: skip
            job.state = "done"
        except InputError as e:
            job.error, job.state = {"field": e.field, "reason": e.reason}, "error"

    def cancel(self, job_id: str | None = None, reason: str = "cancelled") -> None:
        job = self.current if job_id is None else self.jobs.get(job_id)
        if job is not None and job.state == "running":
            job.state, job.reason = "cancelled", reason
            self._replace_worker()  # kills the child at once; the job thread sees the state and returns

    def _replace_worker(self, expected: WorkerProcess | None = None) -> None:
        """Put the warm spare (else a fresh worker, started by its first job) in place of the current
        one (if it is still `expected`), retire that one, and warm the next spare unless one is being
        made: one worker and at most one spare, however many cancels arrive."""
        with self.spare_lock:
            if expected is not None and self.worker is not expected:
                return
            old, self.worker, self.spare = self.worker, self.spare or WorkerProcess(), None
        old.retire()
        self._spare_soon()

    def _spare_soon(self) -> None:
        with self.spare_lock:
            if self.closed or self.making or self.spare is not None:
                return
            self.making = True
        threading.Thread(target=self._make_spare, daemon=True).start()

    def _make_spare(self) -> None:
        """Start and warm a spare worker, now."""
        self.making = True
        spare = WorkerProcess()
        try:
            self._warm(spare)
        finally:
            with self.spare_lock:
                self.making = False
                keep = not self.closed and self.spare is None
                if keep:
                    self.spare = spare
            if not keep:
                spare.retire()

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
            if worker.retired or self.closed:
                return
            worker.run(job)

    def warm(self) -> None:
        """Warm the worker, then a spare, in the background."""

        def run():
            with self.lock:
                self._warm(self.worker)
            self._spare_soon()

        threading.Thread(target=run, daemon=True).start()

    def close(self) -> None:
        self.closed = True
        self.cancel()
        with self.spare_lock:
            for worker in (self.worker, self.spare):
                if worker is not None:
                    worker.retire()
        self.tmp.cleanup()


class Stale(InputError):
    """A mission write made from an older version (409)."""


def _check(mission: dict) -> dict:
    """`Planner.verdict` of `mission`: its problem is not kept (a large one holds its whole matrix)."""
    try:
        problem = missions.check(mission)
    except InputError as e:
        return {"ok": False, "error": e}
    return {"ok": True, "summary": _summary(problem), "tasks": len(problem.tasks)}


def _timeline(problem: Problem, route) -> tuple[list[list[float]], list[float], list[int]]:
    """The route as flown from t = 0: (x, y, t) rows (a hover repeats its point), the arrival time at
    each of its waypoints and the row of each arrival. A dynamic mission's rows are its timed path; on a
    static one the time along each leg's path is its share of the leg's cost over the speed, so arrivals
    are the validator's."""
    xy = problem.instance.xy
    rows, arrivals, t, marks = [[*map(float, xy[route[0]]), 0.0]], [0.0], 0.0, [0]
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
        marks.append(len(rows) - 1)
    return rows, arrivals, marks


def _dedup(rows) -> list[list[float]]:
    """The (x, y) of timed rows, a hover's repeats dropped."""
    return [[x, y] for j, (x, y, _) in enumerate(rows) if j == 0 or rows[j - 1][:2] != [x, y]]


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
    energy (Wh), the flown polyline, the timed path, its holds, its waypoint arrival times and its legs
    (from, to, the length flown in m, the time in s with any hover, the polyline)."""
    rep = validate(problem, routes, n_uavs, check_paths=check_paths)
    uavs, paths, ids = [], [], problem.instance.ids
    for k, route in enumerate(routes):
        rows, arrivals, marks = _timeline(problem, route) if len(route) else ([], [], [])
        # the polyline drawn: the timed path's points, a hover's repeats dropped
        paths.append(_dedup(rows))
        legs = []
        for j in range(len(route) - 1):
            pts = _dedup(rows[marks[j] : marks[j + 1] + 1])
            length = float(np.hypot(*np.diff(np.asarray(pts), axis=0).T).sum()) if len(pts) > 1 else 0.0
            legs.append({"from": int(ids[route[j]]), "to": int(ids[route[j + 1]]), "length": length,
                         "time": arrivals[j + 1] - arrivals[j], "path": pts})  # fmt: skip
        uavs.append({
            "length": rep.route_lengths[k], "time": rep.arrivals[k], "hover": rep.hovers[k],
            "energy": rep.energies[k] / 3600, "timed": rows, "holds": _holds(rows),
            "stops": [[int(ids[w]), t] for w, t in zip(route, arrivals)], "legs": legs,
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
    value = body.get(key)
    if value is None:  # left out, or null: the default
        return None if default is None else kind(default)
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
    app.add_middleware(Guard, planner=planner, port=port)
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
        version, mission, verdict = await run_in_threadpool(planner.held)  # checked once per version
        check = {"ok": True, "summary": verdict["summary"]} if verdict["ok"] else {
            "ok": False, "error": _error(verdict["error"])}  # fmt: skip
        return {"mission": mission, "version": version, "key": planner.key(version), "check": check,
                "origin": planner.origin,
                "solvers": solver_names(), "tiles": planner.tiles,
                "attribution": OSM_ATTRIBUTION if planner.tiles == OSM_TILES else ""}  # fmt: skip

    @app.get("/api/state")
    def state():
        """What a page polls: the mission's version and the current job (to reattach to it)."""
        j = planner.current
        return {"version": planner.version, "key": planner.key(), "job": None if j is None else {
            "job": j.id, "kind": j.kind, "state": j.state, "version": j.version}}  # fmt: skip

    @app.put("/api/mission")
    async def put_mission(request: Request):
        try:
            body = await _json(request)
            if not isinstance(body.get("mission"), dict):
                raise InputError("request", "mission", 'expected {"version": N, "mission": {...}}')
        except InputError as e:
            return _refused(e)
        return await _replace(planner.write, body.get("version"), body["mission"])

    def _refused(e: Exception) -> JSONResponse:  # the mission held stays; 409 if another tab wrote first
        status = 409 if isinstance(e, Stale) else 422
        return JSONResponse({"error": _error(e), "version": planner.version}, status_code=status)

    async def _replace(write, *args):
        """A new mission through `write` (Planner.write, Planner.open): checked, then swapped in."""
        try:
            version, verdict = await run_in_threadpool(write, *args)
        except InputError as e:  # Stale among them
            return _refused(e)
        return {"ok": True, "version": version, "key": planner.key(version), "summary": verdict["summary"]}

    @app.post("/api/open")
    async def open_file(request: Request):
        """A mission file opened on the page: {"version", "name", "text"}, read by the reader of its
        suffix and checked as `uavbench plan FILE` does; the mission and its origin are replaced."""
        try:
            body = await _json(request)
            name, text = body.get("name"), body.get("text")
            if not isinstance(name, str) or not isinstance(text, str):
                raise InputError("request", "name", 'expected {"version": N, "name": "FILE", "text": "..."}')
            plain_name(name, "name")
            if len(name) > 255:
                raise InputError("request", "name", "a file name of at most 255 characters")
            name = Path(name.replace("\\", "/")).name
            if Path(name).suffix.lower() not in OPENED:
                raise InputError(name, "", f"the planner opens {', '.join(OPENED)} files")
        except InputError as e:
            return _refused(e)
        return await _replace(planner.open, body.get("version"), name, text)

    @app.post("/api/score")
    async def score(request: Request):
        """Routes edited on the page (a waypoint inserted on a leg) for the mission held: the validator's
        numbers for exactly these routes, as a solve's run."""
        body = await _json(request)
        if not planner.same_mission(body.get("version")):
            raise InputError("request", "version", "the mission changed since these routes were made")
        problem = await run_in_threadpool(planner.problem)
        routes = body.get("routes")
        try:
            if not isinstance(routes, list) or not routes:
                raise TypeError
            routes = problem.from_ids(routes)
        except (KeyError, TypeError, ValueError):
            raise InputError("request", "routes", "routes of the mission's waypoint ids expected") from None
        unit = "s" if problem.dynamic else "m"
        run = await run_in_threadpool(scored, problem, routes, len(routes))
        return {"run": {"status": "edited", "message": "", "unit": unit, "n_uavs": len(routes),
                        "wall_time": None, "archive": [], **run}, "version": planner.version,
                "key": planner.key()}  # fmt: skip

    @app.post("/api/solve")
    async def solve(request: Request):
        spec = _solver_spec(await _json(request), planner.mission)
        return {"job": (await run_in_threadpool(planner.start, "solve", [spec])).id}

    @app.post("/api/front")
    async def front(request: Request):
        body = await _json(request)
        verdict = await run_in_threadpool(planner.verdict)
        if not verdict["ok"]:
            raise verdict["error"]
        asked = _solver_spec(body, planner.mission)
        n_uavs = asked["n_uavs"]
        if verdict["tasks"] <= FRONT_TASKS:
            spec = {"solver": "dp", "objective": "pareto", "n_uavs": n_uavs, "time_limit": 30.0}
        else:  # the archive within the page's time limit and iterations, 5 s where it gives neither
            budget = {"time_limit": asked["time_limit"], "iterations": asked["iterations"]}
            if budget == {"time_limit": None, "iterations": None}:
                budget["time_limit"] = 5.0
            spec = {"solver": "aco-ls", "objective": "max", "n_uavs": n_uavs, **budget}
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
        if not planner.same_mission(body.get("version")):  # routes solved before an edit fly another mission
            raise InputError(
                "request",
                "version",
                f"these routes were solved for mission version {body.get('version')!r}, the mission is "
                f"now version {planner.version} and not the same: solve again before exporting",
            )
        if not body.get("routes"):
            raise InputError("request", "routes", "nothing to export yet: solve the mission first")
        problem = await run_in_threadpool(planner.problem)
        try:
            routes = problem.from_ids(body.get("routes") or [])
        except (KeyError, TypeError):
            raise InputError("request", "routes", "routes of the mission's waypoint ids expected") from None
        folder = _fresh(inside(planner.folder, body.get("folder") or "plans", "folder"), body)
        origin = body.get("origin") or planner.origin
        if body.get("origin") and not (
            isinstance(origin, list) and len(origin) in (2, 3) and all(_is_number(v) for v in origin)
        ):
            raise InputError("request", "origin", "expected [latitude, longitude] or [lat, lon, altitude]")
        origin = tuple(origin) if origin else None
        if origin is None:
            raise InputError(
                "request",
                "origin",
                "this mission is in local metres: give the latitude and longitude of its (0, 0) in the "
                "origin field to export flight plans",
            )
        files = await run_in_threadpool(export_plans, problem, routes, folder, origin)
        uavs = [{"uav": k, "sysid": k, "plan": str(folder / f"AutoLoad{k}.plan"),
                 "waypoints": str(folder / f"uav{k}.waypoints")}
                for k in range(1, len(routes) + 1)]  # fmt: skip
        return {"files": [str(f) for f in files], "folder": str(folder), "uavs": uavs}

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


def mission_key(mission: dict) -> str:
    """The mission's content key: equal for equal missions, whatever their versions (and whether a number
    came as 3 or 3.0: JSON from the page writes 3.0 as 3)."""

    def plain(v):
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, list):
            return [plain(x) for x in v]
        return float(v) if isinstance(v, int) and not isinstance(v, bool) else v

    text = json.dumps(plain(mission), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


OPENED = (".toml", ".geojson", ".kml", ".plan", ".tsp", ".txt")  # what the page may open


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _summary(problem: Problem) -> str:
    return f"{problem.n} waypoints, {len(problem.instance.obstacles)} obstacles, {problem.costs.name} model"


def _error(e: InputError) -> dict:
    return {"source": e.source, "field": e.field, "reason": e.reason, "message": str(e)}


def _no_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def _finite(text: str) -> float:
    value = float(text)
    if not np.isfinite(value):  # 1e999
        raise ValueError(f"{text} is out of range")
    return value


async def _json(request: Request) -> dict:
    """The request's JSON object (strict JSON: no NaN or Infinity)."""
    try:
        body = json.loads(await request.body(), parse_constant=_no_constant, parse_float=_finite)
    except (ValueError, RecursionError):
        raise InputError("request", "body", "not JSON (or nested too deep)") from None
    if not isinstance(body, dict):
        raise InputError("request", "body", "a JSON object is expected")
    return body
