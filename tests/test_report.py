"""``travkan-codegen report --quick``: every section is produced from the stage APIs on tiny data."""

from __future__ import annotations

import importlib.util
import json

from travkan_codegen.cli import main
from travkan_codegen.evaluation.runners import LABELS


def _fake_bench(path):
    benches = [{"group": "per-frame", "name": f"test_per_frame[{m}]", "param": m,
                "extra_info": {"model": m, "torch_threads": 1, "blas_threads": [1], "omp_num_threads": "1",
                               "cpu_affinity": [0], "compiler": "gcc", "c_flags": "-O2"},
                "stats": {"median": t, "iqr": t / 10, "min": t * 0.9, "rounds": 5}}
               for m, t in (("xgboost", 0.05), ("lite_c", 2e-5), ("spline_c", 1e-3), ("pykan", 0.14))]
    path.write_text(json.dumps({"machine_info": {"cpu": {"brand_raw": "Test CPU"}, "system": "Linux",
                                                 "python_version": "3.11"}, "benchmarks": benches}))


def _table(section: str) -> dict[str, list[str]]:
    """The body rows of the first Markdown table in ``section``: first cell -> the other cells."""
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    return {cells[0]: cells[1:] for cells in ([c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:])}


def test_report_quick_writes_every_section(tmp_path, capsys):
    bench = tmp_path / "bench.json"
    _fake_bench(bench)
    out = tmp_path / "RESULTS.md"
    assert main(["report", "--quick", "--quiet", "--out", str(out), "--bench-json", str(bench)]) == 0
    text = out.read_text()
    for heading in ("## 1. Metrics on simulated scans", "## 2. Metrics on real scans", "## 3. Complexity",
                    "## 4. Ablations", "### Hidden width x initial grid", "### Feature groups",
                    "## 5. Benchmark suite"):
        assert heading in text
    assert "do not edit by hand" in text
    sim = _table(text.split("## 1.")[1].split("## 2.")[0])
    assert list(sim) == ["TravKAN", "TravKAN-Lite (C)", "MLP", "MLP++", "Transformer", "P-SVM", "XGBoost"]
    for label, cells in sim.items():  # five metrics, each a percentage that was computed
        assert len(cells) == 5 and all(0.0 <= float(c) <= 100.0 for c in cells), (label, cells)
    complexity = text.split("## 3.")[1].split("## 4.")[0]
    rows = _table(complexity)
    assert list(rows) == list(LABELS.values())
    # every row is measured here; only the optional pykan peer may be skipped, and then it says why
    skippable = set() if importlib.util.find_spec("kan") else {LABELS["pykan"]}
    for label, (params, _size, median, _iqr, note) in rows.items():
        if label in skippable:
            assert median == "—" and note.startswith("skipped: "), (label, note)
        else:
            assert median != "—", f"{label}: not measured ({note})"
            assert int(params.replace(",", "")) > 0 and float(median) > 0.0, (label, params, median)
    assert "TravKAN-Lite C is " in complexity and "TravKAN exact-spline C is " in complexity  # both timed here
    assert "not measured in this run" not in complexity or skippable
    bench_section = text.split("## 5.")[1]
    assert "Test CPU" in bench_section and "test_per_frame[lite_c]" in bench_section
    assert "TravKAN-Lite C is 2,500x faster than XGBoost per frame (target >= 1000x: met)" in bench_section
    assert "TravKAN exact-spline C is 140x faster than TravKAN in pykan 0.2.8" in bench_section
    assert text.count("| 2 | 4 |") == 1 and "| geom | 22 |" in text


def test_report_bad_bench_json_fails_first(tmp_path, capsys):
    bad = tmp_path / "b.json"
    bad.write_text("[1, 2]")
    out = tmp_path / "R.md"
    assert main(["report", "--quick", "--out", str(out), "--bench-json", str(bad)]) == 2
    assert "--bench-json" in capsys.readouterr().err and not out.exists()
