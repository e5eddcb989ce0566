"""Proof trees (branch-and-price's certificates: arc branches down to leaves that are Lagrangian bounds or
routes too long to fly), tried as a referee would try to fool the checker: random trees on tiny missions
judged against this file's own reading of the branches and a brute-force enumeration of every leaf's
relaxed routes, the truth (dp's optimum) for every accepted claim, branch-and-price's own trees at and
above the optimum, and malformed trees."""

import dataclasses
import json
import math
from fractions import Fraction

import pytest
from conftest import run_cli
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from relaxed import TooMany
from relaxed import least_reduced_cost as brute_force
from tiny import tiny_problem

from benchmark.library.generate import generate, generated_problem
from benchmark.library.readers import read_instance
from benchmark.perf import random_euclidean
from solvers.bounds import checker
from solvers.bounds.branch import STRONG, _search
from solvers.bounds.certificate import Certificate, TreeCertificate, judge, matrix_hash, route_limit
from solvers.bounds.master import _Pool, _unit
from solvers.errors import InputError
from solvers.problem import Problem
from solvers.registry import get_solver

SHRINK = 1 - Fraction(1, 10**12)
EPS = Fraction(1, 10**6)
_OPTIMA = {}


def optimum(p: Problem, n_uavs: int) -> float:
    key = (id(p), n_uavs)
    if key not in _OPTIMA or _OPTIMA[key][0] is not p:  # the problem kept, so that its id is not reused
        _OPTIMA[key] = p, get_solver("dp").solve(p, n_uavs, "max").f2
    return _OPTIMA[key][1]


_PROBLEMS = {}


def problem(size: int, closed: bool, seed: int) -> Problem:
    if (size, closed, seed) not in _PROBLEMS:
        _PROBLEMS[size, closed, seed] = tiny_problem(size, closed, seed)
    return _PROBLEMS[size, closed, seed]


@st.composite
def trees(draw):
    """(problem, N_v, T, unit, delta, nodes): a tiny mission and a random proof tree (JSON nodes) of arc
    branches (depots included), route leaves and Lagrangian leaves, at a T where verdicts turn: around
    the round trip, or just below or above some route's length. An adversary's leaves: random duals, or
    one large dual on a task that an arc of its branch touches (with one UAV the leaf then holds iff the
    cheapest relaxed route through that task, on its branch, is longer than T)."""
    p = problem(draw(st.integers(2, 5)), draw(st.booleans()), draw(st.integers(0, 30)))
    m, unit = len(p.tasks), 1000
    if draw(st.booleans()):
        bound = Fraction(p.round_trip * draw(st.floats(0.9, 2.2))).limit_denominator(10**4)
    else:
        route = draw(st.permutations(p.tasks))[: draw(st.integers(1, m))]
        bound = Fraction(p.route_length([p.start, *route, p.end])) * draw(st.sampled_from([1 - EPS, 1 + EPS]))
    delta = route_limit(p, bound) / draw(st.integers(3, 16))
    legs = [float(p.matrix[a, b]) for a in p.tasks for b in p.tasks if a != b]
    assume(all(Fraction(x) * SHRINK >= delta for x in legs))  # else the checker says delta is too coarse
    scale = int(p.round_trip * unit) + 1
    places = st.integers(-1, m - 1)
    nodes = []

    def node(depth, touched):
        k = len(nodes)
        nodes.append(None)
        kind = draw(st.sampled_from(["branch", "branch", "leaf", "route"]) if depth < 4 else st.just("leaf"))
        if kind == "branch":
            tail, head = draw(places), draw(places)
            assume(tail != head or tail == -1)
            arc = ["start" if tail == -1 else tail, "end" if head == -1 else head]
            near = touched | {x for x in (tail, head) if x >= 0}
            without = node(depth + 1, near)
            nodes[k] = {"arc": arc, "without": without, "with": node(depth + 1, near)}
        elif kind == "route":
            nodes[k] = {"route": draw(st.permutations(range(m)))[: draw(st.integers(0, m))]}
        elif draw(st.booleans()):
            nodes[k] = {"pi": draw(st.lists(st.integers(0, 2 * scale), min_size=m, max_size=m))}
        else:
            pi = [0] * m
            pi[draw(st.sampled_from(sorted(touched) or range(m)))] = draw(st.integers(1, 4 * scale))
            nodes[k] = {"pi": pi}
        if "pi" in nodes[k]:
            nodes[k]["delta"] = str(delta)
        return k

    node(0, set())
    if draw(st.booleans()):
        return p, draw(st.sampled_from([1, 2, 3])), bound, unit, delta, nodes
    # the adversary's best: one UAV, each leaf's one large dual on the task whose cheapest relaxed route on
    # that branch is longest, and T just below or above the weakest leaf's bound, where a checker that
    # reads a branch's arcs otherwise than this file would turn
    values = []
    for k, (removed, flown) in leaves(p, nodes).items():
        route = nodes[k].get("route")
        if route is not None and all(a in flown for a in zip([-1, *route], [*route, -1])):
            continue  # a route leaf that may hold
        big = 4 * scale
        best = None
        for f in range(m):
            pi = [big if t == f else 0 for t in range(m)]
            try:
                least = brute_force(p, unit, delta, bound, pi, removed=removed)
            except TooMany:
                assume(False)
            value = math.inf if least == math.inf else big + least
            if best is None or value > best[0]:
                best = value, pi
        nodes[k] = {"pi": best[1], "delta": str(delta)}
        values.append(best[0])
    finite = [v for v in values if v != math.inf]
    if finite and min(finite) > 0:
        bound = Fraction(min(finite), unit) * draw(st.sampled_from([1 - EPS, 1 + EPS]))
    return p, 1, bound, unit, delta, nodes


