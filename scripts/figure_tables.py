"""The feature tables the figure scripts measure on, built where absent (their folders are build outputs):
the default model's simulated scans (train/make_default.sh's first two steps, into build/default-model)
and the shared SemanticKITTI frames. Imported by scripts/safety_figures.py and scripts/fixed_figures.py.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CLI = [str(REPO / ".venv" / "bin" / "travkan-codegen")]
SHARED = REPO.parent / "shared" / "data"
DEFAULT_MODEL_TABLES = REPO / "build" / "default-model"


def run(*argv: str) -> None:
    """One travkan-codegen command, quiet; a failure stops the script."""
    subprocess.run([*CLI, *argv, "--quiet"], check=True)


def default_sim_test() -> Path:
    """The default model's simulated test split (seed 1, sequence 08: sim_test.npz)."""
    sim = DEFAULT_MODEL_TABLES
    if not (sim / "sim_test.npz").is_file():
        run("simulate", "--out", str(sim / "scans"), "--scans", "30", "--sequences", "00,08", "--seed", "1")
        run("features", "--dataset", "semantickitti", "--root", str(sim / "scans"), "--split", "kitti", "--out",
            str(sim / "sim.npz"), "--jobs", "2")
    return sim / "sim_test.npz"


def shared_kitti(out: Path, *extra: str) -> Path | None:
    """The shared SemanticKITTI frames' table at ``out`` (``extra``: more `features` flags); None where
    ../shared/data has none."""
    if not (SHARED / "semantickitti").is_dir():
        return None
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        run("features", "--dataset", "semantickitti", "--root", str(SHARED / "semantickitti"), *extra, "--out", str(out))
    return out
