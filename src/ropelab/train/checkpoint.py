"""Checkpoints as plain dicts of state dicts, loadable with `torch.load(weights_only=True)`.

A checkpoint holds {"model", "optimizer", "epoch", "step", "batch_in_epoch", "rng", "method",
"model_config", "best_test_loss", "test_loss", "partial_epoch"}. `model_config` is the
method's own config as a dict, so `load_model` rebuilds the network from the checkpoint alone
(nanoGPT's `model_args` pattern) through the method registry, and the planner never needs the
trainer. Nothing is pickled: RNG states are stored as tensors and lists so that the safe loader
accepts them.

`resolve(run, which)` is the one place that turns a run directory into a checkpoint file.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ropelab.config import to_dict
from ropelab.models.base import WorldModel
from ropelab.utils.device import resolve_device
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write

CHECKPOINT_DIR = "checkpoints"
WHICH = ("best", "last")  # best: lowest test loss so far; last: the newest (resume from it)


def checkpoint_path(run_dir: Path, which: str) -> Path:
    """RUN/checkpoints/<which>.pt (which: "last" or "best")."""
    return Path(run_dir) / CHECKPOINT_DIR / f"{which}.pt"


def resolve(run: Path, which: str = "best", required: bool = True) -> Path | None:
    """The checkpoint file of run directory `run` that `which` asks for.

    "best" is best.pt, else last.pt: a run stopped inside its first epoch has had no test pass,
    so its last state is the best there is. "last" is last.pt only. When there is no such file:
    UserError (one message, whichever verb asked), or None if not `required`.
    """
    if which not in WHICH:
        raise UserError(f"checkpoint {which!r}: use best or last")
    run = Path(run)
    names = WHICH[WHICH.index(which):]
    for name in names:
        if checkpoint_path(run, name).is_file():
            return checkpoint_path(run, name)
    if not required:
        return None
    files = " or ".join(f"{CHECKPOINT_DIR}/{name}.pt" for name in names)
    missing = "" if run.is_dir() else "; no such directory"
    raise UserError(f"{run} has no checkpoint ({files}{missing}): train it first with "
                    "`ropelab train --out RUN`")


def rng_state() -> dict[str, Any]:
    """Torch (CPU and CUDA), NumPy-global and Python RNG states, as tensors and lists."""
    np_state = np.random.get_state()
    py_version, py_internal, py_gauss = random.getstate()
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {"key": torch.from_numpy(np_state[1].astype(np.int64)), "pos": int(np_state[2]),
                  "has_gauss": int(np_state[3]), "cached_gaussian": float(np_state[4])},
        "python": {"version": py_version, "internal": list(py_internal), "gauss": py_gauss},
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what `rng_state` captured."""
    torch.set_rng_state(state["torch"])
    npst = state["numpy"]
    np.random.set_state(("MT19937", npst["key"].numpy().astype(np.uint32), npst["pos"],
                         npst["has_gauss"], npst["cached_gaussian"]))
    py = state["python"]
    random.setstate((py["version"], tuple(py["internal"]), py["gauss"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def save_checkpoint(path: Path, model: WorldModel, optimizer: torch.optim.Optimizer, *,
                    epoch: int, step: int, batch_in_epoch: int = 0,
                    best_test_loss: float = float("inf"),
                    test_loss: float = float("nan"),
                    partial_epoch: dict[str, Any] | None = None) -> None:
    """Write a checkpoint atomically (a crash mid-write leaves the previous file intact).

    `epoch` counts completed epochs; `batch_in_epoch` > 0 marks a save inside the next epoch
    (SIGINT/SIGTERM), from which resume skips the batches already trained on;
    `partial_epoch` ({"sums": {name: float}, "n": int}) then holds that epoch's train-metric
    sums so far, so the resumed epoch logs the same means as an uninterrupted one.
    """
    blob = {
        "model": model.state_dict(),
        "optimizer": optimizer.state_dict(),
        "epoch": int(epoch),
        "step": int(step),
        "batch_in_epoch": int(batch_in_epoch),
        "rng": rng_state(),
        "method": model.cfg.method,
        "model_config": to_dict(model.cfg),  # the method's own config class (registry)
        "best_test_loss": float(best_test_loss),
        "test_loss": float(test_loss),
        "partial_epoch": partial_epoch or {"sums": {}, "n": 0},
    }
    with atomic_write(path) as f:
        torch.save(blob, f)


def load_checkpoint(path: Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint with the safe loader; UserError if it is missing or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"no checkpoint at {path}: train first (ropelab train --out ...)")
    try:
        return torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # a truncated or foreign file: say which one
        raise UserError(f"cannot read checkpoint {path}: {e}") from None


def load_model(run_dir: Path, which: str = "best",
               device: str | torch.device = "cpu") -> WorldModel:
    """Rebuild the trained WorldModel of a run directory, in eval mode, on `device`.

    `which` is "best" (lowest test loss; the last checkpoint if the run has no best yet) or
    "last" (`resolve`). The planner uses only this function.
    """
    from ropelab.config import parse_method_config
    from ropelab.models.registry import build_method

    ckpt = load_checkpoint(resolve(run_dir, which))
    cfg = parse_method_config({**ckpt["model_config"], "method": ckpt["method"]}, "model_config")
    model = build_method(cfg.method, cfg)
    model.load_state_dict(ckpt["model"])
    dev = device if isinstance(device, torch.device) else resolve_device(device)
    return model.to(dev).eval()
