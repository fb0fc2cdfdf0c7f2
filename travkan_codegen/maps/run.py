"""Map a recording: per scan a PNG and an .npz, one overview, a summary.json; all into a fresh
folder that replaces ``out`` only once every scan is done (a failure leaves ``out`` as it was).

The main process reads the scans in order and runs the model on each (the Python path, and with the
C backend the compiled extractor and model beside it); with ``jobs`` > 1 a pool of workers draws
and writes each scan's files (``outputs.write_scan``), so a worker holds no model (at most 2 * jobs
scans' per-cell arrays are in flight). On a Dask cluster (``client``) each task maps a whole scan.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections import deque
from concurrent.futures import Future
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from ..atomic import check_output, staged
from ..data.cluster import ordered
from ..data.features import dropped_warning, usable_points
from ..data.grid import PolarGrid
from ..data.labels import cell_labels
from ..data.readers import ScanFile, iter_scan_file
from ..data.scan import Scan
from ..errors import InputError, param
from ..data.workers import worker_pool
from . import render
from .outputs import ScanOutput, write_scan
from .predict import CBackend, ModelSpec, Predictor, sigmoid

SUMMARY = "summary.json"
OVERVIEW = "overview.png"
MAX_THUMBS = 36
FORMAT = "travkan-codegen/map/1"


@dataclass(frozen=True)
class MapSettings:
    spec: ModelSpec
    grid: PolarGrid
    backend: str  # "torch" (the Python path) or "c"
    terrain: str = "reference"
    cross_sensor: bool = False  # accept scans at another intensity scale than the model's


def stem_of(frame_id: str) -> str:
    """A file name from a frame id (``00/000000`` -> ``00_000000``), safe on any file system."""
    stem = re.sub(r"[^A-Za-z0-9._-]", "-", frame_id.replace("/", "_"))
    return "_" + stem[1:] if stem.startswith(".") else stem or "scan"


def iter_selected(files: Sequence[ScanFile], every: int, warn: Callable[[str], None]) -> Iterator[Scan]:
    """Every ``every``-th scan of the files, in order."""
    index = 0
    for item in files:
        for scan in iter_scan_file(item, warn):
            if index % every == 0:
                yield scan
            index += 1


def _cell_array(n_cells: int, ids: np.ndarray, values: np.ndarray, fill) -> np.ndarray:
    out = np.full(n_cells, fill, dtype=np.asarray(values).dtype)
    out[ids] = values
    return out


def scan_output(scan: Scan, settings: MapSettings, predictor: Predictor,
                c_cells: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[ScanOutput, dict]:
    """One scan's files to write (``outputs.write_scan``) and its summary row."""
    grid = settings.grid
    ids, margin, binning, outside = predictor.cells(scan, grid)
    threshold = predictor.threshold
    p_threshold = float(sigmoid(threshold))
    prob = sigmoid(margin).astype(np.float32)
    decision = ((margin > threshold) & ~outside).astype(np.uint8)  # out of the domain: unknown, not traversable
    cell_outside = _cell_array(grid.n_cells, ids, outside, False)
    arrays: dict[str, np.ndarray] = {}
    row: dict = {"frame_id": scan.frame_id, "source": scan.source, "points": scan.n_points}
    if c_cells is not None:  # what the robot computes is what the map shows; the Python path is kept beside it
        c_ids, c_prob = c_cells
        c_decision = ((c_prob.astype(np.float64) > p_threshold) & ~cell_outside[c_ids]).astype(np.uint8)
        py_dec = _cell_array(grid.n_cells, ids, decision.astype(np.int8), -1)
        c_dec = _cell_array(grid.n_cells, c_ids, c_decision.astype(np.int8), -1)
        differing = np.flatnonzero(py_dec != c_dec)
        common = np.intersect1d(ids, c_ids)
        common = common[~cell_outside[common]]  # outside the domain the C says P = 0 (export --ood unknown)
        dp = np.abs(_cell_array(grid.n_cells, c_ids, c_prob, np.nan)[common]
                    - _cell_array(grid.n_cells, ids, prob, np.nan)[common])
        arrays.update(python_cell_id=ids.astype(np.int32), python_prob=prob, python_decision=decision,
                      differing_cell_id=differing.astype(np.int32))
        row.update(c_differing_cells=int(differing.size), c_differing_cell_ids=differing[:20].tolist(),
                   c_max_abs_prob_diff=float(dp.max()) if dp.size else 0.0)
        ids, prob, decision = c_ids, c_prob, c_decision
    arrays.update(cell_id=ids.astype(np.int32), prob=prob, decision=decision, out_of_domain=cell_outside[ids])
    cell_prob = _cell_array(grid.n_cells, ids, prob.astype(np.float64), np.nan)
    cell_prob[cell_outside] = np.nan  # painted in the unknown colour
    n_out = int(cell_outside[ids].sum())
    row.update(valid_cells=int(ids.size), traversable_cells=int(decision.sum()), out_of_domain_cells=n_out,
               out_of_domain_share=n_out / max(ids.size, 1))
    cell_dec = _cell_array(grid.n_cells, ids, decision.astype(np.int8), np.int8(-1))
    truth_all, wrong_title = None, ""
    if scan.labels is not None:
        y, keep = cell_labels(scan.labels, binning, scan.label_scheme, settings.terrain)
        truth_all = _cell_array(grid.n_cells, binning.cell_ids[keep], y[keep], np.int8(-1))
        truth = truth_all[ids]
        known = truth >= 0
        wrong = known & (decision != truth)
        arrays["truth"] = truth
        wrong_title = f"wrong cells: {int(wrong.sum())} of {int(known.sum())}"
        row.update(labelled_cells=int(known.sum()), wrong_cells=int(wrong.sum()),
                   false_traversable=int((wrong & (decision == 1)).sum()))
    stem = stem_of(scan.frame_id)
    arrays.update(frame_id=np.array(scan.frame_id), source=np.array(scan.source), threshold=np.float64(threshold))
    share = 100.0 * row["traversable_cells"] / max(ids.size, 1)
    title = (f"{scan.frame_id}   {scan.n_points} points, {ids.size} valid cells, {share:.1f} % traversable "
             f"(margin > {threshold:g}), {100 * row['out_of_domain_share']:.1f} % outside the model's domain")
    row["files"] = [f"{stem}.png", f"{stem}.npz"]
    output = ScanOutput(stem, arrays, title, "generated C" if c_cells is not None else "Python", cell_prob, truth_all,
                        cell_dec, wrong_title, p_threshold)
    return output, row


