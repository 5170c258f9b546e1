"""Candidate actions for the planners: pick points on the rope, displacements uniform.

One-step candidates are exactly `sim.actions.sample_actions(image, rng, K)` (CFM's sampler:
picks on rope-mask pixels, displacement U[-1, 1]^2), so a learned planner and the oracle that
draw from the same rng state score the same K candidates.

Which pixels are rope: the image's threshold mask (CFM's rule, valid at the none and dr
levels), or, under the hard visuals, the simulator's segmentation of the rope, standing for a
grasp module that finds the rope (docs/evaluation.md, "Hard visuals"). The caller that holds
the world sets it for one decision with `picks_on(world.pick_mask())` (eval.rollout,
plan.episode); every sampler here then draws on it, with the same draws from `rng`, so the
controllers and the planner's optimizers need not know which.

Multi-step sequences (horizon H > 1, beyond the paper) need picks for actions 2..H on a rope
the planner has not seen yet. Simplification: they are drawn from the same distribution as the
first pick, i.e. on the rope mask of the *current* image. After a few centimetres of drag most
such picks still land on or next to the rope, and `RopeWorld.step` grabs the nearest link.
"""

from __future__ import annotations

import numpy as np

from ropelab.sim.actions import picks_on, sample_actions

__all__ = ["picks_on", "refit_sequences", "sample_candidates", "sample_sequences"]

PICK = slice(0, 2)  # (u, v) pick point, normalised image coordinates
MOVE = slice(2, 4)  # (dx, dy) displacement in [-1, 1]
MIN_STD = 0.05  # CEM: floor on the displacement std so the search never collapses to a point


def sample_candidates(image: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 4) float32 one-step candidates on the rope of `image` (uint8 HWC)."""
    return sample_actions(image, rng, n)


def sample_sequences(image: np.ndarray, rng: np.random.Generator, n: int,
                     horizon: int) -> np.ndarray:
    """(n, horizon, 4) float32 action sequences; every pick on the current rope mask.

    With horizon 1 this consumes `rng` exactly as `sample_candidates(image, rng, n)` does and
    returns the same actions, so H = 1 is the paper's planner bit for bit.
    """
    return sample_actions(image, rng, n * horizon).reshape(n, horizon, 4)


def refit_sequences(elites: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """One CEM round: (n, H, 4) new sequences from the elites (E, H, 4), elites kept first.

    Displacements: a diagonal Gaussian fitted per step to the elites, clipped to [-1, 1].
    Picks are not Gaussian (a Gaussian's samples fall off the rope): each new sequence takes,
    per step, the pick of an elite chosen uniformly, so picks stay on rope pixels.
    """
    n_elite, horizon, _ = elites.shape
    n_new = max(n - n_elite, 0)
    mean = elites[:, :, MOVE].mean(axis=0)
    std = np.maximum(elites[:, :, MOVE].std(axis=0), MIN_STD)
    moves = rng.normal(mean, std, size=(n_new, horizon, 2)).clip(-1.0, 1.0)
    donors = rng.integers(0, n_elite, size=(n_new, horizon))
    picks = elites[donors, np.arange(horizon)[None, :], PICK]
    fresh = np.concatenate([picks, moves], axis=-1).astype(np.float32)
    return np.concatenate([elites.astype(np.float32), fresh], axis=0)[:n]
