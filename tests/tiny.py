"""Tiny random instances and a naive enumeration of every solution, for ground-truth tests."""

from itertools import combinations_with_replacement, permutations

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
    """Every way to order the tasks and cut the order into n_uavs routes (some maybe empty), each once:
    an order of the tasks and n_uavs - 1 cut positions in it, in any order of yield."""
    tasks, n = list(problem.tasks), len(problem.tasks)
    for order in permutations(tasks):
        for cuts in combinations_with_replacement(range(n + 1), n_uavs - 1):
            ends = (0, *cuts, n)
            yield [[problem.start, *order[a:b], problem.end] for a, b in zip(ends, ends[1:])]


def enumerated(problem: Problem, n_uavs: int):
    """(min f1, min f2, Pareto front as sorted (f1, f2) list) by naive enumeration."""
    pts = {tuple(round(v, 9) for v in problem.objectives(r)) for r in all_solutions(problem, n_uavs)}
    front, best = [], np.inf
    for f1, f2 in sorted(pts):
        if f2 < best - 1e-9:
            front.append((f1, f2))
            best = f2
    return min(p[0] for p in pts), min(p[1] for p in pts), front
