"""The planner as a server only its user can drive: `uavbench plan` itself, started once for the module on
loopback (with a file-descriptor limit of 256, below what 400 half-sent requests would take), attacked
with raw HTTP and raw sockets, and its page in real headless Chromium."""

import http.server
import json
import os
import queue
import re
import resource
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
from conftest import ROOT, SEED
from test_planner import _client, _free_port, _serve

from benchmark.library.readers import read_instance
from benchmark.planner import app as planner_app
from benchmark.planner import mission as missions
from benchmark.planner.app import MAX_BODY, MAX_CONNECTIONS, Planner
from benchmark.planner.mission import from_instance

pytestmark = pytest.mark.xdist_group("planner-guard")  # its own `uavbench plan`: beside the planner group
FD_LIMIT = 256
SECURITY = {"x-frame-options": "DENY", "x-content-type-options": "nosniff", "referrer-policy": "no-referrer"}


class Plan:
    """`uavbench plan SEED` in a child process: its port, what it printed, the file its browser got."""

    def __init__(self, folder: Path):
        self.port, self.lines, self.used = _free_port(), queue.Queue(), set()
        self.printed: list[str] = []
        opened = folder / "browser.txt"
        browser = folder / "browser.sh"  # the "browser": records what it is asked to open
        browser.write_text(f'#!/bin/sh\necho "$1" >> {opened}\n')
        browser.chmod(0o700)
        path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
        env = dict(os.environ, BROWSER=f"{browser} %s", PYTHONPATH=path)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "benchmark", "plan", str(SEED), "--port", str(self.port),
             "--workdir", str(folder / "work")],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_NOFILE, (FD_LIMIT, FD_LIMIT)),
        )  # fmt: skip
        threading.Thread(target=self._read, daemon=True).start()
        self.base = f"http://127.0.0.1:{self.port}"
        self.link()  # printed once it listens
        self.opened = _until(
            lambda: opened.exists() and opened.read_text().split(), "the browser was never opened"
        )

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line)

    def link(self) -> str:
        """The newest one-time link printed, once it is one not used yet."""
        while True:
            while not self.lines.empty():
                self.printed.append(self.lines.get())
            links = [m for line in self.printed for m in re.findall(r"http://\S+\?token=\S+", line)]
            if links and links[-1] not in self.used:
                return links[-1]
            assert self.proc.poll() is None, "uavbench plan stopped"
            try:
                self.printed.append(self.lines.get(timeout=120))
            except queue.Empty:
                raise AssertionError(f"no new link printed: {self.printed}") from None

    def login(self) -> httpx.Client:
        """A client as the page in a browser that opened the newest link: the cookie and the header token."""
        link = self.link()
        client = httpx.Client(base_url=self.base, timeout=60)
        r = client.get(link)
        self.used.add(link)
        assert r.status_code == 200 and client.cookies, r.text
        token = re.search(r'name="uavbench-token" content="([^"]+)"', client.get("/").text)[1]
        client.headers["X-Uavbench-Token"] = token
        return client

    def fds(self) -> int:
        return len(os.listdir(f"/proc/{self.proc.pid}/fd"))

    def workers(self) -> int:
        """The worker processes the planner runs now (its children running `benchmark worker`)."""
        n = 0
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                ppid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            except (OSError, IndexError, ValueError):
                continue  # ended meanwhile
            n += ppid == self.proc.pid and b"worker" in cmd
        return n


def _until(holds, what: str, timeout: float = 120.0):
    deadline = time.monotonic() + timeout
    while not (value := holds()):
        assert time.monotonic() < deadline, what
        time.sleep(0.02)
    return value


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    p = Plan(tmp_path_factory.mktemp("plan"))
    yield p
    p.proc.send_signal(2)  # Ctrl-C: uvicorn shuts down and the planner stops its workers
    try:
        p.proc.wait(30)
    except subprocess.TimeoutExpired:
        p.proc.kill()
        p.proc.wait()


def _secured(r: httpx.Response) -> None:
    for k, v in SECURITY.items():
        assert r.headers.get(k) == v, (r.request.url, k, r.headers)
    csp = r.headers["content-security-policy"]
    assert "frame-ancestors 'none'" in csp and "default-src 'self'" in csp and "unsafe-inline" not in csp


