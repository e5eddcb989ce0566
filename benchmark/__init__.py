"""uavbench harness: CLI, instance files, runner, store, analysis and reports."""

from importlib.metadata import version
from pathlib import Path

import solvers  # noqa: F401  (its kernel cache folder, before benchmark's own kernels are defined)

__version__ = version("uavbench")  # one source: pyproject.toml
ROOT = Path(__file__).resolve().parent.parent  # the project: instances/, benchmark/experiments/
INSTANCES = ROOT / "instances"
