"""Absolute shape measures beside the geom error (docs/evaluation.md, "Success rates").

- The symmetric chamfer distance between two ropes' link positions: the mean, over both
  ropes' links, of the distance to the nearest link of the other rope (metres). It ignores
  link order, so it credits the goal's shape laid with links swapped or shifted along the rope,
  which the geom error (matched by index, either end) counts as far. It is at most the
  per-link geom error (a nearest link is never further than the matched one).
- Success: the final geom error per link below a threshold in mm (`EvalConfig`).
"""

from __future__ import annotations

import numpy as np

MM_PER_M = 1000.0


def chamfer_distance(links: np.ndarray, goal_links: np.ndarray) -> float:
    """Symmetric chamfer distance (m) between two (n, 2) and (m, 2) point sets."""
    a, b = np.asarray(links, dtype=np.float64), np.asarray(goal_links, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != 2 or b.shape[1] != 2 or not len(a) * len(b):
        raise ValueError(f"chamfer_distance needs two non-empty (n, 2) arrays, got {a.shape} "
                         f"and {b.shape}")
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)  # (n, m)
    return float((d.min(axis=1).mean() + d.min(axis=0).mean()) / 2)


def per_link_mm(geom_error_m: float | np.ndarray, n_links: int) -> float | np.ndarray:
    """A summed geom error (m) as the mean error per link (mm)."""
    return np.asarray(geom_error_m, dtype=np.float64) * MM_PER_M / n_links


def succeeded(geom_error_m: float | np.ndarray, n_links: int, threshold_mm: float
              ) -> np.ndarray:
    """1.0 where the per-link final geom error is below `threshold_mm`, else 0.0."""
    return (per_link_mm(geom_error_m, n_links) < threshold_mm).astype(np.float64)


def success_column(threshold_mm: float) -> str:
    """The name of a success column: "success_10mm"."""
    return f"success_{threshold_mm:g}mm"
