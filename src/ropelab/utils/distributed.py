"""Cross-rank helpers that models may call without knowing whether DDP is running.

`gather_with_grad` is how the contrastive loss keeps its number of negatives under DDP: each
rank's encodings are concatenated across ranks, and gradients flow back to the rank that made
them. Without an initialised process group it returns its input unchanged.
"""

from __future__ import annotations

import torch
import torch.distributed as dist
from torch import Tensor


def is_distributed() -> bool:
    """True inside an initialised torch.distributed process group with more than one rank."""
    return dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1


class _GatherWithGrad(torch.autograd.Function):
    @staticmethod
    def forward(ctx, t: Tensor) -> Tensor:  # type: ignore[override]
        parts = [torch.empty_like(t) for _ in range(dist.get_world_size())]
        dist.all_gather(parts, t.contiguous())
        return torch.cat(parts, dim=0)

    @staticmethod
    def backward(ctx, grad: Tensor) -> Tensor:  # type: ignore[override]
        grad = grad.contiguous()
        dist.all_reduce(grad)  # every rank's loss depends on every rank's rows
        n = grad.shape[0] // dist.get_world_size()
        r = dist.get_rank()
        return grad[r * n:(r + 1) * n]


def gather_with_grad(t: Tensor) -> Tensor:
    """Concatenate `t` (B, ...) over ranks along dim 0, differentiably; identity without DDP."""
    if not is_distributed():
        return t
    return _GatherWithGrad.apply(t)


def rank() -> int:
    """This process's rank (0 without DDP)."""
    return dist.get_rank() if is_distributed() else 0
