"""Names read from files never reach generated code unescaped, and no verb runs code from a file.

One rule (travkan_codegen/names.py) is applied where a name is first read: tables, checkpoint
metadata, manifests. The renderers of emit/literals.py escape any text on top of it.
"""

from __future__ import annotations

import ast
import json
import shutil
import subprocess

import pytest
from _hostile import cli, refused, rewrite_checkpoint, tree, write_model_and_lite, write_recipe, write_table
from hypothesis import given, settings
from hypothesis import strategies as st
from irfixtures import lite_ir

from travkan_codegen.emit import render
from travkan_codegen.emit.literals import c_comment, c_string, py_string
from travkan_codegen.errors import InputError

PAYLOAD = 'a""";import os;os.system("touch PWNED");"""'
HOSTILE_NAMES = {
    "payload": PAYLOAD,
    "named-escape": "x\\N{BULLET}",
    "trigraph": "a??/",
    "nul": "a\x00b",
    "line-separator": "a\u2028b",
    "newline": "a\nb",
    "comment-close": "a*/b",
    "non-ascii": "h\u00f6he",
    "space": "z max",
    "very-long": "x" * 10000,
    "empty": "",
    "leading-dash": "-x",
}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("names")
    write_model_and_lite(folder)
    return folder


def _manifest_with_names(src, dst, names):
    data = json.loads(src.read_text())
    data["model"]["feature_names"] = names
    dst.write_text(json.dumps(data))


@pytest.mark.parametrize("table", ["t.npz", "shards/s0.npz"])
def test_payload_in_a_training_table_is_refused_by_train(tmp_path, table):
    """A table file, or one shard of a table folder (read for its names before any training)."""
    (tmp_path / "shards").mkdir()
    write_table(tmp_path / table, names=[PAYLOAD, "f1", "f2", "f3"])
    write_recipe(tmp_path / "r.toml")
    train = table.split("/")[0]
    before = tree(tmp_path)
    r = cli(tmp_path, "train", "--train", train, "--val", train, "--out", "m.pt", "--config", "r.toml", "--quiet")
    refused(r, f"--train {table}: feature name 0", tmp_path, before)


def test_payload_in_checkpoint_metadata_is_refused_by_export(tmp_path, files):
    shutil.copy(files / "model.pt", tmp_path / "m.pt")
    rewrite_checkpoint(tmp_path / "m.pt", meta={"feature_names": [PAYLOAD, "f1", "f2", "f3"]})
    before = tree(tmp_path)
    r = cli(tmp_path, "export", "--target", "numpy", "--form", "spline", "--model", "m.pt", "--out", "gen")
    refused(r, "--model m.pt: metadata: feature name 0", tmp_path, before)


def test_payload_in_a_manifest_is_refused_by_verify_and_export(tmp_path, files):
    _manifest_with_names(files / "lite.json", tmp_path / "lite.json", [PAYLOAD, "f1", "f2", "f3"])
    shutil.copy(files / "model.pt", tmp_path / "m.pt")
    before = tree(tmp_path)
    refused(cli(tmp_path, "verify", "--model", "m.pt", "--lite", "lite.json"), "--lite lite.json", tmp_path, before)
    refused(cli(tmp_path, "export", "--target", "numpy", "--lite", "lite.json", "--model", "m.pt", "--out", "g"),
            "feature_names[0]", tmp_path, before)


@pytest.mark.parametrize("kind", sorted(HOSTILE_NAMES))
def test_hostile_feature_name_in_a_manifest_is_one_line(tmp_path, files, kind):
    _manifest_with_names(files / "lite.json", tmp_path / "lite.json", [HOSTILE_NAMES[kind], "f1", "f2", "f3"])
    before = tree(tmp_path)
    r = cli(tmp_path, "export", "--target", "numpy", "--form", "lite", "--lite", "lite.json", "--out", "g")
    refused(r, "model.feature_names[0] is", tmp_path, before)


@pytest.mark.parametrize("names, needle", [(["f0", "f0", "f2", "f3"], "twice"), ([0, "f1", "f2", "f3"], "int 0")])
def test_duplicate_and_non_string_names_are_refused(tmp_path, files, names, needle):
    _manifest_with_names(files / "lite.json", tmp_path / "lite.json", names)
    before = tree(tmp_path)
    refused(cli(tmp_path, "export", "--target", "c", "--lite", "lite.json", "--out", "g"), needle, tmp_path, before)