def leaves(p: Problem, nodes) -> dict[int, tuple[frozenset, frozenset]]:
    """This file's reading of the branches: each leaf's (removed arcs, flown arcs). A solution that flies
    arc (i, j) flies no other arc out of task i nor into task j."""
    m, out = len(p.tasks), {}

    def walk(k, removed, flown):
        n = nodes[k]
        if "arc" not in n:
            out[k] = frozenset(removed), frozenset(flown)
            return
        i, j = (-1 if x in ("start", "end") else x for x in n["arc"])
        away = {(i, b) for b in range(-1, m) if b != j} if i >= 0 else set()
        into = {(a, j) for a in range(-1, m) if a != i} if j >= 0 else set()
        walk(n["without"], removed | {(i, j)}, flown)
        walk(n["with"], removed | away | into, flown | {(i, j)})

    walk(0, set(), set())
    return out


def expected(p: Problem, n_uavs: int, bound: Fraction, unit: int, delta: Fraction, nodes) -> bool:
    """A Lagrangian leaf holds iff sum pi + N_v (brute-force least reduced cost over the routes that
    avoid its removed arcs) > N_v T unit; a route leaf iff all its arcs are flown on its branch and its
    length (shrunk by the matrix's trust) is above T'."""
    at = [p.start, *p.tasks]  # -1 -> the start as a tail
    to = [p.end, *p.tasks]  # -1 -> the end as a head
    limit = route_limit(p, bound)
    for k, (removed, flown) in leaves(p, nodes).items():
        n = nodes[k]
        if "route" in n:
            arcs = list(zip([-1, *n["route"]], [*n["route"], -1]))
            length = sum(Fraction(float(p.matrix[at[a + 1], to[b + 1]])) for a, b in arcs) * SHRINK
            if not (all(a in flown for a in arcs) and length > limit):
                return False
            continue
        least = brute_force(p, unit, delta, bound, n["pi"], removed=removed)
        if least != math.inf and not sum(n["pi"]) + n_uavs * least > n_uavs * bound * unit:
            return False
    return True


