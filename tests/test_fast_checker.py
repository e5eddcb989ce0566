"""The compiled checker against the plain one: both judge every case here, and must give the same verdict
(the same reason, so the same L(pi) where the claim fails) and the same least reduced cost; random and
adversarial certificates (the generators of the plain checker's tests), random proof trees, the forged
families, the referee's flight-limit forgeries, and mutated copies of the compiled checker (one route
class or one dominance condition dropped) that these same tests must catch."""

import ast
import math
import sys
import types
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st
from hypothesis.errors import NoSuchExample
from referee import FAR, TRIP, forged, referee_map
from test_checker import _forgeries, _optimum, cases, claim
from test_limits import INSIDE, OUTSIDE, forgeries
from test_proof_tree import trees
from tiny import tiny_problem

from benchmark.library.generate import generated_problem
from solvers.bounds import checker, fast_checker
from solvers.bounds.certificate import TreeCertificate, matrix_hash
from solvers.errors import InputError

QUICK = settings(max_examples=75, deadline=None, suppress_health_check=list(HealthCheck))  # MANY in test-slow
MANY = settings(QUICK, max_examples=3000)


def outcome(module, p, c):
    """A checker's word: ("verdict", proved, reason), ("range",) for the fast checker's int64 refusal,
    or ("refused", field)."""
    try:
        v = module.verify(p, c)
    except getattr(module, "OutOfRange", ()):  # a mutant's own class
        return ("range",)
    except InputError as e:
        return ("refused", e.field)
    return ("verdict", v.proved, v.reason)


def minimum(module, p, c):
    """The exact least reduced cost over the claim's relaxed routes (no cutoff)."""
    if module is checker:
        units = math.floor(checker.route_limit(p, c.bound) / c.delta)
        d = checker._Floored(p.matrix.tolist(), p.start, p.end, p.tasks, c.unit, c.delta, units, c.grain)
        if d.zero_step is not None:
            return "coarse"
        hoods = c.ng or tuple((j,) for j in range(len(c.pi)))
        return checker.least_reduced_cost(d, c.pi, hoods, cuts=c.cuts)[0]
    best, _ = fast_checker.least_reduced_cost(p, c)
    return "coarse" if best is None else best


def same(p, c, fast=fast_checker):
    """The plain and the compiled checker agree on `c` (a Claim or a Tree): the compiled one's word."""
    plain, compiled = outcome(checker, p, c), outcome(fast, p, c)
    if compiled == ("range",):  # only the int64 refusal may differ: values that large
        leaves = [c] if isinstance(c, checker.Claim) else [n for n in c.nodes if isinstance(n, checker.Claim)]
        pis = [leaf.pi for leaf in leaves]
        assert max(abs(x) for pi in pis for x in pi) > 2**50, plain
        return compiled
    assert compiled == plain
    if isinstance(c, checker.Claim) and plain[0] == "verdict":
        assert minimum(fast, p, c) == minimum(checker, p, c)
    return compiled


@QUICK
@given(cases(), st.integers(1, 4))
def test_both_checkers_agree_on_random_and_adversarial_certificates(case, n_uavs):
    p, unit, bound, delta, pi, ng, cuts, grain = case
    same(p, claim(p, n_uavs, bound, unit, delta, pi, ng, cuts, grain))


@QUICK
@given(cases(cut_heavy=True), st.integers(1, 4))
def test_both_checkers_agree_where_subset_row_cuts_charge_the_routes(case, n_uavs):
    p, unit, bound, delta, pi, ng, cuts, grain = case
    same(p, claim(p, n_uavs, bound, unit, delta, pi, ng, cuts, grain))


@pytest.mark.slow
@MANY
@given(st.one_of(cases(), cases(cut_heavy=True)), st.integers(1, 4))
def test_both_checkers_agree_on_thousands_of_certificates(case, n_uavs):
    p, unit, bound, delta, pi, ng, cuts, grain = case
    same(p, claim(p, n_uavs, bound, unit, delta, pi, ng, cuts, grain))


def tree_claim(case):
    p, n_uavs, bound, unit, _, nodes = case
    raw = TreeCertificate(n_uavs, str(bound), unit, matrix_hash(p), tuple(nodes)).fields()
    return p, checker.parse(raw, "tree.json")


@QUICK
@given(trees())
def test_both_checkers_agree_on_random_proof_trees(case):
    same(*tree_claim(case))


@pytest.mark.slow
@settings(MANY, max_examples=1500)
@given(trees())
def test_both_checkers_agree_on_thousands_of_proof_trees(case):
    same(*tree_claim(case))


@pytest.mark.parametrize(
    "n_waypoints, seed, closed", [(8, 1, False), pytest.param(12, 1, False, marks=pytest.mark.slow)]
)
def test_both_checkers_refuse_the_forged_certificates_above_the_optimum(n_waypoints, seed, closed):
    p = generated_problem(n_waypoints, seed, closed)
    for n_uavs in (2, 3):
        bound = Fraction(_optimum(p, n_uavs)).limit_denominator(10**9) * (1 + Fraction(1, 10**9))
        for c in _forgeries(p, n_uavs, bound):
            assert same(p, c)[:2] == ("verdict", False)  # judged (no int64 refusal) and refused


@pytest.mark.parametrize("distance", [INSIDE, OUTSIDE])
def test_both_checkers_agree_on_the_flight_limit_forgeries(tmp_path, distance):
    """The referee's forgeries a hair inside and outside the cap, with duals the int64 arithmetic holds
    (those of 10^45 are the reference checker's: the fast one refuses them in one line)."""
    p = referee_map(tmp_path, distance, "time")
    for name, fields in forgeries(p).items():
        same(p, checker.parse(fields, name))  # the fast checker refuses 10^45 (or judges a route leaf)
        same(p, checker.parse(_scaled(fields), name))
    same(p, checker.parse(_scaled(forged(p, bound="100000")), "f2 > 100 km"))


