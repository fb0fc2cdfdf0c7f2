"""Figures of the symbolic stage on trained models: what `travkan-codegen symbolic` chooses on the
validation table, and how that Lite does on a held-out test table against its own full model and
against a reference model (the paper-protocol TravKAN), plus its size, Cortex-M4F flash and per-frame
time next to the spline C of the same model.

Each case is MODEL:TABLES_PREFIX, the tables being PREFIX_train.npz, PREFIX_val.npz and PREFIX_test.npz.
`symbolic` runs through the CLI on one core (taskset -c 0, OMP_NUM_THREADS=1); its report is read
back from the manifest, the test figures are recomputed here from the manifest (ir.reference).

    .venv/bin/python scripts/lite_figures.py --reference train/default/model.pt \\
        train/default/model.pt:build/default-model/sim --out build/lite-figures
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path


REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from travkan_codegen.data.table import load_table  # noqa: E402
from travkan_codegen.evaluation import runners  # noqa: E402
from travkan_codegen.ir import reference  # noqa: E402
from travkan_codegen.ir.lowering import ir_from_model  # noqa: E402
from travkan_codegen.ir.manifest import IR  # noqa: E402
from travkan_codegen.model.checkpoint import load_checkpoint  # noqa: E402
from travkan_codegen.symbolic.pipeline import full_margin  # noqa: E402
from travkan_codegen.model.metrics import balanced_accuracy, roc_auc  # noqa: E402

def scores(y, margin) -> tuple[float, float]:
    """(ROC AUC, balanced accuracy at margin > 0), in points."""
    return 100.0 * roc_auc(y, margin), 100.0 * balanced_accuracy(y, margin > 0)


ONE_CORE = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def symbolic(model: Path, prefix: str, out: Path, extra: list[str]) -> dict:
    """The CLI on one core; wall and CPU seconds of the child."""
    argv = ["taskset", "-c", "0"] if shutil.which("taskset") else []
    argv += [sys.executable, "-m", "travkan_codegen.cli", "symbolic", "--model", str(model), "--data",
             f"{prefix}_train.npz", "--val", f"{prefix}_val.npz", "--out", str(out), "--quiet", *extra]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(argv, env={**os.environ, **ONE_CORE}, capture_output=True, text=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 2):
        raise SystemExit(f"symbolic failed: {proc.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"rc": proc.returncode, "wall_s": round(time.perf_counter() - start, 1), "cpu_s": round(cpu, 1),
            "message": proc.stderr.strip() or proc.stdout.strip().splitlines()[-1]}


def frame_ms(ir, frame, rounds: int = 7, calls: int = 50) -> float:
    """Best of ``rounds`` averages of ``calls`` NAME_f32_batch calls over the frame (same process, same core)."""
    fn = runners.c_runner("lite_c" if ir.form == "lite" else "spline_c", ir, frame).fn
    for _ in range(20):
        fn()
    best = float("inf")
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - start) / calls)
    return 1e3 * best


def flash(ir, work: Path) -> int | None:
    """Linked Cortex-M4F flash of NAME_f32_batch with libm (scripts/firmware_check.sh), or None."""
    from travkan_codegen.emit import export

    if shutil.which("arm-none-eabi-gcc") is None:
        return None
    export(ir, "c", "travkan_lite", work)
    subprocess.run(["bash", str(REPO / "scripts" / "firmware_check.sh"), "--only", "m4", "--json",
                   str(work / "fw.json"), str(work / "travkan_lite.c")], capture_output=True, text=True)
    if not (work / "fw.json").is_file():
        return None
    for row in json.loads((work / "fw.json").read_text())["artifacts"]:
        if row["name"] == "travkan_lite":
            return row["summary"].get("flash_fw")
    return None


def case(spec: str, ref_model, out: Path, extra: list[str]) -> dict:
    model_path, prefix = spec.split(":", 1)
    model = load_checkpoint(model_path)
    name = Path(model_path).parent.name + "-" + Path(prefix).name
    lite_path = out / f"{name}.json"
    run = symbolic(Path(model_path), prefix, lite_path, extra)
    row = {"case": spec, **run}
    if run["rc"] != 0:
        return row
    ir = IR.from_json(lite_path)
    test = load_table(f"{prefix}_test.npz")
    y, _ = reference.forward(ir, test.X)
    lite = scores(test.y, y[:, 1] - y[:, 0])  # every model at margin 0, as before the models had their own thresholds
    full = scores(test.y, full_margin(model, test.X))
    paper = scores(test.y, full_margin(ref_model, test.X)) if ref_model is not None else None
    frame = runners.frame_of(test)
    spline_ms, lite_ms = frame_ms(ir_from_model(model), frame), frame_ms(ir, frame)
    rep = ir.report
    row.update({"params": rep["n_params"]["total"], "families": rep["families"], "chosen": rep["chosen"],
                "test_rows": len(test), "test_full": full, "test_lite": lite, "test_reference": paper,
                "test_drop_vs_full": [full[0] - lite[0], full[1] - lite[1]],
                "test_drop_vs_reference": None if paper is None else [paper[0] - lite[0], paper[1] - lite[1]],
                "frame_ms": {"spline_c": spline_ms, "lite_c": lite_ms, "ratio": spline_ms / lite_ms},
                "flash_bytes": flash(ir, out / f"{name}-fw")})
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("cases", nargs="+", help="MODEL:TABLES_PREFIX")
    p.add_argument("--reference", help="the paper-protocol TravKAN of the first case's data (drops against it)")
    p.add_argument("--out", type=Path, default=Path("build/lite-figures"))
    p.add_argument("--symbolic-args", default="", help="extra arguments for symbolic, e.g. '--max-auc-drop 0.25'")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    ref = load_checkpoint(args.reference) if args.reference else None
    rows = [case(c, ref, args.out, args.symbolic_args.split()) for c in args.cases]
    (args.out / "figures.json").write_text(json.dumps(rows, indent=1) + "\n")
    for r in rows:
        print(json.dumps(r))


if __name__ == "__main__":
    main()
