"""The packages are layered as the data flows (issue 30; docs/architecture.md, "Layers").

Every import of ptrmgeo by itself, function bodies included (``ast``, no import run),
goes from a package to one of a lower layer or of its own layer, and the packages import
each other without a cycle. A package here is a subpackage (``ptrmgeo.ptrm``) or a
top-level module (``ptrmgeo.geo``); ``ptrmgeo`` itself is its lazy public API.
"""

from __future__ import annotations

import functools

import pytest

from tests.test_architecture import cycles, import_graph

#: the layers, lowest first; each package may import its own layer's and lower ones
LAYERS: tuple[tuple[str, frozenset[str]], ...] = (
    ("base", frozenset({"ptrmgeo", "_lazy", "errors", "params", "forms", "outputs", "geo",
                        "halo", "shard", "realdata", "batchscript", "progress", "ordered"})),
    ("io", frozenset({"io"})),
    ("geomorphons", frozenset({"geomorphon"})),
    ("deployment", frozenset({"parallel"})),
    ("generators", frozenset({"synth"})),
    ("metric", frozenset({"ptrm", "realism", "measures"})),
    ("pipeline", frozenset({"pipeline"})),
    ("reports", frozenset({"reports", "plot"})),
    ("applications", frozenset({"study", "evaluate", "transfer"})),
    ("cli", frozenset({"cli", "__main__"})),
)
RANK = {pkg: rank for rank, (_, pkgs) in enumerate(LAYERS) for pkg in pkgs}
LAYER_OF = {pkg: name for name, pkgs in LAYERS for pkg in pkgs}


def package(module: str) -> str:
    """``ptrmgeo.ptrm.api`` -> ``ptrm``; ``ptrmgeo.geo`` -> ``geo``; ``ptrmgeo`` itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def package_edges(graph: dict[str, set[str]]) -> dict[tuple[str, str], list[str]]:
    """(importing package, imported package) -> the module imports that make the edge."""
    edges: dict[tuple[str, str], list[str]] = {}
    for mod, targets in graph.items():
        for target in targets:
            a, b = package(mod), package(target)
            if a != b:
                edges.setdefault((a, b), []).append(f"{mod} -> {target}")
    return edges


def upward(edges: dict[tuple[str, str], list[str]]) -> list[str]:
    """The edges that go up the layers, in words."""
    return [f"{LAYER_OF[a]} {a} imports {LAYER_OF[b]} {b}: {', '.join(via)}"
            for (a, b), via in sorted(edges.items()) if RANK[b] > RANK[a]]


def package_cycles(edges: dict[tuple[str, str], list[str]]) -> list[list[str]]:
    graph: dict[str, set[str]] = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    return cycles(graph)


@functools.cache
def _real() -> tuple[dict[str, set[str]], dict[tuple[str, str], list[str]]]:
    graph = import_graph()
    return graph, package_edges(graph)


def test_every_package_has_a_layer():
    packages = {package(m) for m in _real()[0]}
    assert packages - set(RANK) == set(), "add the new package to LAYERS (and the docs)"
    assert set(RANK) - packages == set(), "a package in LAYERS no longer exists"


def test_imports_go_down_the_layers():
    assert upward(_real()[1]) == []


def test_no_cycle_between_packages():
    assert package_cycles(_real()[1]) == []


@pytest.mark.parametrize("low, high", [
    ("synth", "ptrm"), ("synth", "realism"), ("synth", "measures"), ("synth", "study"),
    ("synth", "reports"), ("synth", "geomorphon"), ("ptrm", "reports"), ("realism", "reports"),
    ("ptrm", "plot"), ("io", "parallel"), ("io", "ptrm"), ("geomorphon", "io"),
])
def test_named_rules(low, high):
    """The rules of issue 30 by name: generators import no metric, study or figures; the
    metric no figures; reading and writing no deployment or metric; the kernel no I/O."""
    assert (low, high) not in _real()[1]


def test_the_checks_see_an_upward_import_and_a_cycle():
    """Not vacuous: with synth.api -> ptrm.api added (ptrm.api already reaches synth
    through ptrm.reference's generators), both checks fail, naming the edge."""
    graph = {m: set(t) for m, t in _real()[0].items()}
    graph["ptrmgeo.synth.api"].add("ptrmgeo.ptrm.api")
    edges = package_edges(graph)
    assert upward(edges) == ["generators synth imports metric ptrm: "
                             "ptrmgeo.synth.api -> ptrmgeo.ptrm.api"]
    assert any({"ptrm", "synth"} <= set(group) for group in package_cycles(edges))
