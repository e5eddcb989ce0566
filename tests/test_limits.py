"""One reading of every flight limit: a route keeps a limit L iff its length (flight time, energy) is <=
L (1 + LIMIT_TOL) for the validator, `dp`, the bound's producer and the certificate checker alike. Tried
with limits a hair (5e-10 m on 100 m) inside and outside the tolerance, for max_flight_time and the
battery, on the referee's map: seven waypoints, one task 50 m from the depot (a round trip of exactly
100 m, the optimum f2 with N_v = 2), and the referee's forged claims built on it."""

import json
from dataclasses import replace
from fractions import Fraction

import pytest
from referee import FAR, HAIR, SPEED, TRIP, forged, referee_map, write_map

from benchmark.cli import main
from benchmark.library.readers import read_instance
from solvers.bounds import checker, lower_bound
from solvers.bounds.branch import prove
from solvers.problem import LIMIT_TOL, LIMIT_TOL_EXACT, Problem
from solvers.registry import get_solver
from solvers.validator import validate

# the limit as a distance: the round trip lies a hair inside the tolerance, or a hair outside it
INSIDE, OUTSIDE = TRIP - HAIR, (TRIP - HAIR) / (1 + LIMIT_TOL)
ROUTES = [[0, 2, 1, 0], [0, 3, 6, 4, 5, 0]]  # f2 = 100: 10 + 40 + 50


def forgeries(p: Problem) -> dict[str, dict]:
    """The referee's forged claims: as f2 and f1 claims, on q-routes and ng-routes, one-leaf proof trees,
    and a tree whose route leaf says the far task's round trip is longer than T'."""
    claim = forged(p)
    leaf = {k: claim[k] for k in ("pi", "delta", "grain")}
    top = {k: claim[k] for k in ("n_uavs", "bound", "unit", "matrix")}
    full = [list(range(len(p.tasks)))]
    ng = [[j, *(k for k in full[0] if k != j)] for j in full[0]]
    route_tree = [
        {"arc": ["start", FAR], "without": 1, "with": 2},
        leaf,
        {"arc": [FAR, "end"], "without": 3, "with": 4},
        leaf,
        {"route": [FAR]},  # start -> far -> end: 100 m, not longer than T'
    ]
    return {
        "f2 claim": claim,
        "f2 claim on ng-routes": {**claim, "ng": ng},
        "f1 claim": {**claim, "bound": "150", "f1": str(10**20)},
        "one-leaf tree": {**top, "tree": [leaf]},
        "one-leaf tree, f1 claim": {**top, "bound": "150", "f1": str(10**20), "tree": [leaf]},
        "route leaf": {**top, "tree": route_tree},
    }


def test_the_checker_restates_the_rule_of_the_contract():
    assert checker.TOLERANCE == LIMIT_TOL_EXACT and float(checker.TOLERANCE) == LIMIT_TOL


@pytest.mark.parametrize("kind", ["time", "battery"])
def test_inside_the_tolerance_every_reader_takes_the_round_trip(tmp_path, kind):
    p = referee_map(tmp_path, INSIDE, kind)
    assert p.max_route_length < TRIP <= p.route_cap
    assert validate(p, ROUTES, 2).valid and all(p.violation(r) is None for r in ROUTES)
    result = get_solver("dp").solve(p, 2, "max")
    assert result.status == "optimal" and result.f2 == TRIP and validate(p, result.routes, 2).valid
    # the checker's route set holds the round trip (its entries shrunk by its margin)
    assert Fraction(TRIP) * checker.SHRINK <= checker.route_limit(p, Fraction(10**20))
    for name, fields in forgeries(p).items():
        verdict = checker.verify(p, checker.parse(fields, name))
        assert not verdict.proved, name
        if name == "route leaf":
            assert "tree[4]" in verdict.reason and "not longer than T'" in verdict.reason
    # the producer finds and proves the optimum, and certifies nothing above it
    proof = prove(p, 2, None, time_limit=60)
    assert proof.status == "optimal" and proof.f2 == TRIP
    bound = lower_bound(p, 2, upper=150.0, time_limit=20)
    assert bound.value <= TRIP and bound.rejected == 0


