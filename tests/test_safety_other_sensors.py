"""The default Lite against its parent on scans of sensors it was not trained on (the out-of-domain targets,
tested where they hold; docs/symbolic.md "Out of domain" has the figures and what is missed), through
the artifacts users run: the `features` command and the generated NumPy modules, each model at its
own threshold under the exported out-of-domain policy.

- Simulated Ouster OS-128 scans (labelled; seed 11, which no recipe trains on): the Lite says go on
  truly untraversable cells at most 1 point more often than its parent, and where it says go and
  its parent stop, the cell is truly untraversable on at most 1 % of all cells.
- The shared Ouster recordings (unlabelled; another channel at another scale): the Lite says go
  where its parent says stop on at most 1 % of the cells under the default policy "unknown", and it
  is that policy which holds the bound ("decide" would not).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from travkan_codegen.cli import main
from travkan_codegen.data.table import load_table

GENERATED = Path(__file__).resolve().parents[1] / "generated"
HAVE_OUSTER = importlib.util.find_spec("ouster") is not None and importlib.util.find_spec("ouster.sdk") is not None


def generated(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, GENERATED / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def table(argv: list[str], out: Path):
    assert main(["features", *argv, "--out", str(out), "--quiet"]) == 0
    return load_table(out)


@pytest.fixture(scope="module")
def models() -> tuple[ModuleType, ModuleType]:
    """(Lite, parent) as exported: generated/travkan_lite.py and generated/travkan_spline.py."""
    return generated("travkan_lite"), generated("travkan_spline")


def test_on_simulated_os128_scans_the_lite_is_no_less_safe_than_its_parent(tmp_path, models):
    lite, parent = models
    assert main(["simulate", "--out", str(tmp_path / "os128"), "--scans", "3", "--sequences", "00",
                 "--sensor", "os128", "--seed", "11", "--quiet"]) == 0
    t = table(["--dataset", "kitti5", "--root", str(tmp_path / "os128"), "--features", "geom+remission"],
              tmp_path / "os128.npz")
    lite_go, parent_go = lite.predict(t.X), parent.predict(t.X)
    stop = t.y == 0
    assert stop.sum() > 500 and (lite_go & ~parent_go).any()
    false_go_lite, false_go_parent = 100 * lite_go[stop].mean(), 100 * parent_go[stop].mean()
    assert false_go_lite <= false_go_parent + 1.0, (false_go_lite, false_go_parent)
    assert 100 * (lite_go & ~parent_go & stop).mean() <= 1.0


@pytest.mark.skipif(not HAVE_OUSTER, reason="ouster-sdk not installed (optional extra [ouster])")
def test_on_the_shared_ouster_recordings_the_unknown_policy_holds_the_bound(shared_data, tmp_path, models,
                                                                           monkeypatch):
    lite, parent = models
    t = table(["--dataset", "ouster", "--root", str(shared_data / "ouster"), "--unlabelled"], tmp_path / "ouster.npz")
    assert lite.OOD_POLICY == parent.OOD_POLICY == "unknown"
    unsafe = 100 * (lite.predict(t.X) & ~parent.predict(t.X)).mean()
    assert unsafe <= 1.0
    monkeypatch.setattr(lite, "OOD_POLICY", "decide")
    monkeypatch.setattr(parent, "OOD_POLICY", "decide")
    assert 100 * (lite.predict(t.X) & ~parent.predict(t.X)).mean() > max(1.0, unsafe)
