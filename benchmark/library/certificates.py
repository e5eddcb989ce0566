"""Published solutions as routes: MTSPLib `.tours` files and the MILS certificates.

Both are closed tours from the depot (city 1). `load_certificate(path)` returns (instance file, m,
routes as waypoint indices); the validator then recomputes every value, so a certificate is evidence,
not a number to trust.
"""

from __future__ import annotations

import re
from pathlib import Path

from solvers.errors import InputError

from .references import INSTANCES

CERTIFICATES = INSTANCES / "certificates"


def _closed(cities: list[int]) -> list[int]:
    """Waypoint indices of a closed tour through `cities` (1-based ids, depot 1 at either end or not)."""
    inner = [c for c in cities if c != 1]
    return [0, *(c - 1 for c in inner), 0]


def load_certificate(path: str | Path) -> tuple[Path, int, list[list[int]]]:
    path = Path(path)
    text = path.read_text()
    if path.suffix == ".tours":  # NAME-mM[-TAG].tours, a tour per line: "1 32 ... 1   (#26)  Cost: ..."
        match = re.fullmatch(r"(.+)-m(\d+)(-alt|-lkh|-uavbench)?", path.stem)
        routes = [
            _closed([int(t) for t in line.split("(")[0].split()])
            for line in text.splitlines()
            if re.match(r"\s*\d", line)
        ]
        instance = INSTANCES / "mtsplib" / f"{match.group(1)}.tsp"
    else:  # NAME_M_RUN.txt: "Route k: 0-18-20-...", 0-based ids, depot 0
        match = re.fullmatch(r"(.+)_(\d+)_\d+", path.stem)
        routes = [
            _closed([int(t) + 1 for t in line.split(":", 1)[1].strip().split("-")])
            for line in text.splitlines()
            if line.startswith("Route")
        ]
        instance = INSTANCES / "mils" / f"{match.group(1).lower()}_{match.group(2)}.txt"
    if match is None or not routes:
        raise InputError(path, "", "not a certificate file")
    return instance, int(match.group(2)), routes


def all_certificates() -> list[Path]:
    return sorted(CERTIFICATES.glob("mtsplib/*.tours")) + sorted(CERTIFICATES.glob("mils/*.txt"))
