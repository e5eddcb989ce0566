"""The independent certificate checker, tried as a referee would try to fool it: property tests against a
brute-force enumeration of the relaxed route sets (open and closed tours, obstacle maps, flight-time
limits; adversarial duals), forged certificates that claim f2 > T at or above a known optimum, a mutated
fast pricing, and malformed certificate fields. The fast pricing must agree with both."""

import dataclasses
import json
import math
from fractions import Fraction

import numpy as np
import pytest
from conftest import SEED
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from relaxed import TooMany
from relaxed import least_reduced_cost as brute_force
from tiny import tiny_problem

from benchmark.cli import main
from benchmark.library.generate import generated_problem
from benchmark.library.readers import read_instance
from solvers.bounds import check, checker, fast_checker, lower_bound
from solvers.bounds.certificate import Certificate, IntegerData, matrix_hash, route_limit
from solvers.bounds.master import _Pool, _unit, certify_at
from solvers.bounds.pricing import hood_array, ng_neighbourhoods
from solvers.instance import Fleet
from solvers.problem import Problem
from solvers.registry import get_solver

_OBSTACLE_MAPS = {}


def obstacle_map(seed: int) -> Problem:
    """A few generated grid maps with obstacles (3-5 tasks), built once per test process."""
    if seed not in _OBSTACLE_MAPS:
        _OBSTACLE_MAPS[seed] = generated_problem(5 + seed % 3, seed, bool(seed % 2))
    return _OBSTACLE_MAPS[seed]


def with_limit(p: Problem, distance: float) -> Problem:
    fleet = Fleet(p.instance.fleet.sizes, speed=1.0, max_flight_time=distance)
    return Problem(dataclasses.replace(p.instance, fleet=fleet), p.costs)


def claim(p: Problem, n_uavs, bound, unit, delta, pi, ng=(), cuts=(), grain=1) -> checker.Claim:
    return checker.Claim(n_uavs, Fraction(bound), unit, Fraction(delta), tuple(pi),
                         checker.matrix_digest(p.matrix), tuple(ng), grain=grain,
                         cuts=tuple(checker.Cut(tuple(t), tuple(mem), s) for t, mem, s in cuts))  # fmt: skip


@st.composite
def cases(draw, cut_heavy=False):
    """(problem, unit, T, delta, pi, ng, cuts, grain): a small mission, a claim's T, a resource unit
    leaving a few steps, duals from an adversary's repertoire, subset-row cuts (tasks, memory, sigma) on
    random triples with random memories, and the completion table's grain. `cut_heavy`: at least three
    tasks, one cut and equal duals (labels that tie but for the cuts' charges, which then decide a
    dominance)."""
    kind = draw(st.sampled_from(["open", "closed", "obstacles", "limit"]))
    seed = draw(st.integers(0, 10**6))
    if kind == "obstacles":
        p = obstacle_map(seed % 6)
    else:
        p = tiny_problem(draw(st.integers(4 if cut_heavy else 2, 6)), kind == "closed", seed)
    if kind == "limit":
        p = with_limit(p, p.round_trip * draw(st.floats(1.0, 1.6)))
    m, c, t = len(p.tasks), p.matrix, p.tasks
    unit = draw(st.sampled_from([1, 10, 1000, 10**6]))
    bound = Fraction(p.round_trip * draw(st.floats(0.9, 2.5))).limit_denominator(10**4)
    units = draw(st.integers(2, 40))  # R: fine or coarse
    delta = route_limit(p, bound) / units
    scale = int(p.round_trip * unit) + 1
    far = int(np.argmax([c[p.start, k] + c[k, p.end] for k in t]))
    repertoires = ["ties"] if cut_heavy else ["one", "far", "ties", "random", "signed", "huge"]
    repertoire = draw(st.sampled_from(repertoires))
    if repertoire == "one":  # all zero but one large dual on the task farthest from the depots
        pi = [0] * m
        pi[far] = draw(st.integers(1, 8 * scale))
    elif repertoire == "far":  # the weight on the far tasks
        order = np.argsort([-(c[p.start, k] + c[k, p.end]) for k in t])
        pi = [0] * m
        for k in order[: draw(st.integers(1, m))]:
            pi[int(k)] = draw(st.integers(0, 3 * scale))
    elif repertoire == "ties":
        pi = [draw(st.integers(0, 2 * scale))] * m
    elif repertoire == "random":
        pi = draw(st.lists(st.integers(0, 2 * scale), min_size=m, max_size=m))
    elif repertoire == "signed":
        pi = draw(st.lists(st.integers(-2 * scale, 2 * scale), min_size=m, max_size=m))
    else:  # near the int64 limits
        pi = draw(st.lists(st.integers(2**62 - 10**6, 2**63 + 10**6), min_size=m, max_size=m))
    size = draw(st.integers(0, m))
    sub = np.floor(c[np.ix_(t, t)] * unit).astype(np.int64)
    ng = () if size == 0 else tuple(tuple(int(x) for x in row) for row in ng_neighbourhoods(sub, size))
    if ng and m > 1 and draw(st.booleans()):  # grown dynamically: neighbourhoods of any sizes
        others = [st.lists(st.sampled_from([k for k in range(m) if k != j]), unique=True) for j in range(m)]
        ng = tuple((j, *draw(others[j])) for j in range(m))
    cuts = []
    for _ in range(draw(st.integers(1 if cut_heavy else 0, 4)) if m >= 3 else 0):
        tasks = draw(st.permutations(range(m)))[:3]
        memory = sorted(set(tasks) | set(draw(st.lists(st.integers(0, m - 1), max_size=m))))
        cuts.append((tuple(tasks), tuple(memory), -draw(st.integers(0, 2 * scale))))
    return p, unit, bound, delta, pi, ng, tuple(cuts), draw(st.sampled_from([1, 1, 2, 3]))


