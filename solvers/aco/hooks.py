"""The colony's calls back into Python (through `numba.objmode`): the clock, progress reports, and on
dynamic missions the battery scorer and `aco-ls`'s descent in time. The solver sets `scorer`, `descender`
and `progress_scale` before each run; a listener (the runner's worker, the planner) sets `progress`."""

from __future__ import annotations

import time

from numba import njit, objmode

progress = None  # a callable(iterations, best f1, best f2) the colony calls while it runs (the planner's)

scorer = None  # dynamic missions with a battery: a callable(rt, cnt, length) that overwrites length

descender = None  # dynamic missions, aco-ls: a callable(rt, cnt, max_mode) improving the routes in time


def _flown(rt, cnt, length) -> None:
    scorer(rt, cnt, length)


def _descend_routes(rt, cnt, max_mode) -> None:
    descender(rt, cnt, max_mode)


@njit(cache=True)
def _descend(rt, cnt, max_mode):
    """`aco-ls` on a dynamic mission: the descent in time (`solvers.timed_search`) on rt, cnt in place."""
    with objmode():
        _descend_routes(rt, cnt, max_mode)


progress_scale = 1.0  # reported f1, f2 per colony unit: 1 / speed on a dynamic mission (seconds)


def _emit(iterations, f1, f2) -> None:
    if progress is not None:
        progress(int(iterations), float(f1) * progress_scale, float(f2) * progress_scale)


@njit(cache=True)
def _clock():
    with objmode(t="float64"):
        t = time.perf_counter()
    return t


@njit(cache=True)
def _report(iterations, f1, f2):
    with objmode():
        _emit(iterations, f1, f2)
