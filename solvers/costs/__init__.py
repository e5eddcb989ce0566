"""Cost models: the obstacle-avoiding cost c_jk of flying from waypoint j to waypoint k, with its path.

`load_costs(instance, model)` builds the model's matrix (or reads it from the on-disk cache, keyed by a
hash of the instance content, the model, its parameters and `COST_VERSION`) and checks that every
waypoint is reachable from the start depot. Models: `grid` (A*, `solvers.costs.grid`), `visibility`
(`solvers.costs.visibility`), `euclidean` (`solvers.costs.euclidean`).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..instance import MODELS, Instance
from .memory import check_memory

# bump when a model's numbers change (2: no path runs along a wall; 3: visibility clearance grown to
# circumscribe GEOS's widest chords, and by WALL_EPS; 4: touching obstacles are one barrier)
COST_VERSION = 4
_MODULES = {
    "grid": "solvers.costs.grid:GridCosts",
    "visibility": "solvers.costs.visibility:VisibilityCosts",
    "euclidean": "solvers.costs.euclidean:EuclideanCosts",
}


class CostModel:
    """A cost matrix over the instance's waypoints plus the path of every leg.

    Subclasses implement `compute(instance, **params) -> state` (arrays, cached as .npz) and
    `path(a, b) -> (m, 2) polyline` from waypoint index a to b.
    """

    name = ""
    grazing = False  # paths may touch obstacles (see solvers.costs.geometry)

    cache_file: Path | None = None  # where `load_costs` keeps the state (None: not cached)

    def __init__(self, instance: Instance, state: dict, params: dict):
        self.instance, self.state, self.params = instance, state, params
        self.matrix = np.asarray(state["matrix"], dtype=float)

    @classmethod
    def memory(cls, instance: Instance, **params) -> int:
        """Bytes needed to build the matrix, estimated before anything is allocated: here the n x n
        float64 result alone; models with work arrays add theirs."""
        return 8 * instance.n**2

    @classmethod
    def compute(cls, instance: Instance, **params) -> dict:
        raise NotImplementedError

    def path(self, a: int, b: int) -> np.ndarray:
        raise NotImplementedError


def model_class(name: str, source: str = "--model") -> type[CostModel]:
    if name not in MODELS:
        raise InputError(source, "model", f"unknown cost model {name!r} (known: {', '.join(MODELS)})")
    module, cls = _MODULES[name].split(":")
    return getattr(importlib.import_module(module), cls)


def model_conflict(instance: Instance, model: str) -> tuple[str, str] | None:
    """(field, reason) when the cost model cannot answer the instance as its file means it, else None:
    dynamic obstacles need `grid`; a metric other than `exact` is the `euclidean` model's (grid and
    visibility measure real path lengths, which would silently replace the file's metric)."""
    if instance.is_dynamic and model != "grid":
        return "map.model", f"dynamic obstacles need the grid model, not {model}"
    if instance.metric != "exact" and model != "euclidean":
        why = f"the {instance.metric} metric is the euclidean model's; {model} measures real lengths"
        return "map.metric", why
    return None


def cache_dir() -> Path:
    return Path(os.environ.get("UAVBENCH_CACHE", Path.home() / ".cache" / "uavbench")) / "costs"


def load_costs(instance: Instance, model: str | None = None, cache: bool = True, **params) -> CostModel:
    """The cost model `model` (default: the instance's own) for `instance`, cached on disk."""
    cls = model_class(model or instance.model)
    conflict = model_conflict(instance, cls.name)
    if conflict:  # the reader's rules, whichever way the model is chosen
        raise InputError(instance.path, *conflict)
    need = cls.memory(instance, **params)
    if instance.is_dynamic:  # the legs in time: SIPP's states, checked before the grid is built
        from .sipp import check_state_space

        need += check_state_space(instance)
    check_memory(
        need,
        instance.path,
        "waypoints",
        f"the {cls.name} cost matrix of {instance.n:,} waypoints",
    )
    key = json.dumps([instance.content_hash(), cls.name, sorted(params.items()), COST_VERSION])
    file = cache_dir() / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.npz"
    state = None
    cache = cache and cls.name != "euclidean"  # straight lines are cheaper to recompute than to store
    if cache and file.exists():
        try:
            with np.load(file) as data:
                state = {k: data[k] for k in data.files}
        except (OSError, ValueError):
            state = None  # a damaged cache entry is recomputed
    if state is None:
        state = cls.compute(instance, **params)
        if cache:
            file.parent.mkdir(parents=True, exist_ok=True)
            tmp = file.with_suffix(f".{os.getpid()}.tmp.npz")
            np.savez_compressed(tmp, **state)
            os.replace(tmp, file)
    costs = cls(instance, state, params)
    costs.cache_file = file if cache else None
    check_reachable(instance, costs.matrix)
    return costs


def check_reachable(instance: Instance, matrix: np.ndarray) -> None:
    bad = [instance.ids[k] for k in np.flatnonzero(~np.isfinite(matrix[instance.start]))]
    if bad:
        raise InputError(
            instance.path,
            f"waypoints[id={bad[0]}]",
            f"unreachable from start depot {instance.ids[instance.start]}"
            + (f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""),
        )
