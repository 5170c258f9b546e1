"""Pick-and-drag actions: pick sampling on the rope mask, and which link a pick grabs.

Numpy only (the drag itself is physics: `sim.world`). Action (docs/paper.md, CFM): float32
(4,) in [-1, 1], `(u, v, dx, dy)`: pick point in normalised image coordinates and a
displacement in image axes times `SimConfig.drag_scale_m` (conventions: `ropelab.sim`
docstring, conversions: `ropelab.sim.camera`).

Rope mask (`ropelab.task.rope_mask`). CFM segments the rope as the pixels whose R, G and B are
all above 150 (`SimConfig.rope_rgb_threshold`). ropelab keeps exactly that rule, with and without
domain randomization, by keeping the rendered colours on the right side of the threshold:

- without DR the scene's lighting (scene.py) renders CFM's table green at 146 and the rope's
  darkest channel at >= ~160 over the central pixels of every cross-section;
- under DR (randomize.py) the rope colour stays bright (every channel >= ROPE_MIN_CHANNEL), the
  table colour and its textures stay dark (every channel <= TABLE_MAX_CHANNEL), and the light
  levels are rescaled into a band where the dimmest lit rope pixel stays above the threshold
  and the brightest table pixel below it. The walls lie just outside the nominal view and
  are grey, so a jittered camera that catches them sees no "rope" there.

So the mask needs no knowledge of the DR draw. The hard level (randomize.py) breaks these
bands on purpose; there picks come from the simulator's segmentation of the rope instead
(`picks_on`, `RopeWorld.pick_mask`). tests/sim/test_randomize.py checks it on DR
images (every in-view link found, every mask pixel on the rope); a one-off check over 150 DR
draws x 3 states found no exception either.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np

from ropelab.config import SimConfig
from ropelab.sim import camera
from ropelab.task import ROPE_RGB_THRESHOLD, rope_mask


# Where picks come from when the caller gives no mask: set by `picks_on` for the duration of
# one decision (a rollout step, a collection step), read by `sample_actions`. A context
# variable, so that every sampler below the one who knows the world (the controllers, the
# planner's optimizers) draws from the same mask without each passing it on.
_PICK_MASK: ContextVar[np.ndarray | None] = ContextVar("pick_mask", default=None)


@contextmanager
def picks_on(mask: np.ndarray | None) -> Iterator[None]:
    """Within the block, `sample_actions` picks on the bool (H, W) `mask` (a world's
    `pick_mask`: the rope's segmentation under the hard visuals); None keeps the image's
    threshold mask, the default everywhere else."""
    token = _PICK_MASK.set(mask)
    try:
        yield
    finally:
        _PICK_MASK.reset(token)


def sample_actions(image: np.ndarray, rng: np.random.Generator, n: int,
                   threshold: int = ROPE_RGB_THRESHOLD, mask: np.ndarray | None = None
                   ) -> np.ndarray:
    """(n, 4) float32 actions: picks at uniformly drawn rope pixels, (dx, dy) ~ U[-1, 1]^2.

    Rope pixels: `mask` if given, else the mask `picks_on` set, else the threshold mask of
    `image` (CFM's rule); the draws from `rng` are the same whichever mask. A pick is the
    chosen pixel's centre plus uniform jitter within the pixel, so picks cover the rope
    continuously. With an empty mask (rope hidden) picks are uniform over the image.
    """
    size_h, size_w = image.shape[:2]
    mask = _PICK_MASK.get() if mask is None else mask
    rows, cols = np.nonzero(rope_mask(image, threshold) if mask is None else mask)
    if rows.size:
        k = rng.integers(0, rows.size, size=n)
        jitter = rng.uniform(-1.0, 1.0, size=(n, 2))
        u = (2 * cols[k] + 1 + jitter[:, 0]) / size_w - 1
        v = (2 * rows[k] + 1 + jitter[:, 1]) / size_h - 1
        pick = np.stack([u, v], axis=1)
    else:
        pick = rng.uniform(-1.0, 1.0, size=(n, 2))
    disp = rng.uniform(-1.0, 1.0, size=(n, 2))
    return np.clip(np.concatenate([pick, disp], axis=1), -1.0, 1.0).astype(np.float32)


def nearest_link(pick_uv: np.ndarray, link_xyz: np.ndarray, sim: SimConfig,
                 cam_pos: np.ndarray | None = None) -> int:
    """Index of the link whose projected centre is nearest the pick, in image space."""
    uv = camera.world_to_image(link_xyz[:, :2], sim, z_m=link_xyz[:, 2], cam_pos=cam_pos)
    return int(np.argmin(np.sum((uv - np.asarray(pick_uv)[None, :]) ** 2, axis=1)))
