"""Plots shared by training, evaluation and the flight: PNG files and TensorBoard images."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from xview import geometry as G

_IMAGENET_MEAN = np.array([0.485, 0.456, 0.406]) * 255
_IMAGENET_STD = np.array([0.229, 0.224, 0.225]) * 255


def pyplot():
    """matplotlib.pyplot on the headless Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def to_uint8(images, mean=_IMAGENET_MEAN, std=_IMAGENET_STD) -> np.ndarray:
    """Normalised (B, 3, S, S) tensors back to (B, S, S, 3) uint8 RGB."""
    x = images.detach().float().cpu().numpy().transpose(0, 2, 3, 1)
    x = x * np.asarray(std).reshape(1, 1, 1, -1) + np.asarray(mean).reshape(1, 1, 1, -1)
    return np.clip(x + 0.5, 0, 255).astype(np.uint8)


def pair_grid(uav, sat, rel_true, rel_pred, num_cells: int | None, loader=None, sat_side_m: float = 346.41, tile_px: int = 160) -> np.ndarray:
    """A row per pair: the UAV image, and the satellite image with the cell grid, the true
    (green) and predicted (red) cell and position of the UAV drawn on it. (H, W, 3) uint8."""
    mean = loader.mean.ravel() if loader is not None else _IMAGENET_MEAN
    std = loader.std.ravel() if loader is not None else _IMAGENET_STD
    uav_img, sat_img = to_uint8(uav, mean, std), to_uint8(sat, mean, std)
    rows = []
    for k in range(len(uav_img)):
        rows.append(
            np.hstack(
                [
                    cv2.resize(uav_img[k], (tile_px, tile_px)),
                    _draw_cells(sat_img[k], rel_true[k].cpu().numpy(), rel_pred[k].cpu().numpy(), num_cells, sat_side_m, tile_px),
                ]
            )
        )
    return np.vstack(rows)


def _draw_cells(sat: np.ndarray, rel_true: np.ndarray, rel_pred: np.ndarray, num_cells: int | None, side_m: float, size: int) -> np.ndarray:
    """The satellite image on a canvas of the ±200 m cell square (it covers ``side_m`` of it)."""
    r = G.CELL_RANGE_M
    canvas = np.full((size, size, 3), 40, np.uint8)
    inner = max(1, int(round(size * side_m / (2 * r))))
    img = cv2.resize(sat, (inner, inner))
    o = (size - inner) // 2
    lo, hi = max(0, -o), min(inner, size - o)
    canvas[o + lo : o + hi, o + lo : o + hi] = img[lo:hi, lo:hi]

    def px(xy: np.ndarray) -> tuple[int, int]:
        return int(round((xy[0] + r) / (2 * r) * size)), int(round((r - xy[1]) / (2 * r) * size))

    if num_cells:
        n = G.cells_per_side(num_cells)
        for i in range(1, n):
            c = int(round(i * size / n))
            cv2.line(canvas, (c, 0), (c, size), (200, 200, 200), 1)
            cv2.line(canvas, (0, c), (size, c), (200, 200, 200), 1)
        w = 2 * r / n
        for rel, colour in ((rel_true, (0, 255, 0)), (rel_pred, (255, 0, 0))):
            centre = G.cell_center(G.cell_index(np.clip(rel, -r, r)[None], num_cells), num_cells)[0]
            cv2.rectangle(canvas, px(centre + [-w / 2, w / 2]), px(centre + [w / 2, -w / 2]), colour, 2)
    for rel, colour in ((rel_true, (0, 255, 0)), (rel_pred, (255, 0, 0))):
        cv2.circle(canvas, px(np.clip(rel, -r, r)), 4, colour, -1)
    cv2.drawMarker(canvas, px(np.zeros(2)), (255, 255, 0), cv2.MARKER_CROSS, 10, 1)
    return canvas


def distance_histogram_figure(match: np.ndarray, non_match: np.ndarray, title: str = ""):
    """Histograms of feature distances for matching and non-matching pairs (paper Fig. 6)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    both = np.concatenate([match, non_match])
    bins = np.linspace(float(both.min()), float(both.max()) + 1e-6, 40) if both.size else 10
    ax.hist(match, bins=bins, alpha=0.6, label=f"matching ({len(match)})", color="tab:green")
    ax.hist(non_match, bins=bins, alpha=0.6, label=f"non-matching ({len(non_match)})", color="tab:red")
    ax.set_xlabel("feature distance d")
    ax.set_ylabel("pairs")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    return fig


def save_figure(fig, path: str | Path, close: bool = True) -> Path:
    """Save a matplotlib figure as PNG (atomically), and close it unless ``close=False``."""
    import io

    from xview.io import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    if close:
        pyplot().close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)
