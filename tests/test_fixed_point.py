"""The integer Lite (export --precision fixed): C, NumPy and the definition (quant/evaluate.py) agree bit
for bit; the proved bound holds on sampled and adversarial inputs; decisions, flags, quantisation and
the self-test behave as the header says; the C has no floating point without its float helpers."""

from __future__ import annotations

import copy
import json
import re
import shutil
import subprocess
from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from _hostile import cli, json_get, json_paths, refused, tree
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from irfixtures import lite_ir

from travkan_codegen.data import features as F
from travkan_codegen.data.readers import semantickitti
from travkan_codegen.data.scan import Scan
from travkan_codegen.emit import render
from travkan_codegen.errors import InputError
from travkan_codegen.ir import reference as R
from travkan_codegen.ir.manifest import IR
from travkan_codegen.quant.bound import bound
from travkan_codegen.quant.evaluate import ZQ_NONFINITE, forward, traversable
from travkan_codegen.quant.model import build
from travkan_codegen.verify.cffi_build import WARN_FLAGS, stage_sources
from travkan_codegen.verify.fixed_c import build_fixed_c_model
from travkan_codegen.sim.lidar import simulate_points
from travkan_codegen.verify.model_parity import build_c_model, load_numpy_source

REPO = Path(__file__).resolve().parents[1]


def continuous(ir: IR) -> IR:
    """The IR with each piecewise cubic made continuous (every piece starts where the one before ends),
    as the symbolic stage's are; the fixtures' own jump, which the bound must then cover."""
    def fix(e):
        if e.kind != "ppoly":
            return e
        c = np.array(e.coef)
        for i, h in enumerate(np.diff(e.breaks)[:-1]):
            c[i + 1, 0] = np.polyval(c[i, ::-1], h)
        return replace(e, coef=tuple(tuple(float(v) for v in row) for row in c))
    return replace(ir, layers=tuple(replace(L, edges=tuple(fix(e) for e in L.edges)) for L in ir.layers))


MODELS = {
    "default": lambda: IR.from_json(REPO / "train" / "default" / "lite.json"),
    "tiny_margin": lambda: continuous(IR.from_json(REPO / "tests" / "golden" / "tiny_margin.json")),  # margin node
    "kernels": lambda: lite_ir(seed=3, n_spline=0),  # exp, sin, tanh, rational, cubic edges
    "ppoly_margin": lambda: continuous(lite_ir(seed=1, n_spline=0, margin=True, ppoly=0.3)),
    "ppoly_jumps": lambda: lite_ir(seed=2, n_spline=0, margin=True, ppoly=0.3),
}


@lru_cache(maxsize=None)
def model(key: str):
    ir = MODELS[key]()
    q = build(ir)
    return ir, q, bound(q, ir)


@lru_cache(maxsize=None)
def c_model(key: str, compact: bool = False, ood: str = "unknown"):
    ir, _, _ = model(key)
    name = f"tkq_{key}"
    d = stage_sources(render(ir, "c", name, ood=ood, precision="fixed"))
    flags = [f"-D{name.upper()}_COMPACT"] if compact else []
    return build_fixed_c_model(d / f"{name}.c", d / f"{name}.h", name, extra_flags=flags, selftest=True)


@lru_cache(maxsize=None)
def numpy_model(key: str, ood: str = "unknown"):
    ir, _, _ = model(key)
    name = f"tkq_{key}"
    return load_numpy_source(render(ir, "numpy", name, ood=ood, precision="fixed")[f"{name}.py"], name)