@pytest.mark.parametrize("kind", ["time", "battery"])
def test_outside_the_tolerance_every_reader_refuses_it(tmp_path, kind):
    p = referee_map(tmp_path, OUTSIDE, kind)
    assert p.route_cap < TRIP
    report = validate(p, ROUTES, 2)
    assert not report.valid and any("UAV 1" in v and "exceeds" in v for v in report.violations)
    assert p.violation(ROUTES[0]) is not None
    assert get_solver("dp").solve(p, 2, "max").status == "infeasible"
    assert Fraction(TRIP) * checker.SHRINK > checker.route_limit(p, Fraction(10**20))
    # no solution exists, so "f2 > 1e20" is true and the checker may accept it; so does the producer
    assert checker.verify(p, checker.parse(forged(p), "f2 claim")).proved
    assert prove(p, 2, None, time_limit=60).status == "infeasible"


def test_the_validator_and_the_checker_agree_on_every_side_of_the_cap(tmp_path):
    """Routes a hair inside the cap are in the checker's route set; a hair outside (beyond the 1e-12 by
    which the checker shrinks lengths) they are not, and the validator says the same (lengths from 1 mm
    to 10 km)."""
    p = referee_map(tmp_path, INSIDE, "time")
    for scale in (1e-5, 1e-2, 1.0, 1e2):
        length = TRIP * scale
        for limit, keeps in ((length - HAIR * scale, True), (length / (1 + LIMIT_TOL) * (1 - 5e-12), False)):
            fleet = replace(p.instance.fleet, max_flight_time=limit / SPEED)
            q = Problem(replace(p.instance, fleet=fleet), p.costs)
            assert (length <= q.route_cap) == keeps
            assert (Fraction(length) * checker.SHRINK <= checker.route_limit(q, Fraction(10**20))) == keeps


def test_bound_upper_150_certifies_nothing_above_the_optimum(tmp_path, capsys):
    """`uavbench bound --upper 150` on the map, then `--check` of its certificate and of the forgeries."""
    path = write_map(tmp_path, INSIDE, "time")
    cert = tmp_path / "cert.json"
    args = ["bound", path, "--uavs", "2", "--upper", "150", "--time-limit", "20", "--json"]
    assert main([*args, "--certificate", str(cert)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["bound"] <= TRIP and out["rejected"] == 0
    if cert.exists():
        assert main(["bound", path, "--uavs", "2", "--check", str(cert)]) == 0
        capsys.readouterr()
    p = referee_map(tmp_path, INSIDE, "time")
    for name, fields in forgeries(p).items():
        cert.write_text(json.dumps(fields))
        assert main(["bound", path, "--uavs", "2", "--check", str(cert)]) == 1, name
        assert "INVALID" in capsys.readouterr().out


def test_a_flight_limited_eil51_m7_refuses_the_forged_claim():
    """eil51, N_v = 7, with max_flight_time a hair below its round trip (the optimum, 112.07): the
    shipped tours still validate, and "f2 > 1e20" with one huge dual on the farthest task is refused."""
    base = Problem.from_instance(read_instance("instances/mtsplib/eil51.tsp"))
    fleet = replace(base.instance.fleet, max_flight_time=base.round_trip * (1 - 5e-12) / base.speed)
    p = Problem(replace(base.instance, fleet=fleet), base.costs)
    c, t = p.matrix, p.tasks
    far = max(range(len(t)), key=lambda k: c[p.start, t[k]] + c[t[k], p.end])
    assert c[p.start, t[far]] + c[t[far], p.end] > p.max_route_length
    with open("instances/certificates/mtsplib/eil51-m7.tours") as f:
        rows = [line.split("(")[0].split() for line in f if line[:1].isdigit()]
    routes = p.from_ids([[int(x) for x in r] for r in rows])
    assert validate(p, routes, 7).valid
    pi = [10**45 if k == far else 0 for k in range(len(t))]
    fields = {**forged(p), "n_uavs": 7, "grain": 10**10, "pi": pi}
    assert not checker.verify(p, checker.parse(fields, "eil51-m7")).proved
