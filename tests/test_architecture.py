"""The package's shape: no module too long to read, no import circle between its modules.

Both checks read src/inon with `ast` alone (nothing of inon is imported). The import graph
holds the imports that run when a module is imported: those at module level, in its `if`,
`try` and `with` blocks and in its class bodies; imports inside functions and under
`if TYPE_CHECKING:` run later or never, so they are left out.
"""

from __future__ import annotations

import ast
from collections import deque
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "inon"
MAX_LINES = 600


def module_files() -> dict[str, Path]:
    """Every module of the package by its dotted name (a package by its `__init__.py`)."""
    modules: dict[str, Path] = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def is_type_checking(test: ast.expr) -> bool:
    """True for `TYPE_CHECKING` and `typing.TYPE_CHECKING`."""
    if isinstance(test, ast.Name):
        return test.id == "TYPE_CHECKING"
    return isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"


def import_time_statements(body: list[ast.stmt]) -> Iterator[ast.stmt]:
    """The statements of `body` that run when the module is imported, nested blocks included."""
    for node in body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            continue
        yield node
        if isinstance(node, ast.If):
            if not is_type_checking(node.test):
                yield from import_time_statements(node.body)
            yield from import_time_statements(node.orelse)
        elif isinstance(node, ast.Try | ast.TryStar):
            yield from import_time_statements(node.body)
            for handler in node.handlers:
                yield from import_time_statements(handler.body)
            yield from import_time_statements(node.orelse)
            yield from import_time_statements(node.finalbody)
        elif isinstance(node, ast.With | ast.AsyncWith | ast.ClassDef):
            yield from import_time_statements(node.body)
        elif isinstance(node, ast.For | ast.AsyncFor | ast.While):
            yield from import_time_statements(node.body)
            yield from import_time_statements(node.orelse)


def imported_modules(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that `name` imports when it is imported."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    targets: set[str] = set()
    for node in import_time_statements(tree.body):
        if isinstance(node, ast.Import):
            for alias in node.names:
                targets.add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                # A relative import counts from the module's package (a package is its own).
                base = name.split(".")
                drop = node.level - 1 if is_package else node.level
                base = base[: len(base) - drop]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:
                submodule = f"{source}.{alias.name}"
                # `from inon.x import y` where y is a submodule imports inon.x.y.
                targets.add(submodule if submodule in modules else source)
    return {target for target in targets if target in modules and target != name}


def import_graph() -> dict[str, set[str]]:
    modules = module_files()
    return {name: imported_modules(name, path, modules) for name, path in modules.items()}


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components, each sorted (iterative: no recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work: list[tuple[str, Iterator[str]]] = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component: list[str] = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(sorted(component))
    return components


def shortest_circle(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """A shortest circle through the component's first module, as a path back to it."""
    start = component[0]
    inside = set(component)
    previous: dict[str, str] = {}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        for child in sorted(graph[node] & inside):
            if child == start:
                path = [node]
                while path[-1] != start:
                    path.append(previous[path[-1]])
                return [start, *reversed(path[:-1]), start]
            if child not in previous:
                previous[child] = node
                queue.append(child)
    return [start]  # unreachable: a component of two or more modules holds a circle


def test_graph_sees_the_package() -> None:
    graph = import_graph()
    assert len(graph) > 50
    assert "inon.parallel.tasks" in graph["inon.parallel.ray_backend"]
    # inon._entry imports inon.cli only inside its function, so that Ctrl-C is caught early.
    assert "inon.cli" not in graph["inon._entry"]


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from inon.pkg import sub\n", {"inon.pkg.sub"}),
        ("from inon.pkg import name\n", {"inon.pkg"}),
        ("import inon.pkg.sub as s\n", {"inon.pkg.sub"}),
        ("from . import sub\n", {"inon.pkg.sub"}),
        ("from .sub import name\n", {"inon.pkg.sub"}),
        ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import inon.pkg\n", set()),
        ("def f() -> None:\n    import inon.pkg\n", set()),
        ("try:\n    import inon.pkg\nexcept ImportError:\n    pass\n", {"inon.pkg"}),
        ("class C:\n    import inon.pkg.sub\n", {"inon.pkg.sub"}),
    ],
)
def test_imported_modules_counts_import_time_imports(
    tmp_path: Path, source: str, expected: set[str]
) -> None:
    path = tmp_path / "mod.py"
    path.write_text(source, encoding="utf-8")
    modules = dict.fromkeys(["inon", "inon.pkg", "inon.pkg.sub", "inon.pkg.mod"], path)
    assert imported_modules("inon.pkg.mod", path, modules) == expected


def test_circles_are_found_and_named() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    circles = [c for c in strongly_connected(graph) if len(c) > 1]
    assert circles == [["a", "b", "c"]]
    assert shortest_circle(graph, circles[0]) == ["a", "b", "c", "a"]


def test_no_module_over_600_lines() -> None:
    long = {
        name: n
        for name, path in module_files().items()
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines: " + ", ".join(
        f"{name} ({n})" for name, n in sorted(long.items())
    )


def test_no_import_circle() -> None:
    graph = import_graph()
    circles = [
        " -> ".join(shortest_circle(graph, component))
        for component in strongly_connected(graph)
        if len(component) > 1
    ]
    assert not circles, "import circles: " + "; ".join(circles)
