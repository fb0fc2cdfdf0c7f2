"""``travkan-codegen map`` as a user runs it: a bag of the shared KITTI frames in, pictures out,
checked as images (size, the colour of known cells, grey where no points are) and as data."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from _clouds import PC2, Field, cloud_message, kitti_fields, typestores, write_pcd, write_rosbag2
from travkan_codegen.cli import main
from travkan_codegen.data.features import compute_features
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.labels import cell_labels
from travkan_codegen.data.readers import semantickitti
from travkan_codegen.emit.inputs import default_model_dir
from travkan_codegen.ir.manifest import DEFAULT_DOMAIN_MARGIN
from travkan_codegen.maps import render
from travkan_codegen.maps.predict import ModelSpec, Predictor
from travkan_codegen.maps.run import MapSettings, map_scan, stem_of
from travkan_codegen.model.checkpoint import load_checkpoint
from travkan_codegen.model.deployment import model_threshold

T0 = 1_700_000_000_000_000_000
DT = 100_000_000
GRID = PolarGrid()


def cli(*argv: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "travkan_codegen", *argv], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def kitti(kitti_root):
    seq = kitti_root / "sequences" / "00"
    return [semantickitti.read(seq / "velodyne" / f"{i:06d}.bin", seq / "labels" / f"{i:06d}.label") for i in range(3)]


@pytest.fixture(scope="module")
def labelled_bag(kitti, tmp_path_factory) -> Path:
    """A rosbag2 folder of the three KITTI frames, and its label sidecar folder."""
    ts2, _ = typestores()
    root = tmp_path_factory.mktemp("bags")
    write_rosbag2(root / "drive", [("/points", T0 + i * DT, cloud_message(ts2, kitti_fields(s), stamp_ns=T0 + i * DT), PC2)
                                   for i, s in enumerate(kitti)])
    (root / "drive.labels").mkdir()
    for i, s in enumerate(kitti):
        s.labels.astype("<u4").tofile(root / "drive.labels" / f"1700000000.{i * DT:09d}.label")
    return root


@pytest.fixture(scope="module")
def mapped(labelled_bag, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("map") / "maps"
    proc = cli("map", "--intensity-scale", "1", "--dataset", "rosbag", "--root", str(labelled_bag), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return out, proc


def default_probabilities(scan) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell ids, P(traversable) and whether each cell lies outside the model's domain (a normalised
    input beyond its first-layer grid by more than the default margin) of the packaged model on the
    original KITTI scan, computed here."""
    model = load_checkpoint(default_model_dir() / "model.pt")
    ids, X = compute_features(scan)
    x = torch.from_numpy(X.astype(np.float32))
    with torch.no_grad():
        logits = model(x).double().numpy()
        z = model.normalize(x).double().numpy()
    grid, k = model.layers[0].grid.double().numpy(), model.layers[0].k
    outside = ((z < grid[:, k] - DEFAULT_DOMAIN_MARGIN) | (z > grid[:, -k - 1] + DEFAULT_DOMAIN_MARGIN)).any(axis=1)
    return ids, 1.0 / (1.0 + np.exp(logits[:, 0] - logits[:, 1])), outside


