"""InfoNCE equals a float64 computation of the paper's formula; stable; accuracy as defined."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ropelab.models import info_nce
from ropelab.models.losses import info_nce_logits, info_nce_with_accuracy


def _reference(z_pred, z_pos, z_neg):
    """float64 numpy: -mean log h(p, pos) / (h(p, pos) + sum_k h(p, neg_k)), h = exp(-|.|^2)."""
    p, pos, neg = (np.asarray(t, dtype=np.float64) for t in (z_pred, z_pos, z_neg))
    if neg.ndim == 2:
        neg = np.broadcast_to(neg, (p.shape[0],) + neg.shape)
    h_pos = np.exp(-((p - pos) ** 2).sum(-1))
    h_neg = np.exp(-((p[:, None] - neg) ** 2).sum(-1)).sum(-1)
    return float(-np.log(h_pos / (h_pos + h_neg)).mean())


def _reference_accuracy(z_pred, z_pos, z_neg):
    p, pos, neg = (np.asarray(t, dtype=np.float64) for t in (z_pred, z_pos, z_neg))
    if neg.ndim == 2:
        neg = np.broadcast_to(neg, (p.shape[0],) + neg.shape)
    d_pos = ((p - pos) ** 2).sum(-1)
    d_neg = ((p[:, None] - neg) ** 2).sum(-1).min(-1)
    return float((d_pos < d_neg).mean())


@pytest.mark.parametrize("shared", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_info_nce_equals_float64_formula(shared, seed):
    g = torch.Generator().manual_seed(seed)
    B, K, D = 6, 5, 8
    z_pred = 0.5 * torch.randn(B, D, generator=g)
    z_pos = z_pred + 0.3 * torch.randn(B, D, generator=g)
    z_neg = 0.5 * torch.randn((K, D) if shared else (B, K, D), generator=g)
    loss = info_nce(z_pred, z_pos, z_neg)
    assert loss.dtype == torch.float32 and loss.dim() == 0
    assert loss.item() == pytest.approx(_reference(z_pred, z_pos, z_neg), rel=1e-5)
    loss2, acc = info_nce_with_accuracy(z_pred, z_pos, z_neg)
    # the same computation on the same inputs: equal to float32 rounding of the mean
    assert loss2.item() == pytest.approx(loss.item(), rel=1e-6)
    assert acc.item() == pytest.approx(_reference_accuracy(z_pred, z_pos, z_neg))


def test_shared_negatives_equal_the_same_negatives_per_sample():
    g = torch.Generator().manual_seed(3)
    z_pred, z_pos, z_neg = torch.randn(4, 8, generator=g), torch.randn(4, 8, generator=g), \
        torch.randn(7, 8, generator=g)
    per_sample = z_neg.expand(4, 7, 8)
    assert torch.allclose(info_nce(z_pred, z_pos, z_neg), info_nce(z_pred, z_pos, per_sample))


def test_far_latents_stay_finite_and_exact():
    """Distances ~1e4 underflow exp(); logsumexp keeps the loss finite and right."""
    g = torch.Generator().manual_seed(4)
    B, K, D = 5, 4, 8
    z_pred = 30.0 * torch.randn(B, D, generator=g)
    z_pos, z_neg = 30.0 * torch.randn(B, D, generator=g), 30.0 * torch.randn(B, K, D, generator=g)
    z_pred.requires_grad_(True)
    loss = info_nce(z_pred, z_pos, z_neg)
    loss.backward()
    assert torch.isfinite(loss) and torch.isfinite(z_pred.grad).all()
    p, pos, neg = (t.detach().double().numpy() for t in (z_pred, z_pos, z_neg))
    s = np.concatenate([-((p - pos) ** 2).sum(-1)[:, None], -((p[:, None] - neg) ** 2).sum(-1)], 1)
    ref = (np.logaddexp.reduce(s, axis=1) - s[:, 0]).mean()
    assert loss.item() == pytest.approx(ref, rel=1e-5)


def test_collapse_and_perfect_separation():
    z = torch.zeros(4, 8)
    loss, acc = info_nce_with_accuracy(z, z, torch.zeros(4, 9, 8))
    assert loss.item() == pytest.approx(math.log(10)) and acc.item() == pytest.approx(0.0, abs=1e-6)  # ties lose
    z_pred = torch.eye(4, 8) * 10
    far = (-z_pred).unsqueeze(1).expand(4, 3, 8)  # each row's negatives 20 away
    loss, acc = info_nce_with_accuracy(z_pred, z_pred, far)
    # accuracy is a fraction of B samples: one miss moves it by 1/B >> 1e-6
    assert loss.item() < 1e-6 and acc.item() == pytest.approx(1.0, abs=1e-6)


def test_mask_drops_negatives_and_bf16_inputs_give_float32():
    g = torch.Generator().manual_seed(5)
    z_pred, z_pos, cand = torch.randn(3, 8, generator=g), torch.randn(3, 8, generator=g), \
        torch.randn(5, 8, generator=g)
    mask = torch.ones(3, 5, dtype=torch.bool)
    mask[:, 1] = False
    kept = cand[[0, 2, 3, 4]]
    masked, _ = info_nce_with_accuracy(z_pred, z_pos, cand, mask)
    assert masked.item() == pytest.approx(info_nce(z_pred, z_pos, kept).item(), rel=1e-6)
    logits = info_nce_logits(z_pred.bfloat16(), z_pos.bfloat16(), cand.bfloat16())
    assert logits.dtype == torch.float32 and logits.shape == (3, 6)
