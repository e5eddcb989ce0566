"""The seed paper's multi-objective Ant Colony System (`aco`, `aco-ls`), compiled with numba.

`solver` holds the two Solver classes (and the readings of the paper, in its docstring); the compiled
colony is `colony` (the iteration loop), `construction` (eqs. 10-13), `local_search` (the moves, the
repair and the archive), `kernels` (the generator, the eq. 12 weights, flights in time) and `hooks` (its
calls back into Python).
"""
