import contextlib
import io
import multiprocessing
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data"
SEED = ROOT / "instances" / "seed" / "aguiar16.toml"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = Path(tempfile.gettempdir()) / "uavbench-test-artifacts"  # screenshots, outside the checkout


def _compile(names: tuple[str, ...]) -> None:
    from benchmark.library.readers import read_instance
    from solvers.costs.grid import astar_matrix
    from solvers.interface import Budget
    from solvers.problem import Problem
    from solvers.registry import get_solver

    for name in names:
        if name == "bounds":
            from solvers.bounds import lower_bound

            lower_bound(Problem.from_instance(read_instance(SEED), "grid", cache=False), 2, 30.0, 10.0)
        elif name == "dynamic":  # SIPP, conflict intervals, the compiled legs, the colony in time
            import tempfile

            from benchmark.library.generate import generate

            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "dynamic.toml"
                path.write_text(generate(6, 2, 1, "uniform", 40.0, 30.0, False, (2,), 2))
                problem = Problem.from_instance(read_instance(path), cache=False)
            for solver in ("dp", "aco-ls"):
                get_solver(solver).solve(problem, 2, "max", Budget(iterations=5))
        elif name == "plain":  # make perf's yardstick, which tests/test_aco.py checks
            import numpy as np

            from benchmark.plain_moacs import plain_moacs

            c, tasks = np.ones((4, 4)) - np.eye(4), np.array([1, 2], dtype=np.int64)
            plain_moacs(c, 0, 3, tasks, 2, 2, 2, 0.9, 0.05, 1.0, 1.0, 2.0, 0.9, 0.5, 3.0, 2.0, 1)
        elif name == "grid":
            grid = Problem.from_instance(read_instance(SEED), "grid", cache=False).costs
            grid.path(0, 1)
            astar_matrix(grid.grid, grid.state["nodes"][:3])
        else:
            get_solver(name).setup()


def pytest_sessionstart(session):
    """With xdist workers, compile every numba kernel once, into numba's on-disk cache, before they start
    (two processes side by side): the workers and the CLI children then load it instead of compiling the
    same code at the same time. A run in one process (one test, a file, --collect-only) compiles lazily,
    only what its tests call."""
    config = session.config
    if hasattr(config, "workerinput") or config.option.collectonly or not config.getoption("numprocesses", 0):
        return
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        # the colony (with the SIPP calls it compiles once for both kinds of mission) beside the rest
        list(pool.map(_compile, [("aco", "aco-ls", "plain"), ("grid", "bounds", "dp", "dynamic")]))


REQUIRED = set(filter(None, os.environ.get("UAVBENCH_REQUIRE", "").split(",")))  # what .ci/run provides


def require(what: str, present: bool, reason: str) -> None:
    """Skip a test whose `what` (chromium, lkh, bind-mount) is missing here, unless the run declares that
    it provides it (UAVBENCH_REQUIRE, set by .ci/run): then its absence fails the test."""
    if present:
        return
    if what in REQUIRED:
        pytest.fail(f"{what} is required here (UAVBENCH_REQUIRE) but missing: {reason}", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="module")
def chromium() -> str:
    """Headless Chromium's path for the browser tests (Debian's package, which .ci/run installs)."""
    require("chromium", Path(CHROMIUM).exists(), f"headless Chromium not installed at {CHROMIUM}")
    return CHROMIUM


FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip


@pytest.fixture(scope="module")
def browser(chromium):
    """One headless Chromium for a module's page tests; each test opens contexts of its own
    (`new_context`), so no cookie, storage or page is shared between tests."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=FLAGS)
        yield b
        b.close()


@pytest.fixture
def new_context(browser):
    """`new_context(**options)`: a fresh context of the module's Chromium (a browser of its own: its own
    cookies and storage; a 1300 x 900 viewport unless `options` say otherwise), closed after the test."""
    made = []

    def new(**options):
        context = browser.new_context(**{"viewport": {"width": 1300, "height": 900}, **options})
        made.append(context)
        return context

    yield new
    for context in made:
        context.close()


@pytest.fixture(autouse=True, scope="session")
def _cost_cache(tmp_path_factory):
    os.environ["UAVBENCH_CACHE"] = str(tmp_path_factory.mktemp("cache"))


@pytest.fixture
def write_toml(tmp_path):
    """Write a TOML instance; `body` replaces the default sections it names."""

    def write(text: str, name: str = "case.toml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write


def run_cli(*args: str, isolated: bool = False) -> subprocess.CompletedProcess:
    """`uavbench ARGS` from the project root: in this process (what the CLI prints and returns; an
    uncaught exception fails the test), or `isolated` in a child process where that is the point (exit
    codes of signals, what C libraries print on file descriptor 1, a fresh interpreter)."""
    argv = list(map(str, args))
    if isolated:
        return subprocess.run([sys.executable, "-m", "benchmark", *argv], capture_output=True, text=True,
                              cwd=ROOT, env=os.environ.copy(), timeout=300)  # fmt: skip
    from benchmark.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.chdir(ROOT), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:  # argparse's own errors and --help
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    return subprocess.CompletedProcess(["uavbench", *argv], code, out.getvalue(), err.getvalue())


SMALL = """\
name = "small"
waypoints = [
  {id = 1, x = 0, y = 0}, {id = 2, x = 10, y = 0}, {id = 3, x = 5, y = 5}, {id = 4, x = 10, y = 10},
]
obstacles = [{from = [5, -2], to = [5, 2]}]
[map]
model = "grid"
bounds = [-1, -3, 11, 11]
resolution = 1.0
[depots]
start = 1
end = 4
[fleet]
sizes = [1, 2]
speed = 10.0
"""