def map_scan(scan: Scan, settings: MapSettings, predictor: Predictor, out: Path,
             c_cells: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """Write ``<stem>.npz`` and ``<stem>.png`` for one scan; return its summary row."""
    output, row = scan_output(scan, settings, predictor, c_cells)
    write_scan(output, settings.grid, out)
    return row


# A worker holds matplotlib and one figure at a time: 165-193 MB RSS measured over 24 KITTI scans
# (docs/readers-and-maps.md, "Memory and --jobs"); --jobs is bounded by the memory at this much a worker.
WORKER_BYTES = 256 * 2**20


def _cluster_map(job: tuple[Scan, tuple | None], settings: MapSettings, predictor: Predictor) -> tuple[dict, dict]:
    """One scan's map on a cluster worker, into a folder of its own: (summary row, {file name: bytes}),
    so the client writes the files and the workers need no access to ``out``."""
    scan, c_cells = job
    with tempfile.TemporaryDirectory() as tmp:
        row = map_scan(scan, settings, predictor, Path(tmp), c_cells)
        return row, {name: (Path(tmp) / name).read_bytes() for name in row["files"]}


def map_scans(scans: Iterator[Scan], settings: MapSettings, out: Path, jobs: int = 1,
              progress: Callable[[int], None] | None = None, client=None,
              warn: Callable[[str], None] | None = None) -> list[dict]:
    """Summary rows of every scan in order. The model runs here, and with ``jobs`` > 1 a pool of workers
    draws and writes the files (``outputs.write_scan``; at most 2 * jobs scans in flight); a Dask
    ``client`` maps whole scans as tasks on its cluster (the model sent to every worker once)."""
    predictor = Predictor(settings.spec)
    rows: list[dict] = []
    stems: set[str] = set()
    c: CBackend | None = None

    def jobs_of() -> Iterator[tuple[Scan, tuple | None]]:
        nonlocal c
        for scan in scans:
            scan = usable_points(scan, predictor.feature_set)
            dropped = dropped_warning(scan)
            if dropped and warn:
                warn(dropped)
            stem = stem_of(scan.frame_id)
            if stem in stems:
                raise InputError(f"{scan.source}: frame id {scan.frame_id!r} gives the file name {stem} twice")
            stems.add(stem)
            scales = predictor.check_scan(scan, settings.cross_sensor)
            if settings.backend == "c" and c is None:  # the extractor bakes the scans' scales in
                c = CBackend(predictor, settings.grid, scales)
            if c is not None and scales != c.scales:
                raise InputError(f"{scan.source}: intensity scale differs from the earlier scans' (the C extractor "
                                 f"bakes one in); give {param('intensity_scale')}")
            yield scan, c.cells(scan) if c is not None else None

    def done(row: dict) -> None:
        rows.append(row)
        if progress:
            progress(1)

    if client is not None:
        shared = client.scatter(predictor, broadcast=True)
        for row, files in ordered(client, _cluster_map, jobs_of(), lambda job: job[0].source, settings, shared):
            for name, data in files.items():
                (out / name).write_bytes(data)
            done(row)
        return rows
    if jobs <= 1:
        for scan, c_cells in jobs_of():
            done(map_scan(scan, settings, predictor, out, c_cells))
        return rows
    pool = worker_pool(jobs)
    pending: deque[tuple[Future, dict]] = deque()

    def collect() -> None:
        future, row = pending.popleft()
        future.result()
        done(row)

    try:
        for scan, c_cells in jobs_of():
            output, row = scan_output(scan, settings, predictor, c_cells)
            pending.append((pool.submit(write_scan, output, settings.grid, out), row))
            while len(pending) >= 2 * jobs or (pending and pending[0][0].done()):
                collect()
        while pending:
            collect()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return rows


def write_overview(out: Path, rows: list[dict], grid: PolarGrid, label: str) -> None:
    """overview.png from the scans' .npz files (at most MAX_THUMBS thumbnails, evenly spread)."""
    picks = np.unique(np.linspace(0, len(rows) - 1, min(len(rows), MAX_THUMBS)).round().astype(int))
    thumbs = []
    for i in picks:
        with np.load(out / rows[i]["files"][1]) as z:
            prob = np.where(z["out_of_domain"], np.nan, z["prob"].astype(np.float64))
            cell_prob = _cell_array(grid.n_cells, z["cell_id"], prob, np.nan)
        thumbs.append((rows[i]["frame_id"], render.prob_colours(cell_prob)))
    share = np.array([r["traversable_cells"] / max(r["valid_cells"], 1) for r in rows])
    wrong = None
    if all("wrong_cells" in r for r in rows):
        wrong = np.array([r["wrong_cells"] / max(r["labelled_cells"], 1) for r in rows])
    title = f"{len(rows)} scans, {label}" + (f" ({len(picks)} shown)" if len(picks) < len(rows) else "")
    outside = np.array([r["out_of_domain_share"] for r in rows])
    render.overview_figure(out / OVERVIEW, grid, title, thumbs, share, wrong, outside)


def check_out(out: str | os.PathLike) -> Path:
    """Refuse an ``out`` that is a file, or a non-empty folder this verb did not write (no SUMMARY)."""
    return check_output(out, param("out"), "whole", SUMMARY, "a map folder")


def run_map(files: Sequence[ScanFile], settings: MapSettings, out: Path, every: int = 1, jobs: int = 1,
            progress: Callable[[int], None] | None = None, warn: Callable[[str], None] | None = None,
            client=None) -> dict:
    """Map the files into ``out`` (replaced as a whole at the end); return the summary."""
    out = check_out(out)
    with staged() as st:
        tmp = st.whole(out, param("out"))
        rows = map_scans(iter_selected(files, every, warn or (lambda m: None)), settings, tmp, jobs, progress, client,
                         warn)
        write_overview(tmp, rows, settings.grid, settings.spec.label())
        summary = {"format": FORMAT, "model": settings.spec.label(), "model_files": asdict(settings.spec),
                   "backend": settings.backend, "grid": settings.grid.to_dict(), "every": every, "scans": rows}
        (tmp / SUMMARY).write_text(json.dumps(summary, indent=1, sort_keys=True))
    return summary
