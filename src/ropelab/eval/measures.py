"""What `ropelab diagnose` measures: its options, and each quantity by name, where diagnostics.json
holds it and how it may be compared across runs. The one schema between the diagnostics that
write the file (eval.diagnostics) and the report that reads it; numpy-free and torch-free.

A quantity is `unit`-bearing when it is in the model's own distance (a pixel error for
visual_forward, a latent distance for the contrastive models): across methods only its ratio to
"nothing moves" compares. A `truth` quantity is a property of the data, the same for every run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ropelab.utils.errors import UserError

MIN_PROBE_FRAMES = 5  # the probe's alpha is chosen on a held-out fifth: at least one frame


@dataclass(frozen=True)
class Quantity:
    """One diagnostic: its report column, its key path in diagnostics.json, its kind."""

    name: str
    path: tuple[str, ...]
    unit: bool = False
    truth: bool = False


QUANTITIES = (
    Quantity("random pairs ρ", ("distance_vs_geom_error", "random", "spearman")),
    Quantity("near pairs ρ", ("distance_vs_geom_error", "near", "spearman")),
    Quantity("probe R²", ("probe", "r2_test")),
    Quantity("one-step probe R²", ("one_step", "probe_r2_predicted")),
    Quantity("one-step ρ", ("one_step", "spearman")),
    Quantity("one-step error", ("one_step", "error", "predicted"), unit=True),
    Quantity("projected", ("one_step", "error", "projected"), unit=True),
    Quantity("no-move error", ("one_step", "error", "no_move"), unit=True),
    Quantity("goal ρ", ("angle_sweep", "mean", "test_frames_spearman")),
    Quantity("angle ρ", ("angle_sweep", "mean", "spearman")),
    Quantity("⊥ rank", ("angle_sweep", "mean", "perpendicular_rank_latent")),
    Quantity("⊥ rank, true", ("angle_sweep", "mean", "perpendicular_rank_true"), truth=True),
    Quantity("15° / ⊥", ("angle_sweep", "mean", "step_over_perpendicular_latent")),
    Quantity("15° / ⊥, true", ("angle_sweep", "mean", "step_over_perpendicular_true"),
             truth=True),
    Quantity("rank ρ", ("action_ranking", "model", "rho")),
    Quantity("rank ρ, true dyn.", ("action_ranking", "true_dynamics", "rho")),
    Quantity("regret", ("action_ranking", "model", "regret")),
    Quantity("regret, true dyn.", ("action_ranking", "true_dynamics", "regret")),
    # a model whose cost can be anchored (plan.anchor_cost); None for the others
    Quantity("rank ρ, anchored", ("action_ranking", "model_anchored", "rho")),
    Quantity("regret, anchored", ("action_ranking", "model_anchored", "regret")),
)
NO_MOVE = "no-move error"  # the reference of the unit-bearing quantities' ratios


class Diagnostics:
    """One run's diagnostics.json, read by quantity name."""

    def __init__(self, raw: dict[str, Any]) -> None:
        self.raw = raw

    def value(self, quantity: Quantity) -> float | None:
        """The quantity's value; None where the run lacks it (an older file)."""
        d: Any = self.raw
        for k in quantity.path:
            d = d.get(k) if isinstance(d, dict) else None
        return float(d) if isinstance(d, (int, float)) else None

    def unitless(self) -> dict[str, float | None]:
        """Every quantity that compares across methods: the unit-free ones (not the truth's),
        and each unit-bearing one but "nothing moves" over "nothing moves"."""
        by_name = {q.name: q for q in QUANTITIES}
        out = {q.name: self.value(q) for q in QUANTITIES if not q.unit and not q.truth}
        no_move = self.value(by_name[NO_MOVE])
        for q in QUANTITIES:
            if q.unit and q.name != NO_MOVE:
                v = self.value(q)
                out[f"{q.name} / no-move"] = v / no_move if v is not None and no_move else None
        return out


@dataclass
class DiagnoseOptions:
    """How many frames and pairs the diagnostics use (caps; a small split gives fewer)."""

    probe_frames: int = 2000  # train frames the probe is fitted on
    test_frames: int = 1000  # test frames diagnosed: whole trajectories, rounded down (>= 1)
    pairs: int = 1000  # random pairs for each Spearman correlation, and near pairs wanted
    seed: int = 0  # picks the frames and pairs
    device: str = "auto"  # auto | cpu | cuda
    ranking_states: int = 120  # states of the action-ranking check (half far, half near goals)
    ranking_candidates: int = 32  # simulated candidate drags per state

    def check(self) -> None:
        """UserError for a cap below what a correlation or the probe needs."""
        for name, least in (("probe_frames", MIN_PROBE_FRAMES), ("test_frames", 2),
                            ("pairs", 2), ("ranking_states", 2), ("ranking_candidates", 2)):
            if getattr(self, name) < least:
                raise UserError(f"--{name.replace('_', '-')} must be at least {least}, got "
                                f"{getattr(self, name)}")
