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


def metadata(experiment_file: Path) -> dict:
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT, timeout=10
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    versions = {}
    for pkg in PACKAGES:
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = None
    return {
        "machine": machine(),
        "cores": os.cpu_count(),
        "commit": commit,
        "versions": versions,
        "experiment_file": str(experiment_file),
        "experiment_text": experiment_file.read_text(),
    }