def test_map_outputs_and_data(mapped, kitti):
    out, proc = mapped
    stems = [f"drive_1700000000.{i * DT:09d}" for i in range(3)]
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"{s}.png" for s in stems] + [f"{s}.npz" for s in stems] + ["overview.png", "summary.json"])
    summary = json.loads((out / "summary.json").read_text())
    assert [r["frame_id"] for r in summary["scans"]] == [f"drive/1700000000.{i * DT:09d}" for i in range(3)]
    assert summary["model"] == "default model" and summary["model_files"] == {"model": None, "lite": None}
    assert "3 scans mapped" in proc.stdout and "wrong cells:" in proc.stdout
    threshold = model_threshold(load_checkpoint(default_model_dir() / "model.pt"))  # on the margin
    for stem, scan in zip(stems, kitti):
        z = np.load(out / f"{stem}.npz")
        ids, prob, outside = default_probabilities(scan)
        np.testing.assert_array_equal(z["cell_id"], ids)
        np.testing.assert_allclose(z["prob"], prob, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(z["out_of_domain"], outside)
        # margin > threshold, and never for a cell outside the domain (unknown)
        np.testing.assert_array_equal(z["decision"], (prob > 1.0 / (1.0 + np.exp(-threshold))) & ~outside)
        row = next(r for r in summary["scans"] if r["files"][1] == f"{stem}.npz")
        assert row["out_of_domain_cells"] == int(outside.sum())
        y, keep = cell_labels(scan.labels, GRID.bin(scan.xyz))
        np.testing.assert_array_equal(z["truth"], np.where(keep, y, -1))
        assert float(z["threshold"]) == threshold and json.loads(str(z["grid"])) == GRID.to_dict()


def _cell_centres(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ring, sector = cells % GRID.rings, cells // GRID.rings
    rho = GRID.r_min + (ring + 0.5) * GRID.dr
    phi = (sector + 0.5) * GRID.dtheta
    return rho * np.cos(phi), rho * np.sin(phi), rho


def _clear_cells(px: int = render.PANEL_PX) -> np.ndarray:
    """Cells whose centre pixel and its 8 neighbours all lie in the cell, away from the range rings
    and out of the quadrant where the ring labels are written."""
    lut = render.pixel_cells(GRID, px)
    cells = np.arange(GRID.n_cells)
    x, y, rho = _cell_centres(cells)
    rows, cols = (np.floor(v).astype(int) for v in render.pixel_of(x, y, GRID, px))
    ok = np.ones(cells.size, dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            ok &= lut[np.clip(rows + dr, 0, px - 1), np.clip(cols + dc, 0, px - 1)] == cells
    scale = px / (2 * render.half_width(GRID))
    step = render.ring_step(GRID)
    ok &= np.abs(rho - step * np.round(rho / step)) * scale > 3
    ok &= ~((x > 0) & (y < 0))
    return cells[ok]


def _pixels(image: np.ndarray, panel: int, n_panels: int, cells: np.ndarray) -> np.ndarray:
    _, corners, _ = render.panel_boxes(n_panels)
    left, top = corners[panel]
    x, y, _ = _cell_centres(cells)
    rows, cols = (np.floor(v).astype(int) for v in render.pixel_of(x, y, GRID, render.PANEL_PX))
    return image[top + rows, left + cols]


def test_map_png_is_the_grid(mapped, kitti):
    """Size from the layout; the colour of each clear known cell (grey where it is outside the model's
    domain); grey where too few points fell."""
    import matplotlib
    from matplotlib.image import imread

    out, _ = mapped
    stem = f"drive_1700000000.{0:09d}"
    image = imread(out / f"{stem}.png")
    (width, height), _, _ = render.panel_boxes(3)
    assert image.shape == (height, width, 4)
    z = np.load(out / f"{stem}.npz")
    clear = _clear_cells()
    known = np.intersect1d(clear, z["cell_id"])
    assert known.size > 300
    where = np.searchsorted(z["cell_id"], known)
    cmap = matplotlib.colormaps[render.CMAP]
    tol = 1.5 / 255
    colours = np.where(z["out_of_domain"][where][:, None], np.asarray(render.UNKNOWN)[None, :3],
                       cmap(z["prob"][where].astype(np.float64))[:, :3])
    assert 0 < z["out_of_domain"][where].sum() < where.size  # both kinds of cells are checked
    np.testing.assert_allclose(_pixels(image, 0, 3, known)[:, :3], colours, atol=tol)
    truth = z["truth"][where]
    np.testing.assert_allclose(_pixels(image, 1, 3, known)[:, :3], cmap(truth.astype(np.float64))[:, :3], atol=tol)
    wrong = z["decision"][where] != truth
    expected = np.where(wrong[:, None], np.where((z["decision"][where] == 1)[:, None], render.FALSE_TRAVERSABLE,
                                                 render.FALSE_OBSTACLE), render.CORRECT)
    np.testing.assert_allclose(_pixels(image, 2, 3, known)[:, :3], expected[:, :3], atol=tol)
    assert wrong.any() and (~wrong).any()
    counts = np.bincount(GRID.cell_of(kitti[0].xyz) + 1, minlength=GRID.n_cells + 1)[1:]
    empty = clear[counts[clear] == 0]
    sparse = clear[(counts[clear] > 0) & (counts[clear] < GRID.min_points)]
    assert empty.size > 300 and sparse.size > 10
    for panel in range(3):
        for cells in (empty, sparse):
            np.testing.assert_allclose(_pixels(image, panel, 3, cells), np.tile(render.UNKNOWN, (cells.size, 1)), atol=tol)
    _, corners, _ = render.panel_boxes(3)
    left, top = corners[0]
    np.testing.assert_array_equal(image[top + 2, left + 2], [1, 1, 1, 1])  # outside the grid: white
    centre = image[top + render.PANEL_PX // 2 - 2: top + render.PANEL_PX // 2 + 3,
                   left + render.PANEL_PX // 2 - 2: left + render.PANEL_PX // 2 + 3, :3]
    assert centre.max(axis=-1).min() < 0.1  # the sensor marker at the centre


def test_map_overview(mapped):
    from matplotlib.image import imread

    out, _ = mapped
    image = imread(out / "overview.png")
    assert image.shape[1] == 2 * render.MARGIN_PX + 3 * (render.THUMB_PX + 20) and image.shape[2] == 4
    assert (np.abs(image[..., :3] - render.UNKNOWN[:3]).max(axis=-1) < 2 / 255).mean() > 0.05  # the grids are drawn


@pytest.fixture(scope="module")
def small_model(kitti, tmp_path_factory) -> Path:
    """A TravKAN [29, 4, 2] (seeded, normalised on frame 0's cells): quick to compile as C."""
    from travkan_codegen.data.features import feature_names
    from travkan_codegen.model.checkpoint import save_checkpoint
    from travkan_codegen.model.kan import TravKAN

    _, X = compute_features(kitti[0])
    torch.manual_seed(0)
    model = TravKAN(feature_names(), hidden=4, grid_size=5, seed=1)
    model.set_normalization(torch.from_numpy(X.astype(np.float32)))
    path = tmp_path_factory.mktemp("model") / "small.pt"
    save_checkpoint(model, path)
    return path


@pytest.fixture(scope="module")
def frame1_pcd(kitti, tmp_path_factory) -> Path:
    scan = kitti[1]
    cols = {"x": scan.xyz[:, 0], "y": scan.xyz[:, 1], "z": scan.xyz[:, 2], "intensity": scan.remission}
    return write_pcd(tmp_path_factory.mktemp("pcd") / "f1.pcd", cols, dict.fromkeys(cols, np.float32), "binary_compressed")


def test_map_c_backend(tmp_path, frame1_pcd, small_model):
    """A PCD of frame 1 (no labels: one panel) through the generated C extractor and model: its
    differences from the Python path are counted, listed and few."""
    out = tmp_path / "m"
    proc = cli("map", "--model", str(small_model), "--backend", "c", "--intensity-scale", "1", "--dataset", "pcd", "--root", str(frame1_pcd),
               "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    (row,) = json.loads((out / "summary.json").read_text())["scans"]
    z = np.load(out / "f1.npz")
    np.testing.assert_array_equal(z["cell_id"], z["python_cell_id"])
    a = np.full(GRID.n_cells, -1)
    b = np.full(GRID.n_cells, -1)
    a[z["cell_id"]], b[z["python_cell_id"]] = z["decision"], z["python_decision"]
    np.testing.assert_array_equal(z["differing_cell_id"], np.flatnonzero(a != b))
    assert row["c_differing_cells"] == z["differing_cell_id"].size <= z["cell_id"].size // 200
    assert 0.0 < row["c_max_abs_prob_diff"] < 1e-4  # over the cells inside the domain
    outside = z["out_of_domain"]  # the untrained model's few-cell domain: many cells outside, where C says P = 0
    assert outside.any() and (z["prob"][outside] == 0).all() and not z["decision"][outside].any()
    assert f"generated C vs Python: {row['c_differing_cells']} differing cells over {z['cell_id'].size}" in proc.stdout
    from matplotlib.image import imread

    assert imread(out / "f1.png").shape[:2] == render.panel_boxes(1)[0][::-1]
    assert "truth" not in z


def test_map_lite_python_path(tmp_path, frame1_pcd, kitti):
    """--lite maps with the manifest's NumPy reference on the scan's float32 features."""
    from travkan_codegen.ir.reference import forward
    from travkan_codegen.ir.manifest import IR

    lite = default_model_dir() / "lite.json"
    assert main(["map", "--quiet", "--lite", str(lite), "--intensity-scale", "1", "--dataset", "pcd", "--root", str(frame1_pcd),
                 "--out", str(tmp_path / "m")]) == 0
    z = np.load(tmp_path / "m" / "f1.npz")
    ids, X = compute_features(kitti[1])
    logits, _ = forward(IR.from_json(lite), X.astype(np.float32).astype(np.float64))
    np.testing.assert_array_equal(z["cell_id"], ids)
    np.testing.assert_allclose(z["prob"], 1.0 / (1.0 + np.exp(logits[:, 0] - logits[:, 1])), rtol=0, atol=1e-6)


def test_map_reports_a_differing_cell(tmp_path, kitti):
    """The comparison itself: a C result with one cell flipped and one cell missing is reported."""
    scan = kitti[2]
    predictor = Predictor(ModelSpec())
    ids, margin, _, outside = predictor.cells(scan, GRID)
    prob = (1.0 / (1.0 + np.exp(-margin))).astype(np.float32)
    flipped = 1 + int(np.argmax((prob[1:] > 0.9) & ~outside[1:]))  # a cell decided traversable
    c_prob = prob.copy()
    c_prob[flipped] = 0.1
    row = map_scan(scan, MapSettings(ModelSpec(), GRID, "c"), predictor, tmp_path, (ids[1:], c_prob[1:]))
    assert row["c_differing_cells"] == 2 and row["c_differing_cell_ids"] == sorted([int(ids[0]), int(ids[flipped])])


def test_map_bad_input(tmp_path, labelled_bag, kitti):
    """One line naming the argument or message, exit 2, and no output folder."""
    base = ["map", "--intensity-scale", "1", "--dataset", "rosbag", "--root", str(labelled_bag)]
    out = tmp_path / "m"
    cases = [
        (["--every", "0", "--out", str(out)], "--every 0: must be at least 1"),
        (["--model", "a.pt", "--lite", "b.json", "--out", str(out)], "--model/--lite: give one of them, not both"),
        (["--out", str(labelled_bag / "drive" / "metadata.yaml")], "exists and is not a folder"),
        (["--out", str(labelled_bag)], "not a map folder"),
        (["--topic", "/nope", "--out", str(out)], "--topic /nope: not in"),
    ]
    for argv, words in cases:
        err = _main_error(base + argv)
        assert words in err, err
        assert not out.exists()


def _main_error(argv: list[str]) -> str:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stderr(buf):
        assert main(argv + ["--quiet"]) == 2
    lines = buf.getvalue().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("travkan-codegen: error: "), lines
    return lines[0]


def test_map_bad_message_then_skip_bad(tmp_path, kitti):
    """A bad message stops the map (nothing written); --skip-bad maps the rest and names it."""
    ts2, _ = typestores()
    good = [Field(f.name, f.values) for f in kitti_fields(kitti[0])]
    bad = cloud_message(ts2, good[:2] + good[3:], stamp_ns=T0 + DT)  # no z
    write_rosbag2(tmp_path / "b", [("/points", T0, cloud_message(ts2, good, stamp_ns=T0), PC2), ("/points", T0 + DT, bad, PC2)])
    out = tmp_path / "m"
    err = _main_error(["map", "--intensity-scale", "1", "--dataset", "rosbag", "--root", str(tmp_path / "b"), "--out", str(out)])
    assert "message 1 at bag time 1700000000.100000000" in err and "no 'z' field" in err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".m.")]
    assert main(["map", "--quiet", "--skip-bad", "--intensity-scale", "1", "--dataset", "rosbag", "--root", str(tmp_path / "b"), "--out", str(out)]) == 0
    assert [r["frame_id"] for r in json.loads((out / "summary.json").read_text())["scans"]] == ["b/1700000000.000000000"]


def test_map_jobs_and_every_and_rerun(labelled_bag, mapped, tmp_path):
    """--jobs 2 --every 2 maps scans 0 and 2 exactly as one process does; re-running replaces the folder."""
    out = tmp_path / "m"
    assert main(["map", "--quiet", "--jobs", "2", "--every", "2", "--intensity-scale", "1", "--dataset", "rosbag", "--root", str(labelled_bag),
                 "--out", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.npz")) == [f"drive_1700000000.{i * DT:09d}.npz" for i in (0, 2)]
    for p in out.glob("*.npz"):
        a, b = np.load(p), np.load(mapped[0] / p.name)
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key])
    assert main(["map", "--quiet", "--every", "3", "--intensity-scale", "1", "--dataset", "rosbag", "--root", str(labelled_bag),
                 "--out", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.npz")) == [f"drive_1700000000.{0:09d}.npz"]


def test_stem_of_frame_ids():
    assert stem_of("00/000000") == "00_000000"
    assert stem_of("../x y") == "_._x-y"
