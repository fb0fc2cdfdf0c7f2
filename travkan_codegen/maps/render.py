"""Bird's-eye pictures of the polar grid: per-cell colours rasterised through a pixel -> cell
lookup, laid out at fixed pixel positions so the PNGs can be checked pixel by pixel.

View: the sensor at the centre, forward (+x) up, left (+y) to the left; range rings every
``ring_step`` metres; pixels outside the grid's annulus are white, cells without enough points
(unknown) grey. Panels are PANEL_PX square, the thumbnails of the overview THUMB_PX.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import numpy as np

from ..data.grid import PolarGrid

DPI = 100
PANEL_PX = 720
THUMB_PX = 240
EXTENT = 1.05  # the picture spans +-EXTENT * r_max
MARGIN_PX, GAP_PX, TOP_PX, BOTTOM_PX, CBAR_PX, CBAR_LABEL_PX = 20, 50, 70, 60, 24, 90
CMAP = "RdYlGn"  # red: not traversable, green: traversable
UNKNOWN = (0.62, 0.62, 0.62, 1.0)
OUTSIDE = (1.0, 1.0, 1.0, 1.0)
CORRECT = (0.88, 0.88, 0.88, 1.0)
FALSE_TRAVERSABLE = (0.84, 0.0, 0.55, 1.0)  # called traversable, is not: the dangerous error
FALSE_OBSTACLE = (0.12, 0.35, 0.85, 1.0)  # called an obstacle, is traversable


def half_width(grid: PolarGrid) -> float:
    return EXTENT * grid.r_max


def pixel_of(x: np.ndarray, y: np.ndarray, grid: PolarGrid, px: int) -> tuple[np.ndarray, np.ndarray]:
    """(row, column) of sensor-frame points in a px-square panel (fractional; floor gives the pixel)."""
    r = half_width(grid)
    return (r - np.asarray(x)) / (2 * r) * px, (r - np.asarray(y)) / (2 * r) * px


@lru_cache(maxsize=8)
def pixel_cells(grid: PolarGrid, px: int) -> np.ndarray:
    """Flat cell id under the centre of every pixel of a px-square panel (int64 [px, px], -1 outside)."""
    r = half_width(grid)
    centres = r - (np.arange(px) + 0.5) * (2 * r / px)
    x, y = np.meshgrid(centres, centres, indexing="ij")
    xyz = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    return grid.cell_of(xyz).reshape(px, px)


def _cmap():
    import matplotlib  # here and below: matplotlib takes ~0.5 s to import, which only drawing should pay

    return matplotlib.colormaps[CMAP]


def prob_colours(prob: np.ndarray) -> np.ndarray:
    """RGBA per cell [n_cells, 4] from P(traversable) per cell (NaN: unknown)."""
    known = np.isfinite(prob)
    out = np.tile(np.asarray(UNKNOWN), (prob.size, 1))
    out[known] = _cmap()(prob[known])
    return out


def truth_colours(truth: np.ndarray) -> np.ndarray:
    """RGBA per cell from ground truth (1 traversable, 0 not, -1 unknown or dropped)."""
    return prob_colours(np.where(truth >= 0, truth.astype(np.float64), np.nan))


def error_colours(decision: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """RGBA per cell: correct, falsely traversable, falsely an obstacle; unknown where either is."""
    out = np.tile(np.asarray(UNKNOWN), (truth.size, 1))
    known = (truth >= 0) & (decision >= 0)
    out[known] = CORRECT
    out[known & (decision == 1) & (truth == 0)] = FALSE_TRAVERSABLE
    out[known & (decision == 0) & (truth == 1)] = FALSE_OBSTACLE
    return out


def raster(cell_rgba: np.ndarray, grid: PolarGrid, px: int) -> np.ndarray:
    """The px-square RGBA picture (uint8 [px, px, 4]) of per-cell colours. Bytes, as matplotlib would
    make them (x * 255, truncated: the same pixels), a quarter of a float64 picture's 16 MB."""
    table = (np.concatenate([np.asarray([OUTSIDE]), cell_rgba]) * 255).astype(np.uint8)
    return table[pixel_cells(grid, px) + 1]


def panel_boxes(n_panels: int) -> tuple[tuple[int, int], list[tuple[int, int]], tuple[int, int, int, int]]:
    """Layout in pixels: (figure width, height), each panel's (left, top) corner, and the colour
    bar's (left, top, width, height); panels are PANEL_PX square."""
    width = MARGIN_PX + n_panels * PANEL_PX + (n_panels - 1) * GAP_PX + GAP_PX + CBAR_PX + CBAR_LABEL_PX
    height = TOP_PX + PANEL_PX + BOTTOM_PX
    lefts = [MARGIN_PX + i * (PANEL_PX + GAP_PX) for i in range(n_panels)]
    cbar = (lefts[-1] + PANEL_PX + GAP_PX, TOP_PX, CBAR_PX, PANEL_PX)
    return (width, height), [(x, TOP_PX) for x in lefts], cbar


def _axes(fig, left: int, top: int, w: int, h: int):
    width, height = fig.get_size_inches() * DPI
    return fig.add_axes((left / width, 1.0 - (top + h) / height, w / width, h / height))


