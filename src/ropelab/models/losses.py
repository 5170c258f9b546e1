"""The training losses as pure functions: InfoNCE (the contrastive methods) and the optionally
rope-weighted pixel error (the reconstruction baselines).

InfoNCE with the paper's score h(z1, z2) = exp(-||z1 - z2||^2).

docs/paper.md §5 (the paper's eq. 2 and 4, CFM's form): for a predicted next latent z_pred, its
positive z_pos and K negatives z_neg_k,

    L = -mean_b log [ h(z_pred, z_pos) / (h(z_pred, z_pos) + sum_k h(z_pred, z_neg_k)) ]

With scores s = -||z_pred - z||^2 this is the cross-entropy of the positive's column of
log_softmax([s_pos, s_neg_1..K]), computed with logsumexp so that far-apart latents (scores of
-1e4) neither underflow nor give NaN. Squared distances are formed from explicit differences in
float32, not from the expansion |a|^2 - 2ab + |b|^2 (CFM's), which cancels catastrophically when
latents are close. Any autocast dtype of the inputs is undone here.

The rope-weighted pixel error (`pixel_sq_error`, beyond the paper). The rope covers a few per
cent of a 64x64 frame, so a plain per-pixel loss is almost all table: a decoder that paints the
table and blurs the rope away has already removed most of it, and its latent need not hold the
rope at all. With `rope_weight` w > 0 each pixel's squared error is weighted by
1 + w * mask(target), mask = the target frame's rope pixels (`rope_pixel_mask`), and the weights
are divided by their mean over that frame: every frame keeps its total weight of one per
pixel. Why normalise per frame: Adam is blind to a constant loss scale, but not to the
balance between the reconstruction and the methods' other terms (PlaNet's KL and its free
nats, the autoencoder's latent loss), which a weighted sum would tilt by up to 1 + w * (rope
fraction); normalised, w only moves weight from table to rope pixels and those balances stay
the paper's, so w can be compared at the same lr. A frame without rope pixels keeps the plain
loss. w = 0 is the paper's plain loss, computed by exactly the same operations.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ropelab.models.conv import obs_to_signed
from ropelab.task import ROPE_RGB_THRESHOLD


def info_nce_logits(z_pred: Tensor, z_pos: Tensor, z_neg: Tensor,
                    neg_mask: Tensor | None = None) -> Tensor:
    """(B, 1 + K) float32 scores -||z_pred - z||^2: column 0 the positive, then the negatives.

    z_pred, z_pos: (B, D). z_neg: (B, K, D) per-sample negatives or (K, D) shared by all rows.
    neg_mask: optional bool (B, K), False drops that negative for that row (its score -inf);
    used when a shared candidate set contains a row's own positive or own current latent.
    """
    z_pred, z_pos, z_neg = z_pred.float(), z_pos.float(), z_neg.float()
    pos = -(z_pred - z_pos).pow(2).sum(-1, keepdim=True)  # (B, 1)
    if z_neg.dim() == 2:
        z_neg = z_neg.unsqueeze(0)  # (1, K, D), broadcast over rows
    neg = -(z_pred.unsqueeze(1) - z_neg).pow(2).sum(-1)  # (B, K)
    if neg_mask is not None:
        neg = neg.masked_fill(~neg_mask, float("-inf"))
    return torch.cat((pos, neg), dim=1)


def info_nce_with_accuracy(z_pred: Tensor, z_pos: Tensor, z_neg: Tensor,
                           neg_mask: Tensor | None = None) -> tuple[Tensor, Tensor]:
    """(loss, accuracy): the InfoNCE loss and the fraction of rows whose positive scores highest.

    Accuracy counts a row only when its positive beats every negative strictly, so a collapsed
    encoder (all scores equal) scores 0, not 1; a row with no negatives (K = 0) counts. Both are
    0-dim float32 tensors; accuracy carries no gradient.
    """
    logits = info_nce_logits(z_pred, z_pos, z_neg, neg_mask)
    loss = (torch.logsumexp(logits, dim=1) - logits[:, 0]).mean()
    with torch.no_grad():
        floor = logits.new_full((logits.shape[0], 1), float("-inf"))  # so that K = 0 works
        best_neg = torch.cat((logits[:, 1:], floor), dim=1).amax(dim=1)
        accuracy = (logits[:, 0] > best_neg).float().mean()
    return loss, accuracy


def info_nce(z_pred: Tensor, z_pos: Tensor, z_neg: Tensor) -> Tensor:
    """InfoNCE loss (see the module docstring); z_neg is (B, K, D) per sample or (K, D) shared."""
    return info_nce_with_accuracy(z_pred, z_pos, z_neg)[0]


def rope_pixel_mask(frames_uint8: Tensor) -> Tensor:
    """bool (B, H, W): the rope pixels of (B, H, W, 3) uint8 frames, `ropelab.task.rope_mask`.

    The planner's own rule (every channel above 150). It holds under domain randomization,
    because the randomizer keeps the rope's colour and light above the threshold and the
    table's below it (`ropelab.sim.actions`), so the mask needs no knowledge of the DR draw.
    """
    return (frames_uint8[..., :3] > ROPE_RGB_THRESHOLD).all(dim=-1)


def rope_pixel_weights(frames_uint8: Tensor, rope_weight: float) -> Tensor:
    """float32 (B, 1, H, W) weights 1 + rope_weight * mask, divided by their mean per frame.

    Shaped to broadcast over the channels of an NCHW error (module docstring: why per frame).
    """
    weights = 1.0 + rope_weight * rope_pixel_mask(frames_uint8).float()
    return (weights / weights.mean(dim=(1, 2), keepdim=True)).unsqueeze(1)


def pixel_sq_error(pred: Tensor, target_uint8: Tensor, rope_weight: float = 0.0) -> Tensor:
    """float32 (B, 3, H, W) squared error of pred (B, 3, H, W) in [-1, 1] against target frames.

    The target is (B, H, W, 3) uint8, converted with CFM's normalisation (`obs_to_signed`); the
    error is float32 whatever the autocast dtype of `pred`. rope_weight > 0 weights each pixel
    by `rope_pixel_weights` of the target (module docstring); 0 is the plain squared error.
    """
    if rope_weight < 0:
        raise ValueError(f"rope_weight must be >= 0, got {rope_weight}")
    error = (pred.float() - obs_to_signed(target_uint8)).square()
    if rope_weight == 0:
        return error
    return error * rope_pixel_weights(target_uint8, rope_weight)