def codes(q, n: int, seed: int) -> np.ndarray:
    """Random codes over the whole int16 range and inside the clip, every fitted range's ends and their
    neighbours, the clip's ends, and a few non-finite cells."""
    rng = np.random.default_rng(seed)
    zq = np.where(rng.random((n, q.n_in)) < 0.1, rng.integers(-32767, 32768, (n, q.n_in)),
                  rng.integers(-q.clip_q, q.clip_q + 1, (n, q.n_in)))
    ends = np.array(sorted({c for qi in q.layers[0].inputs for e in (qi.lo, qi.hi) for c in (e - 1, e, e + 1)}
                           | {-q.clip_q, q.clip_q, 32767, -32767}))
    pick = rng.random((n, q.n_in)) < 0.2
    zq = np.where(pick, rng.choice(ends, (n, q.n_in)), zq)
    zq[::53, rng.integers(q.n_in)] = ZQ_NONFINITE
    return zq.astype(np.int16)


@pytest.mark.parametrize("key", sorted(MODELS))
def test_c_numpy_and_the_definition_agree_bit_for_bit(key):
    _, q, _ = model(key)
    zq = codes(q, 20_000, 0)
    want, want_flags = forward(q, zq)
    for compact in (False, True):
        got, flags = c_model(key, compact).q_batch(zq)
        assert np.array_equal(got, want), f"compact={compact}: {np.count_nonzero(got != want)} margins differ"
        assert flags == int(np.bitwise_or.reduce(want_flags))
    rows, row_flags = c_model(key).q_rows(zq[:500])
    assert np.array_equal(rows, want[:500]) and np.array_equal(row_flags, want_flags[:500])
    m, f = numpy_model(key).predict_margin_q(zq)
    assert np.array_equal(m, want) and np.array_equal(f, want_flags)


@pytest.mark.parametrize("key", sorted(MODELS))
def test_the_proved_bound_holds_on_sampled_and_adversarial_codes(key):
    ir, q, b = model(key)
    zq = codes(q, 40_000, 1)
    m, flags = forward(q, zq)
    y, _ = R.forward_normalized(ir, np.clip(zq.astype(np.float64), -q.clip_q, q.clip_q) / 2.0**q.in_frac)
    ok = (flags & R.FLAG_NONFINITE) == 0
    err = np.abs(m / 2.0**q.out_frac - (y[:, 1] - y[:, 0]))[ok]
    assert err.max() <= b.margin, f"observed {err.max():.3g} > bound {b.margin:.3g}"
    assert err.max() > 0.0  # the comparison is not vacuous (the model does round)
    # against the model at the unrounded z
    z = np.random.default_rng(2).uniform(-ir.normalization.clip, ir.normalization.clip, (40_000, q.n_in))
    zq = np.round(z * 2.0**q.in_frac).astype(np.int16)
    m, _ = forward(q, zq)
    y, _ = R.forward_normalized(ir, z)
    assert np.abs(m / 2.0**q.out_frac - (y[:, 1] - y[:, 0])).max() <= b.margin_z


def test_the_bound_is_in_the_header_and_its_macros():
    ir, q, b = model("default")
    h = render(ir, "c", "tkq", precision="fixed")["tkq.h"]
    assert f"<= {b.margin:.6g}" in h and f"<= {b.margin_z:.6g}" in h
    macro = int(re.search(r"#define TKQ_MARGIN_BOUND_Q (\d+)", h).group(1))
    assert (macro - 1) / 2.0**q.out_frac < b.margin <= macro / 2.0**q.out_frac


@pytest.mark.parametrize("ood", ["unknown", "decide"])
def test_decisions_follow_the_threshold_and_the_ood_policy(ood):
    ir, q, _ = model("default")
    zq = codes(q, 20_000, 3)
    m, flags = forward(q, zq)
    want = traversable(q, m, flags, ood)
    got, _ = c_model("default", ood=ood).classify(zq)
    assert np.array_equal(got.astype(bool), want)
    assert np.array_equal(numpy_model("default", ood).classify_q(zq), want)
    out = (flags & R.FLAG_OUT_OF_DOMAIN) != 0
    assert out.any() and (~out).any()
    assert not got[(flags & R.FLAG_NONFINITE) != 0].any()
    if ood == "unknown":
        assert not got[out].any()
    else:
        assert np.array_equal(got[out].astype(bool), (m > q.threshold_q)[out] & ((flags[out] & 1) == 0))


