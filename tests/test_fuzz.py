"""Property-based fuzzing of the user's inputs: mutated instance and experiment files.

Each example takes a valid file, applies a few mutations (drop a field, duplicate a list item, retype a
value, insert NaN, inf, huge or negative numbers or odd strings), and runs the CLI on it in-process.
Whatever the file says: exit 0 or 2, never an exception, at most two lines on stderr, and nothing
written outside the results folder.
"""

import contextlib
import copy
import io
import math
import os
import tomllib

import pytest
import tomli_w
from conftest import ROOT, SMALL
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmark.cli import main

ODD_NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -1e308, -1, -1.5, 0, 0.0, 2**63, 1e-300, 10**30]
ODD_STRINGS = ["", " ", "../../escape", "/etc/passwd", "a/b", ".hidden", "nan", "é✈", "x" * 300, "\t", "1e9"]
ODD_VALUES = [*ODD_NUMBERS, *ODD_STRINGS, True, [], {}, [1, 2], {"x": 1}]

EXPERIMENT = """
name = "fuzz"
seed = 3
grace = 5.0
[[group]]
instances = ["{instance}"]
fleet = [1, 2]
objectives = ["max", "sum"]
solvers = [{{ name = "greedy", repetitions = 2 }}, {{ name = "aco", iterations = 5 }}]
"""


def _paths(value, prefix=()):
    """Every place in a parsed TOML document: (path, value)."""
    yield prefix, value
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _paths(v, (*prefix, i))


def _mutate(doc, draw):
    places = sorted((p for p, _ in _paths(doc) if p), key=len, reverse=True)  # simplest: a deep leaf
    path = draw(st.sampled_from(places))
    *head, last = path
    parent = doc
    for key in head:
        parent = parent[key]
    op = draw(st.sampled_from(["retype", "drop", "duplicate", "rename"]))
    if op == "drop":
        del parent[last]
    elif op == "duplicate" and isinstance(parent, list):
        parent.insert(last, copy.deepcopy(parent[last]))
    elif op == "rename" and isinstance(parent, dict):
        parent[last + draw(st.sampled_from(["_", "x", "s"]))] = parent.pop(last)
    else:
        parent[last] = copy.deepcopy(draw(st.sampled_from(ODD_VALUES)))


@st.composite
def mutated(draw, text):
    doc = tomllib.loads(text)
    for _ in range(draw(st.integers(1, 3))):
        if not doc:
            break
        _mutate(doc, draw)
    try:
        return tomli_w.dumps(doc)
    except (TypeError, ValueError):  # a shape TOML cannot hold (e.g. a table inside a mixed array)
        return text.replace("=", "= =", 1)  # then a malformed file instead


def _run(*argv):
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as e:  # argparse
            code = e.code
    return code, err.getvalue()


def _listing(folder):
    return sorted(os.path.relpath(os.path.join(d, f), folder) for d, _, fs in os.walk(folder) for f in fs)


FUZZ = settings(  # derandomized: CI explores the same examples on every run
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
    database=None,
    derandomize=True,
)


@FUZZ
@given(data=st.data())
def test_mutated_instance_files_exit_0_or_2_with_one_line(tmp_path, data):
    for model in ("grid", "visibility"):
        text = data.draw(mutated(SMALL.replace('model = "grid"', f'model = "{model}"')))
        path = tmp_path / "case.toml"
        path.write_text(text)
        code, err = _run("check", path)
        assert code in (0, 2), (text, err)
        assert len(err.splitlines()) <= 2 and "Traceback" not in err, (text, err)
        if code == 0:
            code, err = _run("solve", path, "--solver", "greedy", "--uavs", "2", "--json")
            assert code in (0, 2) and len(err.splitlines()) <= 2, (text, err)


@settings(FUZZ, max_examples=60)
@given(data=st.data())
def test_mutated_experiment_files_exit_0_or_2_and_write_only_results(tmp_path_factory, data):
    work = tmp_path_factory.mktemp("fuzz")
    (work / "small.toml").write_text(SMALL)
    text = data.draw(mutated(EXPERIMENT.format(instance=work / "small.toml")))
    (work / "exp.toml").write_text(text)
    before, root_before = _listing(work), sorted(os.listdir(ROOT))
    code, err = _run("bench", work / "exp.toml", "--results", work / "results", "--no-progress", "-j", "1")
    assert code in (0, 2), (text, err)
    assert len(err.splitlines()) <= 2 and "Traceback" not in err, (text, err)
    after = [f for f in _listing(work) if not f.startswith("results" + os.sep)]
    assert after == before, (text, after)
    assert sorted(os.listdir(ROOT)) == root_before


@pytest.mark.parametrize(
    "bad", ["name = " + "[" * 5000 + "]" * 5000, "name = 1\na = " + "{b = " * 3000 + "1" + "}" * 3000]
)
def test_deeply_nested_files_are_one_line_errors(tmp_path, bad):
    for name in ("case.toml", "exp.toml"):
        (tmp_path / name).write_text(bad)
    for argv in (["check", tmp_path / "case.toml"], ["bench", tmp_path / "exp.toml", "--results", tmp_path]):
        code, err = _run(*argv)
        assert code == 2 and len(err.splitlines()) == 1 and "nested too deeply" in err, err