def ring_step(grid: PolarGrid) -> float:
    """A round ring spacing giving three to six rings."""
    raw = grid.r_max / 4.0
    base = 10.0 ** math.floor(math.log10(raw))
    return next(s * base for s in (1.0, 2.0, 5.0, 10.0) if s * base >= raw)


def _draw_panel(ax, picture: np.ndarray, grid: PolarGrid, title: str, labels: bool = True) -> None:
    from matplotlib.patches import Circle

    r = half_width(grid)
    ax.imshow(picture, extent=(-r, r, -r, r), interpolation="nearest", origin="upper", resample=False)
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_axis_off()
    step = ring_step(grid)
    radius = step
    while radius <= grid.r_max + 1e-9:
        ax.add_patch(Circle((0.0, 0.0), radius, fill=False, lw=0.7, ec=(0, 0, 0, 0.55)))
        if labels:
            ax.text(radius * 0.707, radius * 0.707, f"{radius:g} m", fontsize=8, color=(0, 0, 0, 0.75))
        radius += step
    ax.plot([0.0], [0.0], marker="^", ms=7 if labels else 4, color="black")  # the sensor, facing forward (+x, up)
    ax.set_title(title, fontsize=11 if labels else 7)


def _save(fig, path: Path) -> None:
    """Write the PNG, then drop the figure's pixel buffers (its axes' images and the Agg renderer): a
    Figure is a reference cycle, so without this each one's ~30 MB waits for the cyclic collector,
    and a map process grew by that much a scan (a full collection there costs 0.15 s)."""
    fig.savefig(path, dpi=DPI, format="png")
    fig.clear()
    fig.canvas.__dict__.pop("renderer", None)


def _figure(width: int, height: int):
    from matplotlib.figure import Figure

    return Figure(figsize=(width / DPI, height / DPI), dpi=DPI, facecolor="white")


def scan_figure(path: Path, grid: PolarGrid, title: str, panels: Sequence[tuple[str, np.ndarray]],
                threshold_prob: float, legend: bool) -> None:
    """One scan's PNG: panels of per-cell RGBA (prediction first), a P(traversable) colour bar
    with the decision threshold marked, and a legend of the error colours when ``legend``."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.patches import Patch

    (width, height), corners, (cl, ct, cw, ch) = panel_boxes(len(panels))
    fig = _figure(width, height)
    for (left, top), (panel_title, cell_rgba) in zip(corners, panels):
        _draw_panel(_axes(fig, left, top, PANEL_PX, PANEL_PX), raster(cell_rgba, grid, PANEL_PX), grid, panel_title)
    cax = _axes(fig, cl, ct, cw, ch)
    bar = fig.colorbar(ScalarMappable(Normalize(0.0, 1.0), _cmap()), cax=cax)
    bar.set_label("P(traversable); grey: unknown (too few points, or outside the model's domain)")
    cax.axhline(threshold_prob, color="black", lw=1.5)
    handles = [Patch(color=UNKNOWN, label="unknown")]
    if legend:
        handles += [Patch(color=CORRECT, label="correct"), Patch(color=FALSE_TRAVERSABLE, label="called traversable, is not"),
                    Patch(color=FALSE_OBSTACLE, label="called obstacle, is traversable")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False, fontsize=9)
    fig.suptitle(title, fontsize=12)
    _save(fig, path)


def overview_figure(path: Path, grid: PolarGrid, title: str, thumbs: Sequence[tuple[str, np.ndarray]],
                    share: np.ndarray, wrong: np.ndarray | None, outside: np.ndarray, columns: int = 6) -> None:
    """All scans on one page: thumbnails of (a sample of) the scans and, below, the share of
    traversable cells per scan, of cells outside the model's domain (and of wrong cells, where labels
    exist) along the recording."""
    cols = max(1, min(columns, len(thumbs)))
    rows = math.ceil(len(thumbs) / cols)
    cell_w, cell_h = THUMB_PX + 20, THUMB_PX + 30
    plot_h = 220
    width, height = MARGIN_PX * 2 + cols * cell_w, TOP_PX + rows * cell_h + plot_h + 40
    fig = _figure(max(width, 600), height)
    for k, (label, cell_rgba) in enumerate(thumbs):
        left = MARGIN_PX + (k % cols) * cell_w
        top = TOP_PX + (k // cols) * cell_h
        _draw_panel(_axes(fig, left, top + 20, THUMB_PX, THUMB_PX), raster(cell_rgba, grid, THUMB_PX), grid, label,
                    labels=False)
    ax = _axes(fig, MARGIN_PX + 50, TOP_PX + rows * cell_h + 20, max(width, 600) - 2 * MARGIN_PX - 70, plot_h - 60)
    scans = np.arange(share.size)
    ax.plot(scans, 100.0 * share, color=_cmap()(0.9), lw=1.2, label="traversable cells")
    ax.plot(scans, 100.0 * outside, color=UNKNOWN, lw=1.2, ls="--", label="outside the model's domain")
    if wrong is not None:
        ax.plot(scans, 100.0 * wrong, color=FALSE_TRAVERSABLE, lw=1.2, label="wrong cells")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("scan")
    ax.set_ylabel("% of valid cells")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(title, fontsize=12)
    _save(fig, path)