def tree_of(p, n_uavs, bound, unit, nodes) -> TreeCertificate:
    return TreeCertificate(n_uavs, str(bound), unit, matrix_hash(p), tuple(nodes))


@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
@given(trees())
def test_random_trees_are_judged_as_their_branches_and_a_brute_force_say_and_never_past_the_optimum(case):
    p, n_uavs, bound, unit, delta, nodes = case
    try:
        truth = expected(p, n_uavs, bound, unit, delta, nodes)
    except TooMany:
        assume(False)
    kind, reason = judge(p, tree_of(p, n_uavs, bound, unit, nodes))
    assert kind == ("accepted" if truth else "wrong"), reason
    if kind == "accepted":  # sound: no solution has f2 <= T
        assert bound < optimum(p, n_uavs)


# branch-and-price's trees: (problem, N_v) where the search at the optimum (1 - 1e-9) branches
BRANCHING = [
    pytest.param(lambda: generated_problem(14, 1, True), 2, id="grid-14-s1"),
    pytest.param(lambda: Problem.from_instance(random_euclidean(14, 5)), 2, id="euclid-14-s5"),
]


@pytest.mark.parametrize("strong", [1, STRONG])  # the arc farthest from integer; strong branching
@pytest.mark.parametrize("make, n_uavs", BRANCHING)
def test_branch_and_price_trees_prove_the_optimum_and_raised_claims_are_refused(make, n_uavs, strong):
    p = make()
    best = optimum(p, n_uavs)
    below = Fraction(best * (1 - 1e-9))
    found = _search(p, n_uavs, below, None, _Pool(p), _unit(p), 500, 8, math.inf, strong=strong)
    assert found.complete and found.routes is None and found.nodes > 1
    cert = tree_of(p, n_uavs, below, _unit(p), found.tree)
    assert judge(p, cert) == ("accepted", "")
    above = Fraction(best * (1 + 1e-9))
    assert judge(p, dataclasses.replace(cert, bound=str(above)))[0] == "wrong"  # f2 > T is false there
    again = _search(p, n_uavs, above, None, _Pool(p), _unit(p), 500, 8, math.inf)
    assert again.routes is not None and again.tree is None
    # one leaf moved up: its duals hold only where its branch removed arcs; at the root they do not
    leaf = next(n for n in found.tree if "pi" in n)
    assert judge(p, tree_of(p, n_uavs, below, _unit(p), [leaf]))[0] == "wrong"


@pytest.mark.parametrize("closed", [False, True])
def test_a_route_leaf_holds_exactly_when_its_arcs_are_flown_and_it_is_longer_than_t(closed):
    """One task, one UAV: start -> 0 -> end is the optimum. The tree branches on both of its arcs; each
    `without` side leaves no route through the task (a large dual on it holds), the last `with` side is
    the route itself: the claim holds iff T is below the route's length."""
    p = tiny_problem(1, closed, 3)
    length = p.route_length([p.start, p.tasks[0], p.end])
    assert optimum(p, 1) == pytest.approx(length)
    for bound, kind in (
        (Fraction(length) * (1 - Fraction(1, 10**6)), "accepted"),
        (Fraction(length), "wrong"),
    ):
        leaf = {"pi": [10**9], "delta": str(route_limit(p, bound) / 8)}
        nodes = [{"arc": ["start", 0], "without": 1, "with": 2}, leaf,
                 {"arc": [0, "end"], "without": 3, "with": 4}, leaf, {"route": [0]}]  # fmt: skip
        assert judge(p, tree_of(p, 1, bound, 1000, nodes))[0] == kind
        assert expected(p, 1, bound, 1000, Fraction(leaf["delta"]), nodes) == (kind == "accepted")
    kind, reason = judge(p, tree_of(p, 1, Fraction(length) / 2, 1000, [{"route": [0]}]))
    assert kind == "wrong" and "is not flown" in reason  # not every arc of the route is flown at the root


