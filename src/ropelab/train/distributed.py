"""DDP with no user change: `torchrun --nproc_per_node N -m ropelab train ...` just works.

torchrun sets RANK / WORLD_SIZE / LOCAL_RANK / MASTER_ADDR / MASTER_PORT; `setup` reads them and
initialises the process group (gloo on CPU, nccl on CUDA). Without them the trainer runs as a
single process and every helper here is a no-op, so the loop has one code path.

Why the loss goes through `LossModule`: DDP synchronises gradients from hooks it installs in
`forward`, but the trainer calls `WorldModel.loss`, so the wrapper's `forward` is that call.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import Tensor, nn

from ropelab.models.base import WorldModel
from ropelab.utils.device import resolve_device


@dataclass(frozen=True)
class DistInfo:
    """Where this process sits in the job (rank 0 of 1 without torchrun)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    owns_group: bool = False  # True when `setup` created the process group (so it tears it down)

    @property
    def is_main(self) -> bool:
        """Rank 0 writes checkpoints, logs and figures."""
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def setup(device_name: str) -> tuple[DistInfo, torch.device]:
    """Join the torchrun job if there is one; return this rank's info and device.

    Under torchrun with CUDA each rank takes GPU LOCAL_RANK. A process group that the caller
    already initialised (e.g. a test using torch.multiprocessing) is used as it is.
    """
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    device = resolve_device(device_name)
    if dist.is_available() and dist.is_initialized():
        info = DistInfo(dist.get_rank(), dist.get_world_size(), local_rank, owns_group=False)
    elif world_size > 1:
        backend = "nccl" if device.type == "cuda" else "gloo"
        dist.init_process_group(backend=backend)
        info = DistInfo(dist.get_rank(), dist.get_world_size(), local_rank, owns_group=True)
    else:
        return DistInfo(), device
    if device.type == "cuda":
        device = resolve_device(f"cuda:{info.local_rank}")
        torch.cuda.set_device(device)
    return info, device


def teardown(info: DistInfo, finished: bool) -> None:
    """Destroy the process group if `setup` made it.

    After a run that finished, the ranks first meet at a barrier: rank 0 still writes its last
    checkpoint and figures while the others are done, and a rank that destroyed its gloo group
    and exited meanwhile was once seen to abort in CI ("terminate called without an active
    exception"). After an error there is no barrier: the other ranks may never reach it.
    """
    if info.owns_group and dist.is_initialized():
        if finished:
            dist.barrier()
        dist.destroy_process_group()


class LossModule(nn.Module):
    """`forward(batch) = model.loss(batch)`, so DDP and torch.compile see the loss as forward."""

    def __init__(self, model: WorldModel) -> None:
        super().__init__()
        self.model = model

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        return self.model.loss(batch)


def wrap(module: nn.Module, info: DistInfo, device: torch.device) -> nn.Module:
    """DistributedDataParallel around `module` under DDP, else `module` itself.

    find_unused_parameters=True because some methods leave parameters out of some losses
    (e.g. a decoder a method only uses for figures); the graph walk costs little next to the convs.
    """
    if not info.enabled:
        return module
    ids = [device.index] if device.type == "cuda" else None
    return nn.parallel.DistributedDataParallel(module, device_ids=ids,
                                               find_unused_parameters=True)


def all_reduce_sum(values: Tensor, info: DistInfo) -> Tensor:
    """Sum a float64 CPU/GPU tensor over ranks (identity on one rank)."""
    if info.enabled:
        dist.all_reduce(values, op=dist.ReduceOp.SUM)
    return values


def any_rank(flags: list[bool], info: DistInfo, device: torch.device) -> list[bool]:
    """Element-wise OR of boolean flags over ranks, so every rank stops at the same step."""
    if not info.enabled:
        return flags
    t = torch.tensor([float(f) for f in flags], device=device)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return [bool(v) for v in t.tolist()]
