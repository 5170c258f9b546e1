"""The contrastive options that serve the planner: the metric term (latent distances regress an
image cost) and same-state branch batches (the other branches' next frames as negatives)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ropelab.models.contrastive import CFMModel, ContrastiveConfig
from ropelab.models.terms.base import Encoded, Step
from ropelab.utils.errors import UserError


def _model(seed: int = 0, **kw) -> CFMModel:
    torch.manual_seed(seed)
    return CFMModel(ContrastiveConfig(method="cfm", **kw))


def _change_loss(model: CFMModel, enc: Encoded, target: torch.Tensor | None = None
                 ) -> torch.Tensor:
    """The change term's value (unweighted) for an encoded batch."""
    step = Step(model, enc, model.predict(enc.z_t, enc.action), target)
    return model.parts["change"].loss(step)[1]["change"]


def _rope_images(n: int, seed: int = 0) -> torch.Tensor:
    """uint8 (n, 64, 64, 3): a dark table with a bright segment at a random place and angle,
    so the image costs have rope pixels to compare."""
    rng = np.random.default_rng(seed)
    images = np.full((n, 64, 64, 3), 40, np.uint8)
    t = np.linspace(-1, 1, 60)
    for k in range(n):
        cx, cy, a = rng.uniform(16, 48), rng.uniform(16, 48), rng.uniform(0, np.pi)
        r = np.clip(np.round(cy + 12 * t * np.sin(a)).astype(int), 0, 63)
        c = np.clip(np.round(cx + 12 * t * np.cos(a)).astype(int), 0, 63)
        images[k, r, c] = 230
    return torch.from_numpy(images)


