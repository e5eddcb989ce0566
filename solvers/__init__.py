"""uavbench optimisation core: problem model, cost models, validator and solvers.

Importable on its own; the benchmark harness (`benchmark/`) builds on it.
"""

from . import kernel_cache  # noqa: F401  (before any kernel is defined)
