"""Random-shift augmentation of training batches (DrQ / CURL style), off by default.

Each frame is padded by `shift` pixels on every side with replicate padding (the border pixel
repeated) and cropped back to its size at a random offset in [0, 2 shift]², i.e. moved by up to
`shift` pixels in each image axis. Replicate padding plus a crop is the same as reading every
output pixel from the source pixel at the clamped shifted position, so the shift is one gather
over the whole batch: exact on uint8, no float conversion, no Python loop over the batch.

"same" gives every frame of a row one shift (both frames of a transition, all frames of a
sequence window), so a transition's motion is kept and only the camera appears to move;
"independent" draws one shift per frame. The models see shifted frames everywhere in `loss`,
reconstruction targets included, which is consistent: the target is the frame the model was
shown. The planner never augments, and the test loss, the figures and the rope-mask picks read
raw images.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ropelab.config import TrainConfig
from ropelab.utils.errors import UserError

PAIR_MODES = ("same", "independent")
IMAGE_KEYS = ("obs", "next_obs")  # the uint8 images of a transition batch (sequences: obs)
MAX_SHIFT = 31  # a shift of half a 64-pixel image or more can move the rope out of view


def check_augment(tcfg: TrainConfig) -> None:
    """UserError for augmentation settings the trainer cannot use (checked before any file)."""
    if not 0 <= tcfg.augment_shift <= MAX_SHIFT:
        raise UserError(f"train.augment_shift must be in 0..{MAX_SHIFT} pixels (0 = off), got "
                        f"{tcfg.augment_shift}")
    if tcfg.augment_pairs not in PAIR_MODES:
        raise UserError(f"train.augment_pairs must be one of {', '.join(PAIR_MODES)}, got "
                        f"{tcfg.augment_pairs!r}")


def shift_images(images: Tensor, offsets: Tensor, shift: int) -> Tensor:
    """Replicate-pad `images` (N, H, W, C) by `shift` and crop at `offsets` (N, 2) = (row, col)
    in [0, 2 shift]; returns a new (N, H, W, C) tensor of the same dtype and device.

    Offset (shift, shift) is the identity; (0, 0) moves the content `shift` pixels down-right.
    """
    n, h, w, _ = images.shape
    offsets = offsets.to(images.device, torch.long) - shift
    rows = (torch.arange(h, device=images.device) + offsets[:, :1]).clamp_(0, h - 1)  # (N, H)
    cols = (torch.arange(w, device=images.device) + offsets[:, 1:]).clamp_(0, w - 1)  # (N, W)
    batch = torch.arange(n, device=images.device)[:, None, None]
    return images[batch, rows[:, :, None], cols[:, None, :]]


def draw_offsets(rows: int, frames: int, shift: int, pairs: str,
                 generator: torch.Generator) -> Tensor:
    """Crop offsets (rows, frames, 2) in [0, 2 shift], one per frame ("independent") or one per
    row repeated over its frames ("same"), drawn from `generator` (on the CPU)."""
    per_row = frames if pairs == "independent" else 1
    offsets = torch.randint(0, 2 * shift + 1, (rows, per_row, 2), generator=generator)
    return offsets.expand(rows, frames, 2)


def augment_batch(batch: dict[str, Tensor], shift: int, pairs: str,
                  generator: torch.Generator) -> dict[str, Tensor]:
    """The batch with every image shifted; other entries (actions) are passed through.

    Transition batches hold obs and next_obs (B, H, W, C): frame 0 and 1 of each row. Sequence
    batches hold obs (B, L+1, H, W, C): frames 0..L of each row. `shift` 0 returns `batch`.
    """
    if shift == 0:
        return batch
    out = dict(batch)
    obs = batch["obs"]
    if obs.dim() == 5:  # sequence windows: the frames of a row are consecutive
        offsets = draw_offsets(obs.shape[0], obs.shape[1], shift, pairs, generator)
        out["obs"] = shift_images(obs.flatten(0, 1), offsets.reshape(-1, 2), shift).view(
            obs.shape)
    else:  # each image entry shifted by itself: stacking them would cost a copy of the batch
        keys = [k for k in IMAGE_KEYS if k in batch]
        offsets = draw_offsets(obs.shape[0], len(keys), shift, pairs, generator)
        out.update({k: shift_images(batch[k], offsets[:, i], shift) for i, k in enumerate(keys)})
    return out
