"""The MPC planner: one batched model call per step, the same costs as scoring one by one,
the argmin executed, and the horizon / CEM options. Registry-wide where it matters."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ropelab.config import PlanConfig
from ropelab.models.base import repeat_rows
from ropelab.models.registry import build_method, method_names
from ropelab.plan.mpc import MPCPlanner
from ropelab.plan.samplers import refit_sequences, sample_candidates, sample_sequences
from ropelab.sim import goal, rope_mask
from ropelab.sim.world import RopeWorld
from ropelab.utils.device import resolve_device
from ropelab.utils.errors import UserError
from ropelab.utils.seeding import make_rng


@pytest.fixture(scope="module")
def images():
    world = RopeWorld()
    try:
        world.reset(make_rng(3))
        start = world.render()
    finally:
        world.close()
    return start, goal("90").image


def planner_for(method: str, **plan) -> MPCPlanner:
    torch.manual_seed(0)
    return MPCPlanner(build_method(method), PlanConfig(**{"candidates": 8, **plan}),
                      resolve_device("cpu"))


@pytest.mark.parametrize("method", method_names())
def test_batched_scores_equal_one_by_one(method, images):
    start, goal_image = images
    planner = planner_for(method)
    planner.set_goal(goal_image)
    latent = planner.encode(start)
    actions = sample_candidates(start, make_rng(0), 8)
    batched = planner.score(latent, actions)
    assert batched.shape == (8,)
    np.testing.assert_allclose(batched, planner.score_sequential(latent, actions),
                               rtol=1e-4, atol=1e-5)
    assert not planner.model.training


@pytest.mark.parametrize("method", method_names())
def test_predict_shared_equals_predict_on_repeated_rows(method, images):
    """The planner's first step (`predict_shared`: one latent, K actions) predicts what
    `predict` does on the latent repeated K times. Up to float32 rounding: a convolution on 1
    row and on K rows may sum in another order (~1e-6 of values of order 1)."""
    start, _ = images
    planner = planner_for(method)
    actions = torch.from_numpy(sample_candidates(start, make_rng(0), 8))
    with torch.inference_mode():
        latent = planner.model.encode(torch.from_numpy(start[None].copy()))
        shared = planner.model.predict_shared(latent, actions)
        repeated = planner.model.predict(repeat_rows(latent, 8), actions)
    assert shared.shape == repeated.shape and shared.shape[0] == 8
    torch.testing.assert_close(shared, repeated, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("horizon", [1, 3])
def test_projected_predictions_are_scored_on_the_encoders_sphere(images, horizon):
    """plan.project_predictions: every predicted latent goes through the latent LayerNorm
    before the next step and the distance; the default planner scores the raw predictions."""
    start, goal_image = images
    raw, proj = (planner_for("ours", horizon=horizon, project_predictions=p) for p in (False, True))
    for planner in (raw, proj):
        planner.set_goal(goal_image)
    latent = raw.encode(start)
    seqs = sample_sequences(start, make_rng(0), 8, horizon)
    model = proj.model
    with torch.no_grad():
        z = latent.repeat(8, 1)
        for h in range(horizon):
            z = torch.nn.functional.layer_norm(model.predict(z, torch.from_numpy(
                np.ascontiguousarray(seqs[:, h], dtype=np.float32))), (z.shape[-1],))
        # on the sphere of the encoded latents: squared norm z_dim (8) times var / (var + eps),
        # which LayerNorm's eps (1e-5) pulls ~0.3% under 8 for an untrained model's small spread
        assert z.pow(2).sum(-1).numpy() == pytest.approx(np.full(8, 8.0), rel=1e-2)
        want = model.distance(z, proj.goal).numpy()
    # bf16 autocast in the planner where the CPU has it: 1e-2 relative on costs of order 10
    np.testing.assert_allclose(proj.score(latent, seqs), want, rtol=1e-2, atol=1e-2)
    assert not np.allclose(raw.score(latent, seqs), want, rtol=1e-2, atol=1e-2)


class CallCounter:
    """Counts calls of a model's planning methods (the real methods still run)."""

    def __init__(self, model):
        self.counts = {"encode": 0, "predict": 0, "distance": 0}
        for name in self.counts:
            real = getattr(model, name)

            def wrapped(*args, _real=real, _name=name):
                self.counts[_name] += 1
                if _name == "predict":
                    self.batch = args[0].shape[0]
                return _real(*args)

            setattr(model, name, wrapped)


