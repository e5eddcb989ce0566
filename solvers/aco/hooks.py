"""The colony's clock (clock_gettime from compiled code) and its calls back into Python (through
`numba.objmode`): progress reports, and on dynamic missions the battery scorer and `aco-ls`'s descent in
time. The solver sets `scorer`, `descender` and `progress_scale` before each run; a listener (the runner's
worker, the planner) sets `progress`."""

from __future__ import annotations

import time

from llvmlite import ir
from numba import njit, objmode, types
from numba.core import cgutils
from numba.extending import intrinsic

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


if hasattr(time, "CLOCK_MONOTONIC"):  # POSIX: clock_gettime called from compiled code, ~30 ns a read

    @intrinsic
    def _monotonic(typingctx):
        """clock_gettime(CLOCK_MONOTONIC) in seconds, the clock of `time.perf_counter` on POSIX."""

        def codegen(context, builder, signature, args):
            i32, i64, f64 = ir.IntType(32), ir.IntType(64), ir.DoubleType()
            timespec = ir.LiteralStructType([i64, i64])  # tv_sec, tv_nsec on 64-bit Linux and macOS
            ts = cgutils.alloca_once(builder, timespec)
            fn_type = ir.FunctionType(i32, [i32, timespec.as_pointer()])
            fn = cgutils.get_or_insert_function(builder.module, fn_type, "clock_gettime")
            builder.call(fn, [ir.Constant(i32, time.CLOCK_MONOTONIC), ts])
            sec = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, ts, 0, 0)), f64)
            nsec = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, ts, 0, 1)), f64)
            return builder.fadd(sec, builder.fmul(nsec, ir.Constant(f64, 1e-9)))

        return types.float64(), codegen

    @njit(cache=True)
    def _clock():
        return _monotonic()

else:  # elsewhere through objmode, a call back into Python (~1 us)

    @njit(cache=True)
    def _clock():
        with objmode(t="float64"):
            t = time.perf_counter()
        return t


@njit(cache=True)
def _report(iterations, f1, f2):
    with objmode():
        _emit(iterations, f1, f2)
