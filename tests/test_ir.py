"""IR: byte-deterministic JSON round trip, validation errors, format-1 manifests, margin output and
piecewise-cubic edges, lowering from a TravKAN, model hash."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from irfixtures import lite_ir, spline_ir

from travkan_codegen.errors import InputError
from travkan_codegen.ir import reference
from travkan_codegen.ir.bspline import bspline_basis
from travkan_codegen.ir.lowering import check_model_hash, ir_from_model
from travkan_codegen.ir.manifest import Extrapolation, IR, PPolyEdge, SplineEdge
from travkan_codegen.model.checkpoint import model_sha256
from travkan_codegen.model.kan import TravKAN, b_spline_basis


def small_kan(seed: int = 0, d: int = 4, hidden: int = 3, G: int = 6, k: int = 3) -> TravKAN:
    torch.manual_seed(seed)
    m = TravKAN([f"f{i}" for i in range(d)], hidden=hidden, grid_size=G, k=k, seed=seed)
    X = torch.randn(800, d) * 2 + 1
    m.set_normalization(X)
    m.update_grids(X)  # adaptive, non-uniform knots
    with torch.no_grad():
        for layer in m.layers:
            layer.coef.normal_(0, 0.4)
            layer.scale_base.uniform_(-1, 1)
        m.layers[0].mask[1, 2] = 0.0
        m.layers[1].mask[0, 1] = 0.0
    return m.eval()


def margin_ppoly_ir() -> IR:
    return lite_ir(margin=True, ppoly=0.4, n_spline=0, seed=3)


@pytest.mark.parametrize("make", [spline_ir, lite_ir, margin_ppoly_ir])
def test_ir_json_round_trip_is_byte_identical(tmp_path, make):
    ir = make()
    path = tmp_path / "m.json"
    ir.save(path)
    back = IR.from_json(path)
    assert back == ir
    assert back.to_json() == ir.to_json() == path.read_text()
    assert back.sha256() == ir.sha256()
    assert json.loads(ir.to_json())["format"] == "travkan-ir/3"


def _legacy(ir: IR, fmt: str) -> dict:
    """ir's manifest as format 1 or 2 wrote it: no tails, no domain (format 1: no output either)."""
    data = json.loads(ir.to_json())
    data["format"] = fmt
    del data["domain"]
    if fmt == "travkan-ir/1":
        del data["output"]
    for layer in data["layers"]:
        for e in layer["edges"]:
            e.pop("tail", None)
    return data


def test_older_spline_manifests_load_with_their_grid_domain_and_other_formats_are_refused(tmp_path):
    for fmt in ("travkan-ir/1", "travkan-ir/2"):
        ir = IR.from_json(_write(tmp_path, _legacy(spline_ir(), fmt)))
        assert ir == spline_ir() and ir.output == "logits"
    data = json.loads(lite_ir().to_json())
    data["format"] = "travkan-ir/4"
    with pytest.raises(InputError, match="format must be one of"):
        IR.from_json(_write(tmp_path, data))
    data = json.loads(lite_ir().to_json())
    del data["output"]
    with pytest.raises(InputError, match="missing key 'output'"):
        IR.from_json(_write(tmp_path, data))
    data = json.loads(lite_ir().to_json())
    del data["domain"]
    assert IR.from_json(_write(tmp_path, data)).domain is None  # stated by choice: nothing is out of it
    data = json.loads(lite_ir().to_json())
    del next(e for e in data["layers"][0]["edges"] if e["kind"] == "symbolic")["tail"]
    with pytest.raises(InputError, match="missing key 'tail'"):
        IR.from_json(_write(tmp_path, data))


def test_older_lite_manifests_are_refused_with_the_remedy_or_migrated_from_their_model(tmp_path):
    """A format-1/2 lite manifest has no tails and no domain: without its model it is refused with one
    line naming the remedy; with the model's base scales and grid domain it becomes format 3."""
    ir = lite_ir()
    for fmt in ("travkan-ir/1", "travkan-ir/2"):
        path = _write(tmp_path, _legacy(ir, fmt))
        with pytest.raises(InputError, match=r"re-run `travkan-codegen symbolic`, or give the model it came from"):
            IR.from_json(path)
        scale_base = tuple(np.zeros((layer.in_dim, layer.out_dim)) for layer in ir.layers)
        for layer, sb in zip(ir.layers, scale_base):
            for e in layer.edges:
                sb[e.i, e.j] = getattr(e, "tail", 0.0)
        back = IR.from_json(path, parent=Extrapolation(ir.model.sha256, ir.domain, scale_base))
        assert back == ir
        with pytest.raises(InputError, match="not the model it was extracted from"):
            IR.from_json(path, parent=Extrapolation("f" * 64, ir.domain, scale_base))


