"""The documentation: every runnable example in README.md and docs/ runs, the site builds strictly and
offline, the README stays a short front door, and no page speaks of how the project was developed.

Runnable examples are fenced blocks with an HTML comment on the line before them:

    <!-- test -->               a ```sh block (run by bash -euo pipefail) or a ```python block
    <!-- test: write NAME -->   any fenced block: its text is written to the file NAME first
    <!-- not run: REASON -->    a ```sh or ```python block no test can or should run, and why (it clones
                                the project, builds its environment, starts a server, takes minutes)

Every ```sh, ```bash or ```python block of README.md and docs/ carries one of the three
(test_every_example_is_run_or_says_why_not). The blocks of one page run in order, in one temporary
folder of their own (never in the checkout), with `instances/` and `tests/data/` there links to the
checkout's and `.venv/bin` first on PATH, so a page reads as a user types it: relative paths,
`uavbench ...`.
"""

from __future__ import annotations

import os
import re
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
BIN = Path(sys.executable).parent
MARKED = re.compile(r"^<!-- test(?:: write (\S+))? -->\n```(\w*)[^\n]*\n(.*?)^```$", re.M | re.S)
NOT_RUN = re.compile(r"^[ \t]*<!-- not run: (.*?) -->\n[ \t]*```(\w*)", re.M)
# every fenced block (at any indentation) with the line before it: what needs a marker
FENCED = re.compile(r"^([^\n]*)\n[ \t]*```(\w*)[^\n]*\n(?s:.*?)^[ \t]*```[ \t]*$", re.M)
EXAMPLE_LANGUAGES = {"sh", "bash", "shell", "zsh", "python", "py"}
RUNNERS = {"sh": ["bash", "-euo", "pipefail", "-c"], "bash": ["bash", "-euo", "pipefail", "-c"],
           "python": [sys.executable, "-c"]}  # fmt: skip


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]


def blocks(page: Path) -> list[tuple[str | None, str, str]]:
    """(file to write or None, language, text) of every marked block, in page order."""
    return [(m.group(1), m.group(2), m.group(3)) for m in MARKED.finditer(page.read_text(encoding="utf-8"))]


def environment() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("UAVBENCH_RESULTS", "UAVBENCH_EXTRA_SOLVERS")}
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["MPLBACKEND"] = "Agg"
    return env


def experiments(page: Path) -> list[str]:
    """The names of the experiments a page's written files define (their stores and reports)."""
    return [m.group(1) for target, _, text in blocks(page) if target and target.endswith(".toml")
            for m in [re.search(r'^name = "([^"]+)"', text, re.M)] if m and "[[group]]" in text]  # fmt: skip


def run_page(page: Path, folder: Path) -> None:
    """Run a page's marked blocks in `folder`, failing with the block and its output, and failing (after
    removing it) on anything they wrote into the checkout's results/ or reports/."""
    names = experiments(page)
    outputs = [p for name in names for p in (ROOT / "reports" / name, ROOT / "results" / f"{name}.sqlite")]
    before = {p for p in outputs if p.exists()}
    try:
        _run_blocks(page, folder)
    finally:
        stray = [p for p in outputs if p.exists() and p not in before]
        for p in stray:
            shutil.rmtree(p) if p.is_dir() else p.unlink()
        assert not stray, f"{page.relative_to(ROOT)}: its examples wrote into the checkout: {stray}"


def _run_blocks(page: Path, folder: Path) -> None:
    (folder / "instances").symlink_to(ROOT / "instances")
    (folder / "tests").mkdir()
    (folder / "tests" / "data").symlink_to(ROOT / "tests" / "data")
    for target, language, text in blocks(page):
        if target is not None:
            path = folder / target
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
            continue
        assert language in RUNNERS, (
            f"{page.name}: a <!-- test --> block must be sh or python, not {language!r}"
        )
        done = subprocess.run([*RUNNERS[language], text], cwd=folder, env=environment(), capture_output=True,
                              text=True, timeout=900)  # fmt: skip
        assert done.returncode == 0, (
            f"{page.relative_to(ROOT)}: this block exited {done.returncode}:\n{text}\n"
            f"--- stdout\n{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}"
        )


