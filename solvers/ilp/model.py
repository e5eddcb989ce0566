"""A backend-neutral mixed-integer linear program: columns with bounds and integrality, sparse rows."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix

INF = float("inf")


@dataclass
class MilpModel:
    lb: list[float] = field(default_factory=list)
    ub: list[float] = field(default_factory=list)
    integer: list[bool] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    rows: list[tuple[list[int], list[float], float, float]] = field(default_factory=list)

    def var(self, name: str, lb: float = 0.0, ub: float = INF, integer: bool = False) -> int:
        self.lb.append(float(lb))
        self.ub.append(float(ub))
        self.integer.append(bool(integer))
        self.names.append(name)
        return len(self.lb) - 1

    def binary(self, name: str) -> int:
        return self.var(name, 0.0, 1.0, True)

    def row(self, terms: dict[int, float], lo: float = -INF, hi: float = INF) -> None:
        """lo <= sum(coef * x[idx]) <= hi (terms on the same column are added up)."""
        idx, coef = list(terms), [float(v) for v in terms.values()]
        self.rows.append((idx, coef, float(lo), float(hi)))

    @property
    def n_vars(self) -> int:
        return len(self.lb)

    def matrix(self) -> tuple[csr_matrix, np.ndarray, np.ndarray]:
        indptr, indices, data = [0], [], []
        for idx, coef, _, _ in self.rows:
            indices += idx
            data += coef
            indptr.append(len(indices))
        a = csr_matrix(
            (np.array(data, float), np.array(indices, np.int64), np.array(indptr, np.int64)),
            shape=(len(self.rows), self.n_vars),
        )
        a.sum_duplicates()
        lo = np.array([r[2] for r in self.rows], float)
        hi = np.array([r[3] for r in self.rows], float)
        return a, lo, hi
