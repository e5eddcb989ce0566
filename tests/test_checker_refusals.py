"""No traceback from any certificate: `uavbench bound --check` answers a forged certificate of any size
with one line naming the file, the field and the reason (exit 2), decided from its fields before any
table is allocated or any label made; what it takes, it judges (exit 0 or 1); the compiled checker and
the plain one (`--reference`) alike. The forgeries are the referee's classes: integers of 309 and 5,000
digits in every integer field, resources beyond int64, oversized completion tables (one leaf, and summed
over a proof tree), and wide ng neighbourhoods."""

import json

import pytest
from referee import FAR, TRIP, forged, referee_map, write_map
from tiny import tiny_problem

from benchmark.cli import main
from solvers.bounds import checker
from solvers.errors import InputError

LIMIT = TRIP - 5e-10


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """The referee's map (as a file for the CLI) and a certificate's fields on it that the checker refutes
    when it judges them (so that a refusal before work shows as exit 2, never exit 1)."""
    folder = tmp_path_factory.mktemp("refusals")
    p = referee_map(folder, LIMIT, "time")
    return write_map(folder, LIMIT, "time"), forged(p), p


def _check(tmp_path, capsys, path, text: str) -> tuple[int, str]:
    """`--check` (the compiled checker) and `--check --reference` (the plain one): the same exit code and,
    for a refusal, the same line; the compiled checker's output."""
    cert = tmp_path / "cert.json"
    cert.write_text(text)
    answers = []
    for flags in ([], ["--reference"]):
        code = main(["bound", path, "--uavs", "2", "--check", str(cert), *flags])
        captured = capsys.readouterr()
        answers.append((code, captured.err if code == 2 else captured.out))
    (code, fast), (again, plain) = answers
    assert code == again and (code != 2 or fast == plain), (fast, plain)
    return code, fast


def _refused(tmp_path, capsys, path, text: str, field: str) -> str:
    code, err = _check(tmp_path, capsys, path, text)
    assert code == 2 and err.count("\n") == 1 and str(tmp_path / "cert.json") in err, err
    assert f": {field}: " in err or f".{field}: " in err, err
    return err


def _tree(fields: dict, nodes: list) -> dict:
    return {**{k: fields[k] for k in ("n_uavs", "bound", "unit", "matrix")}, "tree": nodes}


BIG = "7" * 309  # the range message once formatted these as floats
HUGE = "7" * 5000  # beyond Python's int-string limit (4,300 digits)


def _places(fields: dict):
    """(field, JSON text) with `digits` written in one integer field: every place an integer is read."""
    cut = {"tasks": [0, 1, 2], "memory": [0, 1, 2], "dual": -1}
    leaf = {k: fields[k] for k in ("pi", "delta", "grain")}
    branch = {"arc": ["start", FAR], "without": 1, "with": 2}
    for field, obj in (
        ("n_uavs", {**fields, "n_uavs": "@"}),
        ("unit", {**fields, "unit": "@"}),
        ("grain", {**fields, "grain": "@"}),
        ("pi[1]", {**fields, "pi": [fields["pi"][0], "@", *fields["pi"][2:]]}),
        ("bound", {**fields, "bound": "@"}),
        ("delta", {**fields, "delta": "@"}),
        ("f1", {**fields, "f1": "@"}),
        ("ng[0]", {**fields, "ng": [["@"]] + [[j] for j in range(1, len(fields["pi"]))]}),
        ("cuts[0].dual", {**fields, "cuts": [{**cut, "dual": "@"}]}),
        ("cuts[0].tasks", {**fields, "cuts": [{**cut, "tasks": [0, 1, "@"]}]}),
        ("tree[0].arc", _tree(fields, [{**branch, "arc": ["@", "end"]}, leaf, leaf])),
        ("tree[0].with", _tree(fields, [{**branch, "with": "@"}, leaf, leaf])),
        ("tree[2].route", _tree(fields, [branch, leaf, {"route": ["@"]}])),
        ("tree[1].pi[0]", _tree(fields, [branch, {**leaf, "pi": ["@", *fields["pi"][1:]]}, leaf])),
    ):
        yield field, json.dumps(obj).replace('"@"', "@")


