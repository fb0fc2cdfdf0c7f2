"""Library code is free of the CLI: outside commands/ and cli.py no module sees argparse or spells a
flag of a verb, and a refusal names the parameter by its Python name, which only the CLI turns into
the flag, read off its own parsers."""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

import pytest

import travkan_codegen as tk
from travkan_codegen.cli import build_parser, main
from travkan_codegen.commands import flag_spelling
from travkan_codegen.errors import InputError, param, spelled

PACKAGE = Path(tk.__file__).parent
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
# a string quoting another program's command line may carry that program's flags
OTHER_PROGRAM = re.compile(r"firmware_check\.sh|pytest|benchmark")
MAX_DASH_LITERALS = 5  # the target: at most five "--..." literals outside them (other tools' argv)


def library_modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py")
                  if "commands" not in p.relative_to(PACKAGE).parts and p.name != "cli.py")


def verb_flags() -> set[str]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {o for verb in sub.choices.values() for a in verb._actions for o in a.option_strings
            if o.startswith("--")} - {"--help"}


def strings(tree: ast.AST):
    """(string constant, whether it is a docstring) for every str constant, f-string parts included."""
    docs = {id(node.body[0].value) for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and node.body and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node, id(node) in docs


def test_no_library_module_imports_argparse_or_reads_a_namespace():
    bad = []
    for path in library_modules():
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            if any(n.split(".")[0] == "argparse" for n in names):
                bad.append(f"{path.relative_to(PACKAGE)}:{node.lineno} imports argparse")
            if isinstance(node, (ast.Name, ast.Attribute)) and (getattr(node, "id", None) == "Namespace"
                                                                or getattr(node, "attr", None) == "Namespace"):
                bad.append(f"{path.relative_to(PACKAGE)}:{node.lineno} names Namespace")
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "args":
                bad.append(f"{path.relative_to(PACKAGE)}:{node.lineno} reads args.{node.attr}")
    assert not bad, bad


def test_no_library_string_spells_a_flag_of_a_verb():
    flags, bad = verb_flags(), []
    assert {"--max-auc-drop", "--intensity-scale", "--out"} <= flags  # the check sees the verbs' flags
    for path in library_modules():
        for node, _ in strings(ast.parse(path.read_text())):
            spelled_flags = set(FLAG.findall(node.value)) & flags
            if spelled_flags and not OTHER_PROGRAM.search(node.value):
                bad.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {sorted(spelled_flags)}")
    assert not bad, bad


def test_at_most_five_dash_literals_outside_the_commands():
    found = [f"{path.relative_to(PACKAGE)}:{node.lineno} {node.value[:60]!r}"
             for path in library_modules() for node, doc in strings(ast.parse(path.read_text()))
             if not doc and FLAG.search(node.value)]
    assert len(found) <= MAX_DASH_LITERALS, found


def test_the_cli_spells_each_parameter_by_the_flag_its_parser_declares():
    parser = build_parser()
    names = flag_spelling(parser, "symbolic")
    assert names["max_auc_drop"] == "--max-auc-drop" and names["model"] == "--model"
    assert names["intensity_scale"] == "--intensity-scale"  # another verb's flag, for a remedy naming it
    assert "X" not in names  # an API-only parameter keeps its name
    with spelled(names):
        assert param("max_auc_drop") == "--max-auc-drop" and param("X") == "X"
    assert param("max_auc_drop") == "max_auc_drop"


def test_a_deep_module_names_the_parameter_and_the_cli_the_flag(tmp_path, capsys):
    from travkan_codegen.model.training import load_config

    missing = tmp_path / "missing.toml"
    with pytest.raises(InputError, match=f"^config {re.escape(str(missing))}: "):
        load_config(missing)
    table = tmp_path / "t.npz"
    assert main(["train", "--train", str(table), "--val", str(table), "--config", str(missing),
                 "--out", str(tmp_path / "m.pt"), "--quiet"]) == 2
    assert capsys.readouterr().err == f"travkan-codegen: error: --config {missing}: no such file\n"
