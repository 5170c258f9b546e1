"""The task every stage shares: the action layout, the goals, and how near a rope is to a goal.

These facts sit below `sim`, `plan` and `eval` and need only numpy, so the simulator, the
planner and the evaluation read one definition (and the models and configs can import it
without loading MuJoCo).

- Geom error (PAPER.md; CFM's rope evaluation) is the sum over links of the distance between a
  rope's link and the goal's link with the same index, taking the smaller of the two orderings,
  because a straight goal rope read from either end is the same shape (CFM compares both).
- IoU and XOR compare the rope masks of two images (`rope_mask`: CFM's rule, all three
  channels above 150; `ropelab.sim.actions` explains how rendering keeps the rule valid under
  domain randomization).
"""

from __future__ import annotations

import numpy as np

ACTION_DIM = 4  # (u, v, dx, dy): pick point and displacement, conventions in `ropelab.sim`

# The straight-rope goals, by name: the angle from image right, counter-clockwise in the image.
GOAL_ANGLES_DEG = {"0": 0.0, "45": 45.0, "90": 90.0, "135": 135.0}
NAMED_GOALS = tuple(GOAL_ANGLES_DEG)
RANDOM_GOAL = "random"  # the final state of another held-out trajectory (eval.episodes)
ALL_GOALS = (*NAMED_GOALS, RANDOM_GOAL)  # position = the goal's key in child_seed (episodes)
PAPER_GOALS = ("90", "0", "135", "45", RANDOM_GOAL)  # the paper's column order (Tables 1-3)
FIGURE5_GOAL = "90"  # the paper's Figure 5: every method toward the vertical goal

ROPE_RGB_THRESHOLD = 150  # rope pixels: every channel above this (CFM)


def rope_mask(image: np.ndarray, threshold: int = ROPE_RGB_THRESHOLD) -> np.ndarray:
    """bool (H, W): pixels whose three channels all exceed `threshold` (CFM's rule)."""
    return np.all(np.asarray(image)[..., :3] > threshold, axis=-1)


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


def rope_axis(links: np.ndarray) -> tuple[float, float]:
    """(angle in degrees in [0, 180), elongation) of a rope's principal axis.

    Why: the geom error mixes orientation, straightness and position; this separates "laid
    straight, but which way?". The angle uses the goals' convention (`GOAL_ANGLES_DEG`: the
    world x axis is 0 degrees, counter-clockwise); the elongation is the ratio of the two
    singular values of the centred link positions, about 20+ for a straight rope of 25 links
    and 1-4 for a crumpled one.
    """
    centred = np.asarray(links, dtype=np.float64) - np.mean(links, axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    angle = float(np.degrees(np.arctan2(vt[0, 1], vt[0, 0])) % 180.0)
    return angle, float(sv[0] / max(sv[1], 1e-12))


def mask_iou(image_a: np.ndarray, image_b: np.ndarray) -> float:
    """Intersection over union of the two images' rope masks (1.0 when both are empty)."""
    a, b = rope_mask(image_a), rope_mask(image_b)
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)


def mask_xor(image_a: np.ndarray, image_b: np.ndarray) -> int:
    """Number of pixels in exactly one of the two rope masks."""
    return int(np.logical_xor(rope_mask(image_a), rope_mask(image_b)).sum())
