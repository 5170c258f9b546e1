"""The goal critic (models/terms/critic.py): it trains on a real data set's windows, its
InfoNCE is the one its docstring states, its planning cost scores K drags from one frame, and a
run with it round-trips through a checkpoint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ropelab.config import PlanConfig, parse_method_config
from ropelab.data.datasets import dataset_for
from ropelab.models.registry import build_method
from ropelab.models.terms.base import Step
from ropelab.models.terms.critic import future_steps, window_positions
from ropelab.plan.mpc import MPCPlanner
from ropelab.train.checkpoint import checkpoint_path, load_model
from ropelab.utils.errors import UserError

CRITIC = {"info_nce": {}, "critic": {"width": 32, "dim": 16}}


def _model(seed: int = 0, terms=None, **kw):
    torch.manual_seed(seed)
    cfg = parse_method_config({"method": "cfm", "encode_once": True, "sequence_length": 5,
                               "terms": terms or CRITIC, **kw})
    return build_method("cfm", cfg)


def _windows(root, n: int = 12) -> dict[str, torch.Tensor]:
    """The tiny data set's first n whole trajectories (5 actions each) as one batch."""
    view = dataset_for("sequence", root, "train", length=5)
    return view.__getitems__(list(range(n)))


def test_the_critic_learns_which_frames_follow_a_drag(tiny_dataset):
    """Adam steps on the real windows lift the critic's accuracy well above chance: one row's
    positive among its own and the other 11 windows' 55 futures. The heads alone train, on the
    untrained encoder's latents of the batch (encoded once), so the test stays quick."""
    model = _model(terms={"info_nce": {}, "critic": {"encoder_grad": 0.0}})
    critic = model.parts["critic"]
    with torch.no_grad():
        enc = model.read(_windows(tiny_dataset))
    chance = 1 / (11 * 5 + 1)
    opt = torch.optim.Adam([*critic.phi.parameters(), *critic.psi.parameters()], lr=3e-3)
    accuracy = []
    for _ in range(150):
        loss, metrics = critic.loss(Step(model, enc, enc.z_next))
        opt.zero_grad()
        loss.backward()
        opt.step()
        accuracy.append(metrics["critic_accuracy"].item())
    # the mean of the last 10 steps (k is redrawn every step, so one step is noisy) against
    # five times chance: an untrained critic sits near chance (first step)
    assert accuracy[0] < 3 * chance
    assert np.mean(accuracy[-10:]) > 5 * chance


def test_the_critic_loss_is_infonce_over_the_other_windows_futures(tiny_dataset):
    model, batch = _model(), _windows(tiny_dataset, 3)
    torch.manual_seed(7)
    _, metrics = model.loss(batch)
    with torch.no_grad():
        enc = model.read(batch)
        window, _, left = window_positions(enc)
        torch.manual_seed(7)  # the same k as the loss drew (encoding draws nothing)
        k = future_steps(left, model.parts["critic"].cfg.discount)
        critic = model.parts["critic"]
        q = critic.query(enc.z_t, enc.action).double()
        keys = critic.key(enc.z_frames[enc.frame_t + k]).double()
    goals_given_rows, rows_given_goals = [], []
    for r in range(len(q)):
        rivals = [c for c in range(len(q)) if c == r or window[c] != window[r]]
        own = q[r] @ keys[r]
        goals_given_rows.append(torch.logsumexp(torch.stack([q[r] @ keys[c] for c in rivals]),
                                                0) - own)
        rows_given_goals.append(torch.logsumexp(torch.stack([q[c] @ keys[r] for c in rivals]),
                                                0) - own)
    expected = (np.mean(goals_given_rows) + np.mean(rows_given_goals)) / 2
    # float32 logits against a float64 reference of the same scores
    assert metrics["critic"] == pytest.approx(expected, rel=1e-4)


def test_future_steps_stay_in_the_window_and_follow_the_discount():
    left = torch.tensor([1, 3, 10] * 4000)
    torch.manual_seed(0)
    k = future_steps(left, 0.5)
    assert (k >= 1).all() and (k <= left).all()
    assert (k[left == 1] == 1).all()
    # 4,000 draws of P(k=1 | 3 left) = 1 / (1 + 0.5 + 0.25) = 4/7: binomial sd 0.008, so 0.03
    # is about four of them
    assert (k[left == 3] == 1).float().mean().item() == pytest.approx(4 / 7, abs=0.03)
    uniform = future_steps(left, 1.0)  # discount 1: each of the 10 steps with 1/10
    assert (uniform[left == 10] == 10).float().mean().item() == pytest.approx(0.1, abs=0.03)