def agree(case, n_uavs):
    """The checker's minimum is the brute force's, it accepts iff L(pi) > N_v T by brute force, and the
    fast pricing's minimum is the same (by resource; by floored length for the branch-and-price)."""
    p, unit, bound, delta, pi, ng, cuts, grain = case
    units = math.floor(route_limit(p, Fraction(bound)) / Fraction(delta))
    c = p.matrix.tolist()
    floored = checker._Floored(c, p.start, p.end, p.tasks, unit, Fraction(delta), units, grain)
    assume(floored.zero_step is None)  # delta too coarse: the checker says so (tested below)
    try:
        truth = brute_force(p, unit, delta, bound, pi, ng, cuts=cuts)
    except TooMany:
        assume(False)
    c = claim(p, n_uavs, bound, unit, delta, pi, ng, cuts, grain)
    hoods = ng or tuple((j,) for j in range(len(pi)))
    assert checker.least_reduced_cost(floored, pi, hoods, cuts=c.cuts)[0] == truth
    duals = sum(pi) + sum(s for *_, s in cuts)
    assert checker.verify(p, c).proved == (duals + n_uavs * truth > n_uavs * bound * unit)
    data = IntegerData.build(p, unit, Fraction(delta), route_limit(p, Fraction(bound)))
    try:
        fast, _ = data.lagrangian(np.asarray(pi, dtype=np.int64), 1, ng=hood_array(ng) if ng else None,
                                  cuts=cuts)  # fmt: skip
    except (ValueError, OverflowError):  # refused: values the int64 pricing cannot hold
        assert max(abs(x) for x in pi) > 2**40
        return
    if ng or not cuts:
        assert fast - duals == truth
    if ng:  # a ceiling: the minimum below it exactly, else the ceiling (never above the true minimum)
        for ceiling in (truth + 1, truth, truth - 1):
            capped, _ = data.lagrangian(np.asarray(pi, dtype=np.int64), 1, ng=hood_array(ng), cuts=cuts,
                                        ceiling=ceiling)  # fmt: skip
            assert capped - duals == min(truth, ceiling)
    else:  # q-routes are priced without the cuts' penalties: a lower minimum
        assert fast - duals <= truth
    if ng:  # the branch-and-price's pricing: ng-routes limited by their floored length
        try:
            by_length = brute_force(p, unit, delta, bound, pi, ng, by_length=True, cuts=cuts)
        except TooMany:
            return
        fast, _ = data.lagrangian(np.asarray(pi, dtype=np.int64), 1, ng=hood_array(ng), exact=True, cuts=cuts)
        assert fast - duals == by_length


QUICK = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))  # 1500 in test-slow


@QUICK
@given(cases(), st.integers(1, 4))
def test_the_checker_accepts_exactly_when_brute_force_confirms_and_the_fast_pricing_agrees(case, n_uavs):
    agree(case, n_uavs)


@pytest.mark.slow
@settings(QUICK, max_examples=1500)
@given(cases(), st.integers(1, 4))
def test_the_same_on_thousands_of_cases(case, n_uavs):
    agree(case, n_uavs)


def test_a_coarse_delta_is_said_so():
    p = tiny_problem(4, False, 3)
    c = claim(p, 2, p.round_trip, 1000, p.round_trip, [0] * 4)  # one unit per route
    verdict = checker.verify(p, c)
    assert not verdict.proved and "too coarse" in verdict.reason