def test_only_the_printed_link_lets_a_browser_in(plan):
    # the browser was given a private file that moves on to the newest link, not the link itself
    (opened,) = plan.opened
    assert opened.startswith("file://") and "token" not in opened
    page = Path(opened.removeprefix("file://"))
    assert stat.S_IMODE(page.stat().st_mode) == 0o600 and stat.S_IMODE(page.parent.stat().st_mode) == 0o700
    assert f'url={plan.link()}"' in page.read_text()
    seen = []
    with httpx.Client(base_url=plan.base, timeout=30, event_hooks={"response": [seen.append]}) as c:
        refused = [c.get(path) for path in ("/", "/api/mission", "/api/state", "/static/planner.js")]
        refused.append(c.get("/api/mission", headers={"Cookie": f"uavbench-planner-{plan.port}=guess"}))
        refused.append(c.get("/?token=guess"))
        assert [r.status_code for r in refused] == [401] * 6
        link = plan.link()
        r = c.get(link)
        plan.used.add(link)
        cookie = r.headers["set-cookie"]
        assert (
            r.status_code == 200 and 'http-equiv="refresh" content="0; url=/"' in r.text
        )  # to the clean URL
        assert f"uavbench-planner-{plan.port}=" in cookie and {"HttpOnly", "SameSite=Strict", "Path=/"} <= {
            part.strip() for part in cookie.split(";")}  # fmt: skip
        page = c.get("/")
        token = re.search(r'name="uavbench-token" content="([^"]+)"', page.text)[1]
        assert page.status_code == 200 and all(token not in r.text for r in refused)
        assert c.get("/api/mission").status_code == 403  # the cookie without the page's header token
        assert c.get("/api/mission", headers={"X-Uavbench-Token": token}).status_code == 200
        assert (
            c.get(link).status_code == 200
        )  # a browser that has the cookie keeps it: a used link is harmless
    with httpx.Client(base_url=plan.base, timeout=30, event_hooks={"response": [seen.append]}) as other:
        assert other.get(link).status_code == 401  # used up: another browser needs the next link printed
        assert plan.link() != link
        assert other.get("/favicon.ico").status_code == 200
    for r in seen:
        _secured(r)


def test_only_the_page_itself_is_obeyed(plan, tmp_path):
    """Attacked as a foreign page or another local user would: a rebound Host, a foreign Origin, no or a
    wrong token, text/plain, traversal, absolute paths and control characters in names, oversize bodies.
    Each is refused with a 4xx (never a 500) and nothing is written; the page's own requests still work."""
    client = plan.login()
    host = f"127.0.0.1:{plan.port}"
    own = {"Host": host, "Origin": f"http://{host}", "Content-Type": "application/json",
           "X-Uavbench-Token": client.headers["X-Uavbench-Token"],
           "Cookie": "; ".join(f"{k}={v}" for k, v in client.cookies.items())}  # fmt: skip
    body = json.dumps({"path": "ok.toml"}).encode()
    attacks = [
        ({**own, "Host": "evil.example:80"}, body, 403),  # DNS rebinding
        ({**own, "Host": "127.0.0.1:1"}, body, 403),  # another port
        ({**own, "Origin": "http://evil.example"}, body, 403),
        ({**own, "Origin": "null"}, body, 403),
        ({**own, "Origin": f"http://127.0.0.1:{plan.port + 1}"}, body, 403),  # same site, another server
        ({k: v for k, v in own.items() if k != "Cookie"}, body, 401),
        ({k: v for k, v in own.items() if k != "X-Uavbench-Token"}, body, 403),
        ({**own, "X-Uavbench-Token": "guess"}, body, 403),
        ({**own, "Content-Type": "text/plain"}, body, 415),  # a "simple" cross-site POST
        ({**own, "Content-Type": "application/x-www-form-urlencoded"}, b"path=ok.toml", 415),
        (own, b'{"path": "x.toml", "pad": NaN}', 422),
        (own, json.dumps([{"path": "x.toml"}]).encode(), 422),
        *(
            (own, json.dumps({"path": name}).encode(), 422)
            for name in (
                "../escape.toml",
                str(tmp_path / "abs.toml"),
                "sub/../../escape.toml",
                "x.sh",
                "a\0b.toml",
                "a\nb.toml",
                "a\rb.toml",
                "a\x1bb.toml",
                "a\u202eb.toml",
            )
        ),  # fmt: skip
    ]  # (bodies over the limit: test_the_body_limit_holds_however_the_body_is_framed)
    with httpx.Client(base_url=plan.base, timeout=60) as raw:
        for headers, data, status in attacks:
            r = raw.post("/api/save", content=data, headers=headers)
            assert r.status_code == status, (headers, data[:60], r.status_code, r.text[:200])
        for bad in ({"folder": "/tmp/AutoLoad"}, {"folder": "a\0b"}, {"origin": "47,8"}, {"origin": [47]}):
            export = {"routes": [], "origin": [47, 8, 0], "version": 1} | bad
            assert raw.post("/api/export", content=json.dumps(export), headers=own).status_code == 422
        for name in ("../x", "a\0b"):
            r = raw.post("/api/experiment", content=json.dumps({"name": name}), headers=own)
            assert r.status_code == 422
        work = Path(plan.proc.args[plan.proc.args.index("--workdir") + 1])
        assert not list(work.rglob("*")) and not list(tmp_path.rglob("*"))  # nothing written anywhere
        r = raw.post("/api/save", content=body, headers=own)  # the page's own request
        assert r.status_code == 200 and (work / "ok.toml").is_file()
        assert raw.post("/api/save", content=body, headers=own).json()["error"]["field"] == "overwrite"
        (work / "ok.toml").unlink()