BAD = [
    ({"tree": []}, "tree", "a list of 1 to"),
    (
        {"tree": [{"arc": ["start", 0], "without": 1, "with": 1}, {"pi": [0, 0], "delta": "1"}]},
        "tree",
        "child of 2",
    ),
    (
        {"tree": [{"arc": ["start", 0], "without": 0, "with": 1}, {"pi": [0, 0], "delta": "1"}]},
        "tree[0].without",
        "",
    ),
    ({"tree": [{"arc": [0, 0], "without": 1, "with": 2}, {"route": []}, {"route": []}]}, "tree[0].arc", ""),
    ({"tree": [{"route": [0], "pi": [1]}]}, "tree[0]", "route leaf"),
    ({"tree": [{"pi": [0, 0], "delta": "1", "bound": "9"}]}, "tree[0].bound", "not a field of a leaf"),
    ({"tree": [{"pi": [0, 0]}]}, "tree[0].delta", "missing"),
    ({"tree": [{"pi": [0], "delta": "1"}], "pi": [0]}, "pi", "not a field of a proof tree"),
    ({"tree": [{"route": [0]}], "bound": None}, "bound", ""),
]


@pytest.mark.parametrize("change, field, reason", BAD)
def test_a_malformed_tree_is_refused_naming_the_field(change, field, reason):
    raw = {"n_uavs": 1, "bound": "10", "unit": 1000, "matrix": "0" * 64, **change}
    raw = {k: v for k, v in raw.items() if v is not None}
    with pytest.raises(InputError) as e:
        checker.parse(raw, "c.json")
    assert e.value.field == field and reason in e.value.reason


def test_a_tree_round_trips_through_its_file(tmp_path):
    p = tiny_problem(3, False, 0)
    cert = tree_of(p, 1, Fraction(1), 1000, [{"arc": ["start", 0], "without": 1, "with": 2},
                                            {"pi": [0, 0, 0], "delta": "1/8"}, {"route": [0]}])  # fmt: skip
    cert.save(tmp_path / "t.json")
    assert Certificate.load(tmp_path / "t.json") == cert


def test_bound_branch_writes_a_proof_tree_the_checker_accepts_from_its_file(tmp_path):
    """`uavbench bound --branch` on a map whose optimum needs branching: the tree is written, checked in
    the run and again from its file; raised above the optimum, the same tree is refused."""
    path = tmp_path / "map.toml"
    path.write_text(generate(14, 6, 1, "uniform", 60.0, 40.0, True, (2, 3)))
    p = Problem.from_instance(read_instance(path))
    best = optimum(p, 2)
    cert = tmp_path / "tree.json"
    # a tiny root budget: the bisection stops short of the optimum and the branching has to prove it
    args = ["bound", path, "--uavs", "2", "--upper", repr(best), "--time-limit", "0.05", "--branch", "60"]
    out = json.loads(run_cli(*args, "--certificate", cert, "--json").stdout)
    assert out["branch"]["outcome"] == "proof tree accepted by the checker", out
    assert out["proven_optimal"] is False  # --upper's routes were not seen by this run
    low = best * (1 - 1e-9)  # T is that rounded up to 12 digits (1e-15: the floats' own rounding)
    assert low * (1 - 1e-15) <= out["bound"] <= low * (1 + 1e-11)
    assert isinstance(Certificate.load(cert), TreeCertificate)
    r = run_cli("bound", path, "--uavs", "2", "--check", cert)
    assert r.returncode == 0 and "valid" in r.stdout and "leaves of the proof tree" in r.stdout
    # the same tree claimed for a T above the optimum is refused, exit 1
    raw = json.loads(cert.read_text())
    raw["bound"] = str(Fraction(best * (1 + 1e-9)))
    cert.write_text(json.dumps(raw))
    r = run_cli("bound", path, "--uavs", "2", "--check", cert)
    assert r.returncode == 1 and "INVALID" in r.stdout