def test_quantize_in_c_equals_numpy_and_rounds_to_nearest():
    ir, q, _ = model("default")
    rng = np.random.default_rng(4)
    mean, std = np.asarray(ir.normalization.mean), 1.0 / np.asarray(ir.normalization.inv_std)
    X = (mean + std * rng.normal(0, 2.5, (5_000, q.n_in))).astype(np.float32)
    X[::7, 2] = np.nan
    X[::11, 3] = np.inf
    X[::13, 4] = -np.inf
    X[::17, 5] = 3e38
    X[::19, 6] = -0.0
    zq_c, flags_c = c_model("default").quantize(X)
    zq_np, flags_np = numpy_model("default").quantize(X)
    assert np.array_equal(zq_c, zq_np) and flags_c == int(np.bitwise_or.reduce(flags_np))
    finite = np.isfinite(X).all(axis=1)
    assert (zq_c[~finite] == ZQ_NONFINITE).any(axis=1).all()
    mean32, inv32 = (np.asarray(v, dtype=np.float32) for v in (ir.normalization.mean, ir.normalization.inv_std))
    z32 = np.clip((X[finite] - mean32) * inv32, -np.float32(ir.normalization.clip), np.float32(ir.normalization.clip))
    assert np.abs(zq_c[finite] - z32.astype(np.float64) * 2.0**q.in_frac).max() <= 0.5  # float32 z, rounded


@pytest.mark.parametrize("compact", [False, True])
def test_selftest_passes_on_its_integer_goldens(compact):
    failures, err = c_model("default", compact).selftest()
    assert failures == 0 and err == 0.0


def test_selftest_catches_a_wrong_golden(tmp_path):
    ir, _, _ = model("kernels")
    files = render(ir, "c", "tkq_bad", precision="fixed")
    c = files["tkq_bad.c"]
    table = re.search(r"tkq_bad_golden_margin\[\d+\] = \{\n    (-?\d+)", c)
    files["tkq_bad.c"] = c[:table.start(1)] + str(int(table.group(1)) + 1) + c[table.end(1):]
    d = stage_sources(files)
    failures, _ = build_fixed_c_model(d / "tkq_bad.c", d / "tkq_bad.h", "tkq_bad", selftest=True).selftest()
    assert failures == 1


def _preprocessed(c_path: Path, *defines: str) -> str:
    return subprocess.run(["gcc", "-std=c99", "-E", "-P", *defines, f"-I{c_path.parent}", str(c_path)],
                          capture_output=True, text=True, check=True).stdout


def test_no_floating_point_without_the_float_helpers():
    ir, _, _ = model("kernels")
    d = stage_sources(render(ir, "c", "tkq_int", precision="fixed"))
    body = _preprocessed(d / "tkq_int.c").split("tkq_int_twos_complement_arithmetic_shift", 1)[1]
    code = re.sub(r'"(\\.|[^"\\])*"', '""', body)  # string literals (the info text) are not arithmetic
    assert not re.findall(r"\b(?:float|double)\b|\d\.\d*|\d[eE][+-]?\d", code)
    helpers = _preprocessed(d / "tkq_int.c", "-DTKQ_INT_WITH_FLOAT_HELPERS")
    assert re.search(r"\bfloat\b", helpers)  # the detector sees them where they are


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_strict_c99_with_every_option(tmp_path, cc):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    ir, _, _ = model("kernels")
    d = stage_sources(render(ir, "c", "tkq_strict", precision="fixed"))
    for opts in ([], ["-DTKQ_STRICT_COMPACT"], ["-DTKQ_STRICT_WITH_FLOAT_HELPERS", "-DTKQ_STRICT_WITH_SELFTEST"],
                 ["-DTKQ_STRICT_SELFTEST_MAIN", "-DTKQ_STRICT_WITH_SELFTEST", "-DTKQ_STRICT_COMPACT"]):
        cmd = [cc, "-std=c99", "-O2", *WARN_FLAGS, *opts, "-c", str(d / "tkq_strict.c"), "-o", str(tmp_path / "o.o")]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stderr}"


