"""InfoNCE with the paper's score h(z1, z2) = exp(-||z1 - z2||^2), as pure functions.

PAPER.md item 5 (the paper's eq. 2 and 4, CFM's form): for a predicted next latent z_pred, its
positive z_pos and K negatives z_neg_k,

    L = -mean_b log [ h(z_pred, z_pos) / (h(z_pred, z_pos) + sum_k h(z_pred, z_neg_k)) ]

With scores s = -||z_pred - z||^2 this is the cross-entropy of the positive's column of
log_softmax([s_pos, s_neg_1..K]), computed with logsumexp so that far-apart latents (scores of
-1e4) neither underflow nor give NaN. Squared distances are formed from explicit differences in
float32, not from the expansion |a|^2 - 2ab + |b|^2 (CFM's), which cancels catastrophically when
latents are close. Any autocast dtype of the inputs is undone here.
"""

from __future__ import annotations

import torch
from torch import Tensor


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