def _optimum(p, n_uavs):
    return get_solver("dp").solve(p, n_uavs, "max").f2


def _forgeries(p, n_uavs, bound, resolutions=(400, 64000), factors=(0.5, 1.0, 1.01, 3.0)):
    """Certificates of the referee's kind: all duals zero but one, on the task farthest from the depots,
    of many sizes, with fine and coarse resource units, on q-routes and ng-routes."""
    c, t = p.matrix, p.tasks
    far = int(np.argmax([c[p.start, k] + c[k, p.end] for k in t]))
    unit = _unit(p)
    for units in resolutions:
        delta = route_limit(p, bound) / units
        for size in (0, 8):
            sub = np.floor(c[np.ix_(t, t)] * unit).astype(np.int64)
            ng = () if size == 0 else tuple(tuple(int(x) for x in r) for r in ng_neighbourhoods(sub, size))
            for factor in (*factors, n_uavs):
                pi = [0] * len(t)
                pi[far] = int(factor * n_uavs * bound * unit) + 1
                yield claim(p, n_uavs, bound, unit, delta, pi, ng)


@pytest.mark.parametrize(
    "n_waypoints, seed, closed",
    [
        (8, 1, False),
        pytest.param(12, 1, False, marks=pytest.mark.slow),
        pytest.param(13, 2, True, marks=pytest.mark.slow),
        pytest.param(14, 3, False, marks=pytest.mark.slow),
    ],
)
def test_forged_certificates_above_the_optimum_are_rejected(n_waypoints, seed, closed):
    p = generated_problem(n_waypoints, seed, closed)
    for n_uavs in (2, 3):
        bound = Fraction(_optimum(p, n_uavs)).limit_denominator(10**9) * (1 + Fraction(1, 10**9))
        for forged in _forgeries(p, n_uavs, bound):
            assert not checker.verify(p, forged).proved
            data = IntegerData.build(p, forged.unit, forged.delta, route_limit(p, bound))
            ng = np.asarray(forged.ng) if forged.ng else None
            value, _ = data.lagrangian(np.asarray(forged.pi, dtype=np.int64), n_uavs, ng=ng)
            assert value is None or value <= n_uavs * bound * forged.unit  # the fast pricing is not fooled


@pytest.mark.slow
@pytest.mark.parametrize("name, n_uavs, optimum", [("eil51", 7, 112.0714), ("berlin52", 5, 2440.922),
                                                    ("berlin52", 7, 2440.922)])  # fmt: skip
def test_forged_mtsplib_certificates_are_rejected(name, n_uavs, optimum):
    """The referee's forgeries: f2 > T for T above a proven optimum (the round-trip bound). The compiled
    checker judges all of them, this one those at T = the round trip (each about 10 s here), and both
    give the same verdict."""
    p = Problem.from_instance(read_instance(f"instances/mtsplib/{name}.tsp"))
    assert p.round_trip == pytest.approx(optimum, abs=1e-3)  # proven: some route is that long
    for at_round_trip, bound in ((True, Fraction(p.round_trip).limit_denominator(10**6)),
                                 (False, Fraction(optimum * 1.0001))):  # fmt: skip
        for k, forged in enumerate(_forgeries(p, n_uavs, bound, (64000,), (1.0, 1.01))):  # fine units
            fast = fast_checker.verify(p, forged)
            assert not fast.proved
            if at_round_trip and k % 3 == 0:  # the far task's dual N_v T + 1, on q-routes and ng-routes
                plain = checker.verify(p, forged)
                assert not plain.proved and plain.reason == fast.reason


def test_duals_near_the_integer_limits_prove_nothing():
    """ "f2 > 10000 m for N_v = 1" with duals near 2^63 on a mission whose optimum is far below."""
    p = tiny_problem(5, False, 2)
    assert _optimum(p, 1) < 10000
    for big in (2**63 - 1, 2**63, 2**63 + 7, 2**64, 10**20):
        for pi in ([big] * 5, [big, 0, 0, 0, 0], [big, -big, big, -big, big]):
            forged = claim(p, 1, 10000, 1000, Fraction(10000, 4000), pi)
            assert not checker.verify(p, forged).proved