def _transitions(B: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {"obs": _rope_images(B, seed), "next_obs": _rope_images(B, seed + 1),
            "action": torch.rand(B, 4, generator=g) * 2 - 1}


def test_without_the_metric_term_the_loss_is_the_papers():
    batch = _transitions(6)
    plain, metrics = _model().loss(batch)
    assert set(metrics) == {"accuracy"}
    shaped, metrics = _model(metric_weight=0.5).loss(batch)
    assert set(metrics) == {"accuracy", "metric"} and metrics["metric"] > 0
    # the same InfoNCE part: the metric term adds exactly weight x its value (1e-5: float32)
    assert shaped.item() == pytest.approx(plain.item() + 0.5 * metrics["metric"], rel=1e-5)


def test_the_metric_term_learns_the_image_cost():
    """A few Adam steps on one batch bring the latent distances toward the sliced Wasserstein
    distances: the metric term falls and its rank correlation with the cost rises."""
    from ropelab.eval.stats import spearman
    from ropelab.task import sliced_quantiles

    model, batch = _model(metric_weight=1.0), _transitions(16)
    images = torch.cat((batch["obs"], batch["next_obs"]))
    phi = sliced_quantiles(images.numpy())
    target = ((phi[:, None] - phi[None]) ** 2).sum(-1)[np.triu_indices(32, 1)]

    def rank_agreement() -> float:
        with torch.no_grad():
            z = model.encode(images)
        d = torch.cdist(z, z).pow(2).numpy()[np.triu_indices(32, 1)]
        return spearman(d, target)

    before = (model.parts["metric"].pairs_loss(model.encode(images), images).item(), rank_agreement())
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    # 8 steps: by then the term is below 0.13 of its start and the rank correlation up > 0.8
    # on seeds 0 and 1, far past the bounds asserted below
    for _ in range(8):
        loss = model.parts["metric"].pairs_loss(model.encode(images), images)
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = (model.parts["metric"].pairs_loss(model.encode(images), images).item(), rank_agreement())
    assert after[0] < 0.5 * before[0] and after[1] > before[1] + 0.2


def test_a_cost_without_descriptor_is_refused():

    with pytest.raises(UserError, match="no descriptor"):
        _model(metric_weight=1.0, metric_cost="xor")


def _branch_batch(B: int, NB: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    next_obs = torch.stack([_rope_images(NB, seed + 10 + b) for b in range(B)])
    return {"obs": _rope_images(B, seed), "next_obs": next_obs,
            "action": torch.rand(B, NB, 4, generator=g) * 2 - 1}


def test_one_branch_is_a_transition_batch():
    """With one branch per state there is no sibling: the loss is the transition loss."""
    batch = _branch_batch(6, 1)
    as_transitions = {"obs": batch["obs"], "next_obs": batch["next_obs"][:, 0],
                      "action": batch["action"][:, 0]}
    branch = _model(branch_negatives=True)
    assert branch.data_kind == "branch"
    a, _ = branch.loss(batch)
    b, _ = _model().loss(as_transitions)
    assert a.item() == pytest.approx(b.item(), rel=1e-6)


def test_siblings_are_negatives_of_each_other():
    """Row (b, k): its positive, the other states' current latents and the other branches of
    its own state compete; nothing else (checked against an explicit float64 InfoNCE)."""
    B, NB = 3, 4
    model, batch = _model(branch_negatives=True), _branch_batch(B, NB)
    loss, _ = model.loss(batch)
    with torch.no_grad():
        z = model.encode(batch["obs"]).double().numpy()
        zn = model.encode(batch["next_obs"].flatten(0, 1)).double().numpy().reshape(B, NB, -1)
        pred = model.predict(model.encode(batch["obs"]).repeat_interleave(NB, 0),
                             batch["action"].flatten(0, 1)).double().numpy().reshape(B, NB, -1)
    rows = []
    for b in range(B):
        for k in range(NB):
            negs = [z[j] for j in range(B) if j != b] + [zn[b, j] for j in range(NB) if j != k]
            s = np.array([-((pred[b, k] - zn[b, k]) ** 2).sum()]
                         + [-((pred[b, k] - n) ** 2).sum() for n in negs])
            rows.append(np.logaddexp.reduce(s) - s[0])
    assert loss.item() == pytest.approx(np.mean(rows), rel=1e-4)


def test_a_sibling_with_the_positives_own_frame_is_no_negative():
    """A drag within the tolerance moves nothing: two such branches share one frame, and a
    frame identical to the positive must not compete with it."""
    batch = _branch_batch(2, 3)
    batch["next_obs"][0, 2] = batch["next_obs"][0, 1]  # branches 1 and 2 of state 0: one frame
    model = _model(branch_negatives=True)
    loss, _ = model.loss(batch)
    (_, mask), = model.read(batch).negatives  # rows x sibling candidates
    assert not mask[1, 2] and not mask[2, 1] and mask[1, 0] and mask[0, 1]
    assert not mask[:3, 3:].any() and not mask[3:, :3].any()  # never another state's branch
    assert torch.isfinite(loss)


def test_a_metric_head_splits_the_cost_from_the_latent():
    """With metric_head the planner's distance compares the head's images of the latents
    (trained by the metric term), while the dynamics and InfoNCE keep the latent itself."""
    from ropelab.utils.errors import UserError

    model, batch = _model(metric_weight=1.0, metric_head=16), _transitions(6)
    with torch.no_grad():
        z = model.encode(batch["obs"])
        h = model.metric_head(z)
        assert torch.allclose(model.distance(z, z[:1]), (h - h[:1]).pow(2).sum(-1))
    loss, metrics = model.loss(batch)
    loss.backward()
    assert model.metric_head[0].weight.grad.abs().sum() > 0 and metrics["metric"] > 0
    with pytest.raises(UserError, match="metric_head"):
        _model(metric_head=16)  # nothing would train the head


def test_the_descriptor_regression_term_falls_under_training():
    """The fast half of the test below: a dozen Adam steps on one batch lower the term that
    regresses the head's outputs (of frames and of predictions) onto the descriptors by a
    fifth at least (seed 0 falls further: the margin is for rounding across CPUs)."""
    model = _model(metric_weight=1.0, metric_head=64, metric_mode="descriptor")
    batch = _transitions(8)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    terms = []
    for _ in range(12):
        loss, metrics = model.loss(batch)
        terms.append(metrics["metric"])
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert terms[-1] < 0.8 * terms[0]


@pytest.mark.slow  # 150 steps: the predictions need ~100 before they move toward their targets
def test_the_descriptor_head_regresses_the_cost_of_frames_and_of_predictions():
    """metric_mode=descriptor: the head outputs the sliced-Wasserstein descriptor (its squared
    distance is the cost), regressed for every frame and, through the forward model, for
    every next frame; training brings each predicted descriptor toward its next frame's."""
    from ropelab.task import sliced_quantiles

    model = _model(metric_weight=1.0, metric_head=64, metric_mode="descriptor")
    batch = _transitions(8)
    target = torch.from_numpy(sliced_quantiles(batch["next_obs"].numpy())).float() * 512 ** 0.5

    def prediction_error() -> float:
        with torch.no_grad():
            z_pred = model.predict(model.encode(batch["obs"]), batch["action"])
            return (model.cost_features(z_pred) - target).pow(2).mean().item()

    assert model.metric_head[-1].out_features == 512  # 16 directions x 32 quantiles
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    for _ in range(150):
        loss, metrics = model.loss(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    # better than the one descriptor for all of them (0.04 against 0.08 measured): each
    # predicted descriptor is its own next frame's
    spread = (target - target.mean(0)).pow(2).mean().item()
    assert prediction_error() < 0.75 * spread and "metric" in metrics


def test_the_change_term_is_relative_to_no_change_and_leaves_the_encoder_alone():
    """change_weight: the head's error on the descriptor change a drag makes, over the change
    itself. A constant head predicts no change, which scores exactly 1; the term's gradient
    reaches the head and the forward model, never the encoder (its latents are detached)."""
    with pytest.raises(UserError, match="change_weight"):
        _model(metric_weight=1.0, change_weight=1.0)  # pairs mode: no descriptor to change
    model = _model(metric_weight=1.0, metric_head=32, metric_mode="descriptor", change_weight=1.0)
    batch = _transitions(8)
    with torch.no_grad():
        model.metric_head[-1].weight.zero_()  # h(z) = its bias, whatever z
    _, metrics = model.loss(batch)
    # a ratio of two means over the same squared changes: float32 rounding only
    assert metrics["change"] == pytest.approx(1.0, rel=1e-5)

    model = _model(metric_weight=1.0, metric_head=32, metric_mode="descriptor", change_weight=1.0)
    enc = model.read(batch)
    _change_loss(model, enc).backward()
    assert all(p.grad is None for p in model.encoder.parameters())
    assert model.metric_head[-1].weight.grad.abs().sum() > 0
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.dynamics.parameters())


def test_the_change_head_is_trained_by_the_change_term_on_detached_latents():
    """change_head: an MLP (z_t, a_t) -> the descriptor change, trained by the change term and
    needing no metric head. A head that outputs zeros predicts no change and scores exactly 1;
    a few steps on one batch bring it well below, and the encoder never gets its gradient."""
    with pytest.raises(UserError, match="change_head"):
        _model(change_head=32)  # nothing would train it
    batch = _transitions(8)
    model = _model(change_head=32, change_weight=1.0)
    assert not hasattr(model, "metric_head")
    with torch.no_grad():
        model.change_head[-1].weight.zero_()
        model.change_head[-1].bias.zero_()
    _, metrics = model.loss(batch)
    assert metrics["change"] == pytest.approx(1.0, rel=1e-5)  # float32 rounding only

    enc = model.read(batch)
    target = model.head_targets(enc.images)
    opt = torch.optim.Adam(model.change_head.parameters(), lr=1e-2)
    for _ in range(50):
        loss = _change_loss(model, enc, target)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert all(p.grad is None for p in model.encoder.parameters())
    assert _change_loss(model, enc, target).item() < 0.5  # 8 changes to fit: far below 1


def test_info_nce_weight_zero_trains_the_change_head_alone():
    """info_nce_weight=0, the control of what the contrastive latent adds: only the change
    head gets a gradient; the encoder and the dynamics stay as initialised."""
    with pytest.raises(UserError, match="info_nce_weight"):
        _model(info_nce_weight=0.0)  # nothing left to train
    model = _model(change_head=16, change_weight=1.0, info_nce_weight=0.0)
    loss, metrics = model.loss(_transitions(6))
    loss.backward()
    assert "accuracy" in metrics and "change" in metrics
    assert all(p.grad is None for p in model.encoder.parameters())
    assert all(p.grad is None for p in model.dynamics.parameters())
    assert all(p.grad is not None for p in model.change_head.parameters())


def test_a_change_head_leaves_the_latent_and_the_dynamics_bit_for_bit():
    """The demo trains ours with a change head beside it and plans the paper's row with the
    same run: a few optimizer steps with and without the head give equal encoder and dynamics
    weights (the head is built last and reads detached latents)."""
    batches = [_transitions(6, seed) for seed in range(3)]
    weights = []
    for kw in ({}, {"change_head": 16, "change_weight": 1.0}):
        model = _model(**kw)
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        for batch in batches:
            loss, _ = model.loss(batch)
            opt.zero_grad()
            loss.backward()
            opt.step()
        weights.append({k: v for k, v in model.state_dict().items()
                        if not k.startswith("change_head")})
    plain, with_head = weights
    assert plain.keys() == with_head.keys()
    assert all(torch.equal(plain[k], with_head[k]) for k in plain)