def test_hostile_name_in_a_table_is_refused_before_training(tmp_path):
    write_table(tmp_path / "t.npz", names=["a\u2028b", "f1", "f2", "f3"])
    before = tree(tmp_path)
    r = cli(tmp_path, "train", "--train", "t.npz", "--val", "t.npz", "--out", "m.pt")
    refused(r, "\\u2028", tmp_path, before)


def test_every_accepted_character_renders_and_compiles(tmp_path):
    """The rule's whole alphabet survives C comments, C strings and Python literals unchanged."""
    names = ["AZaz09_", "a.b:c+d-e", "9lives", "x" * 64]
    ir = lite_ir(widths=(4, 3, 2), G=5, seed=2)
    ir = type(ir)(ir.form, ir.generator, type(ir.model)(ir.model.sha256, tuple(names), ir.model.widths, ir.model.k),
                  ir.normalization, ir.layers, ir.report)
    ns: dict = {}
    exec(compile(render(ir, "numpy", "tk_names")["tk_names.py"], "tk_names.py", "exec"), ns)
    assert list(ns["FEATURE_NAMES"]) == names
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    for fname, text in render(ir, "c", "tk_names").items():
        (tmp_path / fname).write_text(text)
    strict = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wconversion", "-Wdouble-promotion", "-Wtrigraphs"]
    r = subprocess.run(["gcc", *strict, "-fsyntax-only", str(tmp_path / "tk_names.c")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_render_refuses_an_in_memory_ir_with_a_bad_name():
    ir = lite_ir(widths=(4, 3, 2), G=5)
    bad = type(ir)(ir.form, ir.generator, type(ir.model)(ir.model.sha256, (PAYLOAD, "f1", "f2", "f3"),
                                                         ir.model.widths, ir.model.k),
                   ir.normalization, ir.layers, ir.report)
    with pytest.raises(InputError, match="feature_names"):
        render(bad, "numpy", "tk")


@settings(max_examples=3000, deadline=None)
@given(st.text())
def test_py_string_is_one_ascii_literal_of_the_text(text):
    literal = py_string(text)
    assert literal.isascii() and literal.isprintable() and ast.literal_eval(literal) == text


@settings(max_examples=3000, deadline=None)
@given(st.text())
def test_c_comment_cannot_end_the_comment_splice_lines_or_form_trigraphs(text):
    body = c_comment(text)
    assert body.isascii() and body.isprintable()
    assert "*/" not in body and "/*" not in body and "?" not in body and "\\" not in body


@settings(max_examples=3000, deadline=None)
@given(st.text())
def test_c_string_is_one_c_literal_of_the_text(text):
    literal = c_string(text)
    assert literal.isascii() and literal.isprintable() and "??" not in literal
    assert _c_string_value(literal) == text.encode("utf-8", "surrogatepass")


def _c_string_value(literal: str) -> bytes:
    """Decode a C string literal the way a C compiler does (the escapes c_string may write)."""
    assert literal[0] == literal[-1] == '"'
    body, out, i = literal[1:-1], bytearray(), 0
    while i < len(body):
        ch = body[i]
        assert ch != '"', "unescaped quote"
        if ch == "\\":
            nxt = body[i + 1]
            if nxt in "01234567":
                out.append(int(body[i + 1:i + 4], 8))
                i += 4
                continue
            assert nxt in '\\"?', f"unexpected escape \\{nxt}"
            out.append(ord(nxt))
            i += 2
            continue
        out.append(ord(ch))
        i += 1
    return bytes(out)


def test_c_renderers_compile_strictly_on_nasty_text(tmp_path):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    nasty = [PAYLOAD, "??/", "??=??(??)", "a*/b/*c", "x\\", "\u2028\u2029", "\x00\x01\x1b[31m", "\\N{BULLET}", "\"'"]
    lines = [f"/* {c_comment(t)} */\nconst char *s{i} = {c_string(t)};" for i, t in enumerate(nasty)]
    src = tmp_path / "t.c"
    src.write_text("\n".join(lines) + "\n")
    r = subprocess.run(["gcc", "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wtrigraphs", "-Wcomment",
                        "-fsyntax-only", str(src)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
