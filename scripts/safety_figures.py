"""Figures of the Lite out of its domain (docs/symbolic.md, "Out of domain"; README): how the Lite behaves where its
parent was not trained, against that parent, on shifted tables.

Tables (built once into --work if absent, with the CLI): the default model's simulated test scans
(train/make_default.sh's first two steps), simulated scans of the other simulated sensor
(simulate --sensor os128, seed 11: not the seed any recipe uses), and, where ../shared/data exists,
its three SemanticKITTI frames (the training sensor, a real scene) and its Ouster recordings
(another sensor; unlabelled).

    .venv/bin/python scripts/safety_figures.py policies [--lite train/default/lite.json]
    .venv/bin/python scripts/safety_figures.py routes [--lite train/default/lite.json]

``policies``: per table and out-of-domain margin, the share of cells out of the domain and, for
--ood decide and unknown, the cells where the Lite (its threshold) says go and the parent (its
threshold) stop, the false-traversable rates, balanced accuracy and ROC AUC of both.
``routes``: the Lite's extrapolation written four ways -- the formula unclamped (the earlier Lite),
clamped holding its end value, clamped plus its tail (what the IR does), clamped plus the parent's
exact increment -- on validation rows with one input pushed past the domain and on the tables.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from figure_tables import SHARED, default_sim_test, run, shared_kitti  # noqa: E402

from travkan_codegen.ir import reference  # noqa: E402
from travkan_codegen.ir.bspline import silu  # noqa: E402
from travkan_codegen.ir.lowering import extrapolation  # noqa: E402
from travkan_codegen.ir.manifest import IR, SymbolicEdge  # noqa: E402
from travkan_codegen.model.checkpoint import load_checkpoint  # noqa: E402
from travkan_codegen.model.metrics import balanced_accuracy, roc_auc  # noqa: E402
from travkan_codegen.model.threshold import choose_threshold  # noqa: E402
from travkan_codegen.symbolic.model_arrays import margin_layer, model_arrays  # noqa: E402
from travkan_codegen.symbolic.probes import pushed  # noqa: E402


def tables(work: Path) -> dict[str, Path]:
    """name -> feature table, built where absent."""
    out = {"simulated HDL-64 test scans": default_sim_test(), "simulated os128 scans": work / "os128.npz"}
    if not out["simulated os128 scans"].is_file():
        run("simulate", "--out", str(work / "os128"), "--scans", "12", "--sequences", "00", "--sensor", "os128",
            "--seed", "11")
        run("features", "--dataset", "kitti5", "--root", str(work / "os128"), "--features", "geom+remission",
            "--out", str(out["simulated os128 scans"]))
    if (kitti := shared_kitti(work / "kitti.npz")) is not None:
        out["SemanticKITTI frames (shared)"] = kitti
    if (SHARED / "ouster").is_dir():
        out["Ouster recordings (shared, unlabelled)"] = work / "ouster.npz"
        if not out["Ouster recordings (shared, unlabelled)"].is_file():
            run("features", "--dataset", "ouster", "--root", str(SHARED / "ouster"), "--unlabelled", "--out",
                str(work / "ouster.npz"))
    return out


def parent_margin(model, X: np.ndarray, normalized: bool = False) -> np.ndarray:
    """The parent's float64 margin of raw features X (or of normalised inputs)."""
    import torch

    m = model.double()
    with torch.no_grad():
        x = torch.as_tensor(X, dtype=torch.float64)
        logits = (m.forward_normalized(x) if normalized else m(x)).numpy()
    return logits[:, 1] - logits[:, 0]


def scores(y, margin, go) -> dict[str, float]:
    if np.unique(y).size < 2:
        return {}
    return {"fpr": 100 * go[y == 0].mean(), "bal": 100 * balanced_accuracy(y, go), "auc": 100 * roc_auc(y, margin)}


