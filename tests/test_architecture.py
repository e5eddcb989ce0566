"""The house's shape: the import graph of `solvers` and `benchmark` (every import statement, function-level
ones too) has no circle, and `solvers` never imports `benchmark` (the core is usable on its own)."""

import ast

from conftest import ROOT


def _imports() -> dict[str, set[str]]:
    """module -> the project modules it imports (an import of a package's submodule counts as that
    submodule's, not the package's)."""
    files = {}
    for f in [*ROOT.glob("solvers/**/*.py"), *ROOT.glob("benchmark/**/*.py")]:
        name = ".".join(f.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        files[name] = f
    graph = {}
    for name, f in files.items():
        package = name if f.name == "__init__.py" else name.rpartition(".")[0]
        out = set()
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(parts + ([node.module] if node.module else []))
                subs = {f"{base}.{a.name}" for a in node.names} & files.keys()
                out |= subs if len(subs) == len(node.names) else {base} | subs
        graph[name] = {m for m in out if m in files and m != name}
    return graph


def _circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One circle of the graph, or None (depth-first search, colouring the nodes)."""
    state, stack = {}, []

    def visit(u):
        state[u] = "open"
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == "open":
                return stack[stack.index(v) :] + [v]
            if v not in state and (found := visit(v)):
                return found
        state[u] = "done"
        stack.pop()
        return None

    for u in sorted(graph):
        if u not in state and (found := visit(u)):
            return found
    return None


def test_the_import_graph_has_no_circle():
    circle = _circle(_imports())
    assert circle is None, " -> ".join(circle)


def test_the_circle_finder_finds_circles():
    assert _circle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _circle({"a": {"b"}, "b": set(), "c": {"b"}}) is None
    graph = _imports()
    graph["solvers.costs.lattice"] = graph["solvers.costs.lattice"] | {"solvers.costs.sipp"}  # a mutation
    assert _circle(graph) is not None


def test_the_core_never_imports_the_harness():
    graph = _imports()
    leaks = {(m, t) for m, targets in graph.items() if m.startswith("solvers") for t in targets}
    assert not [pair for pair in leaks if pair[1].startswith("benchmark")]