def test_the_numpy_target_decides_raw_features_like_the_c():
    ir, q, _ = model("default")
    X = np.random.default_rng(5).normal(0, 3, (3_000, q.n_in)) * (1.0 / np.asarray(ir.normalization.inv_std)) \
        + np.asarray(ir.normalization.mean)
    mod = numpy_model("default")
    zq, _ = c_model("default").quantize(X)
    got, _ = c_model("default").classify(zq)
    assert np.array_equal(mod.predict(X), got.astype(bool))


# -- bad input: one line naming the edge or the flag, exit 2, nothing written --------------------------
TINY_MARGIN = json.loads((REPO / "tests" / "golden" / "tiny_margin.json").read_text())


def _tanh_edge(data: dict) -> dict:
    return next(e for layer in data["layers"] for e in layer["edges"] if e.get("family") == "tanh")


def _edited(edit) -> dict:
    data = copy.deepcopy(TINY_MARGIN)
    edit(data)
    return data


BAD_FIXED = {
    "clip beyond int16": (lambda d: d["normalization"].__setitem__("clip", 1e6), "normalization.clip"),
    "pole in the domain": (lambda d: _tanh_edge(d).update(expr="p0*x/(1 - p1*x**2)", params={"p0": 1.0, "p1": 0.5}),
                           "edge (1, 0): a divisor reaches 0"),
    "no kernel": (lambda d: _tanh_edge(d).update(expr="p0*log(2 + sin(x))", params={"p0": 1.0}),
                  "edge (1, 0): log has no fixed-point kernel"),
    "sums beyond int32 codes": (lambda d: _tanh_edge(d).update(expr="p0*exp(p1*x**3)", params={"p0": 1.0, "p1": 1.0}),
                                "layers[1] input 0"),
    # found by the fuzzing below: a piecewise cubic's coefficient beyond the coarsest format
    "coefficient beyond every format": (lambda d: d["layers"][0]["edges"][2]["coef"][0].__setitem__(0, 1.0633823966279327e37),
                                        "fits no format"),
}


@pytest.mark.parametrize("case", sorted(BAD_FIXED))
def test_an_unrepresentable_manifest_is_refused_in_one_line(tmp_path, case):
    edit, needle = BAD_FIXED[case]
    (tmp_path / "m.json").write_text(json.dumps(_edited(edit)))
    before = tree(tmp_path)
    r = cli(tmp_path, "export", "--target", "c", "--precision", "fixed", "--lite", "m.json", "--out", "out")
    refused(r, needle, tmp_path, before)


@pytest.mark.parametrize("args, needle", [
    (["--form", "spline"], "--precision fixed"),
    (["--with-features"], "--with-features"),
    (["--lite", str(REPO / "tests" / "golden" / "tiny_lite.json")], "edge (0, 0): a spline edge"),
    (["--precision", "double"], "--precision"),
])
def test_fixed_export_flags_are_checked(tmp_path, args, needle):
    before = tree(tmp_path)
    r = cli(tmp_path, "export", "--target", "c", "--precision", "fixed", *args, "--out", "out")
    refused(r, needle, tmp_path, before)


def test_the_default_fixed_export_writes_both_files(tmp_path):
    r = cli(tmp_path, "export", "--target", "c", "--precision", "fixed", "--out", "out")
    assert r.rc == 0, r.err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["travkan_lite_fixed.c", "travkan_lite_fixed.h"]


FLOAT_PATHS = [p for p in json_paths(TINY_MARGIN) if type(json_get(TINY_MARGIN, p)) is float]
NUMBERS = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [0.0, -0.0, 1e-320, 1e-45, 1e-6, 3.4e38, 1e300, -1e300, 1e6, -1e6, 40.0, -40.0])


