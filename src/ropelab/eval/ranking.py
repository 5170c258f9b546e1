"""The action-ranking check: does a model rank the drags on offer as the truth does?

A one-step planner only has to rank K candidate drags from one state. This measures exactly
that, without planning episodes (docs/evaluation.md, "Action ranking"):

1. States and goals (`ranking_set`): M held-out frames (at most `state_count`; the val split
   where the data set has one, else test: `data.splits.held_out_split`; "test" below), test
   trajectories at steps 1 <= t <= T - 2 (no evaluation episode starts at t = 0 or aims at a
   final frame t = T), each with a goal that is, alternately, far (a frame 1..T-1 of another
   test trajectory) or near (the frame two drags later in the same trajectory, where a
   planner must resolve small differences). K candidates per state from the planner's own
   sampler and pick rule (under the hard visuals on the rope's segmentation, as planning
   picks: `RopeWorld.pick_mask`), each simulated once in the true simulator: next frames,
   link positions, true geom error to the goal. Cached (one .npz per data set and
   settings), so every run of a study shares the simulations, as the oracle's records are
   shared.
2. Per model (`rank_model`): its planning score for each candidate, once with its own
   prediction (`predict_shared` from the encoded state) and once with the encoded true next
   frames (true dynamics, the model's cost): the second separates the cost from the dynamics.
   A model whose cost can be anchored at the observed frames (plan.anchor_cost) is also
   scored with its own prediction under that cost, and a model with a goal critic
   (plan.critic_cost) with the critic's score.
   The image costs (task.IMAGE_COSTS) are scored the same way, as references.
3. Per score (`ranking_scores`): the mean over states of the Spearman ρ between score and true
   error, and the top-1 regret: the true error of the score's choice minus the best
   candidate's, over the candidates' standard deviation (0 = always the best candidate).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.data.readers import Dataset
from ropelab.data.splits import held_out_split
from ropelab.eval.stats import spearman
from ropelab.task import IMAGE_COSTS, geom_errors
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write
from ropelab.utils.seeding import make_rng

FORMAT = "ropelab-ranking-v1"
_STREAM = 7  # make_rng(seed, _STREAM, ...) streams, apart from the diagnostics' own
NEAR_STEPS = 2  # a near goal: the frame this many drags later in the same trajectory
KINDS = ("far", "near")


@dataclass
class RankingSet:
    """M states with K simulated candidates each (arrays; index m is the state)."""

    images: np.ndarray  # uint8 (M, H, W, 3) the current frames
    goal_images: np.ndarray  # uint8 (M, H, W, 3)
    goal_kind: np.ndarray  # int (M,) 0 far, 1 near (KINDS)
    actions: np.ndarray  # float32 (M, K, 4)
    next_images: np.ndarray  # uint8 (M, K, H, W, 3)
    true_errors: np.ndarray  # float64 (M, K) geom error to the goal after each candidate


def _key(dataset: Dataset, states: int, candidates: int, seed: int) -> str:
    blob = json.dumps([FORMAT, dataset.manifest["config_id"], states, candidates, seed])
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def state_count(wanted: int, n_trajectories: int, length: int) -> int:
    """The states the check draws: `wanted`, at most the test split's intermediate frames
    (steps 1..T-2 of each of its trajectories), which a bigger draw could only repeat."""
    return min(wanted, n_trajectories * max(0, length - 2))


def ranking_set(dataset: Dataset, states: int, candidates: int, seed: int,
                cache_dir: Path | None = None) -> RankingSet:
    """The states, goals and simulated candidates of the check (see the module docstring),
    read from `cache_dir` when they were simulated before with the same settings."""
    path = Path(cache_dir) / f"ranking-{_key(dataset, states, candidates, seed)}.npz" \
        if cache_dir is not None else None
    if path is not None and path.is_file():
        with np.load(path) as f:
            return RankingSet(**{k: f[k] for k in RankingSet.__dataclass_fields__})
    out = _simulate(dataset, states, candidates, seed)
    if path is not None:
        with atomic_write(path) as f:
            np.savez(f, **out.__dict__)
    return out


def _draw(test: Any, states: int, seed: int) -> list[tuple[int, int, int, int, int]]:
    """(trajectory, t, goal trajectory, goal t, kind) per state."""
    T = test.length
    if T < 3 or test.n_trajectories < 2:
        raise UserError("the action-ranking check needs test trajectories of >= 3 actions and "
                        ">= 2 of them (intermediate frames and a far goal)")
    rng = make_rng(seed, _STREAM)
    out = []
    for m in range(states):
        traj, t = int(rng.integers(test.n_trajectories)), int(rng.integers(1, T - 1))
        if m % 2:  # near: the same trajectory, NEAR_STEPS later, never its final frame
            out.append((traj, t, traj, min(t + NEAR_STEPS, T - 1), 1))
        else:  # far: another trajectory's intermediate frame
            other = int(rng.integers(test.n_trajectories - 1))
            other += other >= traj
            out.append((traj, t, other, int(rng.integers(1, T)), 0))
    return out


def _simulate(dataset: Dataset, states: int, candidates: int, seed: int) -> RankingSet:
    from ropelab.plan.samplers import picks_on, sample_candidates
    from ropelab.sim.world import RopeWorld

    test = dataset.split(held_out_split(dataset.manifest))
    draws = _draw(test, states, seed)
    world = RopeWorld(dataset.sim)
    images, goals, kinds, actions, nexts, errors = [], [], [], [], [], []
    try:
        for m, (traj, t, goal_traj, goal_t, kind) in enumerate(draws):
            world.apply_dr(test.dr(traj))
            state = test.states(traj, t)[0]
            image = test.obs(traj, t)[0]
            goal_links = test.links(goal_traj, goal_t)[0].astype(np.float64)
            world.set_state(state)
            with picks_on(world.pick_mask(image.shape[0])):  # the planner's pick rule
                cand = sample_candidates(image, make_rng(seed, _STREAM, m), candidates)
            frames, links = [], []
            for action in cand:
                world.set_state(state)
                world.step(action)
                frames.append(world.render())
                links.append(world.links())
            images.append(image)
            goals.append(test.obs(goal_traj, goal_t)[0])
            kinds.append(kind)
            actions.append(cand)
            nexts.append(np.stack(frames))
            errors.append(geom_errors(np.stack(links), goal_links))
    finally:
        world.close()
    return RankingSet(np.stack(images), np.stack(goals), np.asarray(kinds), np.stack(actions),
                      np.stack(nexts), np.stack(errors))


def ranking_scores(costs: np.ndarray, true_errors: np.ndarray,
                   kind: np.ndarray | None = None) -> dict[str, Any]:
    """Mean per-state Spearman ρ of `costs` (M, K) with `true_errors` (M, K) and the mean
    top-1 regret (true error of the cost's choice minus the best, over the candidates'
    standard deviation); also per goal kind when `kind` (M,) is given. States whose true
    errors or costs are all equal rank nothing and are left out of ρ."""
    costs, true_errors = np.asarray(costs, np.float64), np.asarray(true_errors, np.float64)
    rho = np.array([spearman(c, e) for c, e in zip(costs, true_errors)])
    chosen = true_errors[np.arange(len(costs)), np.argmin(costs, axis=1)]
    spread = true_errors.std(axis=1)
    regret = (chosen - true_errors.min(axis=1)) / np.where(spread > 0, spread, np.nan)

    def summary(rows: np.ndarray) -> dict[str, float | None]:
        r, g = rho[rows], regret[rows]
        return {"rho": float(np.nanmean(r)) if np.isfinite(r).any() else None,
                "regret": float(np.nanmean(g)) if np.isfinite(g).any() else None,
                "states": int(rows.sum())}

    out = summary(np.ones(len(costs), bool))
    if kind is not None:
        out.update({name: summary(np.asarray(kind) == i) for i, name in enumerate(KINDS)})
    return out


def image_cost_scores(rs: RankingSet) -> dict[str, dict[str, Any]]:
    """The true-dynamics ranking of every image cost (run-independent references)."""
    out = {}
    for name in IMAGE_COSTS.names():
        cost = IMAGE_COSTS.get(name).obj
        costs = np.stack([cost(n, g) for n, g in zip(rs.next_images, rs.goal_images)])
        out[name] = ranking_scores(costs, rs.true_errors, rs.goal_kind)
    return out


def rank_model(model: Any, rs: RankingSet, device: Any) -> dict[str, dict[str, Any]]:
    """The model's ranking with its own dynamics ("model") and with the true next frames
    ("true_dynamics"), in fp32 under inference mode; for a model whose cost can be anchored
    at the observed frames (`WorldModel.anchored`, plan.anchor_cost), also its own dynamics
    under that cost ("model_anchored"; with true next frames it is the image cost itself),
    and for a model with a goal critic (`WorldModel.critic`, plan.critic_cost) the critic's
    score of each candidate ("model_critic")."""
    predicted, true = _model_costs(model, rs, device)
    out = {"model": ranking_scores(predicted, rs.true_errors, rs.goal_kind),
           "true_dynamics": ranking_scores(true, rs.true_errors, rs.goal_kind)}
    for key, planner_of in (("model_anchored", model.anchored), ("model_critic", model.critic)):
        try:
            planner = planner_of()
        except UserError:  # the model has no such cost
            continue
        predicted, _ = _model_costs(planner, rs, device, true_frames=False)
        out[key] = ranking_scores(predicted, rs.true_errors, rs.goal_kind)
    return out


def _model_costs(model: Any, rs: RankingSet, device: Any,
                 true_frames: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """(M, K) planning scores of every candidate: from the model's prediction, and (unless
    `true_frames` is off: the M K next frames are most of the work) from the encoded true
    next frame."""
    import torch

    from ropelab.eval.encoding import encode_frames

    z_now = encode_frames(model, rs.images, device, "ranking: states")
    z_goal = encode_frames(model, rs.goal_images, device, "ranking: goals")
    M, K = rs.true_errors.shape
    predicted = np.empty((M, K))
    with torch.inference_mode():
        for m in range(M):
            action = torch.from_numpy(np.ascontiguousarray(rs.actions[m])).to(device)
            z_pred = model.predict_shared(z_now[m:m + 1], action)
            predicted[m] = model.distance(z_pred, z_goal[m:m + 1]).float().cpu().numpy()
    if not true_frames:
        return predicted, None
    z_next = encode_frames(model, rs.next_images.reshape(M * K, *rs.next_images.shape[2:]),
                           device, "ranking: true next frames")
    z_next = z_next.reshape(M, K, *z_next.shape[1:])
    true = np.empty((M, K))
    with torch.inference_mode():
        for m in range(M):
            true[m] = model.distance(z_next[m], z_goal[m:m + 1]).float().cpu().numpy()
    return predicted, true
