"""Figures of the integer Lite (docs/fixed-point.md; RESULTS.md): its decisions against the float Lite's, its
formats and its proved bound, and the time of its export.

    .venv/bin/python scripts/fixed_figures.py agreement [--work build/fixed-figures]
    .venv/bin/python scripts/fixed_figures.py formats [--lite train/default/lite.json]
    .venv/bin/python scripts/fixed_figures.py export-time [--runs 3]

``agreement``: generated/travkan_lite_fixed.c (NAME_quantize_f32, then NAME_classify_q_batch) against
generated/travkan_lite.c (NAME_classify_f32_batch), both built through cffi, on the default model's
simulated test scans (train/make_default.sh's first two steps, built into build/default-model where absent)
and, where ../shared/data exists, its three SemanticKITTI frames: decisions equal, ROC AUC of each margin,
the largest |margin difference| against the proved bound, and the share of cells whose fixed margin lies
further than the bound from the threshold (their decision is the real-number model's, proved).
``formats``: the Q formats, terms and kernels the integer model chose (quant/model.py), and its bound.
``export-time``: wall and CPU seconds of ``travkan-codegen export --target c --precision fixed`` of the
default model, in a fresh process (the best of --runs).
"""

from __future__ import annotations

import argparse
import collections
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from figure_tables import CLI, default_sim_test, shared_kitti  # noqa: E402

from travkan_codegen.data.table import load_table  # noqa: E402
from travkan_codegen.ir.manifest import IR  # noqa: E402
from travkan_codegen.model.metrics import roc_auc  # noqa: E402
from travkan_codegen.quant import ops  # noqa: E402
from travkan_codegen.quant.bound import bound  # noqa: E402
from travkan_codegen.quant.model import build  # noqa: E402
from travkan_codegen.verify.fixed_c import build_fixed_c_model  # noqa: E402
from travkan_codegen.verify.model_parity import build_c_model  # noqa: E402

GENERATED = REPO / "generated"


def tables(work: Path) -> dict[str, Path]:
    """name -> feature table, built where absent (the simulated test scans, the shared KITTI frames)."""
    out = {"simulated test scans": default_sim_test()}
    if (kitti := shared_kitti(work / "kitti.npz", "--split", "none")) is not None:
        out["SemanticKITTI frames (shared)"] = kitti
    return out


def agreement(work: Path) -> None:
    flt = build_c_model(GENERATED / "travkan_lite.c", GENERATED / "travkan_lite.h", "travkan_lite")
    fix = build_fixed_c_model(GENERATED / "travkan_lite_fixed.c", GENERATED / "travkan_lite_fixed.h", "travkan_lite_fixed")
    header = (GENERATED / "travkan_lite_fixed.h").read_text()
    out_frac = int(fix.lib.TRAVKAN_LITE_FIXED_OUT_FRAC)
    bound_q = int(fix.lib.TRAVKAN_LITE_FIXED_MARGIN_BOUND_Q)
    threshold_q = int(fix.lib.TRAVKAN_LITE_FIXED_THRESHOLD_Q)
    policy = re.search(r'_OOD_POLICY "(\w+)"', header).group(1)
    print(f"generated/ (--ood {policy}); bound {bound_q / 2.0**out_frac:.4f} (TRAVKAN_LITE_FIXED_MARGIN_BOUND_Q)")
    print("| cells | decisions equal | differ | ROC AUC float / fixed (pt) | max abs margin difference | "
          "beyond the bound from the threshold |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, path in tables(work).items():
        t = load_table(path)
        X = np.ascontiguousarray(t.X, dtype=np.float32)
        go_f, _ = flt.classify(X)
        logits, _ = flt.f32(X)
        m_f = logits[:, 1].astype(np.float64) - logits[:, 0]
        zq, _ = fix.quantize(X)
        go_q, _ = fix.classify(zq)
        mq, _ = fix.q_batch(zq)
        m_q = mq / 2.0**out_frac
        same = go_f == go_q
        auc = "—"
        if t.y is not None and np.unique(t.y).size == 2:
            a_f, a_q = 100 * roc_auc(t.y, m_f), 100 * roc_auc(t.y, m_q)
            auc = f"{a_f:.3f} / {a_q:.3f} ({a_q - a_f:+.4f})"
        proved = 100 * np.mean(np.abs(mq.astype(np.int64) - threshold_q) > bound_q)
        print(f"| {name} ({len(X):,}) | {100 * same.mean():.3f} % | {int((~same).sum())} | {auc} | "
              f"{np.max(np.abs(m_q - m_f)):.2e} | {proved:.2f} % |")


def formats(lite: Path) -> None:
    ir = IR.from_json(lite)
    q = build(ir)
    b = bound(q, ir)
    print(f"inputs Q{q.in_frac} (clip {q.clip_q} codes), margin Q{q.out_frac}, threshold {q.threshold_q} "
          f"({q.threshold_q / 2.0**q.out_frac:.6f})")
    for layer in q.layers:
        wide = sum(t.wide for t in layer.terms)
        kinds = collections.Counter(type(o).__name__ for qi in layer.inputs for o in qi.program.ops)
        fracs = collections.Counter(layer.fracs)
        print(f"layer {layer.index}: {len(layer.inputs)} inputs (codes Q{sorted({qi.frac for qi in layer.inputs})}), "
              f"node sums Q{dict(sorted(fracs.items()))}, {len(layer.terms)} terms ({len(layer.terms) - wide} int16 x int16, "
              f"{wide} 32 x 32), {sum(len(qi.ends) for qi in layer.inputs)} ends (tail Q{layer.tail_frac} -> silu "
              f"Q{layer.silu_frac}), ops {dict(sorted(kinds.items()))}")
    print(f"kernel cores: {', '.join(sorted(ops.CORES))}")
    print(f"bound given zq {b.margin:.6f}, given z {b.margin_z:.6f}")


def export_time(runs: int) -> None:
    best = None
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as d:
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run([*CLI, "export", "--target", "c", "--precision", "fixed", "--out", d, "--quiet"], check=True)
            wall = time.perf_counter() - t0
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
            best = min(best or (wall, cpu), (wall, cpu))
    print(f"export --target c --precision fixed (default model): {best[0]:.2f} s wall, {best[1]:.2f} s CPU "
          f"(best of {runs})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("agreement")
    a.add_argument("--work", type=Path, default=REPO / "build" / "fixed-figures")
    f = sub.add_parser("formats")
    f.add_argument("--lite", type=Path, default=REPO / "train" / "default" / "lite.json")
    e = sub.add_parser("export-time")
    e.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    if args.what == "agreement":
        agreement(args.work)
    elif args.what == "formats":
        formats(args.lite)
    else:
        export_time(args.runs)


if __name__ == "__main__":
    main()