def test_critic_cost_scores_k_candidates_from_one_frame(tiny_dataset):
    model, batch = _model(), _windows(tiny_dataset, 2)
    frame, goal = batch["obs"][0, 0].numpy(), batch["obs"][1, 5].numpy()
    plan = PlanConfig(candidates=6, critic_cost=True, precision="fp32")
    planner = MPCPlanner(model, plan, torch.device("cpu"))
    planner.set_goal(goal)
    actions = np.random.default_rng(0).uniform(-1, 1, (6, 4)).astype(np.float32)
    costs = planner.score(planner.encode(frame), actions)
    assert costs.shape == (6,) and np.isfinite(costs).all()
    assert np.ptp(costs) > 0  # the drag, not the frame alone, sets the score
    critic = model.parts["critic"]
    with torch.no_grad():
        z = model.encode(torch.from_numpy(np.stack([frame, goal])))
        expected = -(critic.query(z[:1].expand(6, -1), torch.from_numpy(actions))
                     @ critic.key(z[1:]).T).squeeze(1)
    # float32 on every CPU (auto would be bf16 autocast on a bf16 host): the same products in
    # another order, so 1e-5
    np.testing.assert_allclose(costs, expected.numpy(), rtol=1e-5, atol=1e-5)
    assert planner.act(frame, np.random.default_rng(1)).shape == (4,)


def test_the_critic_cost_needs_a_critic_and_is_not_the_anchored_cost():
    with pytest.raises(UserError, match="no goal critic"):
        MPCPlanner(_model(terms={"info_nce": {}}), PlanConfig(critic_cost=True),
                   torch.device("cpu"))
    with pytest.raises(UserError, match="set one of them"):
        MPCPlanner(_model(), PlanConfig(critic_cost=True, anchor_cost=True),
                   torch.device("cpu"))


@pytest.mark.parametrize("terms,kw,message", [
    (CRITIC, {"encode_once": False}, "encode_once=true"),
    ({"info_nce": {}, "critic": {"discount": 0.0}}, {}, "discount"),
    ({"info_nce": {}, "critic": {"encoder_grad": 2.0}}, {}, "encoder_grad"),
    ({"info_nce": {}, "critic": {"weight": 0.0}}, {}, "weight must be > 0")])
def test_bad_critic_settings_say_what_to_do(terms, kw, message):
    with pytest.raises(UserError, match=message):
        _model(terms=terms, **kw)


def test_by_default_the_critic_leaves_the_latent_and_the_dynamics_bit_for_bit(tiny_dataset):
    """encoder_grad 0 (the default): a few optimizer steps with and without the critic give
    equal encoder and dynamics weights (its heads are built last and read detached latents),
    so `ours` and `ours critic` plan from the same latent."""
    batch = _windows(tiny_dataset, 2)
    weights = []
    for terms in ({"info_nce": {}}, CRITIC):
        model = _model(terms=terms)
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        for _ in range(2):
            loss, _ = model.loss(batch)
            opt.zero_grad()
            loss.backward()
            opt.step()
        weights.append({k: v for k, v in model.state_dict().items()
                        if not k.startswith("critic_")})
    plain, with_critic = weights
    assert plain.keys() == with_critic.keys()
    assert all(torch.equal(plain[k], with_critic[k]) for k in plain)
    assert model.critic_phi[0].weight.grad.abs().sum() > 0  # the heads did train


@pytest.mark.parametrize("share", [0.0, 0.5])
def test_encoder_grad_is_the_share_of_the_critics_gradient_in_the_encoder(tiny_dataset, share):
    model = _model(terms={"info_nce": {}, "critic": {"encoder_grad": share}})
    enc = model.read(_windows(tiny_dataset, 2))
    torch.manual_seed(3)
    value, _ = model.parts["critic"].loss(Step(model, enc, enc.z_next))
    value.backward()
    grads = [p.grad for p in model.encoder.parameters()]
    assert all(g is None for g in grads) if share == 0 else any(
        g is not None and g.abs().sum() > 0 for g in grads)


def test_a_trained_run_with_the_critic_round_trips_through_its_checkpoint(tmp_path, cli,
                                                                          tiny_dataset):
    """`ropelab train` reads sequence batches for it, logs its metrics, and the run's
    checkpoint (torch.load with weights_only=True) rebuilds the same critic."""
    run = tmp_path / "run"
    code, _, err = cli("train", "--data", str(tiny_dataset), "--out", str(run), "--method",
                       "cfm", "--epochs", "1", "--batch-size", "10", "--max-steps-per-epoch",
                       "2", "--set", "model.encode_once=true", "--set",
                       "model.sequence_length=5", "--set",
                       "model.terms={info_nce: {}, critic: {width: 32, dim: 16}}")
    assert code == 0, err
    assert "critic_accuracy" in (run / "metrics.csv").read_text().splitlines()[0]
    loaded = load_model(run, "last")
    ckpt = torch.load(checkpoint_path(run, "last"), weights_only=True)
    assert "critic_phi.0.weight" in ckpt["model"]
    fresh = _model(seed=1)
    fresh.load_state_dict(ckpt["model"])
    frames = _windows(tiny_dataset, 1)["obs"][0]
    with torch.no_grad():
        assert torch.equal(loaded.critic().encode(frames), fresh.eval().critic().encode(frames))


def test_train_help_lists_the_critic(cli):
    code, out, _ = cli("train", "--help")
    assert code == 0
    assert "critic: " in out and "encoder_grad" in " ".join(out.split())

