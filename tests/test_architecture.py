"""Layout rules of issue 17: no import cycles, command-line programs only in ptrmgeo.cli."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "ptrmgeo"


def _modules() -> dict[str, Path]:
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = path
    return mods


def import_graph() -> dict[str, set[str]]:
    """ptrmgeo module -> the ptrmgeo modules it imports anywhere (function bodies too)."""
    mods = _modules()

    def owner(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package
                    for _ in range(node.level - 1):
                        up = up.rpartition(".")[0]
                    base = f"{up}.{base}" if base else up
                # `from pkg import submodule` imports the submodule, `from mod import name` mod
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                           for a in node.names]
            else:
                continue
            for target in targets:
                found = owner(target)
                if found and found != mod:
                    graph[mod].add(found)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_imports():
    graph = import_graph()
    assert "ptrmgeo.ptrm.defaults" in graph["ptrmgeo.ptrm.model"]
    assert "ptrmgeo.pipeline.score" in graph["ptrmgeo.cli.score"]  # inside a function
    assert "ptrmgeo.params" in graph["ptrmgeo.ptrm.reference"]
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_command_line_programs_live_in_ptrmgeo_cli():
    """No parser or ``main`` outside ptrmgeo/cli (options may be *generated* elsewhere)."""
    offenders = []
    for mod, path in _modules().items():
        if mod.startswith("ptrmgeo.cli") or mod == "ptrmgeo.__main__":
            continue
        tree = ast.parse(path.read_text())
        if any(isinstance(n, ast.FunctionDef) and n.name == "main" for n in tree.body):
            offenders.append(f"{mod}.main")
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "ArgumentParser":
                offenders.append(f"{mod}: ArgumentParser()")
    assert offenders == []


#: library modules still finding the repository through their own file (issue 17); the list
#: may only shrink: package data goes through importlib.resources, repository files are
#: passed in by the caller (the CLI defaults to repository-relative paths)
SOURCE_TREE_PATHS: set[str] = set()


def test_library_code_does_not_locate_the_source_tree():
    offenders = set()
    for mod, path in _modules().items():
        if mod.startswith("ptrmgeo.cli"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr == "parents" \
                    and "__file__" in ast.dump(node.value):
                offenders.add(mod)
    assert offenders <= SOURCE_TREE_PATHS, sorted(offenders - SOURCE_TREE_PATHS)
