import re

import pytest
from conftest import run_cli

from benchmark.library.certificates import all_certificates, load_certificate
from benchmark.library.generate import generate
from benchmark.library.readers import read_instance
from benchmark.library.references import INSTANCES, load_references
from solvers.problem import Problem
from solvers.validator import validate


@pytest.mark.slow
def test_every_shipped_instance_passes_check():
    files = sorted(
        str(p)
        for p in INSTANCES.rglob("*")
        if p.suffix in (".toml", ".tsp", ".geojson", ".kml")
        or (p.suffix == ".txt" and p.parent == INSTANCES / "mils")
    )
    assert len(files) >= 1 + 4 + 77 + 12 + 1
    r = run_cli("check", *files)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count(": ok (") == len(files)


def test_references_load_and_match_the_csv():
    refs = load_references()
    rows = (INSTANCES / "references.csv").read_text().strip().splitlines()[1:]
    assert len(refs) == sum(",minmax," in r for r in rows) == 93
    assert load_references("sum")[("eil51", 5)].value == 428.8718
    assert refs[("eil51", 2)].value == 222.7333703383 and refs[("eil51", 2)].proven
    for name, _ in refs:
        path = (
            INSTANCES
            / ("mtsplib" if "_" not in name else "mils")
            / (name + (".tsp" if "_" not in name else ".txt"))
        )
        assert path.exists(), name


@pytest.mark.slow
def test_certificates_recompute_to_their_reference_values():
    refs = load_references()
    checked, matched, certified = 0, set(), set()
    for cert in all_certificates():
        file, m, routes = load_certificate(cert)
        inst = read_instance(file)
        rep = validate(Problem.from_instance(inst), routes, m, check_paths=False)
        if cert.stem == "u2152_20_13":  # known to leave one city out
            assert not rep.valid and any("visited 0 times" in v for v in rep.violations)
            continue
        assert rep.valid, (cert.name, rep.violations[:2])
        ref = refs[(inst.name, m)]
        certified.add((inst.name, m))
        # to the reference's printed digits (4, or 10 for values recomputed here): half a unit of the last
        # (fl1400 m = 10 comes closest, 4.95e-5 below 5763.2578; 1e-3 would pass a value 20 units off)
        half = 0.5 * 10.0 ** -len(ref.printed.partition(".")[2])
        assert rep.f2 >= ref.value - half, cert.name  # no certificate beats its reference
        if abs(rep.f2 - ref.value) <= half:
            matched.add((inst.name, m))
        checked += 1
    assert checked == 20 + 10 + 3 + 72 - 1  # MTSPLib CPLEX tours, LKH-3 tours, tours found here, MILS
    # a reference with certificates is the value of one of them (unless its source says none was read)
    for key in certified - matched:
        assert "no certificate read" in refs[key].source, key


def test_generator_is_deterministic_and_matches_the_shipped_scaling_suite():
    assert generate(30, 8, 7, "clustered") == generate(30, 8, 7, "clustered")
    assert generate(30, 8, 7) != generate(30, 8, 8)
    for path in sorted((INSTANCES / "scaling").glob("*.toml")):
        n, k = map(int, re.fullmatch(r"n(\d+)-k(\d+)", path.stem).groups())
        assert path.read_text() == generate(n, k, n, "uniform", 200, 200, False, (2, 5, 10)), path.name


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("layout", ["uniform", "clustered"])
def test_generated_instances_are_always_reachable(tmp_path, seed, layout):
    out = tmp_path / "g.toml"
    out.write_text(generate(25, 30, seed, layout, 60, 40))
    inst = read_instance(out)
    p = Problem.from_instance(inst, "grid")  # raises if any waypoint is cut off
    assert inst.n == 25 and len(inst.obstacles) == 30
    routes = [[p.start, *p.tasks, p.end], [p.start, p.end]]
    assert validate(p, routes, 2).valid
    assert validate(Problem.from_instance(inst, "visibility"), routes, 2).valid


def test_generate_cli_writes_and_checks(tmp_path):
    out = tmp_path / "m.toml"
    r = run_cli("generate", "--waypoints", 12, "--obstacles", 4, "--seed", 1, "--map", "50x30", "--out", out)
    assert r.returncode == 0 and "12 waypoints, 4 obstacles" in r.stdout
    assert run_cli("check", out).returncode == 0
    bad = run_cli("generate", "--waypoints", 12, "--map", "50by30")
    assert bad.returncode == 2 and "expected WxH" in bad.stderr


