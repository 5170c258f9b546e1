"""Evaluation metrics (PAPER.md; CFM's rope evaluation): geom error, mask IoU and XOR.

Geom error is the sum over links of the distance between a rope's link and the goal's link
with the same index, taking the smaller of the two orderings, because a straight goal rope
read from either end is the same shape (CFM compares against both). IoU and XOR compare the
rope masks (`ropelab.sim.actions.rope_mask`) of two images.
"""

from __future__ import annotations

import numpy as np

from ropelab.sim.actions import rope_mask


def geom_error(links: np.ndarray, goal_links: np.ndarray) -> float:
    """Sum of per-link distances (m) to the goal, min over the goal's two orderings."""
    links = np.asarray(links, dtype=np.float64)
    goal_links = np.asarray(goal_links, dtype=np.float64)
    if links.shape != goal_links.shape or links.ndim != 2 or links.shape[1] != 2:
        raise ValueError(f"geom_error needs two (n, 2) arrays, got {links.shape} and "
                         f"{goal_links.shape}")
    forward = np.linalg.norm(links - goal_links, axis=1).sum()
    backward = np.linalg.norm(links - goal_links[::-1], axis=1).sum()
    return float(min(forward, backward))


def mask_iou(image_a: np.ndarray, image_b: np.ndarray) -> float:
    """Intersection over union of the two images' rope masks (1.0 when both are empty)."""
    a, b = rope_mask(image_a), rope_mask(image_b)
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)


def mask_xor(image_a: np.ndarray, image_b: np.ndarray) -> int:
    """Number of pixels in exactly one of the two rope masks."""
    return int(np.logical_xor(rope_mask(image_a), rope_mask(image_b)).sum())
