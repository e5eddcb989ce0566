"""Memory checks before big work: what this process can still get, and a one-line refusal past half of it."""

from __future__ import annotations

import resource
from pathlib import Path

import psutil

from ..errors import InputError


def available_memory() -> int:
    """Bytes this process can still get: what the system can give without swapping, within the process's
    own limits (`ulimit -v` / RLIMIT_AS and RLIMIT_DATA, over what it already holds) and its cgroup's
    memory limit (containers, systemd slices)."""
    room = [psutil.virtual_memory().available]
    me = psutil.Process().memory_info()
    for limit, used in ((resource.RLIMIT_AS, me.vms), (resource.RLIMIT_DATA, me.rss)):
        soft = resource.getrlimit(limit)[0]
        if soft != resource.RLIM_INFINITY:
            room.append(max(0, soft - used))
    try:
        cap = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if cap != "max":
            room.append(max(0, int(cap) - int(Path("/sys/fs/cgroup/memory.current").read_text())))
    except (OSError, ValueError):
        pass  # no cgroup v2 limit visible
    return min(room)


def check_memory(need: int, source: str, field: str, what: str, hint: str = "") -> None:
    """Refuse (one line) work whose estimate `need` exceeds half the available memory: the other half is
    left to the solvers and the rest of the machine."""
    avail = available_memory()
    if need > avail // 2:
        raise InputError(
            source,
            field,
            f"{what} needs ~{need / 2**30:.1f} GiB, more than half the {avail / 2**30:.1f} GiB available"
            + (f"; {hint}" if hint else ""),
        )
