"""uavbench harness: CLI, instance files, runner, store, analysis and reports."""

from pathlib import Path

__version__ = "0.1.0"
ROOT = Path(__file__).resolve().parent.parent  # the project: instances/, results/, reports/
INSTANCES = ROOT / "instances"
