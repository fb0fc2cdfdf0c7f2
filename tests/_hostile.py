"""The hostile-input suite's tools: the CLI run as a user runs it, and what a refusal must look like.

``cli(folder, *args)`` runs ``python -m travkan_codegen`` in a subprocess inside ``folder``;
``refused(result, needle, folder, before)`` asserts exit code 2, exactly one output line (the
error, naming the file or argument), no traceback, and no file created, changed or removed in
``folder`` (``before`` = ``tree(folder)`` taken before the run). Small valid inputs for the
verbs come from ``write_model`` (with its Lite: ``write_model_and_lite``), ``write_table`` and
``write_recipe``; ``json_paths`` walks a JSON document for mutation tests.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from irfixtures import lite_ir

from travkan_codegen.data.table import FeatureTable, save_table
from travkan_codegen.model.checkpoint import model_sha256, save_checkpoint
from travkan_codegen.model.kan import TravKAN

ERROR = "travkan-codegen: error: "
TINY_RECIPE = """hidden = 3
batch_size = 256
grid_update_epochs = 1
[[stages]]
grid = 4
epochs = 2
"""


@dataclass
class Result:
    rc: int
    out: str
    err: str

    @property
    def lines(self) -> list[str]:
        return [line for line in (self.out + self.err).splitlines() if line.strip()]


def cli(folder: Path, *args, timeout: float = 300, env: dict[str, str] | None = None) -> Result:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1", **(env or {})}
    proc = subprocess.run([sys.executable, "-m", "travkan_codegen", *map(str, args)], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=timeout)
    return Result(proc.returncode, proc.stdout, proc.stderr)


def tree(folder: Path) -> dict[str, tuple[str, int, float]]:
    """Every entry below ``folder`` (links not followed): kind, size, mtime."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = Path(root) / name
            st = p.lstat()
            kind = "link" if p.is_symlink() else "dir" if p.is_dir() else "file"
            out[str(p.relative_to(folder))] = (kind, st.st_size if kind == "file" else 0, st.st_mtime_ns)
    return out


def refused(r: Result, needle: str, folder: Path | None = None, before: dict | None = None) -> None:
    """Exit 2 with one line naming the problem; nothing else printed; the folder as it was."""
    assert "Traceback" not in r.err, r.err
    assert r.rc == 2, f"rc {r.rc}\n{r.out}\n{r.err}"
    assert len(r.lines) == 1 and r.err.startswith(ERROR), f"not one error line:\n{r.out}{r.err}"
    assert needle in r.err, f"{needle!r} not in {r.err!r}"
    if folder is not None:
        after = tree(folder)
        assert after == before, f"files changed: {sorted(set(after.items()) ^ set(before.items()))}"


def write_model(path: Path, names: list[str] | None = None, hidden: int = 3, seed: int = 0) -> TravKAN:
    torch.manual_seed(seed)
    names = names or [f"f{i}" for i in range(4)]
    model = TravKAN(names, hidden=hidden, grid_size=5, k=3)
    X = torch.randn(300, len(names)) * 2 + 1
    model.set_normalization(X)
    model.update_grids(X)
    save_checkpoint(model, path)
    return model


def write_model_and_lite(folder: Path) -> Path:
    """``folder/model.pt`` and a small Lite manifest ``folder/lite.json`` that names its hash."""
    model = write_model(folder / "model.pt")
    lite_ir(widths=(4, 3, 2), G=5, sha=model_sha256(model)).save(folder / "lite.json")
    return folder


def rewrite_checkpoint(path: Path, meta: dict | None = None, state: dict | None = None) -> None:
    """Change a saved checkpoint's metadata entries and/or tensors (what a hostile file holds)."""
    obj = torch.load(path, weights_only=True)
    if meta:
        obj["meta_json"] = json.dumps({**json.loads(obj["meta_json"]), **meta})
    if state:
        obj["state_dict"].update(state)
    torch.save(obj, path)


def write_table(path: Path, X: np.ndarray | None = None, names: list[str] | None = None, seed: int = 0,
                rows: int = 300, raw: bool = False, **arrays) -> None:
    """A labelled table (y depends on column 0) through save_table, or (``raw`` or any array given by
    keyword) the arrays as they are through np.savez."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(rows, 4)) if X is None else X
    n = X.shape[0]
    names = names or [f"f{i}" for i in range(X.shape[-1] if X.ndim == 2 else 4)]
    signal = X[:, 0] if X.ndim == 2 and X.dtype.kind in "fiu" else np.zeros(n)
    y = (signal + 0.5 * rng.normal(size=n) > 0).astype(np.int8)
    if raw or arrays:
        fields = {"X": X, "y": y, "feature_names": np.asarray(names), "frame_id": np.array(["s0"] * n),
                  "cell_id": np.arange(n, dtype=np.int32), **arrays}
        np.savez(path, **fields)
    else:
        save_table(FeatureTable(X.astype(np.float32), y, names, np.array(["s0"] * n), np.arange(n, dtype=np.int32)),
                   path)


def write_recipe(path: Path, text: str = TINY_RECIPE) -> Path:
    path.write_text(text)
    return path


def write_scans(root: Path, n: int = 2, seed: int = 0, sequences: tuple[str, ...] = ("00",)) -> Path:
    """A SemanticKITTI-layout folder of ``n`` random ground-plane scans with road/wall labels per sequence."""
    rng = np.random.default_rng(seed)
    for seq in sequences:
        for sub in ("velodyne", "labels"):
            (root / "sequences" / seq / sub).mkdir(parents=True, exist_ok=True)
        for i in range(n):
            rho, phi = rng.uniform(3, 40, 40000), rng.uniform(0, 2 * np.pi, 40000)
            wall = rng.random(40000) < 0.2
            z = np.where(wall, rng.uniform(-1.7, 1.0, 40000), -1.73 + 0.02 * rng.normal(size=40000))
            pts = np.stack([rho * np.cos(phi), rho * np.sin(phi), z, rng.random(40000)], axis=1).astype("<f4")
            pts.tofile(root / "sequences" / seq / "velodyne" / f"{i:06d}.bin")
            np.where(wall, 50, 40).astype("<u4").tofile(root / "sequences" / seq / "labels" / f"{i:06d}.label")
    return root


def unwritable(tmp_path: Path) -> Path:
    """A folder nothing can be created in (root ignores permissions, so then a folder of /proc)."""
    if os.geteuid() != 0:
        folder = tmp_path / "readonly"
        folder.mkdir()
        folder.chmod(0o555)
        return folder
    return Path("/proc/self")


def json_paths(node, prefix=()):
    """Every path (a tuple of keys and indices) into a parsed JSON document, its root () first."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from json_paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from json_paths(v, prefix + (i,))


def json_get(node, path):
    for key in path:
        node = node[key]
    return node
