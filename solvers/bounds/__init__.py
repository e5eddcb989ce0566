"""Certified lower bounds on the min-max objective f2 (the longest route) beyond exact reach.

`lower_bound(problem, n_uavs, upper)` bisects on T with column generation (`master`) and exact pricing
over relaxed routes (`pricing`), and returns the largest T certified by a `Certificate` that the
independent checker (`checker`, also `check(problem, certificate)`) accepted: it shares no code with the
pricing and recomputes everything in Python integers and fractions.
"""

from . import checker
from .certificate import Certificate, check
from .master import BoundResult, lower_bound

__all__ = ["BoundResult", "Certificate", "check", "checker", "lower_bound"]
