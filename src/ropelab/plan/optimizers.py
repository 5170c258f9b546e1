"""Planner optimizers: how a planner searches candidate action sequences under a cost.

An optimizer is registered by name (`@OPTIMIZERS.add("cem", rounds=...)`) as a function

    search(image, rng, search: Search, score) -> (best (H, 4) sequence, its cost)

where `score` maps (K, H, 4) sequences to (K,) costs: the model's latent distance for a
learned planner, the true simulator's geom error for the oracle, so "oracle with CEM"
differs from a model with CEM only in the model. `rounds(search)` says how many times it calls
`score` (the cost estimate prices a plan by it). `validate(plan)`, optional (default: no
checks), raises a UserError for `PlanConfig` settings the optimizer cannot search with, so the
planner checks an optimizer's own settings without knowing its name. With horizon 1 and no CEM
rounds both built-ins draw and score exactly the paper's one-step candidates (plan.samplers).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ropelab.config import PlanConfig
from ropelab.plan.samplers import refit_sequences, sample_sequences
from ropelab.utils.errors import UserError
from ropelab.utils.registry import Registry

Score = Callable[[np.ndarray], np.ndarray]


def no_checks(plan: PlanConfig) -> None:
    """The default `validate`: an optimizer that reads no settings beyond K and H."""


OPTIMIZERS = Registry("planner optimizer", "ropelab.optimizers", required=("rounds",),
                      defaults={"validate": no_checks})


@dataclass(frozen=True)
class Search:
    """What one search may do: K sequences of H actions, CEM-style refinement rounds."""

    candidates: int  # K sequences per round
    horizon: int  # H actions per sequence
    iterations: int = 0  # refinement rounds after the first (CEM)
    elites: int = 1  # sequences kept per round (CEM)


def _best(seqs: np.ndarray, costs: np.ndarray) -> tuple[np.ndarray, float]:
    best = int(np.argmin(costs))
    return seqs[best], float(costs[best])


@OPTIMIZERS.add("random", rounds=lambda search: 1)
def random_shooting(image: np.ndarray, rng: np.random.Generator, search: Search,
                    score: Score) -> tuple[np.ndarray, float]:
    """K random sequences, scored once; the best one (the paper's planner at H = 1)."""
    seqs = sample_sequences(image, rng, search.candidates, search.horizon)
    return _best(seqs, score(seqs))


def check_elites(plan: PlanConfig) -> None:
    """CEM keeps `cem_elites` of the `candidates` sequences of each round."""
    if not 1 <= plan.cem_elites <= plan.candidates:
        raise UserError("plan.cem_elites must be between 1 and plan.candidates")


@OPTIMIZERS.add("cem", rounds=lambda search: 1 + search.iterations, validate=check_elites)
def cem(image: np.ndarray, rng: np.random.Generator, search: Search,
        score: Score) -> tuple[np.ndarray, float]:
    """Random shooting, then `iterations` rounds refitted to the `elites` best
    (plan.samplers.refit_sequences: Gaussian displacements, picks from the elites)."""
    seqs = sample_sequences(image, rng, search.candidates, search.horizon)
    costs = score(seqs)
    for _ in range(search.iterations):
        elites = seqs[np.argsort(costs, kind="stable")[:search.elites]]
        seqs = refit_sequences(elites, rng, search.candidates)
        costs = score(seqs)
    return _best(seqs, costs)
