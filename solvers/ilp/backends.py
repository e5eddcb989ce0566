"""One MILP, three ways to solve it: HiGHS through highspy (direct), CBC through PuLP, and cvxpy.

`solve(backend, model, cost, time_limit, gap, threads, warm, trace)` minimises cost @ x and returns a
`BackendResult` with status optimal / feasible (a limit stopped it with an incumbent) / timeout (no
incumbent) / infeasible / error, the solution vector, and the best bound where the backend reports it.
`trace` collects (seconds, incumbent, bound) from highspy's MIP callbacks (the other two report none).
Bounds: HiGHS's dual bound (highspy and cvxpy, from its info); CBC's from its log (PuLP reports none).
"""

from __future__ import annotations

import os
import re
import tempfile
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..highs import new_highs, quiet_stdout
from .model import INF, MilpModel

BACKENDS = ("highs", "cbc", "cvxpy")
# tight integrality: a big-M row times an integrality slack must stay below the Pareto step (1e-5 relative)
TOLERANCES = {"mip_feasibility_tolerance": 1e-9, "primal_feasibility_tolerance": 1e-9}


@dataclass
class BackendResult:
    status: str
    x: np.ndarray | None = None
    objective: float | None = None
    bound: float | None = None


def solve(
    backend: str,
    model: MilpModel,
    cost: np.ndarray,
    time_limit: float | None = None,
    gap: float = 1e-6,
    threads: int = 1,
    warm: np.ndarray | None = None,
    trace: list | None = None,
) -> BackendResult:
    return {"highs": _highs, "cbc": _cbc, "cvxpy": _cvxpy}[backend](
        model, cost, time_limit, gap, threads, warm, trace if trace is not None else []
    )


def _highs(model, cost, time_limit, gap, threads, warm, trace) -> BackendResult:
    import highspy

    h = new_highs(threads)
    for key, value in (
        ("mip_rel_gap", float(gap)),
        *TOLERANCES.items(),
    ):
        h.setOptionValue(key, value)
    if time_limit:
        h.setOptionValue("time_limit", float(time_limit))
    n = model.n_vars
    a, lo, hi = model.matrix()
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = n, a.shape[0]
    lp.col_cost_ = np.asarray(cost, float)
    lp.col_lower_, lp.col_upper_ = np.array(model.lb), np.array(model.ub)
    lp.row_lower_, lp.row_upper_ = lo, hi
    csc = a.tocsc()
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = csc.indptr, csc.indices, csc.data
    lp.integrality_ = [
        highspy.HighsVarType.kInteger if i else highspy.HighsVarType.kContinuous for i in model.integer
    ]
    h.passModel(lp)
    t0 = time.perf_counter()
    h.cbMipImprovingSolution.subscribe(
        lambda e: trace.append(
            (time.perf_counter() - t0, e.data_out.objective_function_value, e.data_out.mip_dual_bound)
        )
    )
    if warm is not None:
        sol = highspy.HighsSolution()
        sol.col_value = list(map(float, warm))
        sol.value_valid = True
        h.setSolution(sol)
    h.run()  # (minimize() would run it again)
    status = h.getModelStatus()
    info = h.getInfo()
    has_x = info.primal_solution_status >= 2
    x = np.array(h.getSolution().col_value) if has_x else None
    bound = info.mip_dual_bound if np.isfinite(info.mip_dual_bound) else None
    ms = highspy.HighsModelStatus
    if status == ms.kOptimal:
        return BackendResult("optimal", x, info.objective_function_value, bound)
    if status == ms.kInfeasible:
        return BackendResult("infeasible")
    if status in (ms.kTimeLimit, ms.kIterationLimit, ms.kSolutionLimit, ms.kInterrupt):
        return BackendResult(
            "feasible" if has_x else "timeout", x, info.objective_function_value if has_x else None, bound
        )
    return BackendResult("error")


