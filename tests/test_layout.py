"""The package's shape: no import cycles (function-level imports included), few loose modules."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "travkan_codegen"
TOP_LEVEL = {"__init__", "__main__", "cli", "errors", "atomic"}  # the entry points and shared plumbing
MAX_LOOSE = 2


def module_files() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package (a package is its __init__)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imported(node: ast.Import | ast.ImportFrom, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The package's modules one import statement loads by name (``from p import x``: p.x if a module, else p)."""
    if isinstance(node, ast.Import):
        return {a.name for a in node.names if a.name in known}
    if node.level:
        base = module.split(".")
        base = base[: len(base) - node.level + (1 if is_package else 0)]
        base = ".".join(base + ([node.module] if node.module else []))
    else:
        base = node.module or ""
    targets = set()
    for alias in node.names:
        sub = f"{base}.{alias.name}"
        targets.add(sub if sub in known else base)
    return targets & known


def imports_of(source: str, module: str, is_package: bool, known: set[str]) -> set[str]:
    """The package's modules ``module`` imports anywhere in its body (functions, classes, guards)."""
    deps = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            deps |= _imported(node, module, is_package, known)
    return deps - {module}


def import_graph() -> dict[str, set[str]]:
    files = module_files()
    return {m: imports_of(p.read_text(), m, p.name == "__init__.py", set(files)) for m, p in files.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One shortest cycle through each strongly connected component of more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm; the graph is a few dozen modules deep at most
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_shortest_cycle(graph, comp) for comp in sorted(components, key=min)]


def _shortest_cycle(graph: dict[str, set[str]], comp: set[str]) -> list[str]:
    """Breadth-first from the component's first module back to itself, inside the component."""
    start = min(comp)
    parents: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & comp):
                if w == start:  # v's parents lead back to start
                    path = [v]
                    while path[-1] != start:
                        path.append(parents[path[-1]])
                    return [*reversed(path), start]
                if w not in parents:
                    parents[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle in component {sorted(comp)}")


def test_import_graph_has_no_cycles():
    found = cycles(import_graph())
    assert not found, f"{len(found)} import cycle(s):\n" + "\n".join(" -> ".join(c) for c in found)


def test_cycle_finder_sees_function_level_and_relative_imports():
    """The checker itself: relative and absolute imports, inside functions too, resolve to modules."""
    known = {"p", "p.a", "p.b", "p.sub", "p.sub.c", "p.d"}
    src = "from . import b\n\ndef f():\n    from .sub.c import g\n    import p.d\n    import numpy\n"
    assert imports_of(src, "p.a", False, known) == {"p.b", "p.sub.c", "p.d"}
    # in a package's __init__, "." is the package itself: .c is p.sub.c; ".." is p (x is a name in it)
    assert imports_of("from .c import g\nfrom .. import x\n", "p.sub", True, known) == {"p.sub.c", "p"}
    graph = {"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": {"p.a"}, "p.d": {"p.a"}, "p.e": {"p.f"}, "p.f": {"p.e"}}
    assert cycles(graph) == [["p.a", "p.b", "p.c", "p.a"], ["p.e", "p.f", "p.e"]]
    assert cycles({"p.a": {"p.b"}, "p.b": set()}) == []


def test_at_most_two_loose_top_level_modules():
    loose = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem not in TOP_LEVEL)
    assert len(loose) <= MAX_LOOSE, f"loose modules beside {sorted(TOP_LEVEL)}: {loose}; move them into a stage"

