"""One way to start HiGHS (highspy) in this process, for the ILP backends and the bounds' LPs.

HiGHS prints a banner from C at its first construction: it goes to /dev/null, so stdout stays one JSON
document under `--json`. Its thread pool is global to the process and fixed by the first run: a later run
asking for another thread count fails, so the pool is restarted whenever the count changes.
"""

from __future__ import annotations

import contextlib
import os
import sys

import highspy

_threads: int | None = None  # the count the global pool was last started with


@contextlib.contextmanager
def quiet_stdout():
    sys.stdout.flush()
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def new_highs(threads: int = 1) -> highspy.Highs:
    """A silent Highs instance running on `threads` threads."""
    global _threads
    with quiet_stdout():
        h = highspy.Highs()
    if _threads not in (None, int(threads)):
        highspy.Highs.resetGlobalScheduler(True)
    _threads = int(threads)
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", int(threads))
    return h
