"""``travkan-codegen report --quick``: every section is produced from the stage APIs on tiny data."""

from __future__ import annotations

import importlib.util
import json
from dataclasses import replace
from pathlib import Path

from travkan_codegen.cli import main
from travkan_codegen.evaluation.firmware import board_table, read_firmware_json
from travkan_codegen.evaluation.results import (
    PEER_KEYS,
    Split,
    metric_lines,
    quick_plan,
    ratio_lines,
    recipe_lines,
    travkan_rows,
)
from travkan_codegen.evaluation.runners import LABELS

PEER_PACKAGES = {"tl2cgen_xgboost": ("tl2cgen", "treelite"), "emlearn_mlp": ("emlearn",)}
INSTALLED = {k: all(importlib.util.find_spec(p) for p in ps) for k, ps in PEER_PACKAGES.items()}


def _fake_bench(path):
    benches = [{"group": "per-frame", "name": f"test_per_frame[{m}]", "param": m,
                "extra_info": {"model": m, "torch_threads": 1, "blas_threads": [1], "omp_num_threads": "1",
                               "cpu_affinity": [0], "compiler": "gcc", "c_flags": "-O2"},
                "stats": {"median": t, "iqr": t / 10, "min": t * 0.9, "rounds": 5}}
               for m, t in (("xgboost", 0.05), ("lite_c", 2e-5), ("spline_c", 1e-3), ("pykan", 0.14),
                            ("tl2cgen_xgboost", 1e-4), ("emlearn_mlp", 4e-4))]
    path.write_text(json.dumps({"machine_info": {"cpu": {"brand_raw": "Test CPU"}, "system": "Linux",
                                                 "python_version": "3.11"}, "benchmarks": benches}))


def _table(section: str) -> dict[str, list[str]]:
    """The body rows of the first Markdown table in ``section``: first cell -> the other cells."""
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    return {cells[0]: cells[1:] for cells in ([c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:])}


def _fake_firmware(path: Path) -> None:
    """The shape of `firmware_check.sh --only cortex-m --json`: a scan run and a Lite run per board."""
    runs = []
    for board, core, frame in (("mps2-an386", "Cortex-M4F", 44_358_480), ("mps2-an385", "Cortex-M3", 925_172_120)):
        runs.append({"board": board, "core": core, "artifact": "travkan_features", "bench": "scan", "selftest": "pass",
                     "frame_instructions": frame, "features_instructions": frame // 2, "points": 124_668,
                     "valid_cells": 3_361, "flash": 23_981, "ram_workspace": 797_168, "ram_points": 1_994_688,
                     "instructions_per_cell": frame / 3_361, "equal_host": True, "bits_equal_host": True,
                     "scan": "000000.bin", "model": "travkan_lite"})
        runs.append({"board": board, "core": core, "artifact": "travkan_lite", "bench": "model", "selftest": "pass",
                     "instructions_per_cell": 2_831.7, "cells": 3_361, "flash": 10_476, "equal_host": True,
                     "bits_equal_host": False})
    path.write_text(json.dumps({"format": "travkan-codegen/firmware-check/1", "ok": True, "cortex_m": runs}))


