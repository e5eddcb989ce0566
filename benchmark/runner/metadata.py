"""What a run records about where it ran: machine, cores, package versions, git commit, experiment text."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
from pathlib import Path

from .. import ROOT

PACKAGES = (
    "numpy",
    "scipy",
    "numba",
    "shapely",
    "highspy",
    "pulp",
    "cvxpy",
    "ortools",
    "pyvrp",
    "LKHpy",
    "pandas",
)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def commit() -> str:
    """The checkout's git commit ("" outside a git checkout)."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT, timeout=10
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def provenance(command: list[str]) -> dict:
    """Where and when a benchmark's figures were measured (`perf` and `quality --json-out`): the command,
    the machine, the commit, the date, and the load average at the end (others sharing the cores)."""
    import datetime

    return {
        "command": " ".join(command),
        "machine": machine(),
        "commit": commit(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "load": [round(x, 2) for x in os.getloadavg()],  # 1, 5, 15 min
    }


def metadata(experiment_file: Path) -> dict:
    versions = {}
    for pkg in PACKAGES:
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = None
    return {
        "machine": machine(),
        "cores": os.cpu_count(),
        "commit": commit(),
        "versions": versions,
        "experiment_file": str(experiment_file),
        "experiment_text": experiment_file.read_text(),
    }