def test_one_batched_call_per_step_and_argmin_executed(images):
    start, goal_image = images
    planner = planner_for("ours", candidates=16)
    counter = CallCounter(planner.model)
    planner.set_goal(goal_image)
    action = planner.act(start, make_rng(7))
    # encode: goal + current; distance: the K candidates in one call, plus the current
    # latent's own distance for the planning trace (one row)
    assert counter.counts == {"encode": 2, "predict": 1, "distance": 2}
    assert counter.batch == 16
    # the executed action is the candidate with the smallest predicted cost
    candidates = sample_candidates(start, make_rng(7), 16)
    costs = planner.score(planner.encode(start), candidates)
    np.testing.assert_array_equal(action, candidates[int(np.argmin(costs))])
    assert rope_mask(start).any()


def test_horizon_one_sequences_are_the_paper_candidates(images):
    start, _ = images
    np.testing.assert_array_equal(sample_sequences(start, make_rng(1), 10, 1)[:, 0],
                                  sample_candidates(start, make_rng(1), 10))


@pytest.mark.parametrize("optimizer", ["random", "cem"])
def test_horizon_planning(optimizer, images):
    start, goal_image = images
    planner = planner_for("ours", candidates=12, horizon=3, optimizer=optimizer,
                          cem_iterations=2, cem_elites=4)
    counter = CallCounter(planner.model)
    planner.set_goal(goal_image)
    seq = planner.plan_sequence(start, make_rng(2))
    assert seq.shape == (3, 4) and np.all(np.abs(seq) <= 1)
    rounds = 1 + (2 if optimizer == "cem" else 0)
    assert counter.counts["predict"] == 3 * rounds
    assert counter.counts["distance"] == rounds + 1  # + the trace's distance of the current


def test_cem_refit_keeps_elites_and_rope_picks(images):
    start, _ = images
    elites = sample_sequences(start, make_rng(4), 5, 2)
    new = refit_sequences(elites, make_rng(5), 20)
    assert new.shape == (20, 2, 4)
    np.testing.assert_array_equal(new[:5], elites)
    elite_picks = {tuple(p) for p in elites[:, :, :2].reshape(-1, 2)}
    assert all(tuple(p) in elite_picks for p in new[:, :, :2].reshape(-1, 2))
    assert np.all(np.abs(new) <= 1)


def test_plan_before_goal_is_an_error(images):
    start, _ = images
    with pytest.raises(RuntimeError, match="set_goal"):
        planner_for("ours").act(start, make_rng(0))


def test_the_noop_candidate_is_chosen_only_when_no_drag_is_predicted_to_help(images):
    """With plan.noop_candidate the planner stays put exactly when the best candidate's
    predicted cost is not below the current image's own; otherwise it is the paper's."""
    start, goal_image = images
    plain, with_noop = planner_for("ours"), planner_for("ours", noop_candidate=True)
    for planner in (plain, with_noop):
        planner.set_goal(goal_image)
    at_goal = planner_for("ours", noop_candidate=True)
    at_goal.set_goal(start)  # the goal is the current image: distance 0, no drag beats it
    np.testing.assert_array_equal(at_goal.act(start, make_rng(7)), np.zeros(4, np.float32))
    assert at_goal.last_search["chosen_drag"] == 0.0
    a, b = plain.act(start, make_rng(7)), with_noop.act(start, make_rng(7))
    now, chosen = with_noop.last_search["distance_now"], plain.last_search["distance_chosen"]
    if chosen < now:
        np.testing.assert_array_equal(a, b)  # a drag is predicted to help: the same drag
    else:
        np.testing.assert_array_equal(b, np.zeros(4, np.float32))