def _scaled(fields):
    """The forgery with its huge dual 10^12 instead of 10^45 (still above every route), in micrometres."""
    leaf = {"delta": f"1/{10**6}", "grain": 1000}
    out = {**fields, "unit": 10**6}
    if "tree" in out:
        out["tree"] = [{**n, **leaf, "pi": [10**12 if x else 0 for x in n["pi"]]} if "pi" in n else n
                       for n in out["tree"]]  # fmt: skip
    else:
        out.update(leaf, pi=[10**12 if x else 0 for x in out["pi"]])
    return out


def test_the_fast_checker_restates_the_rules_and_refuses_what_the_plain_one_refuses():
    assert fast_checker.TOLERANCE == checker.TOLERANCE
    assert Fraction(fast_checker.TRUST - 1, fast_checker.TRUST) == checker.SHRINK
    for name in ("MAX_UNITS", "MAX_TABLE", "MAX_TREE_TABLE", "MAX_MEMORIES"):
        assert getattr(fast_checker, name) == getattr(checker, name), name
    p = tiny_problem(40, True, 1)
    assert fast_checker.digest(p.matrix) == checker.matrix_digest(p.matrix)


def test_values_beyond_int64_are_refused_in_one_line_not_overflowed():
    p = tiny_problem(5, False, 2)
    for big in (2**62, 2**63 + 7, 10**20):
        c = claim(p, 1, 10000, 1000, Fraction(10000, 4000), [big, 0, 0, 0, 0])
        with pytest.raises(fast_checker.OutOfRange, match="reference checker"):
            fast_checker.verify(p, c)
        assert not checker.verify(p, c).proved
    c = claim(p, 1, 10000, 1000, Fraction(10000, 4000), [2**40, 0, 0, 0, 0])  # fits: judged the same
    same(p, c)


def test_the_fast_checker_imports_neither_the_plain_checker_nor_the_producer():
    tree = ast.parse((ROOT / "solvers/bounds/fast_checker.py").read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            names |= {node.module or ""} | {a.name for a in node.names}
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
    assert not names & {"checker", "pricing", "master", "certificate", "cuts", "branch", "front"}, names
    claims = ast.parse((ROOT / "solvers/bounds/claims.py").read_text())
    assert all(not isinstance(n, ast.ImportFrom) or n.module in ("__future__", "dataclasses", "fractions",
               "pathlib", "errors") for n in ast.walk(claims))  # fmt: skip


# mutated copies of the compiled checker: (what is changed, the line as written, the line mutated)
MUTATIONS = {
    "the idle route dropped": ("    bar = min(idle, cutoff + 1)\n", "    bar = cutoff + 1\n"),
    "the routes of one task dropped": (
        "        if re[j] >= 0 and u + re[j] <= units and v + ce[j] < bar:\n",
        "        if p >= 0 and re[j] >= 0 and u + re[j] <= units and v + ce[j] < bar:\n",
    ),
    "the predecessor's class dropped from rule 1": (
        "        cls = 0 if p < 0 or where[j, p] >= 0 else p + 1\n",
        "        cls = 0\n",
    ),
    "the cuts' charges dropped from rule 1": (
        "        owed = _owed(table, words, lc[a], zero) if with_cuts else 0\n",
        "        owed = 0\n",
    ),
}


def mutant(name: str):
    """A copy of the compiled checker with one mutation, compiled on its own (no cache)."""
    text = Path(fast_checker.__file__).read_text()
    line, mutated = MUTATIONS[name]
    assert text.count(line) == 1, name
    module = types.ModuleType(f"solvers.bounds.mutant{abs(hash(name))}")
    module.__package__ = "solvers.bounds"
    sys.modules[module.__name__] = module  # its dataclasses look their module up
    source = text.replace(line, mutated).replace("cache=True", "cache=False")
    exec(compile(source, f"<mutant: {name}>", "exec"), module.__dict__)
    return module


def caught(module) -> bool:
    def differs(args) -> bool:
        case, n_uavs = args
        p, unit, bound, delta, pi, ng, cuts, grain = case
        try:
            same(p, claim(p, n_uavs, bound, unit, delta, pi, ng, cuts, grain), module)
        except AssertionError:
            return True
        return False

    for strategy, examples in ((cases(), 600), (cases(cut_heavy=True), 3000)):  # about 1 in 300 catches
        try:  # a cut's mutation: 3000 draws miss it with odds of e^-10
            find(
                st.tuples(strategy, st.integers(1, 4)),
                differs,
                settings=settings(QUICK, max_examples=examples, database=None),
            )  # as on a fresh clone
            return True
        except NoSuchExample:
            pass
    return False


@pytest.mark.slow  # each mutant is a fresh compile of the checker (15-30 s): the tests' power, not the code's
@pytest.mark.parametrize("name", MUTATIONS)
def test_the_differential_tests_catch_a_mutated_compiled_checker(name):
    assert caught(mutant(name)), name


def test_a_label_limit_is_one_line():
    p = generated_problem(12, 1, False)
    bound = Fraction(_optimum(p, 2)) * Fraction(99, 100)
    c = next(_forgeries(p, 2, bound, (64000,), (1.0,)))
    with pytest.raises(InputError, match="more than 10 labels"):
        fast_checker.verify(p, c, max_labels=10)
    _ = np, FAR, TRIP