def test_a_fast_pricing_without_one_route_class_writes_certificates_the_checker_rejects(monkeypatch):
    """Mutation: routes through the task farthest from the depots vanish from the fast pricing (but for
    the master's first columns). Its certificates then claim too much, and the checker must say so."""
    p = tiny_problem(8, False, 5)
    n_uavs, opt = 2, _optimum(p, 2)
    c, t = p.matrix, p.tasks
    far = int(np.argmax([c[p.start, k] + c[k, p.end] for k in t]))
    honest = IntegerData.lagrangian

    def mutated(self, pi, *args, **kwargs):
        arcs = np.zeros((len(pi) + 1, len(pi) + 1), dtype=bool)
        arcs[:, far] = True  # no priced route visits `far`
        return honest(self.without(arcs), pi, *args, **kwargs)

    bound = Fraction(opt).limit_denominator(10**9) * (1 + Fraction(1, 10**6))  # above the optimum
    unit = _unit(p)
    honest_cert, _ = certify_at(p, n_uavs, bound, _Pool(p), unit, 4000, math.inf, 8)
    assert honest_cert is None  # the honest pricing cannot certify a false claim
    monkeypatch.setattr(IntegerData, "lagrangian", mutated)
    lying, _ = certify_at(p, n_uavs, bound, _Pool(p), unit, 4000, math.inf, 8)
    assert lying is not None and Fraction(lying.bound) > Fraction(opt)  # the mutant claims f2 > OPT
    assert not check(p, lying)
    result = lower_bound(p, n_uavs, upper=opt * 1.05, time_limit=20)  # the bound keeps only checked ones
    assert result.value <= opt + 1e-9 and (result.certificate is None or check(p, result.certificate))
    assert result.rejected >= 1


def _write(tmp_path, fields) -> str:
    path = tmp_path / "cert.json"
    path.write_text(fields if isinstance(fields, str) else json.dumps(fields))
    return str(path)


@pytest.fixture(scope="module")
def seed_certificate():
    p = Problem.from_instance(read_instance(SEED), "grid")
    result = lower_bound(p, 2, upper=26.4853, time_limit=20)
    assert result.certificate is not None and result.rejected == 0
    return result.certificate.fields()


BAD_FIELDS = [
    ("pi", [1, 2, 3]),  # another task count (with ng: one row per task)
    ("pi", None),
    ("pi", ["1"]),
    ("pi", [1.5]),
    ("pi", [True]),
    ("bound", "1e400"),
    ("bound", "inf"),
    ("bound", None),
    ("bound", 26.5),
    ("bound", "-3/2"),
    ("bound", "0"),
    ("delta", "1/0"),
    ("delta", "nan"),
    ("unit", "1000"),
    ("unit", 0),
    ("unit", 10**20),
    ("n_uavs", 3),  # another fleet (checked with --uavs 2)
    ("n_uavs", 0),
    ("n_uavs", "2"),
    ("matrix", "0" * 64),  # another matrix
    ("matrix", 7),
    ("ng", [[0, 1]]),  # one row, not one per task
    ("ng", [[1]] * 15),  # rows not starting with their own task
    ("ng", "all"),
    ("extra", 1),
]