def test_report_quick_writes_every_section(tmp_path, capsys):
    bench, firmware = tmp_path / "bench.json", tmp_path / "fw.json"
    _fake_bench(bench)
    _fake_firmware(firmware)
    out = tmp_path / "RESULTS.md"
    assert main(["report", "--quick", "--quiet", "--out", str(out), "--bench-json", str(bench),
                 "--firmware-json", str(firmware)]) == 0
    text = out.read_text()
    for heading in ("## 1. Metrics on simulated scans", "## 2. Metrics on real scans", "## 3. Complexity",
                    "## 4. Ablations", "### Hidden width x initial grid", "### Feature groups",
                    "## 5. Benchmark suite", "## 6. Microcontrollers"):
        assert heading in text
    boards = _table(text.split("## 6.")[1])
    assert list(boards) == ["mps2-an386 (Cortex-M4F)", "mps2-an385 (Cortex-M3)"]
    assert boards["mps2-an386 (Cortex-M4F)"][:3] == ["44.4 M", "22.2 M (178 a point)", "2,832"]
    assert boards["mps2-an385 (Cortex-M3)"][-2:] == ["797,168 + 1,994,688 B", "every bit"]
    assert "do not edit by hand" in text
    plan = quick_plan()
    kan = travkan_rows(plan)
    section1 = text.split("## 1.")[1].split("## 2.")[0]
    sim = _table(section1)
    peer_rows = [LABELS[k] for k in PEER_KEYS if INSTALLED[k]]
    assert list(sim) == [r for pair in kan.values() for r in pair] + ["MLP", "MLP++", "Transformer", "P-SVM",
                                                                       "XGBoost"] + peer_rows
    for label, cells in sim.items():  # five metrics, each a percentage that was computed
        assert len(cells) == 5 and all(0.0 <= float(c) <= 100.0 for c in cells), (label, cells)
    if INSTALLED["tl2cgen_xgboost"]:  # the tl2cgen C of the early-stopped forest ranks the cells as xgboost does
        assert sim[LABELS["tl2cgen_xgboost"]][3] == sim["XGBoost"][3]
    for k in PEER_KEYS:
        assert (f"- {LABELS[k]}: not measured (" in section1) != INSTALLED[k]
    assert "ROC AUC drop" in section1 and "balanced-accuracy drop" in section1

    complexity = text.split("## 3.")[1].split("## 4.")[0]
    rows = _table(complexity)
    labels = [label for name, label in LABELS.items() if not (name == "lite_paper_c" and plan.one_recipe)]
    labels[labels.index(LABELS["xgboost"])] = f"XGBoost {plan.xgb_timing_trees}x6 (xgboost predict)"
    assert list(rows) == labels
    # every row is measured here; only the optional peers may be skipped, and then they say why
    skippable = {LABELS[k] for k in PEER_KEYS if not INSTALLED[k]} | (
        set() if importlib.util.find_spec("kan") else {LABELS["pykan"]})
    for label, (params, _size, median, _iqr, bal, auc, note) in rows.items():
        if label in skippable:
            assert median == "—" and note.startswith("skipped: ") and "pip install" in note, (label, note)
        else:
            assert median != "—", f"{label}: not measured ({note})"
            assert int(params.replace(",", "")) > 0 and float(median) > 0.0, (label, params, median)
            assert 0.0 <= float(bal) <= 100.0 and 0.0 <= float(auc) <= 100.0, (label, bal, auc)
    lite_row = kan["travkan"][1]
    assert rows[LABELS["lite_c"]][4:6] == [sim[lite_row][0], sim[lite_row][3]]  # bal. acc., ROC AUC of section 1
    for k in PEER_KEYS:
        if INSTALLED[k]:
            assert rows[LABELS[k]][4:6] == [sim[LABELS[k]][0], sim[LABELS[k]][3]]
    forest = rows[f"XGBoost {plan.xgb_timing_trees}x6 (xgboost predict)"]
    assert forest[-1].startswith(f"{plan.xgb_timing_trees} trees (early stopping off), ")
    for target in ("than TravKAN exact-spline C per frame (target >= 8x", f"than XGBoost {plan.xgb_timing_trees}x6 "
                   "(xgboost predict) per frame (target >= 1000x", "than TravKAN in pykan 0.2.8"):
        assert target in complexity

    bench_section = text.split("## 5.")[1]
    assert "Test CPU" in bench_section and "test_per_frame[lite_c]" in bench_section
    for line in ("TravKAN-Lite C is 2,500x faster than XGBoost 3000x6 (xgboost predict) per frame (target >= 1000x: met)",
                 "TravKAN-Lite C is 50x faster than TravKAN exact-spline C per frame (target >= 8x: met)",
                 "TravKAN-Lite C is 5.00x faster than XGBoost as tl2cgen C per frame (target >= 10x: NOT met)",
                 "TravKAN-Lite C is 20x faster than MLP as emlearn C per frame (target >= 10x: met)",
                 "TravKAN exact-spline C is 140x faster than TravKAN in pykan 0.2.8"):
        assert line in bench_section
    assert text.count("| 2 | 4 |") == 1 and "| geom | 22 |" in text