def policies(model, ir: IR, paths: dict[str, Path], margins: list[float]) -> None:
    print("| table | margin | out of domain | Lite go, parent stop: decide / unknown | false traversable parent / Lite "
          "decide / unknown | bal. acc. parent / Lite decide / unknown | ROC AUC parent / Lite |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, path in paths.items():
        d = np.load(path)
        X, y = d["X"].astype(np.float64), d["y"]
        mp = parent_margin(model, X)
        gp = mp > model.threshold
        for m in margins:
            lite = replace(ir, domain=replace(ir.domain, margin=m))
            out, flags = reference.forward(lite, X)
            ml = out[:, 1] - out[:, 0]
            go = {p: reference.traversable(ml, flags, lite.threshold, p) for p in ("decide", "unknown")}
            unsafe = " / ".join(f"{100 * np.mean(go[p] & ~gp):.2f} %" for p in go)
            s = {p: scores(y, ml, go[p]) for p in go}
            sp = scores(y, mp, gp)
            fpr = bal = auc = "—"
            if sp:
                fpr = f"{sp['fpr']:.2f} / {s['decide']['fpr']:.2f} / {s['unknown']['fpr']:.2f}"
                bal = f"{sp['bal']:.2f} / {s['decide']['bal']:.2f} / {s['unknown']['bal']:.2f}"
                auc = f"{sp['auc']:.2f} / {s['decide']['auc']:.2f}"
            ood = 100 * np.mean((flags & reference.FLAG_OUT_OF_DOMAIN) != 0)
            print(f"| {name} ({len(y)} cells) | {m:g} | {ood:.1f} % | {unsafe} | {fpr} | {bal} | {auc} |")


def routes(model, ir: IR, paths: dict[str, Path], val: Path) -> None:
    layers, _ = model_arrays(model)
    parent = [layers[0], margin_layer(layers[1])]

    def margin(z: np.ndarray, route: str) -> np.ndarray:
        v = z
        for li, layer in enumerate(ir.layers):
            out = np.tile(np.asarray(layer.bias), (v.shape[0], 1))
            for e in layer.edges:
                if not isinstance(e, SymbolicEdge):
                    continue
                x = v[:, e.i]
                c = x if route == "unclamped" else np.clip(x, *e.domain)
                out[:, e.j] += reference.formula(e, c)
                if route == "tail":
                    out[:, e.j] += np.where(x == c, 0.0, e.tail * (silu(x) - silu(c)))
                elif route == "parent":
                    out[:, e.j] += (parent[li].edges_from(e.i, x) - parent[li].edges_from(e.i, c))[:, e.j]
            v = out
        return v[:, 0]

    names = ("unclamped", "hold", "tail", "parent")
    print("| cells | " + " | ".join(f"Lite go, parent stop: {n}" for n in names) + " |")
    print("|---|" + "---:|" * len(names))
    zv = reference.normalize(ir.normalization, np.load(val)["X"].astype(np.float64))[0]
    domain = extrapolation(model).domain
    for push in (0.25, 1.0, 3.0):
        probes = pushed(zv, domain, ir.normalization.clip, push)
        with_model = parent_margin(model, probes, normalized=True) > model.threshold
        cells = " | ".join(f"{100 * np.mean((margin(probes, n) > ir.threshold) & ~with_model):.2f} %" for n in names)
        print(f"| validation rows, one input {push:g} past the domain | {cells} |")
    for name, path in paths.items():
        X = np.load(path)["X"].astype(np.float64)
        z = reference.normalize(ir.normalization, X)[0]
        gp = parent_margin(model, X) > model.threshold
        cells = " | ".join(f"{100 * np.mean((margin(z, n) > ir.threshold) & ~gp):.2f} %" for n in names)
        print(f"| {name} | {cells} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("policies", "routes"))
    ap.add_argument("--model", default=str(REPO / "train" / "default" / "model.pt"))
    ap.add_argument("--lite", default=str(REPO / "train" / "default" / "lite.json"))
    ap.add_argument("--work", default=str(REPO / "build" / "safety"))
    ap.add_argument("--margins", default="0,0.25,0.5", help="comma-separated out-of-domain margins (policies)")
    ap.add_argument("--at-rule", action="store_true", help="the Lite at the threshold its validation rule gives "
                    "(best balanced accuracy on build/default-model/sim_val.npz), not the raised one it carries")
    args = ap.parse_args()
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    model = load_checkpoint(args.model)
    ir = IR.from_json(args.lite, parent=extrapolation(model))
    if args.at_rule:
        val = np.load(REPO / "build" / "default-model" / "sim_val.npz")
        y, _ = reference.forward(ir, val["X"].astype(np.float64))
        ir = replace(ir, threshold=choose_threshold(val["y"], y[:, 1] - y[:, 0]).threshold)
    paths = tables(work)
    print(f"model {args.model} (threshold {model.threshold:+.4g}), Lite {args.lite} (threshold {ir.threshold:+.4g})\n")
    if args.what == "policies":
        policies(model, ir, paths, [float(m) for m in args.margins.split(",")])
    else:
        routes(model, ir, paths, REPO / "build" / "default-model" / "sim_val.npz")
    return 0


if __name__ == "__main__":
    sys.exit(main())