RUNNABLE = [p for p in pages() if any(language in RUNNERS for target, language, _ in blocks(p) if not target)]
PLUGIN = DOCS / "tutorials" / "score-your-heuristic.md"


SLOW_PAGES = {
    "docs/how-to/dynamic-missions.md",
    "docs/how-to/geographic-missions.md",
    "docs/how-to/pareto-fronts.md",
}  # 8-30 s; paths from the project's root, as `_page` compares them


def _page(page: Path):
    """A page whose examples run an experiment or a bound (worker processes, a bisection: 15-50 s), or take
    more than a few seconds (SLOW_PAGES), is left to `make test-slow`, as is the plug-in tutorial's."""
    slow = str(page.relative_to(ROOT)) in SLOW_PAGES or any(
        re.search(r"uavbench (bench|bound)\b", text) for target, _, text in blocks(page) if not target
    )
    marks = [pytest.mark.slow] if slow else []
    return pytest.param(page, marks=marks, id=str(page.relative_to(ROOT)))


@pytest.mark.parametrize("page", [_page(p) for p in RUNNABLE if p != PLUGIN])
def test_page_examples_run(page, tmp_path):
    run_page(page, tmp_path)


@pytest.mark.slow  # a bench of 40 jobs; the plug-in path itself is covered by tests/test_plugins.py
def test_plugin_tutorial_scores_the_plugin(tmp_path):
    """The tutorial's own blocks write the plug-in and the experiment; its bench stores the plug-in's
    runs, validated, beside the others, and its report is written."""
    written = {target for target, _, _ in blocks(PLUGIN) if target}
    assert {"my_sweep.py", "sweep-study.toml"} <= written
    run_page(PLUGIN, tmp_path)
    db = sqlite3.connect(tmp_path / "results" / "sweep-study.sqlite")
    rows = dict(db.execute("SELECT solver, COUNT(*) FROM results WHERE valid = 1 GROUP BY solver").fetchall())
    db.close()
    assert rows.get("my-sweep") == 12, rows
    assert {"aco", "greedy", "dp"} <= rows.keys()
    assert (tmp_path / "reports" / "sweep-study" / "index.html").is_file()


def test_every_marked_block_is_found():
    """A marker whose block the pattern misses (a typo, a block that is not fenced) would silently test
    nothing: every marker must own a block."""
    for page in pages():
        text = page.read_text(encoding="utf-8")
        assert text.count("<!-- test") == len(blocks(page)), page.relative_to(ROOT)


def test_every_example_is_run_or_says_why_not():
    """Every runnable-looking block (```sh, ```bash, ```python) of README.md and docs/ is either run by
    test_page_examples_run (`<!-- test -->`, or written by `<!-- test: write NAME -->` for a later block)
    or says why it is not (`<!-- not run: REASON -->`), so a new example cannot silently go untested."""
    unmarked = []
    for page in pages():
        text = page.read_text(encoding="utf-8")
        for m in FENCED.finditer(text):
            before, language = m.group(1).strip(), m.group(2)
            if language not in EXAMPLE_LANGUAGES or before.startswith("<!-- test"):
                continue
            if not re.fullmatch(r"<!-- not run: .*\S.* -->", before):
                line = text.count("\n", 0, m.start()) + 2
                unmarked.append(f"{page.relative_to(ROOT)}:{line}: {text[m.end(1) :].splitlines()[2][:80]}")
        owned = len(NOT_RUN.findall(text))
        assert text.count("<!-- not run") == owned, (
            f"{page.relative_to(ROOT)}: a not-run marker owns no block"
        )
    assert not unmarked, "blocks with neither <!-- test --> nor <!-- not run: REASON -->:\n" + "\n".join(
        unmarked
    )