def test_two_recipes_get_two_rows_and_the_lites_are_judged_against_the_paper():
    plan = quick_plan()
    plan = replace(plan, travkan=replace(plan.travkan_paper, seed=7, grid_eps=0.5))
    assert not plan.one_recipe
    kan = travkan_rows(plan)
    assert list(kan) == ["travkan_paper", "travkan"]
    metrics = lambda bal, auc: {"bal_acc": bal, "miou": 0.0, "f1": 0.0, "roc_auc": auc, "pr_auc": 0.0}  # noqa: E731
    rows = {kan["travkan_paper"][0]: metrics(95.0, 99.0), kan["travkan_paper"][1]: metrics(94.5, 98.8),
            kan["travkan"][0]: metrics(95.2, 99.1), kan["travkan"][1]: metrics(93.0, 98.0), "XGBoost": metrics(95.5, 99.3)}
    split = Split({}, {}, {}, {"emlearn_mlp": "emlearn not installed (optional peer: ...)"}, rows)
    lines = metric_lines(split, plan)
    assert "- TravKAN (paper protocol) ROC AUC minus XGBoost ROC AUC: -0.3 points (target >= -0.5: met)." in lines
    assert ("- TravKAN-Lite (paper protocol, C) against TravKAN (paper protocol): ROC AUC drop +0.2 points, "
            "balanced-accuracy drop +0.5 points (targets <= 0.5 and <= 1.0: met).") in lines
    assert ("- TravKAN-Lite (default recipe, C) against TravKAN (paper protocol): ROC AUC drop +1.0 points, "
            "balanced-accuracy drop +2.0 points (targets <= 0.5 and <= 1.0: NOT met).") in lines
    assert "- MLP as emlearn C: not measured (emlearn not installed (optional peer: ...))." in lines
    split.models = {"transformer": type("T", (), {"d_model": 16})(), "xgboost": type("X", (), {"n_trees": 7})(),
                    "psvm": type("P", (), {"n_support_vectors": lambda self: [1, 2, 3]})()}
    recipes = recipe_lines(plan, split)
    assert recipes[0].startswith("- TravKAN (paper protocol) (travkan.toml) [d, 4, 2]")
    assert recipes[1].startswith("- TravKAN (default recipe) (") and recipes[1].endswith(
        "beside the paper's protocol: grid_eps = 0.5, seed = 7.")


def test_ratio_lines_say_slower_and_missing_rows():
    rows = [{"name": "lite_c", "median_ms": 2.0}, {"name": "spline_c", "median_ms": 1.0},
            {"name": "emlearn_mlp", "median_ms": None}]
    lines = ratio_lines(rows)
    assert "- TravKAN-Lite C is 2.00x slower than TravKAN exact-spline C per frame (target >= 8x: NOT met)." in lines
    assert "- TravKAN-Lite C vs MLP as emlearn C: not measured in this run (a row is missing)." in lines
    assert len(lines) == 6


def test_report_bad_bench_json_fails_first(tmp_path, capsys):
    bad = tmp_path / "b.json"
    bad.write_text("[1, 2]")
    out = tmp_path / "R.md"
    assert main(["report", "--quick", "--out", str(out), "--bench-json", str(bad)]) == 2
    assert "--bench-json" in capsys.readouterr().err and not out.exists()


def test_board_table_adds_the_fixed_point_model_where_it_ran(tmp_path):
    """A fixed-point model's bench (firmware_check's "fixed" runs) gets its own column, board by board."""
    path = tmp_path / "fw.json"
    _fake_firmware(path)
    data = json.loads(path.read_text())
    assert "integer only" not in board_table(data["cortex_m"])  # no fixed run: the table as before
    data["cortex_m"].append({"board": "mps2-an385", "core": "Cortex-M3", "artifact": "travkan_lite_fixed",
                             "bench": "fixed", "selftest": "pass", "instructions_per_cell": 2_893.4, "cells": 3_361,
                             "flash": 18_607, "equal_host": True, "bits_equal_host": True})
    path.write_text(json.dumps(data))
    boards = _table(board_table(read_firmware_json(path)))
    assert boards["mps2-an385 (Cortex-M3)"][2:4] == ["2,832", "2,893"]
    assert boards["mps2-an386 (Cortex-M4F)"][2:4] == ["2,832", "-"]  # no fixed run on that board
    assert all(len(cells) == 7 for cells in boards.values())


def test_report_bad_firmware_json_fails_first(tmp_path, capsys):
    out = tmp_path / "R.md"
    for text in ("[1, 2]", '{"format": "travkan-codegen/firmware-check/1", "cortex_m": [{"board": 1}]}', "{"):
        bad = tmp_path / "f.json"
        bad.write_text(text)
        assert main(["report", "--quick", "--out", str(out), "--firmware-json", str(bad)]) == 2
        assert "--firmware-json" in capsys.readouterr().err and not out.exists()
