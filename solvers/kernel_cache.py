"""Where numba keeps uavbench's compiled kernels: one folder per version of their sources.

numba's own cache checks only the stamp of the file that defines a function, while a kernel carries the
code of every kernel it calls from other files: after an edit of `costs/sipp.py`, the colony's cached
code would still run the old search. So the cache folder is named by a digest of every source file that
defines kernels (any edit starts a fresh folder; earlier ones are left for their own versions), under
the user's cache (`UAVBENCH_KERNELS`, default ~/.cache/uavbench/kernels), never in the checkout. A
NUMBA_CACHE_DIR set by the user is respected. Imported before any kernel is defined (`solvers`,
`benchmark`)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

ROOT = Path(__file__).resolve().parent.parent


def kernel_sources() -> dict[Path, bytes]:
    """The project's files that define numba kernels and their bytes, in a fixed order (each read once)."""
    files = sorted(p for pkg in ("solvers", "benchmark") for p in (ROOT / pkg).rglob("*.py"))
    texts = {p: p.read_bytes() for p in files}
    return {p: b for p, b in texts.items() if b"@njit" in b or b"@intrinsic" in b}


def folder() -> Path:
    digest = hashlib.sha256()
    for p, text in kernel_sources().items():
        digest.update(p.relative_to(ROOT).as_posix().encode() + b"\0" + text)
    base = Path(os.environ.get("UAVBENCH_KERNELS", Path.home() / ".cache" / "uavbench" / "kernels"))
    return base / digest.hexdigest()[:16]


if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = str(folder())
