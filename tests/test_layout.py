"""The package's shape and its description: few loose modules beside the entry points, every module
mapped to its stage in docs/architecture.md, no doc naming a module path that does not exist, no
issue-tracker numbers in code or docs (import cycles: test_import_graph.py)."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "travkan_codegen"
TOP_LEVEL = {"__init__", "__main__", "cli", "errors", "atomic"}  # the entry points and shared plumbing
MAX_LOOSE = 2


def test_at_most_two_loose_top_level_modules():
    loose = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem not in TOP_LEVEL)
    assert len(loose) <= MAX_LOOSE, f"loose modules beside {sorted(TOP_LEVEL)}: {loose}; move them into a stage"


DOCS = [*sorted((REPO / "docs").glob("*.md")), REPO / "README.md", REPO / "examples" / "firmware" / "README.md"]
SOURCE_DIRS = ("travkan_codegen", "tests", "scripts", "train", "examples", "templates", ".ci")
PY_PATH = re.compile(r"(?<![\w./-])((?:[\w-]+/)*[a-z_][\w-]*\.py)(?!\.?\w)")  # NAME.py placeholders start upper-case


def test_module_paths_in_docs_exist():
    """A .py path a doc names is a file of the checkout: `data/features.py`, not a module that moved."""
    files = [p.relative_to(REPO).as_posix() for d in (*SOURCE_DIRS, "generated") for p in (REPO / d).rglob("*.py")]
    names = {f.rsplit("/", 1)[-1] for f in files}
    stale = []
    for doc in DOCS:
        for m in PY_PATH.finditer(doc.read_text()):
            path = m.group(1)
            ok = any(f == path or f.endswith("/" + path) for f in files) if "/" in path else path in names
            if not ok:
                stale.append(f"{doc.relative_to(REPO)}: {path}")
    assert not stale, "paths that name no file:\n" + "\n".join(stale)


def _module_table_script():
    spec = importlib.util.spec_from_file_location("module_table", REPO / "scripts" / "module_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_architecture_doc_lists_every_module_under_its_stage():
    """docs/architecture.md's module table names every module of the tree, each under its stage."""
    mt = _module_table_script()
    text = (REPO / "docs" / "architecture.md").read_text()
    assert mt.BEGIN in text and mt.END in text, "docs/architecture.md has no module table (module_table.py --write)"
    rows = [ln for ln in text.split(mt.BEGIN)[1].split(mt.END)[0].splitlines() if ln.startswith("|")][2:]
    listed = {}
    for row in rows:
        stage, module = (c.strip() for c in row.strip("|").split("|")[:2])
        listed[module.strip("`")] = stage
    want = {path: stage for stage, path, _ in mt.modules()}
    missing, extra = sorted(set(want) - set(listed)), sorted(set(listed) - set(want))
    assert not missing and not extra, (f"not in the table: {missing}; in the table, not in the tree: {extra} "
                                       "(python scripts/module_table.py --write)")
    wrong = {m: (listed[m], want[m]) for m in want if listed[m] != want[m]}
    assert not wrong, f"listed under the wrong stage (listed, actual): {wrong}"
    unordered = set(want.values()) - set(mt.STAGES)
    assert not unordered, f"stage folders missing from scripts/module_table.py's STAGES: {sorted(unordered)}"


ISSUE_REF = re.compile(r"\bissues? #?(?:\d+|[A-Z])\b", re.IGNORECASE)


def test_no_issue_numbers_in_code_or_docs():
    """Comments and docs say what and why; an issue tracker's numbers mean nothing to a reader."""
    suffixes = {".py", ".j2", ".c", ".h", ".toml", ".sh", ".md", ""}
    texts = [*DOCS, REPO / "pyproject.toml", REPO / "Makefile"]
    for d in SOURCE_DIRS:  # generated/ is emitted text, checked against the templates
        texts += [p for p in (REPO / d).rglob("*") if p.is_file() and p.suffix in suffixes]
    found = [f"{p.relative_to(REPO)}: {m.group(0)}" for p in texts
             for m in ISSUE_REF.finditer(p.read_text(errors="ignore"))]
    assert not found, "\n".join(found)


def test_readme_formula_block_is_explain_of_the_manifest_it_names():
    """The README's formula block is what scripts/readme_formula.py writes for the manifest its first
    line names (make default-model rewrites it from train/default/lite.json)."""
    spec = importlib.util.spec_from_file_location("readme_formula", REPO / "scripts" / "readme_formula.py")
    rf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rf)
    text = (REPO / "README.md").read_text()
    assert text.count(rf.BEGIN) == 1 and text.count(rf.END) == 1, "README.md needs one formula block"
    shown = text[text.index(rf.BEGIN):text.index(rf.END) + len(rf.END) + 1]
    lite = re.search(r"explain --lite (\S+)`", shown).group(1)
    if not (REPO / lite).is_file():
        pytest.skip(f"the README's formula block shows {lite}, not in this checkout (make default-model rewrites it)")
    assert shown == rf.block(lite), "README formula block is stale (python scripts/readme_formula.py --write)"
    assert rf.replaced(text, shown) == text
