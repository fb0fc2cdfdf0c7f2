"""The package's import graph has no cycle, counting every import statement (function-level ones
too), the parent packages an import runs first, and the CLI's discovery of every verb module; and
no stage (subpackage) imports back from a stage that imports it, even where no module cycle exists."""

from __future__ import annotations

import ast
from pathlib import Path

import travkan_codegen

ROOT = Path(travkan_codegen.__file__).resolve().parent
PACKAGE = ROOT.name


def modules() -> dict[str, tuple[Path, bool]]:
    """{dotted name: (file, is a package)} for every .py file of the package."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def imported_names(name: str, is_package: bool, node: ast.Import | ast.ImportFrom) -> list[str]:
    """Absolute names an import statement may load: the module and, for ``from``, each name in it."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = name.split(".") if is_package else name.split(".")[:-1]
    if node.level:
        base = base[: len(base) - (node.level - 1)]
        prefix = ".".join(base + ([node.module] if node.module else []))
    else:
        prefix = node.module or ""
    return [prefix] + [f"{prefix}.{alias.name}" for alias in node.names]


def import_graph() -> dict[str, set[str]]:
    mods = modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, (path, is_package) in mods.items():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for target in imported_names(name, is_package, node):
                parts = target.split(".")
                for i in range(1, len(parts) + 1):  # importing a.b.c runs a and a.b first
                    dep = ".".join(parts[:i])
                    if dep in mods and dep != name and not name.startswith(dep + "."):
                        graph[name].add(dep)
    graph[f"{PACKAGE}.cli"] |= {m for m in mods if m.startswith(f"{PACKAGE}.commands.")}  # importlib discovery
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                group = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    group.append(w)
                    if w == v:
                        break
                if len(group) > 1:
                    found.append(sorted(group))
    return found


def test_no_import_cycles():
    graph = import_graph()
    assert len(graph) > 50 and graph[f"{PACKAGE}.model.checkpoint"]  # the walk saw the package
    found = cycles(graph)
    assert not found, "\n".join(" <-> ".join(group) for group in found)


def test_cycle_finder_sees_function_level_and_discovery_edges():
    """The checks above would catch a checkpoint <-> baselines style cycle and a verb importing cli."""
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    graph = import_graph()
    cli = f"{PACKAGE}.cli"
    assert f"{PACKAGE}.commands.demo" in graph[cli]
    assert not any(cli in graph[m] for m in graph if m.startswith(f"{PACKAGE}.commands."))
    graph[f"{PACKAGE}.commands.demo"].add(cli)  # what a function-level ``from ..cli import main`` adds
    assert cycles(graph) == [sorted([cli, f"{PACKAGE}.commands.demo"])]


def stage_of(module: str) -> str:
    """A module's stage: its subpackage (travkan_codegen.ir), or the module itself at the top level."""
    return ".".join(module.split(".")[:2])


def stage_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The module graph with every stage's modules merged into one node."""
    out: dict[str, set[str]] = {}
    for module, deps in graph.items():
        stage = stage_of(module)
        out.setdefault(stage, set()).update(stage_of(d) for d in deps if stage_of(d) != stage)
    return out


def test_no_stage_imports_back():
    stages = stage_graph(import_graph())
    assert {f"{PACKAGE}.ir", f"{PACKAGE}.model"} <= stages[f"{PACKAGE}.symbolic"]  # the walk saw the stages
    found = cycles(stages)
    assert not found, "\n".join(" <-> ".join(group) for group in found)


def test_stage_check_sees_a_two_way_import_without_a_module_cycle():
    """model.deployment reading a bound from ir.expr while ir.lowering reads model.deployment: no module
    cycle, but model and ir would import each other."""
    graph = import_graph()
    graph[f"{PACKAGE}.model.deployment"] |= {f"{PACKAGE}.ir", f"{PACKAGE}.ir.expr"}
    assert not cycles(graph)
    assert cycles(stage_graph(graph)) == [[f"{PACKAGE}.ir", f"{PACKAGE}.model"]]
