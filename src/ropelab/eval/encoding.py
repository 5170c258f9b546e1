"""A model on many frames: batched encoding, prediction and distances, fp32 under inference
mode, with a progress bar on long runs (the diagnostics and the action-ranking check)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import Tensor
from tqdm import tqdm

from ropelab.models.base import WorldModel

BATCH = 256  # frames per encode / predict / distance call


def _batches(n: int, desc: str) -> Any:
    starts = range(0, n, BATCH)
    return tqdm(starts, desc=desc, leave=False, dynamic_ncols=True, disable=len(starts) < 4)


@torch.inference_mode()
def encode_frames(model: WorldModel, frames: np.ndarray, device: torch.device,
                  desc: str = "encode") -> Tensor:
    """uint8 (N, 64, 64, 3) -> latents (N, ...) float32 on `device`, in batches."""
    out = [model.encode(torch.from_numpy(frames[i:i + BATCH]).to(device)).float()
           for i in _batches(len(frames), desc)]
    return torch.cat(out)


@torch.inference_mode()
def predict_latents(model: WorldModel, latents: Tensor, actions: np.ndarray,
                    device: torch.device) -> Tensor:
    """One step of the model's dynamics for every row: (N, ...) and (N, 4) -> (N, ...)."""
    a = torch.from_numpy(np.ascontiguousarray(actions, dtype=np.float32)).to(device)
    out = [model.predict(latents[i:i + BATCH], a[i:i + BATCH]).float()
           for i in _batches(len(latents), "predict")]
    return torch.cat(out)


@torch.inference_mode()
def pair_distances(model: WorldModel, a: Tensor, b: Tensor) -> np.ndarray:
    """`model.distance(a[i], b[i])` for every row i, float64 (N,)."""
    out = [model.distance(a[i:i + BATCH], b[i:i + BATCH]).float().cpu()
           for i in range(0, len(a), BATCH)]
    return torch.cat(out).double().numpy()
