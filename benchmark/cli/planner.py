"""`uavbench plan` (the mission planner in the browser) and `worker` (the runner's isolated job process,
not listed in --help)."""

from __future__ import annotations

from pathlib import Path

from solvers.errors import InputError
from solvers.problem import Problem

from ..library.readers import read_instance
from .args import (
    folder,
    positive,
    tiles,
)


def cmd_plan(args) -> int:
    import socket
    import threading
    import webbrowser

    from ..planner.app import OSM_TILES, Planner, server
    from ..planner.mission import from_instance

    mission, origin = None, None
    if args.file:
        inst = read_instance(args.file)
        Problem.from_instance(inst)  # the same checks as `uavbench check`, before the page opens
        mission, origin = from_instance(inst), inst.origin
    folder = Path(args.workdir or (Path(args.file).resolve().parent if args.file else Path.cwd()))
    folder.mkdir(exist_ok=True)
    tiles = OSM_TILES if args.tiles is None else None if args.tiles == "none" else args.tiles
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn does: a listener still refuses it
    try:  # bound and listening before anything is said or opened: a port in use is one line, not a
        sock.bind(("127.0.0.1", args.port))  # squatter's page, and nobody can take it from here on
        sock.listen(2048)
    except OSError as e:
        sock.close()
        raise InputError("--port", "port", f"127.0.0.1:{args.port} cannot be used ({e.strerror})") from None
    planner = Planner(mission, origin, folder, tiles)
    url = f"http://127.0.0.1:{args.port}/"
    opener = Path(planner.tmp.name) / "open.html"  # in a private folder (0700)

    def link(token: str) -> str:
        return f"{url}?token={token}"

    def next_link(token: str) -> None:  # a browser used the link: the next one, for another browser
        _write_private(opener, _redirect_page(link(token)))
        print(f"opened in a browser; to open it in another one: {link(token)}", flush=True)

    planner.on_link = next_link
    _write_private(opener, _redirect_page(link(planner.login)))
    planner.warm()
    print(f"uavbench planner on {url} (writes only inside {folder}; Ctrl-C stops it)", flush=True)
    print(f"open it with this one-time link: {link(planner.login)}", flush=True)
    if not args.no_browser:  # the browser is given a private file, not the link: no token on its command line
        threading.Thread(target=webbrowser.open, args=(opener.as_uri(),), daemon=True).start()
    server(planner, args.port).run(sockets=[sock])
    return 0


def _redirect_page(link: str) -> str:
    """A page that moves on to `link` (no script: the planner's pages run none inline)."""
    return (
        f'<!doctype html><meta charset="utf-8"><meta http-equiv="refresh" content="0; url={link}">'
        f'<title>uavbench planner</title><p><a href="{link}">Open the uavbench planner</a></p>\n'
    )


def _write_private(path: Path, text: str) -> None:
    """Write `text` readable by its owner only."""
    import os

    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)


def cmd_worker(args) -> int:
    from ..runner.worker import worker_main

    return worker_main()


def add(sub) -> None:
    """The subcommands of this module, on the `uavbench` parser's subparsers."""
    c = sub.add_parser("plan", help="the mission planner in the browser (a local server on 127.0.0.1)")
    c.add_argument("file", metavar="FILE", nargs="?", help="a mission to start from (any instance format)")
    c.add_argument("--port", type=positive(int, 65535), default=8765)
    c.add_argument(
        "--no-browser", action="store_true", help="do not open the page (open the one-time link it prints)"
    )
    c.add_argument(
        "--tiles",
        type=tiles,
        metavar="URL|none",
        help="base-map tiles of a geographic mission, {z}/{x}/{y} in the URL (default: OpenStreetMap); "
        "none: a blank grid",
    )
    c.add_argument(
        "--workdir",
        type=folder,
        metavar="DIR",
        help="the one folder the page may write into (default: the mission's folder, or here)",
    )
    c.set_defaults(run=cmd_plan)
    c = sub.add_parser("worker")  # the runner's isolated job process: no help, so not listed
    c.set_defaults(run=cmd_worker)
