"""Tiling uint8 images into one picture, for figures: numpy only, so that figure code reads
no torch (the report, `ropelab show`)."""

from __future__ import annotations

import numpy as np

GRID_GAP_PX = 2  # white border between figure tiles


def image_grid(rows: list[np.ndarray]) -> np.ndarray:
    """Stack rows of uint8 (N, H, W, 3) images into one uint8 (H', W', 3) grid.

    Rows may hold different numbers of images (short rows are padded with black); tiles are
    separated by a white gap so neighbouring frames stay distinguishable.
    """
    if not rows:
        raise ValueError("image_grid needs at least one row")
    shapes = {r.shape[1:] for r in rows}
    if len(shapes) != 1 or any(r.dtype != np.uint8 or r.ndim != 4 for r in rows):
        raise ValueError(f"rows must be uint8 (N, H, W, 3) of one size, got {shapes}")
    (h, w, c), n = shapes.pop(), max(len(r) for r in rows)
    g = GRID_GAP_PX
    grid = np.full((len(rows) * (h + g) + g, n * (w + g) + g, c), 255, dtype=np.uint8)
    for i, row in enumerate(rows):
        top = g + i * (h + g)
        for j in range(n):
            left = g + j * (w + g)
            tile = row[j] if j < len(row) else np.zeros((h, w, c), np.uint8)
            grid[top : top + h, left : left + w] = tile
    return grid


def tile_centres(count: int, size: int) -> list[float]:
    """Pixel centres of the first `count` tiles of `size` px along one axis of an
    `image_grid`, for the tick labels of a figure drawn over it."""
    return [GRID_GAP_PX + (size + GRID_GAP_PX) * k + size / 2 - 0.5 for k in range(count)]
