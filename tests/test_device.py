"""Training on a chosen device: --device auto|cpu|cuda resolves against torch's CUDA check (mocked
here both ways), a CUDA request without CUDA is one line and exit 2, the KAN's tensors follow the
model's device (checked with torch's 'meta' device as the default, which refuses a mix of devices),
and where CUDA exists the protocol, its grid stages and the baselines run there (``cuda`` marker)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from _synthetic import synthetic_table
from travkan_codegen.cli import main
from travkan_codegen.data.table import save_table
from travkan_codegen.errors import InputError
from travkan_codegen.model.device import resolve_device
from travkan_codegen.model.kan import TravKAN
from travkan_codegen.model.training import config_from_dict, fit

HAVE_CUDA = torch.cuda.is_available()
TINY = {"hidden": 3, "batch_size": 1500, "grid_update_epochs": 1, "stages": [{"grid": 4, "epochs": 2},
                                                                             {"grid": 6, "epochs": 1}]}


def test_auto_picks_cuda_only_where_torch_sees_it():
    assert resolve_device("auto", lambda: False) == torch.device("cpu")
    assert resolve_device("auto", lambda: True) == torch.device("cuda")
    assert resolve_device("cuda", lambda: True) == torch.device("cuda")
    assert resolve_device("cpu", lambda: True) == torch.device("cpu")
    with pytest.raises(InputError, match="^device cuda: no CUDA device here"):
        resolve_device("cuda", lambda: False)
    with pytest.raises(InputError, match="^device tpu"):
        resolve_device("tpu", lambda: True)


@pytest.mark.skipif(HAVE_CUDA, reason="this machine has CUDA: the refusal path needs one without")
def test_cuda_request_without_cuda_is_one_line_and_writes_nothing(tmp_path, capsys):
    save_table(synthetic_table(seed=1), tmp_path / "t.npz")
    assert main(["train", "--device", "cuda", "--train", str(tmp_path / "t.npz"), "--val", str(tmp_path / "t.npz"),
                 "--out", str(tmp_path / "m.pt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("travkan-codegen: error: --device cuda") and not (tmp_path / "m.pt").exists()


def test_kan_tensors_follow_the_model_device():
    """The forward and backward passes (span search, de Boor, the sparse products) and the grid update
    with 'meta' as the default device: a tensor made inside without the model's device would land on
    'meta' and refuse to mix with the CPU ones. (The least-squares refits run on the CPU by design, so
    the grid stages are checked on CUDA below.)"""
    model = TravKAN([f"f{i}" for i in range(5)], hidden=3, grid_size=4)
    x = torch.randn(64, 5)
    with torch.device("meta"):
        with pytest.raises(RuntimeError):  # the detector works: a default-device tensor does not mix
            torch.arange(5) + x[0]
        out = model(x)
        out.sum().backward()
        model.update_grids(x)
    assert out.device.type == "cpu" and out.shape == (64, 2)
    assert all(p.grad is not None and p.grad.device.type == "cpu" for p in model.parameters())


def test_psvm_refuses_a_gpu():
    from travkan_codegen.model.baselines.training import train_psvm

    t = synthetic_table()
    with pytest.raises(InputError, match="^device cuda: P-SVM"):
        train_psvm(t, t, None, True, None, torch.device("cuda"))


def test_psvm_trains_on_the_cpu_under_auto_where_cuda_exists(tmp_path, monkeypatch):
    """auto means "the GPU where a family can use one": P-SVM (libsvm) then still trains, on the CPU."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    save_table(synthetic_table(seed=1), tmp_path / "t.npz")
    args = ["train", "--quiet", "--model", "psvm", "--train", str(tmp_path / "t.npz"), "--val", str(tmp_path / "t.npz")]
    assert main([*args, "--device", "auto", "--out", str(tmp_path / "p.npz")]) == 0
    assert main([*args, "--device", "cuda", "--out", str(tmp_path / "q.npz")]) == 2 and not (tmp_path / "q.npz").exists()


def test_fit_returns_the_model_on_the_cpu_and_matches_the_default():
    """fit(device=cpu) is the protocol as before: the same weights as without the argument."""
    cfg = config_from_dict(TINY, "test")
    tr, va = synthetic_table(seed=1), synthetic_table(seed=2)
    a, b = (TravKAN(tr.feature_names, 3, 4, seed=0) for _ in range(2))
    fit(a, tr, va, cfg, quiet=True)
    fit(b, tr, va, cfg, quiet=True, device=torch.device("cpu"))
    for (ka, va_), (kb, vb) in zip(a.state_dict().items(), b.state_dict().items()):
        assert ka == kb and torch.equal(va_, vb)
    assert all(p.device.type == "cpu" for p in a.parameters())