@pytest.mark.parametrize("field, value", BAD_FIELDS)
def test_a_bad_certificate_field_is_one_line_and_exit_2(tmp_path, capsys, seed_certificate, field, value):
    fields = {**seed_certificate, field: value}
    if field == "pi" and isinstance(value, list):
        fields["ng"] = []  # else the rows of ng, one per task, disagree first
    path = _write(tmp_path, fields)
    assert main(["bound", str(SEED), "--uavs", "2", "--check", path]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and path in err and (field in err or field == "pi" and "duals" in err)


@pytest.mark.parametrize("text", ["[1, 2, 3]", "null", "{not json", "\udcff", "[" * 100000, '{"pi": 1}'])
def test_a_certificate_that_is_no_object_is_one_line_and_exit_2(tmp_path, capsys, text):
    path = tmp_path / "cert.json"
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    assert main(["bound", str(SEED), "--uavs", "2", "--check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err


def test_wrong_certificates_exit_1_with_what_failed(tmp_path, capsys, seed_certificate):
    assert main(["bound", str(SEED), "--uavs", "2", "--check", _write(tmp_path, seed_certificate)]) == 0
    assert "valid: every solution with N_v = 2 has f2 >" in capsys.readouterr().out
    pi = seed_certificate["pi"]
    k = pi.index(max(pi))
    for change in (
        {"pi": pi[:k] + [pi[k] * 3] + pi[k + 1 :]},  # one dual raised
        {"pi": [10**20] * len(pi)},  # huge duals: judged, exactly
        {"bound": "26486/1000"},  # above the optimum 26.4853
        {"ng": [list(range(j, min(j + 2, len(pi)))) for j in range(len(pi))], "bound": "27"},  # ragged ng
    ):
        path = _write(tmp_path, {**seed_certificate, **change})
        assert main(["bound", str(SEED), "--uavs", "2", "--check", path]) == 1
        out = capsys.readouterr().out
        assert "INVALID: L(pi) =" in out and "route" in out


FAR_TASK = """\
name = "far"
waypoints = [{id = 1, x = 0, y = 0}, {id = 2, x = 100, y = 0}, {id = 3, x = 1, y = 0}, {id = 4, x = 0, y = 1},
             {id = 5, x = 1, y = 1}, {id = 6, x = 2, y = 1}]
[map]
model = "euclidean"
[depots]
start = 1
end = 1
[fleet]
sizes = [2]
"""


def test_the_round_trip_bound_says_at_least(capsys, write_toml):
    """Where only the round-trip bound is certified (it may equal the optimum), the output says >=: one UAV
    flies to the far task and back (200 m), the other the four near ones, so the round trip is the optimum
    and the bisection above it certifies nothing (eil51 with N_v = 7 in test-slow)."""
    assert main(["bound", str(write_toml(FAR_TASK)), "--uavs", "2", "--upper", "200.0001"]) == 0
    out = capsys.readouterr().out
    assert "f2 >= 200.0000" in out and "f2 > " not in out


@pytest.mark.slow
def test_the_round_trip_bound_says_at_least_on_eil51(capsys):
    assert main(["bound", "instances/mtsplib/eil51.tsp", "--uavs", "7", "--upper", "112.0715"]) == 0
    out = capsys.readouterr().out
    assert "f2 >= 112.07" in out and "f2 > " not in out


def test_the_shipped_producer_and_checker_agree_on_the_matrix_digest():
    p = Problem.from_instance(read_instance(SEED), "grid")
    assert matrix_hash(p) == checker.matrix_digest(p.matrix)
    cert = Certificate(2, "20", 1000, "1/100", (0,) * len(p.tasks), matrix_hash(p))
    assert Certificate.load(_write_fields(cert)) == cert


def _write_fields(cert):
    import tempfile

    path = tempfile.NamedTemporaryFile("w", suffix=".json", delete=False).name
    cert.save(path)
    return path


@pytest.mark.parametrize("seed", [1, 3])
def test_more_cuts_than_one_word_of_counters_price_the_same_everywhere(seed):
    """70 cuts (the fast pricing keeps its counters in two 64-bit words): checker, brute force and the
    fast ng pricing agree on the least reduced cost, by resource and by floored length."""
    p = tiny_problem(6, False, seed)
    rng = np.random.default_rng(seed)
    unit, bound = 1000, Fraction(p.round_trip * 1.6).limit_denominator(10**4)
    delta = route_limit(p, bound) / 30
    cuts = []
    for _ in range(70):
        tasks = tuple(int(t) for t in rng.choice(6, 3, replace=False))
        memory = tuple(sorted(set(tasks) | {int(t) for t in rng.choice(6, rng.integers(0, 4))}))
        cuts.append((tasks, memory, -int(rng.integers(0, 5000))))
    pi = [int(x) for x in rng.integers(0, 3 * int(p.round_trip * unit), 6)]
    sub = np.floor(p.matrix[np.ix_(p.tasks, p.tasks)] * unit).astype(np.int64)
    ng = tuple(tuple(int(x) for x in row) for row in ng_neighbourhoods(sub, 3))
    truth = brute_force(p, unit, delta, bound, pi, ng, cuts=cuts, max_routes=10**6)
    assert truth > brute_force(p, unit, delta, bound, pi, ng, max_routes=10**6)  # the cuts count here
    c = claim(p, 1, bound, unit, delta, pi, ng, cuts)
    units = math.floor(route_limit(p, bound) / delta)
    floored = checker._Floored(p.matrix.tolist(), p.start, p.end, p.tasks, unit, delta, units)
    assert floored.zero_step is None  # (else the checker refuses: its tables need a unit a step)
    assert checker.least_reduced_cost(floored, pi, ng, cuts=c.cuts)[0] == truth
    data = IntegerData.build(p, unit, delta, route_limit(p, bound))
    duals = sum(pi) + sum(s for *_, s in cuts)
    fast, _ = data.lagrangian(np.asarray(pi, dtype=np.int64), 1, ng=np.asarray(ng), cuts=cuts)
    assert fast - duals == truth
    by_length = brute_force(p, unit, delta, bound, pi, ng, by_length=True, cuts=cuts, max_routes=10**6)
    fast, _ = data.lagrangian(np.asarray(pi, dtype=np.int64), 1, ng=np.asarray(ng), exact=True, cuts=cuts)
    assert fast - duals == by_length