@pytest.mark.filterwarnings("error::RuntimeWarning")
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(FLOAT_PATHS), NUMBERS), min_size=1, max_size=3))
def test_a_fuzzed_manifest_is_refused_or_keeps_its_bound(changes):
    """Whatever validates either renders in both fixed targets -- bit-exact with the definition and
    inside its proved bound -- or is refused in one line; nothing wraps."""
    data = copy.deepcopy(TINY_MARGIN)
    for path, value in changes:
        json_get(data, path[:-1])[path[-1]] = value
    try:
        ir = IR.from_dict(data, "--lite m.json")
        files = render(ir, "numpy", "tkq_fuzz", precision="fixed")
        render(ir, "c", "tkq_fuzz", precision="fixed", selftest_vectors=0)
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    q = build(ir)
    b = bound(q, ir)
    zq = codes(q, 400, 7)
    m, flags = load_numpy_source(files["tkq_fuzz.py"], "tkq_fuzz").predict_margin_q(zq)
    assert np.array_equal((m, flags), forward(q, zq))
    y, _ = R.forward_normalized(ir, np.clip(zq.astype(np.float64), -q.clip_q, q.clip_q) / 2.0**q.in_frac)
    ok = (flags & R.FLAG_NONFINITE) == 0
    assert np.all(np.abs(m / 2.0**q.out_frac - (y[:, 1] - y[:, 0]))[ok] <= b.margin)


def _default_decisions(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """generated/'s float Lite (NAME_classify_f32_batch) and integer Lite (NAME_quantize_f32, then
    NAME_classify_q_batch) on the same feature rows."""
    gen = REPO / "generated"
    flt = build_c_model(gen / "travkan_lite.c", gen / "travkan_lite.h", "travkan_lite")
    fix = build_fixed_c_model(gen / "travkan_lite_fixed.c", gen / "travkan_lite_fixed.h", "travkan_lite_fixed")
    X = np.ascontiguousarray(X, dtype=np.float32)
    return flt.classify(X)[0], fix.classify(fix.quantize(X)[0])[0]


def _assert_decisions_agree(tables: list[np.ndarray]) -> None:
    X = np.concatenate(tables)
    go_f, go_q = _default_decisions(X)
    same = go_f == go_q
    assert len(X) > 2_000 and 0.2 < go_f.mean() < 0.9  # real cells of both classes
    assert same.mean() >= 0.999, f"{int((~same).sum())} of {len(X)} cells decided differently"


def test_default_fixed_lite_decides_like_the_float_lite_on_simulated_test_scans():
    """Issue target: >= 99.9 % of the cells of the default model's simulated test scans (seed 1,
    sequence 08, as train/make_default.sh) get the float Lite's decision (scripts/fixed_figures.py
    agreement measures the whole split)."""
    scans = [simulate_points(1, i, "hdl64", "08")[0].astype(np.float64) for i in (3, 9)]
    _assert_decisions_agree([F.compute_features(Scan(xyz=np.ascontiguousarray(p[:, :3]),
                                                     remission=np.ascontiguousarray(p[:, 3])))[1] for p in scans])


def test_default_fixed_lite_decides_like_the_float_lite_on_shared_kitti(kitti_root):
    frames = sorted((kitti_root / "sequences" / "00" / "velodyne").glob("*.bin"))[:3]
    _assert_decisions_agree([F.compute_features(semantickitti.read(f))[1] for f in frames])


def test_a_subnormal_coefficient_gets_the_finest_format_not_an_overflow():
    """Found by the fuzzing above: 2^31 / 1e-320 overflows to inf, and floor(log2(inf)) is no integer."""
    from travkan_codegen.quant.kernels import frac_for

    assert frac_for(1e-320) == 62 and frac_for(1.0) == 30
    data = copy.deepcopy(TINY_MARGIN)
    json_get(data, ("layers", 1, "edges", 2, "coef", 0))[0] = 1e-320
    try:
        render(IR.from_dict(data, "m.json"), "numpy", "tkq_sub", precision="fixed")
    except InputError as exc:  # refused in one line is the other allowed outcome
        assert "\n" not in str(exc)
