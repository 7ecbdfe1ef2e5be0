"""The first-party modules import one another without a cycle, counting every import that runs: at
the top and inside functions alike (a function-local import only hides a cycle). Imports under
``if TYPE_CHECKING:`` never run and are left out.

``from pkg import name`` counts as an import of ``pkg.name`` when that is a module, of ``pkg``
otherwise; a relative import is resolved against its module's package.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.helpers import REPO

PACKAGES = ("orchestrator", "bus_schemas", "bus_runtime", "plant", "controller", "worlds", "fmi")


def module_names(packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    """Every module of the packages by dotted name (a package by its own name, for its __init__.py)."""
    out = {}
    for package in packages:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The first-party modules that module ``name`` (at path) imports, anywhere in its body."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def add(target: str) -> None:
        while target and target not in modules:  # import a.b.c of a module a.b: the module it names
            target = target.rpartition(".")[0]
        if target and target != name:
            found.add(target)

    for node in _runtime_nodes(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base)
    return found


def _runtime_nodes(tree: ast.AST):
    """Every node of the tree but those under ``if TYPE_CHECKING:`` (its else branch is kept)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            todo.extend(node.orelse)
        else:
            todo.extend(ast.iter_child_nodes(node))


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def import_graph(packages: tuple[str, ...] = PACKAGES) -> dict[str, set[str]]:
    modules = module_names(packages)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as [a, b, ..., a], or None if it has none."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    for start in sorted(graph):
        if start in state:
            continue
        path, stack = [start], [iter(sorted(graph[start]))]
        state[start] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif nxt not in state and nxt in graph:
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph[nxt])))
    return None


def test_the_cycle_finder_finds_a_cycle_and_only_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_imports_are_resolved_to_modules_and_function_local_ones_count():
    graph = import_graph(("orchestrator",))
    # a function-local import (the live view only for --live) and a from-import of a module
    assert "orchestrator.view.live" in graph["orchestrator.episode.command"]
    assert "orchestrator.view.translate" in graph["orchestrator.view.live"]
    assert "orchestrator.batch.cluster" in graph["orchestrator.batch.runner"]  # only with --scheduler
    # under TYPE_CHECKING only: never imported
    assert "orchestrator.record.summary" not in graph["orchestrator.episode.command"]


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycle(package):
    graph = import_graph()
    inside = {name: {t for t in targets if t.split(".")[0] == package} for name, targets in graph.items()
              if name.split(".")[0] == package}
    cycle = find_cycle(inside)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_import_cycle_across_the_packages():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_orchestrator_subpackages_import_nothing_when_imported():
    """Their __init__ is a docstring only: importing one of their modules loads nothing else first."""
    for name, path in module_names(("orchestrator",)).items():
        if path.name == "__init__.py":
            body = ast.parse(path.read_text()).body
            assert all(isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant) for n in body), name


def test_each_room_imports_only_what_docs_architecture_says():
    """docs/architecture.md, "Who imports whom": the shared layers below everything, plant/ and
    controller/ beside each other on them, and the orchestrator's few modules that import either."""
    rooms: dict[str, set[str]] = {}
    for name, targets in import_graph().items():
        for target in targets:
            if target.split(".")[0] != name.split(".")[0]:
                rooms.setdefault(target.split(".")[0], set()).add(name)
    allowed = {"bus_schemas": set(PACKAGES) - {"bus_schemas"}, "bus_runtime": {"plant", "controller", "orchestrator"},
               "controller": {"orchestrator", "fmi"}, "plant": {"orchestrator", "fmi"}, "worlds": {"orchestrator"},
               "fmi": {"orchestrator"}, "orchestrator": {"fmi"}}
    wrong = [f"{m} -> {room}" for room, ms in rooms.items() for m in sorted(ms)
             if m.split(".")[0] not in allowed.get(room, set())]
    assert not wrong, wrong
    assert {m for m in rooms["bus_runtime"] if not m.startswith("orchestrator.")} == {"plant.node", "controller.node"}
    assert {m for m in rooms["plant"] if m.startswith("orchestrator.")} == {"orchestrator.episode.inprocess"}
    learning = "orchestrator.learn."  # the learning observation and policies: controller parts, no plant
    assert {m for m in rooms["controller"] if m.startswith("orchestrator.") and not m.startswith(learning)} \
        == {"orchestrator.checks", "orchestrator.cli", "orchestrator.episode.inprocess"}


def test_nothing_under_bench_imports_the_tests():
    """The benchmarks and their lab (bench/lab/) stand on the packages alone; the tests may import
    bench/lab/, never the other way round."""
    offenders = []
    for path in sorted((REPO / "bench").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            offenders += [f"{path.relative_to(REPO)}: {n}" for n in names if n == "tests" or n.startswith("tests.")]
    assert not offenders, offenders