def _put_raw(client: httpx.Client, text: str) -> httpx.Response:
    return client.put("/api/mission", content=text, headers={"Content-Type": "application/json"})


def test_a_refused_mission_is_never_kept(plan):
    client = plan.login()
    held = client.get("/api/mission").json()
    mission, version = held["mission"], held["version"]
    hostile = "<img src=x onerror=alert(1)>"
    bad_id = json.loads(json.dumps(mission))
    bad_id["waypoints"][3]["id"] = hostile
    timed = json.loads(json.dumps(mission))
    timed["obstacles"][0] |= {"active": [[hostile, 5]], "track": [[hostile, 1, 1]]}
    many = json.loads(json.dumps(mission)) | {"map": {"model": "euclidean"}, "obstacles": [],
                                               "depots": {"start": 1, "end": 1}}  # fmt: skip
    many["waypoints"] = [{"id": k + 1, "x": float(k % 1000), "y": float(k // 1000)} for k in range(100_000)]
    text = json.dumps({"version": version, "mission": mission})
    x0 = f'"x": {json.dumps(mission["waypoints"][2]["x"])}'
    bodies = [
        *(text.replace(x0, f'"x": {v}', 1) for v in ("NaN", "Infinity", "1e999")),
        *(json.dumps({"version": version, "mission": m}) for m in (bad_id, timed, many)),
    ]
    assert all(b != text for b in bodies[:3]) and len(bodies[-1]) < MAX_BODY
    for body in bodies:
        r = _put_raw(client, body)
        assert r.status_code == 422 and r.json()["version"] == version, r.text[:300]
        now = client.get("/api/mission")
        assert (
            now.status_code == 200 and now.json()["mission"] == mission and now.json()["version"] == version
        )
    assert "GiB" in r.json()["error"]["reason"]  # the last one: refused by the memory check
    r = _put_raw(client, text)  # and a good write still goes through
    assert r.status_code == 200 and r.json()["version"] == version + 1


def test_the_check_runs_once_per_mission_version(tmp_path, monkeypatch):
    runs = []
    check = missions.check

    def counted(mission):  # the real check, counted
        runs.append(1)
        return check(mission)

    monkeypatch.setattr(missions, "check", counted)
    with _client(Planner(from_instance(read_instance(SEED)), folder=tmp_path, tiles=None)) as client:
        gets = [threading.Thread(target=client.get, args=("/api/mission",)) for _ in range(8)]
        for t in gets:
            t.start()
        for t in gets:
            t.join()
        assert len(runs) == 1
        held = client.get("/api/mission").json()
        held["mission"]["fleet"]["speed"] = 12.0
        assert client.put("/api/mission", json=held).status_code == 200
        for _ in range(4):
            assert client.get("/api/mission").json()["check"]["ok"]
        assert client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).status_code == 200
    assert len(runs) == 2  # the write's check is the new version's


def _request(port: int, head: bytes, body=(), read: bool = True) -> tuple[bytes, int]:
    """Send `head`, then the chunks of `body` while the server reads them; (its answer, bytes sent)."""
    with socket.create_connection(("127.0.0.1", port), timeout=60) as s:
        s.sendall(head)
        sent, answer = 0, b""
        s.setblocking(False)
        for chunk in body:
            view = memoryview(chunk)
            while view:
                try:
                    answer += s.recv(65536)
                    break  # answered before the body ended
                except BlockingIOError:
                    pass
                try:
                    n = s.send(view)
                    sent, view = sent + n, view[n:]
                except BlockingIOError:
                    time.sleep(0.001)
                except (BrokenPipeError, ConnectionResetError):
                    break
            else:
                continue
            break
        s.setblocking(True)
        try:
            while read and (data := s.recv(65536)):
                answer += data
        except ConnectionResetError:
            pass
        return answer, sent


def test_the_body_limit_holds_however_the_body_is_framed(plan):
    client = plan.login()
    host = f"127.0.0.1:{plan.port}"
    cookie = "; ".join(f"{k}={v}" for k, v in client.cookies.items())
    token = client.headers["X-Uavbench-Token"]
    head = (f"PUT /api/mission HTTP/1.1\r\nHost: {host}\r\nCookie: {cookie}\r\n"
            f"Content-Type: application/json\r\nX-Uavbench-Token: {token}\r\n")  # fmt: skip
    mib = b"x" * 2**20
    chunked = (b"%x\r\n%s\r\n" % (len(mib), mib) for _ in range(30))  # 30 MiB in 1 MiB chunks
    answer, sent = _request(plan.port, (head + "Transfer-Encoding: chunked\r\n\r\n").encode(), chunked)
    assert answer.startswith(b"HTTP/1.1 413") and sent < 30 * 2**20  # refused before it was all read
    both = (head + "Content-Length: 10\r\nTransfer-Encoding: chunked\r\n\r\n").encode()
    answer, sent = _request(plan.port, both, (b"%x\r\n%s\r\n" % (len(mib), mib) for _ in range(30)))
    assert answer.split(b" ")[1] in (b"400", b"413") and sent < 30 * 2**20
    answer, _ = _request(plan.port, (head + f"Content-Length: {30 * 2**20}\r\n\r\n").encode())
    assert answer.startswith(b"HTTP/1.1 413")  # a declared size is refused before any of it is sent
    assert client.get("/api/mission").status_code == 200


def test_half_sent_requests_neither_use_up_descriptors_nor_lock_the_page_out(plan):
    client = plan.login()
    assert client.get("/api/state").status_code == 200
    before = plan.fds()
    lorises = []
    try:
        for _ in range(400):  # more than the planner may open file descriptors
            s = socket.create_connection(("127.0.0.1", plan.port), timeout=30)
            s.sendall(f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{plan.port}\r\nX-A: ".encode())
            lorises.append(s)
        for _ in range(3):  # the page is still answered, on fresh connections
            with httpx.Client(base_url=plan.base, timeout=60, cookies=client.cookies,
                              headers=client.headers) as fresh:  # fmt: skip
                assert fresh.get("/api/state").status_code == 200
        assert plan.fds() <= before + MAX_CONNECTIONS + 8

        def closed(s) -> bool:
            s.setblocking(False)
            try:
                return s.recv(1) == b""
            except BlockingIOError:
                return False
            except ConnectionResetError:
                return True

        # the oldest half-sent ones were closed to make room (the rest go at their header deadline)
        _until(lambda: sum(map(closed, lorises)) >= len(lorises) - MAX_CONNECTIONS, "none was closed", 60)
    finally:
        for s in lorises:
            s.close()


def test_a_request_s_headers_have_a_deadline(tmp_path, monkeypatch):
    monkeypatch.setattr(planner_app, "HEADER_TIMEOUT", 0.3)
    planner = Planner(folder=tmp_path, tiles=None)
    srv, thread, url = _serve(planner)
    port = int(url.split(":")[2].split("/")[0])
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=30) as half:
            half.sendall(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())
            with socket.create_connection(("127.0.0.1", port), timeout=30) as kept:  # answered, then trickles
                kept.sendall(f"GET /favicon.ico HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
                assert kept.recv(65536).startswith(b"HTTP/1.1 200")
                for s in (half, kept):
                    s.settimeout(0.05)
                    deadline = time.monotonic() + 30
                    while True:  # one byte at a time, each well within uvicorn's keep-alive timeout
                        try:
                            if s.recv(1) == b"":
                                break
                        except TimeoutError:
                            pass
                        except ConnectionResetError:
                            break
                        assert time.monotonic() < deadline, "the connection was never closed"
                        try:
                            s.sendall(b"X")
                        except (BrokenPipeError, ConnectionResetError):
                            break
    finally:
        srv.should_exit = True
        thread.join(10)


def test_solve_and_cancel_pairs_leave_one_worker_and_one_spare(plan):
    client = plan.login()
    counts = []
    watching = threading.Event()

    def watch():
        while not watching.wait(0.01):
            counts.append(plan.workers())

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        for _ in range(20):
            body = {"solver": "aco", "n_uavs": 2, "time_limit": 60, "iterations": 10**7}
            job = client.post("/api/solve", json=body).json()["job"]
            assert client.post(f"/api/jobs/{job}/cancel").json()["state"] == "cancelled"
        job = client.post("/api/solve", json={"solver": "greedy", "n_uavs": 2}).json()["job"]
        done = _until(
            lambda: (j := client.get(f"/api/jobs/{job}").json())["state"] != "running" and j, "no end"
        )
        assert done["state"] == "done" and done["result"]["runs"][0]["valid"]
        _until(lambda: plan.workers() <= 2, "more than a worker and a spare stay")
    finally:
        watching.set()
        watcher.join()
    # the worker, the spare and one being killed at most, at any moment
    assert max(counts) <= 3, max(counts)


# ---------------------------------------------------------------- the page in a real browser


def _framer(page_url: str):
    """A page on another port of 127.0.0.1 (the same site) that frames the planner."""
    html = (
        f'<!doctype html><iframe id="f" src="{page_url}" width="900" height="600" '
        'onload="document.body.dataset.loaded = 1"></iframe>'
    ).encode()

    class Framer(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(html)))
            self.end_headers()
            self.wfile.write(html)

        def log_message(self, *args):
            pass

    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Framer)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv


VIOLATIONS = """window.__csp = [];
document.addEventListener("securitypolicyviolation", (e) => window.__csp.push(e.violatedDirective));"""


def test_the_page_shows_mission_data_as_text_and_cannot_be_framed(plan, new_context):
    static = ROOT / "benchmark" / "planner" / "static"
    js = (static / "planner.js").read_text()
    assert not re.search(r"(innerHTML|outerHTML)\s*=|insertAdjacentHTML|document\.write", js)
    assert not re.search(r"bindTooltip\((?!text\()", js)  # every tooltip an element with textContent
    html = (static / "index.html").read_text()
    assert not re.search(r"<script(?![^>]*\bsrc=)|\son[a-z]+=|\sstyle=", html)  # nothing inline
    hostile = "<img src=x onerror=window.__xss=1>"
    context = new_context()
    context.add_init_script(VIOLATIONS)
    page, errors = context.new_page(), []
    page.on("pageerror", lambda e: errors.append(str(e)))
    # opened as `uavbench plan` opens it: the private file, which moves on to the link, then the page
    page.goto(plan.opened[0])
    page.wait_for_url(f"{plan.base}/")
    page.wait_for_function("() => document.getElementById('mission-ok')?.textContent.includes('16 way')")
    plan.used.update(re.findall(r"url=(\S+)\"", Path(plan.opened[0].removeprefix("file://")).read_text()))
    # a hostile waypoint id and dynamic-obstacle strings, sent by the page: refused, shown as text
    r = page.evaluate(f"""async () => {{ const m = JSON.parse(JSON.stringify(mission));
        m.waypoints[3].id = {json.dumps(hostile)}; m.obstacles[0].active = [[{json.dumps(hostile)}, 5]];
        try {{ await api("PUT", "/api/mission", {{ version, mission: m }}); return 200; }}
        catch (err) {{ say("mission-error", err); return err.status; }} }}""")
    assert r == 422 and page.evaluate("mission.waypoints[3].id") == 4
    # and drawn as text when they are in the page's mission (the page never parses them as markup)
    page.evaluate(f"""async () => {{ mission.waypoints[3].id = {json.dumps(hostile)};
        mission.obstacles[0].active = [[{json.dumps(hostile)}, 5]];
        mission.obstacles[0].track = [[0, 0, 0], [{json.dumps(hostile)}, 1, 1]];
        await drawMission(null); layers.dynamic.eachLayer((l) => l.openTooltip()); }}""")
    shown = page.evaluate("""() => ({
        tips: [...document.querySelectorAll('.leaflet-tooltip')].map((t) => [t.textContent,
               t.querySelectorAll('*').length]),
        cells: [...document.querySelectorAll('#items td')].map((c) => c.textContent),
        imgs: document.querySelectorAll('img[src="x"]').length, xss: window.__xss === undefined,
        error: document.getElementById('mission-error').textContent })""")
    tips = dict(shown["tips"])
    assert tips[hostile] == 1 and all(n == 1 for n in tips.values())  # one <span>, no markup inside
    assert any(hostile in t and "active" in t for t in tips)  # the dynamic obstacle's tooltip
    assert hostile in shown["cells"] and shown["imgs"] == 0 and shown["xss"]
    # framed by a page of the same site (another port of 127.0.0.1): the browser refuses to show it
    framer = _framer(f"{plan.base}/")
    try:
        evil = context.new_page()
        evil.goto(f"http://127.0.0.1:{framer.server_address[1]}/")
        evil.wait_for_function("() => document.body.dataset.loaded")  # the frame is done loading
        assert evil.frame_locator("#f").locator("#solve").count() == 0  # the page is not shown in it
    finally:
        framer.shutdown()
    assert page.evaluate("window.__csp") == [] and errors == []  # the page runs under its own CSP
