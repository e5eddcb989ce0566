"""Certified lower bounds on the min-max objective f2 (the longest route) beyond exact reach.

`lower_bound(problem, n_uavs, upper)` bisects on T with column generation (`master`) and exact pricing
over relaxed routes (`pricing`), and returns the largest T it certifies with a `Certificate` that
`check(problem, certificate)` re-verifies in exact arithmetic (`certificate`).
"""

from .certificate import Certificate, check
from .master import BoundResult, lower_bound

__all__ = ["BoundResult", "Certificate", "check", "lower_bound"]
