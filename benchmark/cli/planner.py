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

    import uvicorn

    from ..planner.app import OSM_TILES, Planner, create_app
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
    try:  # bound before anything is said or opened: a port in use is one line, not a squatter's page
        sock.bind(("127.0.0.1", args.port))
    except OSError as e:
        sock.close()
        raise InputError("--port", "port", f"127.0.0.1:{args.port} cannot be used ({e.strerror})") from None
    planner = Planner(mission, origin, folder, tiles)
    planner.warm()
    url = f"http://127.0.0.1:{args.port}/"
    print(f"uavbench planner on {url} (writes only inside {folder}; Ctrl-C stops it)", flush=True)
    if not args.no_browser:
        threading.Timer(1.0, webbrowser.open, args=(url,)).start()
    config = uvicorn.Config(create_app(planner, args.port), log_level="warning")
    uvicorn.Server(config).run(sockets=[sock])
    return 0


def cmd_worker(args) -> int:
    from ..runner.worker import worker_main

    return worker_main()


def add(sub) -> None:
    """The subcommands of this module, on the `uavbench` parser's subparsers."""
    c = sub.add_parser("plan", help="the mission planner in the browser (a local server on 127.0.0.1)")
    c.add_argument("file", metavar="FILE", nargs="?", help="a mission to start from (any instance format)")
    c.add_argument("--port", type=positive(int, 65535), default=8765)
    c.add_argument("--no-browser", action="store_true", help="do not open the page")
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
