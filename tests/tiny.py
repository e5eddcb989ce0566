"""Tiny random instances and a naive enumeration of every solution, for ground-truth tests."""

from itertools import permutations

import numpy as np

from solvers.instance import Fleet, Instance
from solvers.problem import Problem


def tiny_problem(n_tasks: int, closed: bool, seed: int, obstacles=()) -> Problem:
    rng = np.random.default_rng(seed)
    n = n_tasks + (1 if closed else 2)
    xy = rng.uniform(0, 100, (n, 2)).round(3)
    inst = Instance(
        name=f"tiny{n_tasks}{'c' if closed else 'o'}{seed}",
        ids=tuple(range(1, n + 1)),
        xy=xy,
        start=0,
        end=0 if closed else n - 1,
        fleet=Fleet((2, 3)),
        model="euclidean",
        bounds=(0, 0, 100, 100),
        obstacles=tuple(obstacles),
    )
    return Problem.from_instance(inst, cache=False)


def all_solutions(problem: Problem, n_uavs: int):
    """Every way to order the tasks and cut the order into n_uavs routes (some maybe empty)."""
    tasks = problem.tasks
    for perm in permutations(list(tasks) + [-1] * (n_uavs - 1)):
        routes, cur = [], [problem.start]
        for k in perm:
            if k == -1:
                routes.append(cur + [problem.end])
                cur = [problem.start]
            else:
                cur.append(k)
        routes.append(cur + [problem.end])
        yield routes


def enumerated(problem: Problem, n_uavs: int):
    """(min f1, min f2, Pareto front as sorted (f1, f2) list) by naive enumeration."""
    pts = {tuple(round(v, 9) for v in problem.objectives(r)) for r in all_solutions(problem, n_uavs)}
    front, best = [], np.inf
    for f1, f2 in sorted(pts):
        if f2 < best - 1e-9:
            front.append((f1, f2))
            best = f2
    return min(p[0] for p in pts), min(p[1] for p in pts), front
