"""Model-predictive control over a WorldModel: the paper's one-step planner, and horizons.

Per step (docs/paper.md, "Planning"; CFM's planner): sample K candidate actions on the rope, predict
each next latent from the current one, execute the candidate whose prediction is nearest the goal
latent. The current image is encoded once and its latent shared by the K candidates, so all K go
through ONE batched `predict_shared` + `distance` call (CFM's reference loops over the candidates
one at a time; `score_sequential` keeps that loop as the reference for tests and
bench/bench_plan.py). The goal is encoded once per episode (`set_goal`).

Horizon H > 1 (beyond the paper): sequences of H actions are rolled through `predict` H times (still
one batched call per step) and scored by the distance of the LAST predicted latent to the goal; the
first action of the best sequence is executed (receding horizon). With `plan.noop_candidate` the
zero action competes too, scored by the current latent itself. With `plan.anchor_cost` the
planner plans with `model.anchored()`: the current and goal frames enter the cost exactly, and
only the change a drag makes is predicted; with `plan.critic_cost` it plans with
`model.critic()`, a goal critic's score of the current frame and each drag. The search is a
registered optimizer (plan.optimizers: "random" shooting, "cem", or a plugin's); at H = 1 it is
always the paper's random shooting. Picks for later actions are drawn on the current rope mask.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from ropelab.config import PlanConfig
from ropelab.models.base import WorldModel
from ropelab.plan.optimizers import OPTIMIZERS, Search
from ropelab.utils.device import autocast, resolve_precision
from ropelab.utils.errors import UserError


class MPCPlanner:
    """Plans with `model` (put in eval mode, on `device`) under `plan`'s settings."""

    def __init__(self, model: WorldModel, plan: PlanConfig, device: torch.device) -> None:
        if plan.candidates < 1 or plan.horizon < 1:
            raise UserError("plan.candidates and plan.horizon must be >= 1")
        if plan.horizon > 1 and plan.optimizer not in OPTIMIZERS:
            raise UserError(f"unknown plan.optimizer {plan.optimizer!r}; known: "
                            f"{', '.join(OPTIMIZERS.names())}")
        if plan.optimizer in OPTIMIZERS:  # its settings, checked at every horizon
            OPTIMIZERS.get(plan.optimizer).validate(plan)
        if plan.anchor_cost and plan.critic_cost:
            raise UserError("plan.anchor_cost and plan.critic_cost are two planning costs: "
                            "set one of them")
        if plan.anchor_cost:  # the cost anchored at the observed frames (PlanConfig)
            model = model.anchored()
        if plan.critic_cost:  # a goal critic's score of the current frame and each drag
            model = model.critic()
        self.model = model.to(device).eval()
        self.plan = plan
        self.device = device
        # The same autocast as training: bf16 where the hardware runs it natively, where it scores
        # the candidates several times faster (docs/benchmarks.md, "Figures behind code
        # comments"); distances come back as float32.
        self.dtype = resolve_precision(plan.precision, device)
        self.goal: Tensor | None = None
        self.last_search: dict[str, float] = {}  # `_trace` of the last plan_sequence

    # ---- model calls ---------------------------------------------------------------------
    def encode(self, image: np.ndarray) -> Tensor:
        """(H, W, 3) uint8 image -> latent (1, ...)."""
        with torch.inference_mode(), autocast(self.device, self.dtype):
            obs = torch.from_numpy(np.array(image, dtype=np.uint8)[None]).to(self.device)
            return self.model.encode(obs)

    def set_goal(self, goal_image: np.ndarray) -> None:
        """Encode the goal image once; every later `act` plans toward it."""
        self.goal = self.encode(goal_image)

    def score(self, latent: Tensor, actions: np.ndarray) -> np.ndarray:
        """Costs (K,) of candidate actions (K, 4) or sequences (K, H, 4) from `latent` (1, ...).

        One batched model call per step of the horizon (`predict_shared` from the one latent
        first, then `predict` on K rows) and one `distance` call in all.
        """
        if self.goal is None:
            raise RuntimeError("MPCPlanner.set_goal must be called before planning")
        seq = actions[:, None] if actions.ndim == 2 else actions  # (K, H, 4)
        with torch.inference_mode(), autocast(self.device, self.dtype):
            a = torch.from_numpy(np.ascontiguousarray(seq, dtype=np.float32)).to(self.device)
            z = latent  # (1, ...): every candidate starts from it
            for h in range(a.shape[1]):
                z = (self.model.predict_shared(z, a[:, h]) if h == 0
                     else self.model.predict(z, a[:, h]))
                if self.plan.project_predictions:
                    z = self.model.project(z)
            return self.model.distance(z, self.goal).float().cpu().numpy()

    def score_images(self, images: np.ndarray) -> np.ndarray:
        """(K,) costs of candidate next frames (K, H, W, 3) uint8: encoded and scored by the
        model's distance to the goal (true dynamics with the model's cost)."""
        if self.goal is None:
            raise RuntimeError("MPCPlanner.set_goal must be called before planning")
        with torch.inference_mode(), autocast(self.device, self.dtype):
            obs = torch.from_numpy(np.ascontiguousarray(images, dtype=np.uint8)).to(self.device)
            return self.model.distance(self.model.encode(obs), self.goal).float().cpu().numpy()

    def score_sequential(self, latent: Tensor, actions: np.ndarray) -> np.ndarray:
        """The same costs as `score`, one candidate at a time (CFM's way): a reference only."""
        return np.concatenate([self.score(latent, actions[i:i + 1])
                               for i in range(actions.shape[0])])

    # ---- planning ------------------------------------------------------------------------
    def plan_sequence(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The best (H, 4) action sequence from `image` under the model."""
        p = self.plan
        latent = self.encode(image)
        scored: list[tuple[np.ndarray, np.ndarray]] = []

        def score(seqs: np.ndarray) -> np.ndarray:
            costs = self.score(latent, seqs)
            scored.append((seqs, costs))
            return costs

        search = OPTIMIZERS.get(p.optimizer if p.horizon > 1 else "random").obj
        best, cost = search(image, rng, Search(p.candidates, p.horizon, p.cem_iterations,
                                               p.cem_elites), score)
        self.last_search = self._trace(latent, best, cost, *scored[0])
        if p.noop_candidate and cost >= self.last_search["distance_now"]:
            best = np.zeros_like(best)  # staying keeps the current image: no model needed
            self.last_search.update(distance_chosen=self.last_search["distance_now"],
                                    chosen_drag=0.0)
        return best

    def _trace(self, latent: Tensor, best: np.ndarray, cost: float, first: np.ndarray,
               first_costs: np.ndarray) -> dict[str, float]:
        """What the planner saw when it chose (why planning stalls: docs/results.md):
        the model's distance now and after the chosen action, the chosen drag against the
        smallest and the median drag among the first-round candidates (drags in [0, sqrt 2]
        action units), and the spread of the candidates' predicted costs."""
        with torch.inference_mode(), autocast(self.device, self.dtype):
            now = float(self.model.distance(latent, self.goal).float()[0])
        drags = np.linalg.norm(first[:, 0, 2:], axis=-1)
        return {"distance_now": now, "distance_chosen": cost,
                "chosen_drag": float(np.linalg.norm(best[0, 2:])),
                "min_drag": float(drags.min()), "median_drag": float(np.median(drags)),
                "cost_spread": float(np.std(first_costs))}

    def act(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The (4,) float32 action to execute now (the first of the best sequence)."""
        return self.plan_sequence(image, rng)[0].astype(np.float32)
