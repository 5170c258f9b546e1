"""Shared set-up for the trainer tests: a quick config and two instrumented cfm models.

The instrumented models are the real cfm method (encoder, dynamics, InfoNCE) with one hook
changed, registered under their own names: one sends itself SIGTERM after a chosen step (to test
the interrupt checkpoint), one returns a NaN loss from a chosen step on (to test the stop).
"""

from __future__ import annotations

import os
import signal
from typing import ClassVar

import torch
from torch import Tensor

from ropelab.config import Config, TrainConfig
from ropelab.models.contrastive import CFMModel, ContrastiveConfig
from ropelab.config import default_method_config
from ropelab.models.registry import register


def quick_config(method: str = "cfm", **train: object) -> Config:
    """cfm-sized runs that take a second or two per epoch on one CPU thread."""
    fields = {"epochs": 2, "batch_size": 10, "warmup_steps": 2, "max_steps_per_epoch": 2,
              "precision": "auto", "figure_every": 1, **train}
    return Config(model=default_method_config(method), train=TrainConfig(**fields))


def state_equal(a: dict[str, Tensor], b: dict[str, Tensor]) -> bool:
    """Bit-for-bit equality of two state dicts."""
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@register("cfm_sigterm_test")
class SigtermAtStep(CFMModel):
    """cfm that sends itself SIGTERM after optimizer step `at` (None: never)."""

    at: ClassVar[int | None] = None

    def on_step(self, step: int) -> None:
        if step == self.at:
            os.kill(os.getpid(), signal.SIGTERM)


@register("cfm_nan_test")
class NanFromStep(CFMModel):
    """cfm whose loss is NaN from the `at`-th call in training mode on."""

    at: ClassVar[int] = 1 << 30

    def __init__(self, cfg: ContrastiveConfig) -> None:
        super().__init__(cfg)
        self.steps = 0

    def on_step(self, step: int) -> None:
        self.steps = step

    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        loss, metrics = super().loss(batch)
        if self.training and self.steps >= self.at:
            loss = loss * float("nan")
        return loss, metrics
