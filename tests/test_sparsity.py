"""Training-time sparsity (pykan's regulariser), attribution-based pruning and the fine-tune."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from test_training import balanced_accuracy, synthetic_table

from travkan_codegen.ir import reference
from travkan_codegen.ir.lowering import ir_from_model
from travkan_codegen.model.checkpoint import load_checkpoint, save_checkpoint
from travkan_codegen.model.kan import TravKAN
from travkan_codegen.model.pruning import attribute, prune
from travkan_codegen.model.sparsity import forward_with_scales, penalty
from travkan_codegen.model.training import PruneConfig, Stage, TrainConfig, build_travkan, fit


def tiny_model(seed: int, widths=(3, 4), grid: int = 5) -> TravKAN:
    """[d, H, 2] in float64 with random coefficients and scales, identity normalisation."""
    torch.manual_seed(seed)
    model = TravKAN([f"f{i}" for i in range(widths[0])], hidden=widths[1], grid_size=grid, norm_clip=50.0).double()
    with torch.no_grad():
        for layer in model.layers:
            layer.coef.normal_()
            layer.scale_base.normal_()
            layer.scale_sp.normal_()
    return model


def silu(v: np.ndarray) -> np.ndarray:
    return v / (1 + np.exp(-v))


def pykan_reg(scales_out_in: list[np.ndarray], l1: float, ent: float) -> float:
    """pykan's MultKAN.reg written out with loops, on pykan's [out, in] orientation."""
    total = 0.0
    for vec in scales_out_in:
        n_out, n_in = vec.shape
        rows = [vec[r] / (vec[r].sum() + 1) for r in range(n_out)]
        cols = [vec[:, c] / (vec[:, c].sum() + 1) for c in range(n_in)]
        h_row = -np.mean([sum(p * math.log2(p + 1e-4) for p in row) for row in rows])
        h_col = -np.mean([sum(p * math.log2(p + 1e-4) for p in col) for col in cols])
        total += l1 * vec.sum() + ent * (h_row + h_col)
    return total


def test_penalty_equals_hand_computation():
    """Splines zeroed, so phi_ij = scale_base_ij * silu(x_i): every scale is computable by hand."""
    model = tiny_model(0, widths=(2, 3))
    with torch.no_grad():
        for layer in model.layers:
            layer.coef.zero_()
    x = np.array([[0.3, -1.2], [1.5, 0.4], [-0.7, 2.0], [0.1, -0.1], [2.2, 0.9]])
    sb0 = model.layers[0].scale_base.detach().numpy()
    sb1 = model.layers[1].scale_base.detach().numpy()
    h = np.array([[sum(sb0[i, j] * silu(r[i]) for i in range(2)) for j in range(3)] for r in x])
    a0 = np.array([[np.std(sb0[i, j] * silu(x[:, i]), ddof=1) / (np.std(x[:, i], ddof=1) + 0.1) for i in range(2)]
                   for j in range(3)])  # [out, in]
    a1 = np.array([[np.std(sb1[j, k] * silu(h[:, j]), ddof=1) / (np.std(h[:, j], ddof=1) + 0.1) for j in range(3)]
                   for k in range(2)])
    logits, scales = forward_with_scales(model, torch.from_numpy(x))
    assert np.allclose(scales[0].detach().numpy().T, a0, rtol=1e-9, atol=0)
    assert np.allclose(scales[1].detach().numpy().T, a1, rtol=1e-9, atol=0)
    assert torch.allclose(logits, model(torch.from_numpy(x)), atol=1e-12)
    got = penalty(scales, 0.7, 1.9).item()
    assert got == pytest.approx(pykan_reg([a0, a1], 0.7, 1.9), rel=1e-10)
    assert penalty(scales, 1.0, 0.0).item() == pytest.approx(a0.sum() + a1.sum(), rel=1e-12)


@pytest.fixture(scope="module")
def pykan():
    return pytest.importorskip("kan", reason="pykan (optional 'peers' extra) is not installed")


def _pykan_copy(pykan, layers, widths, grid: int):
    peer = pykan.MultKAN(width=list(widths), grid=grid, k=3, seed=0, auto_save=False, save_act=True,
                         symbolic_enabled=False, device="cpu").double()
    with torch.no_grad():
        for ours, theirs in zip(layers, peer.act_fun):
            for name in ("grid", "coef", "scale_base", "scale_sp", "mask"):
                getattr(theirs, name).data = ours[name].clone()
    return peer


def test_penalty_and_attribution_equal_pykan(pykan):
    """Regulariser: pykan's MultKAN.reg('edge_forward_spline_n'). Attribution: pykan's attribute()
    on the margin network [d, H, 1] whose output edge j is phi_j1 - phi_j0 (one spline edge)."""
    model = tiny_model(1)
    z = torch.randn(400, 3, dtype=torch.float64) * 0.8
    with torch.no_grad():
        model.layers[1].mask[2, 0] = 0.0  # a masked edge counts as 0 in both
        layers = [{n: getattr(la, n).detach() for n in ("grid", "coef", "scale_base", "scale_sp", "mask")}
                  for la in model.layers]
    peer = _pykan_copy(pykan, layers, model.widths, 5)
    peer(z)
    _, scales = forward_with_scales(model, z)
    want = peer.reg("edge_forward_spline_n", 0.7, 1.9, 0.0, 0.0).item()
    assert penalty(scales, 0.7, 1.9).item() == pytest.approx(want, rel=1e-9)

    out = layers[1]
    sp = out["scale_sp"] * out["mask"]
    margin_layer = {"grid": out["grid"], "mask": torch.ones(4, 1, dtype=torch.float64),
                    "scale_base": (out["scale_base"][:, 1] * out["mask"][:, 1]
                                   - out["scale_base"][:, 0] * out["mask"][:, 0]).unsqueeze(1),
                    "scale_sp": torch.ones(4, 1, dtype=torch.float64),
                    "coef": (sp[:, 1, None] * out["coef"][:, 1] - sp[:, 0, None] * out["coef"][:, 0]).unsqueeze(1)}
    margin_peer = _pykan_copy(pykan, [layers[0], margin_layer], [3, 4, 1], 5)
    margin_peer(z)
    margin_peer.attribute()
    ours = attribute(model, z)  # identity normalisation: raw x = z
    assert torch.allclose(ours.inputs, margin_peer.node_scores[0], rtol=1e-9)
    assert torch.allclose(ours.hidden, margin_peer.node_scores[1], rtol=1e-9)
    assert torch.allclose(ours.edges, margin_peer.edge_scores[0].T, rtol=1e-9)


FAST = TrainConfig(hidden=6, batch_size=512, lr=0.02, grid_update_epochs=3, early_stop_patience=6,
                   stages=(Stage(5, 25), Stage(10, 10)))


def _state(model) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in model.state_dict().items()}


def _train(cfg: TrainConfig, n: int = 3000):
    train, val = synthetic_table(n, 0), synthetic_table(1000, 1)
    model = build_travkan(train.feature_names, cfg)
    result = fit(model, train, val, cfg, quiet=True)
    return model, result


def test_zero_sparsity_gives_the_same_weights_as_the_paper_protocol():
    cfg = TrainConfig(hidden=4, batch_size=512, lr=0.02, grid_update_epochs=2, stages=(Stage(5, 6), Stage(8, 3)))
    paper, _ = _train(cfg)
    zero, _ = _train(TrainConfig(**{**cfg.__dict__, "sparsity": 0.0, "sparsity_l1": 5.0, "sparsity_entropy": 7.0}))
    live, _ = _train(TrainConfig(**{**cfg.__dict__, "sparsity": 1e-2}))
    a, b, c = _state(paper), _state(zero), _state(live)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


@pytest.fixture(scope="module")
def sparse_and_pruned():
    """One model trained with sparsity, then pruned and fine-tuned with distillation, and the
    same recipe without the [prune] step (same seed: identical until the prune)."""
    cfg = TrainConfig(**{**FAST.__dict__, "sparsity": 3e-3})
    dense, _ = _train(cfg, 6000)
    pruned_cfg = TrainConfig(**{**cfg.__dict__, "prune": PruneConfig(epochs=10, distill=1.0)})
    pruned, result = _train(pruned_cfg, 6000)
    return dense, pruned, result


def test_prune_masks_exactly_what_attribution_scores_low(sparse_and_pruned):
    dense, _, _ = sparse_and_pruned
    model = TravKAN.from_meta(dense.meta())
    model.load_state_dict(dense.state_dict())
    x = torch.from_numpy(synthetic_table(3000, 5).X)
    th_in, th_node, th_edge = 0.05, 0.02, 0.03
    first = attribute(model, x)
    report = prune(model, x, th_in, th_node, th_edge)
    m0, m1 = model.layers[0].mask, model.layers[1].mask
    dropped_in = first.inputs <= th_in
    dropped_hidden = first.hidden <= th_node
    assert dropped_in.any()  # feature d is noise
    assert (m0[dropped_in] == 0).all() and (m0[:, dropped_hidden] == 0).all() and (m1[dropped_hidden] == 0).all()
    # the second pass is scored on the node-pruned model, exactly as pykan's prune()
    probe = TravKAN.from_meta(dense.meta())
    probe.load_state_dict(dense.state_dict())
    with torch.no_grad():
        probe.layers[0].mask[dropped_in] = 0
        probe.layers[0].mask[:, dropped_hidden] = 0
        probe.layers[1].mask[dropped_hidden] = 0
    second = attribute(probe, x)
    keep_edge = (second.edges > th_edge) & (probe.layers[0].mask != 0)
    keep_hidden = (second.hidden > th_edge) & keep_edge.any(dim=0)
    want0 = keep_edge & keep_hidden.unsqueeze(0)
    assert torch.equal(m0 != 0, want0)
    assert torch.equal(m1 != 0, keep_hidden.unsqueeze(1).expand(-1, 2) & (probe.layers[1].mask != 0))
    assert report.edges_kept == (int(want0.sum()), 2 * int(keep_hidden.sum()))
    assert report.hidden_kept == int(keep_hidden.sum()) and report.inputs_kept == int(want0.any(dim=1).sum())


def test_pruned_and_fine_tuned_model_keeps_accuracy(sparse_and_pruned):
    dense, pruned, result = sparse_and_pruned
    test = synthetic_table(3000, 2)
    kept = result.pruned["edges_kept"]
    assert kept[0] <= 0.5 * dense.layers[0].mask.numel()
    assert int((pruned.layers[0].mask != 0).sum()) == kept[0]
    assert (pruned.layers[0].mask[3] == 0).all()  # the noise feature is gone
    assert any(h.get("pruned") for h in result.history)
    ba_dense, ba_pruned = balanced_accuracy(dense, test), balanced_accuracy(pruned, test)
    assert ba_pruned >= 0.95 and ba_pruned >= ba_dense - 0.01, (ba_dense, ba_pruned)


def test_pruned_model_is_a_checkpoint_and_its_ir_drops_masked_edges(sparse_and_pruned, tmp_path):
    _, pruned, _ = sparse_and_pruned
    save_checkpoint(pruned, tmp_path / "p.pt", {"note": "pruned"})
    back = load_checkpoint(tmp_path / "p.pt")
    assert torch.equal(back.layers[0].mask, pruned.layers[0].mask)
    ir = ir_from_model(back)
    for li, layer in enumerate(back.layers):
        live = {(int(i), int(j)) for i, j in torch.nonzero(layer.mask)}
        assert {(e.i, e.j) for e in ir.layers[li].edges} == live
    X = synthetic_table(500, 3).X.astype(np.float64)
    with torch.no_grad():
        want = back.double()(torch.from_numpy(X)).numpy()
    got, _ = reference.forward(ir, X)
    assert np.max(np.abs(got - want)) <= 1e-10 * max(1.0, np.abs(want).max())


def test_coarse_fine_tune_grid_and_lr():
    cfg = TrainConfig(**{**FAST.__dict__, "stages": (Stage(8, 8),), "sparsity": 3e-3,
                         "prune": PruneConfig(grid=5, epochs=3, lr_scale=0.5)})
    model, result = _train(cfg)
    assert model.grid_size == 5 and model.layers[0].coef.shape[2] == 5 + 3
    tuned = [h for h in result.history if h.get("pruned")]
    assert tuned and tuned[0]["grid"] == 5 and tuned[0]["lr"] == pytest.approx(FAST.lr * 0.5)


def test_sparsity_concentrates_the_model_on_fewer_edges():
    """The point of the regulariser: the same recipe with it has a smaller penalty on held-out
    rows and fewer first-layer edges that attribution keeps, at no loss of accuracy."""
    plain, _ = _train(FAST)
    sparse, _ = _train(TrainConfig(**{**FAST.__dict__, "sparsity": 1e-2}))
    x = torch.from_numpy(synthetic_table(3000, 5).X)
    test = synthetic_table(3000, 2)
    with torch.no_grad():
        reg = {name: penalty(forward_with_scales(m, x)[1], 1.0, 2.0).item()
               for name, m in (("plain", plain), ("sparse", sparse))}
    live = {name: int((attribute(m, x).edges > 0.03).sum()) for name, m in (("plain", plain), ("sparse", sparse))}
    assert reg["sparse"] < 0.8 * reg["plain"], reg
    assert live["sparse"] < live["plain"], live
    assert balanced_accuracy(sparse, test) >= balanced_accuracy(plain, test) - 0.01
