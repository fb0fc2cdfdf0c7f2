"""generated/ is exactly what the exports of train/make_default.sh produce: every committed file,
byte for byte, in this process, in fresh processes under different hash seeds, and from an
installed wheel run outside the checkout."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import site
import subprocess
import sys
from pathlib import Path


from travkan_codegen.cli import main

REPO = Path(__file__).resolve().parents[1]
GENERATED = REPO / "generated"
RECIPE = REPO / "train" / "make_default.sh"


def recipe_exports() -> list[list[str]]:
    """The `travkan-codegen export ...` argument lists of train/make_default.sh, which rebuilds generated/."""
    exports = []
    for line in RECIPE.read_text().replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        if len(words) > 1 and words[0].endswith("travkan-codegen") and words[1] == "export":
            assert "--out" not in words, f"{RECIPE.name}: an export that does not write generated/: {line}"
            exports.append(words[1:])
    return exports


EXPORTS = recipe_exports()
# one process, every export: what each subprocess below runs (argv from the environment, no quoting)
EXPORT_SCRIPT = (
    "import json, os, sys\n"
    "from travkan_codegen.cli import main\n"
    "import travkan_codegen\n"
    "print(travkan_codegen.__file__)\n"
    "for argv in json.loads(os.environ['TK_EXPORTS']):\n"
    "    rc = main(argv + ['--out', os.environ['TK_OUT']])\n"
    "    if rc:\n"
    "        sys.exit(rc)\n"
)


def committed() -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(GENERATED.iterdir())}


def read_dir(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def assert_same_files(got: dict[str, bytes], want: dict[str, bytes], what: str) -> None:
    assert sorted(got) == sorted(want), (
        f"{what}: files {sorted(set(got) - set(want))} only in the export, {sorted(set(want) - set(got))} only in "
        f"generated/ (each committed file must come from an export in {RECIPE.name})")
    stale = [name for name in want if got[name] != want[name]]
    assert not stale, f"{what}: {stale} differ from generated/; re-export (see {RECIPE.name})"


def test_recipe_covers_every_target_form_and_precision():
    def precision(a):
        return a[a.index("--precision") + 1] if "--precision" in a else "float"
    kinds = {(a[a.index("--target") + 1], a[a.index("--form") + 1], precision(a)) for a in EXPORTS}
    assert kinds == {("c", "lite", "float"), ("c", "spline", "float"), ("numpy", "lite", "float"),
                     ("numpy", "spline", "float"), ("c", "lite", "fixed"), ("numpy", "lite", "fixed")}
    assert any("--with-features" in a for a in EXPORTS)


def test_generated_dir_equals_a_fresh_export(tmp_path):
    """Every committed file in generated/ is what the recipe's exports write now, and nothing else."""
    for argv in EXPORTS:
        assert main([*argv, "--out", str(tmp_path)]) == 0, argv
    assert_same_files(read_dir(tmp_path), committed(), "fresh export")


def run_exports(out: Path, env: dict[str, str], cwd: Path, python_flags: tuple[str, ...] = ()) -> subprocess.Popen:
    """Every recipe export in one fresh interpreter, writing ``out``; its first output line names the package used."""
    out.mkdir()
    env = {**env, "TK_EXPORTS": json.dumps(EXPORTS), "TK_OUT": str(out)}
    return subprocess.Popen([sys.executable, *python_flags, "-c", EXPORT_SCRIPT], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(proc: subprocess.Popen) -> str:
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, out + err
    return out.splitlines()[0]


def test_exports_in_two_processes_with_different_hash_seeds_are_byte_identical(tmp_path):
    """Set or dict order that leaks into generated text shows up only across processes."""
    procs = {}
    for seed in ("0", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        procs[seed] = run_exports(tmp_path / f"seed{seed}", env, tmp_path)
    for proc in procs.values():
        finish(proc)
    a, b = read_dir(tmp_path / "seed0"), read_dir(tmp_path / "seed12345")
    assert sorted(a) == sorted(b) and len(a) >= 8
    assert [name for name in a if a[name] != b[name]] == [], "hash-seed dependent output"
    assert_same_files(a, committed(), "PYTHONHASHSEED=0 export")


def test_installed_wheel_exports_generated_from_another_folder(tmp_path):
    """Build the wheel from a clean copy of the checkout, install it into its own folder and export
    there, away from the checkout: templates and the default model must come from the wheel."""
    src = tmp_path / "src"
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".*", "build", "dist", "*.egg-info", "__pycache__",
                                                             "demo-out", "out"))
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(tmp_path / "dist"), str(src)],
                   check=True, capture_output=True, timeout=300)
    (wheel,) = (tmp_path / "dist").glob("travkan_codegen-*.whl")
    target = tmp_path / "installed"
    subprocess.run([*pip, "install", "--no-deps", "--target", str(target), str(wheel)], check=True,
                   capture_output=True, timeout=300)
    assert (target / "bin" / "travkan-codegen").is_file()  # the console script is declared
    work = tmp_path / "elsewhere"
    work.mkdir()
    # -S: no .pth files, so the checkout's editable install is invisible; the environment's
    # site-packages come after the wheel's folder on PYTHONPATH (torch, numpy, jinja2, ...).
    path = os.pathsep.join([str(target), *site.getsitepackages()])
    env = {**os.environ, "PYTHONPATH": path}
    proc = run_exports(work / "generated", env, work, python_flags=("-S",))
    module = Path(finish(proc))
    assert module.is_relative_to(target), f"exported with {module}, not the installed wheel"
    assert_same_files(read_dir(work / "generated"), committed(), "installed wheel")