@pytest.mark.parametrize("digits", [BIG, "-" + BIG, HUGE])
def test_integers_of_any_length_in_any_field_are_one_line(tmp_path, capsys, mission, digits):
    path, fields, _ = mission
    for field, text in _places(fields):
        err = _refused(tmp_path, capsys, path, text.replace("@", digits), field)
        assert "digits" in err, err


def test_resources_beyond_int64_are_judged_not_overflowed(tmp_path, capsys, mission):
    """T = 1e-13 m in units of 2e-19 m: the tasks' steps take up to 3e20 units, never put in an int64
    table (a step beyond R is absent). f2 > 1e-13 is true: valid."""
    path, fields, _ = mission
    claim = {**fields, "bound": f"1/{10**13}", "unit": 1, "delta": f"1/{5 * 10**18}", "grain": 1,
             "pi": [1, 0, 0, 0, 0, 0]}  # fmt: skip
    code, out = _check(tmp_path, capsys, path, json.dumps(claim))
    assert code == 0 and "valid" in out


def test_a_table_beyond_the_limit_is_refused_before_it_is_built(tmp_path, capsys, mission):
    """1.5 million layers x 6 tasks (9 million entries, 216 MB and more): refused on its size, although a
    judged certificate would be refuted (exit 1)."""
    path, fields, _ = mission
    assert _check(tmp_path, capsys, path, json.dumps(fields))[0] == 1  # judged: refuted
    err = _refused(tmp_path, capsys, path, json.dumps({**fields, "grain": 66666667}), "grain")
    assert "completion table" in err and str(checker.MAX_TABLE) in err
    err = _refused(tmp_path, capsys, path, json.dumps({**fields, "grain": 1}), "grain")
    assert "grains per route" in err


def test_a_tree_whose_tables_add_up_beyond_the_limit_is_refused_before_any_leaf(tmp_path, capsys, mission):
    """Twelve leaves of 4.9 million entries each: over MAX_TREE_TABLE in all, refused before the first
    (refutable) leaf is judged."""
    path, fields, _ = mission
    leaf = {"pi": fields["pi"], "delta": fields["delta"], "grain": 122549020}  # 816,000 layers
    nodes = []
    for k in range(11):  # a chain: branch k splits into a leaf and the next branch
        nodes += [{"arc": ["start", k % 6], "without": 2 * k + 1, "with": 2 * k + 2}, leaf]
    nodes.append(leaf)
    assert 12 * 816001 * 6 > checker.MAX_TREE_TABLE
    err = _refused(tmp_path, capsys, path, json.dumps(_tree(fields, nodes)), "tree")
    assert "over its leaves" in err


def test_wide_neighbourhoods_are_refused_before_labelling():
    """The referee's 40 tasks with 16-wide ng sets: 40 x 2^15 memories, refused at once; 8-wide are taken."""
    p = tiny_problem(40, True, 1)
    m = len(p.tasks)
    pi = [0] * m
    pi[0] = 10**15

    def claim(width):
        ng = [[j, *(k for k in range(m) if k != j)][:width] for j in range(m)]
        return {"n_uavs": 2, "bound": "1000", "unit": 1000, "delta": "1", "pi": pi, "ng": ng,
                "matrix": checker.matrix_digest(p.matrix)}  # fmt: skip

    with pytest.raises(InputError, match=r"ng: 1310720 ng memories"):
        checker.verify(p, checker.parse(claim(16), "forged.json"))
    assert not checker.verify(p, checker.parse(claim(8), "honest-sized.json")).proved


@pytest.mark.parametrize("text", ['{"n_uavs": 1e400}', '{"pi": [NaN]}', '{"unit": -Infinity}'])
def test_floats_where_integers_belong_are_one_line(tmp_path, capsys, mission, text):
    path, fields, _ = mission
    obj = json.loads(text)
    key = next(iter(obj))
    whole = json.dumps({**fields, key: "@"}).replace('"@"', text.split(": ", 1)[1][:-1])
    _refused(tmp_path, capsys, path, whole, key if key != "pi" else "pi[0]")