def test_references_proven_on_another_files_matrix_carry_its_proof():
    """A MILS row proven by the MTSPLib file with the same matrix: the cited certificate names this row's
    matrix (hash) and claims f2 > value (1 - 1e-9), and the cited routes reach the value on this row's
    file."""
    import csv
    from fractions import Fraction

    from solvers.bounds import Certificate
    from solvers.bounds.certificate import matrix_hash

    with open(INSTANCES / "references.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if re.match(r"the \w+ matrix", r["proof"])]
    assert len(rows) >= 2
    for r in rows:
        cert_path, tours = re.search(
            r"\((bounds/\S+\.json),.*\((certificates/\S+\.tours)\)", r["proof"]
        ).groups()
        p = Problem.from_instance(read_instance(INSTANCES / r["file"]))
        cert = Certificate.load(INSTANCES / cert_path)
        assert cert.matrix == matrix_hash(p) and cert.n_uavs == int(r["m"]), r["instance"]
        value = Fraction(r["value"])
        assert value * (1 - Fraction(11, 10**10)) <= Fraction(cert.bound) < value, r["instance"]
        _, m, routes = load_certificate(INSTANCES / tours)
        report = validate(p, routes, m)
        assert report.valid and m == int(r["m"]) and abs(report.f2 - float(value)) <= 1e-9, r["instance"]


def test_references_proven_by_the_depot_bound_meet_it():
    # closed tours: a route through city i is at least 2 d(depot, i) long, so f2 >= 2 max_i d(depot, i)
    import csv

    with open(INSTANCES / "references.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["proof"].startswith("equals the lower bound 2*max d")]
    assert len(rows) >= 3
    for r in rows:
        p = Problem.from_instance(read_instance(INSTANCES / r["file"]))
        assert r["proven_optimal"] == "true"
        bound = 2 * p.matrix[p.start].max()
        # the value to its printed digits (4 decimals), but where the source printed 2 (MILS Table A.1,
        # padded with zeros in the file): the proof says "to the printed precision" for those
        digits = 2 if r["proof"].endswith("to the printed precision") else len(r["value"].split(".")[1])
        assert float(r["value"]) == pytest.approx(bound, abs=0.5 * 10.0**-digits), r["instance"]
    assert sum(r["proof"].endswith("to the printed precision") for r in rows) == 3  # the 2-decimal ones


def _bounded_references() -> list[dict]:
    import csv

    with open(INSTANCES / "references.csv", newline="") as f:
        return [r for r in csv.DictReader(f) if r.get("lower_bound")]


def test_every_case_beyond_the_round_trip_bound_ships_a_lower_bound():
    assert len(_bounded_references()) >= 11  # the 16 MTSPLib cases but the 5 with the round-trip bound alone


LONG_CHECKS = {"bounds/mtsplib/eil76-m3.json"}  # 20 million labels, 2.5 GB: `make test-proofs`


def _certificate_case(r: dict):
    marks = [pytest.mark.proofs] if r["lower_bound_certificate"] in LONG_CHECKS else []
    return pytest.param(r, marks=[pytest.mark.slow, *marks], id=r["lower_bound_certificate"])


def _recheck(r: dict, reference: bool = False) -> None:
    from fractions import Fraction

    from solvers.bounds import Certificate, check

    cert = Certificate.load(INSTANCES / r["lower_bound_certificate"])
    p = Problem.from_instance(read_instance(INSTANCES / r["file"]), cert.model or None)
    assert cert.n_uavs == int(r["m"]) and check(p, cert, reference), r["lower_bound_certificate"]
    assert Fraction(r["lower_bound"]) == Fraction(cert.bound)  # printed exactly
    assert float(r["lower_bound"]) <= float(r["value"])
    if float(r["lower_bound"]) >= float(r["value"]) * (1 - 1e-9):
        assert r["proven_optimal"] == "true"


@pytest.mark.parametrize("r", [_certificate_case(r) for r in _bounded_references()])
def test_shipped_lower_bounds_are_rechecked_from_their_certificates_in_exact_arithmetic(r):
    """Every lower bound in references.csv comes with a certificate that proves f2 > bound on the shipped
    file (recomputed here from the matrix in exact integer arithmetic by the compiled checker), below the
    best known (one test a certificate, so that they spread over the workers)."""
    _recheck(r)


def test_a_shipped_lower_bound_is_rechecked_by_the_reference_checker_too():
    """The plain checker on the shipped certificate it takes quickest (eil76 m = 2: ng-routes of 8 tasks,
    no cuts)."""
    (r,) = [r for r in _bounded_references() if r["lower_bound_certificate"].endswith("eil76-m2.json")]
    _recheck(r, reference=True)