def test_the_anchored_cost_is_the_image_cost_on_frames_and_adds_the_predicted_change(images):
    """plan.anchor_cost: for observed frames the planner's distance is the sw image cost
    itself (the head's descriptor of D entries scaled by √D, so D times SW²), and a candidate
    scores the current frame's descriptor plus the change the model predicts for it."""
    from ropelab.config import ContrastiveConfig
    from ropelab.task import IMAGE_COSTS

    start, goal_image = images
    torch.manual_seed(0)
    model = build_method("ours", ContrastiveConfig(metric_weight=1.0, metric_head=16,
                                                   metric_mode="descriptor"))
    planner = MPCPlanner(model, PlanConfig(candidates=8, anchor_cost=True),
                         resolve_device("cpu"))
    planner.set_goal(goal_image)
    latent = planner.encode(start)
    d = model.metric_head[-1].out_features
    sw = IMAGE_COSTS.get("sw").obj(start[None], goal_image)[0]
    # float32 descriptors (their entries ~10 px) minus and plus the head's estimate: 1e-4
    with torch.inference_mode():
        now = planner.model.distance(latent, planner.goal).item()
    assert now == pytest.approx(d * sw, rel=1e-4)

    actions = sample_candidates(start, make_rng(1), 8)
    with torch.no_grad():
        obs = torch.from_numpy(np.stack([start, goal_image]))
        z = model.encode(obs).float()
        phi = model.head_targets(obs)
        h = model.cost_features
        change = h(model.predict(z[:1].expand(8, -1), torch.from_numpy(actions))) - h(z[:1])
        expected = (phi[:1] + change - phi[1:]).pow(2).sum(-1).numpy()
    np.testing.assert_allclose(planner.score(latent, actions), expected, rtol=1e-4)

    with pytest.raises(UserError, match="anchor_cost"):
        MPCPlanner(build_method("ours"), PlanConfig(anchor_cost=True), resolve_device("cpu"))
    # a change head predicts the change itself: the score adds its output to the exact φ
    head = build_method("ours", ContrastiveConfig(change_head=16, change_weight=1.0))
    planner = MPCPlanner(head, PlanConfig(candidates=8, anchor_cost=True), resolve_device("cpu"))
    planner.set_goal(goal_image)
    latent = planner.encode(start)
    with torch.no_grad():
        z = head.encode(obs).float()
        change = head.change_head(torch.cat((z[:1].expand(8, -1), torch.from_numpy(actions)), -1))
        expected = (phi[:1] + change - phi[1:]).pow(2).sum(-1).numpy()
    np.testing.assert_allclose(planner.score(latent, actions), expected, rtol=1e-4)
    with pytest.raises(UserError, match="anchor_cost"):
        MPCPlanner(build_method("visual_forward"), PlanConfig(anchor_cost=True),
                   resolve_device("cpu"))


@pytest.mark.parametrize("horizon", [1, 3])
def test_cem_refuses_elites_outside_its_candidates(horizon):
    """CEM's own check (plan.optimizers), asked by the planner whatever the horizon."""
    for elites in (0, 9):  # candidates: 8
        with pytest.raises(UserError, match="^plan.cem_elites must be between 1 and "
                                            "plan.candidates$"):
            planner_for("cfm", horizon=horizon, optimizer="cem", cem_elites=elites)
    planner_for("cfm", horizon=horizon, optimizer="cem", cem_elites=8)
    planner_for("cfm", horizon=horizon, optimizer="random", cem_elites=9)  # not its setting


def test_the_planner_asks_the_optimizer_it_names_to_validate_the_settings(monkeypatch):
    """An optimizer registered with `validate` refuses settings in the planner without the
    planner knowing its name; one registered without it gets the no-op default."""
    from ropelab.plan.optimizers import OPTIMIZERS, no_checks, random_shooting

    monkeypatch.setattr(OPTIMIZERS, "_entries", dict(OPTIMIZERS._entries))
    seen = []

    def at_most_four(plan: PlanConfig) -> None:
        seen.append(plan)
        if plan.candidates > 4:
            raise UserError("plan.candidates must be at most 4 for few_only")

    OPTIMIZERS.add("few_only", rounds=lambda search: 1, validate=at_most_four)(random_shooting)
    OPTIMIZERS.add("unchecked", rounds=lambda search: 1)(random_shooting)
    assert OPTIMIZERS.get("unchecked").validate is no_checks
    with pytest.raises(UserError, match="at most 4 for few_only"):
        planner_for("cfm", horizon=2, optimizer="few_only")
    planner = planner_for("cfm", horizon=2, optimizer="few_only", candidates=4)
    assert seen[-1] is planner.plan
    planner_for("cfm", horizon=2, optimizer="unchecked", candidates=100)