def test_site_builds_strictly_and_offline(tmp_path):
    """`mkdocs build --strict` (what `make docs` runs) succeeds, and no page loads a script, a stylesheet,
    a font or an image from another host (plain hyperlinks are fine)."""
    site = tmp_path / "site"
    done = subprocess.run([str(BIN / "mkdocs"), "build", "--strict", "--quiet", "--site-dir", str(site)],
                          cwd=ROOT, env=environment() | {"NO_MKDOCS_2_WARNING": "1"}, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-5000:]
    remote = re.compile(
        r"<(?:script|img|iframe|source)\b[^>]*\bsrc=[\"']?(?:https?:)?//"
        r"|<link\b[^>]*\bhref=[\"']?(?:https?:)?//|@import\s+url\(|url\([\"']?https?://"
    )
    pages_ = list(site.rglob("*.html"))
    assert len(pages_) > 30
    loads = [f"{p.relative_to(site)}: {m.group(0)}" for p in pages_ + list(site.rglob("*.css"))
             for m in remote.finditer(p.read_text(encoding="utf-8"))]  # fmt: skip
    assert not loads, loads[:5]
    cli = (site / "reference" / "cli.html").read_text(encoding="utf-8")
    assert "uavbench solve" in cli and "--time-limit" in cli and "uavbench worker" not in cli


def test_readme_is_a_short_front_door():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines; the rest belongs in docs/"
    assert any("make test" in line for line in lines)


# pytest's own hook and fixture-scope names (its API): not the project's history
PYTEST_API = re.compile(r"pytest_session\w*|scope=[\"']session[\"']|\bsession\.config|\(session\)")
SEARCHED = ("*.md", "docs/**/*.md", "docs/**/*.py", "mkdocs.yml", "Makefile", "pyproject.toml",
            "solvers/**/*.py", "benchmark/**/*.py", "benchmark/**/*.html", "benchmark/**/*.toml",
            "tests/**/*.py", "instances/**/*.md")  # fmt: skip


def test_no_development_history_in_words():
    """The docs and the code describe the present: no 'session N' of development anywhere."""
    word = re.compile(r"\bsessions?\b", re.I)
    found = []
    for pattern in SEARCHED:
        for path in sorted(ROOT.glob(pattern)):
            if path == Path(__file__) or ".venv" in path.parts or not path.is_file():
                continue
            for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
                if word.search(PYTEST_API.sub("", line)):
                    found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:100]}")
    assert not found, "\n".join(found[:20])


def _hooks():
    import importlib.util

    spec = importlib.util.spec_from_file_location("docs_hooks", DOCS / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Page:
    class file:
        src_uri = "x.md"


def test_hook_fails_the_build_on_an_unknown_or_failing_block():
    from mkdocs.exceptions import PluginError

    hooks = _hooks()
    with pytest.raises(PluginError, match="unknown generated block"):
        hooks.on_page_markdown("<!-- generated: nonsense -->\n", _Page, None, None)
    with pytest.raises(PluginError, match="no such file"):
        hooks.on_page_markdown("<!-- generated: include NOPE.md -->\n", _Page, None, None)
    assert hooks.on_page_markdown("text <!-- generated: cli --> inline\n", _Page, None, None).startswith(
        "text"
    )


def test_generated_reference_covers_the_code():
    """Every status has its meaning in the glossary, every registered solver a row, every command a
    section (but the hidden worker), every certificate field a row."""
    from solvers.bounds import checker
    from solvers.interface import STATUSES
    from solvers.registry import SOLVERS

    hooks = _hooks()
    glossary, table, cli, fields = (
        hooks.statuses(),
        hooks.solver_table(),
        hooks.cli(),
        hooks.certificate_fields(),
    )
    assert all(f"`{s}`\n:   " in glossary for s in STATUSES)
    assert all(f"| `{name}` |" in table for name in SOLVERS)
    for command in ("check", "solve", "bench", "report", "bound", "front", "plan", "generate"):
        assert f"## `uavbench {command}`" in cli
    assert "uavbench worker" not in cli
    assert all(f"`{k}`" in fields for k in checker.REQUIRED + checker.OPTIONAL)