def _cbc(model, cost, time_limit, gap, threads, warm, trace) -> BackendResult:
    import pulp

    prob = pulp.LpProblem("uavbench", pulp.LpMinimize)
    xs = [
        prob.add_variable(
            f"v{k}",
            None if model.lb[k] == -INF else model.lb[k],
            None if model.ub[k] == INF else model.ub[k],
            pulp.LpInteger if model.integer[k] else pulp.LpContinuous,
        )
        for k in range(model.n_vars)
    ]
    prob += pulp.lpSum(float(c) * xs[k] for k, c in enumerate(cost) if c)
    for r, (idx, coef, lo, hi) in enumerate(model.rows):
        expr = pulp.LpAffineExpression([(xs[k], v) for k, v in zip(idx, coef)])
        if lo == hi:
            prob += expr == lo, f"r{r}"
        else:
            if lo > -INF:
                prob += expr >= lo, f"r{r}l"
            if hi < INF:
                prob += expr <= hi, f"r{r}h"
    if warm is not None:
        for v, w in zip(xs, warm):
            v.setInitialValue(float(round(w)) if v.cat == pulp.LpInteger else float(w))
    with warnings.catch_warnings():  # the bundled CBC is deprecated for PuLP 4; pyproject pins pulp < 4
        warnings.simplefilter("ignore", DeprecationWarning)
        with tempfile.TemporaryDirectory() as tmp:
            log = os.path.join(tmp, "cbc.log")
            solver = pulp.PULP_CBC_CMD(
                msg=False,
                timeLimit=time_limit,
                gapRel=gap,
                threads=threads,
                warmStart=warm is not None,
                logPath=log,
            )
            prob.solve(solver)
            text = open(log).read() if os.path.exists(log) else ""
    x = np.array([v.value() if v.value() is not None else np.nan for v in xs], float)
    has_x = not np.isnan(x).any()
    if prob.status == pulp.LpStatusOptimal and prob.sol_status == pulp.LpSolutionOptimal:
        value = float(cost @ x)
        return BackendResult("optimal", x, value, value - gap * abs(value))  # pruned to within the gap
    if prob.status == pulp.LpStatusInfeasible or prob.sol_status == pulp.LpSolutionInfeasible:
        return BackendResult("infeasible")
    if has_x and prob.sol_status in (pulp.LpSolutionIntegerFeasible, pulp.LpSolutionOptimal):
        return BackendResult("feasible", x, float(cost @ x), _cbc_bound(text))
    return BackendResult("timeout" if time_limit else "error", bound=_cbc_bound(text))


def _cbc_bound(log: str) -> float | None:
    """CBC's last printed best possible objective, less half a unit of its last printed digit (so that
    the rounding of the log can only weaken the bound, never overstate it)."""
    found = re.findall(r"best possible (-?\d+(?:\.(\d+))?)", log)
    if not found:
        return None
    number, decimals = found[-1]
    return float(number) - 0.5 * 10.0 ** -len(decimals)


def _cvxpy(model, cost, time_limit, gap, threads, warm, trace) -> BackendResult:
    import cvxpy as cp

    n = model.n_vars
    integer = np.array(model.integer)
    xi = cp.Variable(int(integer.sum()), integer=True) if integer.any() else None
    xc = cp.Variable(int((~integer).sum())) if (~integer).any() else None
    perm = np.concatenate([np.flatnonzero(integer), np.flatnonzero(~integer)])
    parts = [v for v in (xi, xc) if v is not None]
    x = cp.hstack(parts) if len(parts) > 1 else parts[0]  # x[q] is column perm[q]
    a, lo, hi = model.matrix()
    a = a[:, perm]
    lb, ub, c = np.array(model.lb)[perm], np.array(model.ub)[perm], np.asarray(cost, float)[perm]
    cons = []
    eq = lo == hi
    if eq.any():
        cons.append(a[eq] @ x == lo[eq])
    for mask, side, sign in ((~eq & (lo > -INF), lo, 1), (~eq & (hi < INF), hi, -1)):
        if mask.any():
            cons.append(sign * (a[mask] @ x) >= sign * side[mask])
    if np.isfinite(lb).any():
        cons.append(x[np.isfinite(lb)] >= lb[np.isfinite(lb)])
    if np.isfinite(ub).any():
        cons.append(x[np.isfinite(ub)] <= ub[np.isfinite(ub)])
    prob = cp.Problem(cp.Minimize(c @ x), cons)
    opts = {"threads": int(threads), "mip_rel_gap": float(gap), **TOLERANCES}
    if time_limit:
        opts["time_limit"] = float(time_limit)
    try:
        with quiet_stdout():  # cvxpy's HiGHS interface prints its banner on stdout
            prob.solve(solver=cp.HIGHS, **opts)
    except cp.SolverError:
        return BackendResult("error")
    stats = prob.solver_stats.extra_stats if prob.solver_stats is not None else None
    bound = getattr(stats, "mip_dual_bound", None)
    bound = float(bound) if bound is not None and np.isfinite(bound) else None
    if prob.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return BackendResult("infeasible")
    if x.value is None:
        return BackendResult("timeout" if time_limit else "error", bound=bound)
    out = np.empty(n)
    out[perm] = x.value
    status = "optimal" if prob.status == cp.OPTIMAL else "feasible"
    return BackendResult(status, out, float(cost @ out), bound)