def test_an_unknown_top_level_key_is_refused(tmp_path):
    """A misspelt "deployment" would otherwise mean threshold 0 and scale 1, silently."""
    data = json.loads(lite_ir().to_json())
    data["deploymnet"] = data.pop("deployment")
    with pytest.raises(InputError, match="unknown top-level key 'deploymnet'"):
        IR.from_json(_write(tmp_path, data))
    data["\x1b[2J"] = 1
    with pytest.raises(InputError, match="key must be printable text"):
        IR.from_json(_write(tmp_path, data))


def test_margin_form_and_ppoly_edges():
    """One margin node gives the logits (-m/2, m/2); a ppoly edge clamps into its breakpoints,
    evaluates the piece of the clamped value and adds its tail beyond them; a layer without spline
    edges needs no grids."""
    ir = margin_ppoly_ir()
    assert ir.layer_widths() == (5, 4, 1) and ir.n_out == 2 and ir.layers[1].grids == ()
    X = np.random.default_rng(2).normal(0, 3, (300, 5))
    y, _ = reference.forward(ir, X)
    assert np.array_equal(y[:, 0], -y[:, 1])
    e = next(e for layer in ir.layers for e in layer.edges if isinstance(e, PPolyEdge) and len(e.coef) >= 2)
    b, c = e.breaks, e.coef
    x = np.array([b[0] - 5.0, b[0], b[1], 0.5 * (b[0] + b[1]), b[-1], b[-1] + 7.0])
    def piece(m, t):
        return sum(c[m][q] * (t - b[m]) ** q for q in range(4))
    def silu(t):
        return t / (1.0 + np.exp(-t))
    assert e.tail != 0.0
    want = [piece(0, b[0]) + e.tail * (silu(x[0]) - silu(b[0])), piece(0, b[0]), piece(1, b[1]), piece(0, x[3]),
            piece(len(c) - 1, b[-1]), piece(len(c) - 1, b[-1]) + e.tail * (silu(x[5]) - silu(b[-1]))]
    assert np.allclose(reference.ppoly_edge(e, x), want, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("mutate, needle", [
    (lambda d: d.update(output="probability"), "output"),
    (lambda d: d["layers"][1].update(out_dim=2), "do not match"),
    (lambda d: d["model"]["widths"].__setitem__(2, 3), "needs 2 logits"),
    (lambda d: _ppoly(d)["breaks"].reverse(), "strictly increasing"),
    (lambda d: _ppoly(d)["coef"].pop(), "one piece per interval"),
    (lambda d: _ppoly(d)["coef"][0].pop(), "4 coefficients"),
    (lambda d: _ppoly(d).update(coef="1, 2"), "list of pieces"),
    (lambda d: _ppoly(d).update(breaks=[], coef=[]), "2..2048 breaks"),  # no domain: refused, not a traceback
    (lambda d: d["layers"][0].update(grids=[[0.0, 1.0]]), "grids"),
])
def test_margin_and_ppoly_validation(tmp_path, mutate, needle):
    data = json.loads(margin_ppoly_ir().to_json())
    mutate(data)
    with pytest.raises(InputError, match=needle):
        IR.from_json(_write(tmp_path, data))


def _ppoly(data) -> dict:
    return next(e for layer in data["layers"] for e in layer["edges"] if e["kind"] == "ppoly" and len(e["coef"]) > 1)


def _write(tmp_path, data) -> str:
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return str(p)


@pytest.mark.parametrize("mutate, needle", [
    (lambda d: d.update(format="other/1"), "format"),
    (lambda d: d["layers"][0]["edges"].reverse(), "sorted"),
    (lambda d: d["layers"][0]["edges"][0]["coef"].pop(), "coefficients"),
    (lambda d: d["layers"][0]["grids"][0].reverse(), "non-decreasing"),
    (lambda d: d["normalization"]["std"].__setitem__(0, 0.0), "std"),
    (lambda d: d["model"]["widths"].__setitem__(1, 99), "widths"),
    (lambda d: d["layers"][1].pop("bias"), "bias"),
    (lambda d: d["layers"][0]["edges"][0].update(kind="weird"), "kind"),
])
def test_ir_validation_names_the_file(tmp_path, mutate, needle):
    data = json.loads(spline_ir().to_json())
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(InputError) as exc:
        IR.from_json(path)
    assert path in str(exc.value) and needle in str(exc.value)


@pytest.mark.parametrize("expr, needle", [
    ("p0*y", "'y' is not allowed"),
    ("p0*gamma(x)", "parsable"),
    ("p0*x +* 2", "parsable"),
    ("__import__('os')", "parsable"),
    ("().__class__.__base__", "parsable"),
    ("x[0]", "parsable"),
    ("p0*x if x else 1", "parsable"),
])
def test_ir_symbolic_expr_is_checked(tmp_path, expr, needle):
    data = json.loads(lite_ir().to_json())
    edge = next(e for e in data["layers"][0]["edges"] if e["kind"] == "symbolic")
    edge["expr"] = expr
    with pytest.raises(InputError, match=needle):
        IR.from_json(_write(tmp_path, data))


def test_ir_rejects_nonfinite_and_garbage(tmp_path):
    text = spline_ir().to_json().replace('"clip": 5.0', '"clip": NaN')
    with pytest.raises(InputError, match="JSON"):
        IR.from_json(_write(tmp_path, text))
    with pytest.raises(InputError, match="JSON"):
        IR.from_json(_write(tmp_path, "{not json"))
    with pytest.raises(InputError, match="no such file"):
        IR.from_json(tmp_path / "absent.json")


def test_ir_from_model_folds_mask_and_scales():
    m = small_kan()
    ir = ir_from_model(m)
    assert ir.form == "spline" and ir.model.sha256 == model_sha256(m)
    assert ir.model.widths == (4, 3, 2) and ir.model.k == 3
    l0 = ir.layers[0]
    assert (1, 2) not in {(e.i, e.j) for e in l0.edges} and len(l0.edges) == 4 * 3 - 1
    e = next(e for e in l0.edges if (e.i, e.j) == (2, 1))
    assert isinstance(e, SplineEdge)
    assert e.scale_sp == float(m.layers[0].scale_sp[2, 1].detach()) and e.coef[0] == float(m.layers[0].coef[2, 1, 0].detach())
    assert np.array_equal(np.asarray(l0.grids), m.layers[0].grid.double().numpy())


def test_reference_matches_torch_float64():
    """The NumPy reference (used for goldens) equals torch's float64 forward, in and out of the grid."""
    m = small_kan(1)
    ir = ir_from_model(m)
    X = np.random.default_rng(0).normal(1, 4, (500, 4))
    with torch.no_grad():
        want = m.double()(torch.from_numpy(X)).numpy()
    got, flags = reference.forward(ir, X)
    assert np.max(np.abs(got - want)) <= 1e-12 * max(1.0, np.abs(want).max())
    assert (flags & reference.FLAG_CLIPPED).any()
    g = m.layers[0].grid.double()
    x = torch.cat([g[:1], g[:1] - 1e-9, g[-1:] + 0.0, g[-1:] - 1e-9], dim=1).T.repeat(1, 4)
    assert np.allclose(bspline_basis(x.numpy(), g.numpy(), 3), b_spline_basis(x, g, 3).numpy(), atol=1e-15)


def test_torch_normalization_agrees_with_the_ir_policy():
    """TravKAN divides by std, the IR (generated code, reference, symbolic stage) multiplies by the
    stored 1/std: the same z to an ulp or two, the same clipping, and +-Inf clips to +-clip in both."""
    m = small_kan(2).double()
    ir = ir_from_model(m)
    X = np.random.default_rng(1).normal(1, 8, (4000, 4))
    X[:2, 1] = np.inf, -np.inf
    with torch.no_grad():
        want = m.normalize(torch.from_numpy(X)).numpy()
    got, flags = reference.normalize(ir.normalization, X)
    assert np.all(np.abs(got - want) <= 2 * np.spacing(np.abs(want)))
    clip = ir.normalization.clip
    assert got[0, 1] == want[0, 1] == clip and got[1, 1] == want[1, 1] == -clip
    assert np.array_equal((flags & reference.FLAG_CLIPPED) != 0, (np.abs(want) >= clip).any(axis=1))


def test_manifest_from_another_model_is_refused():
    m1, m2 = small_kan(0), small_kan(5)
    ir = ir_from_model(m1)
    check_model_hash(ir, m1)
    with pytest.raises(InputError, match="another model"):
        check_model_hash(ir, m2)