@pytest.mark.cuda
@pytest.mark.skipif(not HAVE_CUDA, reason="no CUDA device on this machine (torch.cuda.is_available() is False)")
def test_protocol_and_baselines_on_cuda(tmp_path):
    from travkan_codegen.model.baselines.training import BASELINES
    from travkan_codegen.model.scores import model_scores

    cfg = config_from_dict(TINY, "test")
    tr, va = synthetic_table(seed=1), synthetic_table(seed=2)
    cpu, gpu = TravKAN(tr.feature_names, 3, 4, seed=0), TravKAN(tr.feature_names, 3, 4, seed=0)
    fit(cpu, tr, va, cfg, quiet=True)
    fit(gpu, tr, va, cfg, quiet=True, device=torch.device("cuda"))  # grid updates, refinement, batches on the GPU
    assert gpu.grid_size == 6 and all(p.device.type == "cpu" for p in gpu.parameters())
    a, b = model_scores(cpu, va), model_scores(gpu, va)
    assert np.corrcoef(a, b)[0, 1] > 0.99  # the same protocol; float sums in another order
    for name in ("mlp", "xgboost"):
        model = BASELINES[name](tr, va, cfg, True, None, torch.device("cuda"))
        assert np.isfinite(model_scores(model, va)).all()
    save_table(tr, tmp_path / "t.npz")
    assert main(["train", "--quiet", "--device", "cuda", "--train", str(tmp_path / "t.npz"), "--val",
                 str(tmp_path / "t.npz"), "--out", str(tmp_path / "m.pt")]) == 0


def _pipeline_files(tmp_path):
    from _symbolic_model import synthetic_table as nonlinear

    for name, (n, seed) in {"train": (4000, 0), "val": (1000, 1), "test": (2000, 2)}.items():
        save_table(nonlinear(n, seed), tmp_path / f"{name}.npz")
    recipe = tmp_path / "r.toml"
    recipe.write_text("hidden = 4\nlr = 0.02\nbatch_size = 500\ngrid_update_epochs = 2\ngrid_sample_size = 4000\n"
                      "[[stages]]\ngrid = 6\nepochs = 6\n[[stages]]\ngrid = 8\nepochs = 2\n")
    return recipe


def _verbs(tmp_path, device: str, recipe) -> list[list[str]]:
    f = {n: str(tmp_path / f"{n}.npz") for n in ("train", "val", "test")}
    model, lite = str(tmp_path / f"m-{device}.pt"), str(tmp_path / f"l-{device}.json")
    return [["train", "--quiet", "--device", device, "--train", f["train"], "--val", f["val"], "--config", str(recipe),
             "--out", model],
            ["symbolic", "--quiet", "--device", device, "--best-effort", "--model", model, "--data", f["train"],
             "--val", f["val"], "--out", lite],
            ["evaluate", "--quiet", "--device", device, "--test", f["test"], "--models", model, "--lite", lite,
             "--json", str(tmp_path / f"r-{device}.json")]]


@pytest.mark.skipif(HAVE_CUDA, reason="this machine has CUDA: the refusal path needs one without")
@pytest.mark.parametrize("verb", [0, 1, 2])
def test_every_verb_refuses_cuda_without_cuda_in_one_line(tmp_path, capsys, verb):
    recipe = tmp_path / "r.toml"
    recipe.write_text("[[stages]]\ngrid = 6\nepochs = 1\n")
    assert main(_verbs(tmp_path, "cuda", recipe)[verb]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("travkan-codegen: error: --device cuda: no CUDA device here")
    assert [p.name for p in tmp_path.iterdir()] == ["r.toml"]


@pytest.mark.cuda
@pytest.mark.skipif(not HAVE_CUDA, reason="no CUDA device on this machine (torch.cuda.is_available() is False)")
def test_train_symbolic_evaluate_end_to_end_on_cuda(tmp_path):
    """train, symbolic (its joint refits) and evaluate with --device cuda, then the same on the CPU: both
    runs complete and land on models of the same quality (the float sums run in another order)."""
    import json

    recipe = _pipeline_files(tmp_path)
    for device in ("cuda", "cpu"):
        for argv in _verbs(tmp_path, device, recipe):
            assert main(argv) == 0, argv
    res = {d: json.loads((tmp_path / f"r-{d}.json").read_text())["models"] for d in ("cuda", "cpu")}
    assert res["cuda"].keys() == res["cpu"].keys() and len(res["cuda"]) >= 2
    for name in res["cpu"]:
        assert abs(res["cuda"][name]["roc_auc"] - res["cpu"][name]["roc_auc"]) <= 2.0, name
    # the checkpoint trained on the GPU scores the same on either device
    from travkan_codegen.model.checkpoint import load_checkpoint
    from travkan_codegen.model.scores import model_scores
    from _symbolic_model import synthetic_table as nonlinear

    model, test = load_checkpoint(tmp_path / "m-cuda.pt"), nonlinear(2000, 2)
    assert np.abs(model_scores(model, test, torch.device("cuda")) - model_scores(model, test)).max() <= 1e-4


def test_symbolic_refit_tensors_follow_the_device():
    """The joint refit (symbolic --device) with 'meta' as the default device: every tensor it makes must
    name the refit's device, or the CPU refit below would meet a 'meta' tensor and fail."""
    from _symbolic_model import trained

    from travkan_codegen.symbolic.pipeline import SymbolicOptions, run_search
    from travkan_codegen.symbolic.refit import refit

    model, train, _ = trained()
    outcome = run_search(model, train, SymbolicOptions(budget=0.05))
    rows = outcome.search.fit
    with torch.device("meta"):
        info = refit(outcome.lite, rows.z, rows.margin, rows.rho, torch.device("cpu"))
    assert info["rows"] == len(rows.z) and np.isfinite(info["loss_after"])
