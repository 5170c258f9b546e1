"""Contrastive models `ours` and `cfm`: the loss is InfoNCE over the right negatives, one encoder
call per batch, encode_once, bf16 autocast, DDP gathering; and the three forward models."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from ropelab.models.contrastive import CFMModel, ContrastiveConfig, ContrastiveModel, OursModel
from ropelab.models.terms.rotation_negatives import ROTATION_DEG, rotate_images, rotation_angles
from ropelab.models.dynamics import build_dynamics
from ropelab.models.encoders import CFMEncoder, ResNetEncoder, count_parameters
from ropelab.utils.errors import UserError


def _transitions(B: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    obs, next_obs = torch.randint(0, 256, (2, B, 64, 64, 3), dtype=torch.uint8, generator=g)
    return {"obs": obs, "next_obs": next_obs, "action": torch.rand(B, 4, generator=g) * 2 - 1}


def _sequences(B: int, T: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {"obs": torch.randint(0, 256, (B, T + 1, 64, 64, 3), dtype=torch.uint8, generator=g),
            "action": torch.rand(B, T, 4, generator=g) * 2 - 1}


def _row_loss(pred: np.ndarray, pos: np.ndarray, negs: list[np.ndarray]) -> float:
    """float64: -log h(pred, pos) / (h(pred, pos) + sum h(pred, neg)), h = exp(-|.|^2)."""
    s = np.array([-((pred - pos) ** 2).sum()] + [-((pred - n) ** 2).sum() for n in negs])
    return float(np.logaddexp.reduce(s) - s[0])


def _model(seed: int = 0, **kw) -> ContrastiveModel:
    torch.manual_seed(seed)
    return CFMModel(ContrastiveConfig(method="cfm", **kw))


@pytest.mark.parametrize("negatives, own", [("current", False), ("next", False),
                                             ("current", True)])
def test_transition_loss_is_infonce_over_the_other_samples(negatives, own):
    """own_negative: the row's own current latent is one more negative (all B current)."""
    model, batch, B = _model(negatives=negatives, own_negative=own), _transitions(5), 5
    loss, metrics = model.loss(batch)
    with torch.no_grad():
        z = model.encode(batch["obs"]).double().numpy()
        zn = model.encode(batch["next_obs"]).double().numpy()
        pred = model.predict(model.encode(batch["obs"]), batch["action"]).double().numpy()
    cand = z if negatives == "current" else zn
    ref = np.mean([_row_loss(pred[i], zn[i], [cand[j] for j in range(B) if own or j != i])
                   for i in range(B)])
    assert loss.item() == pytest.approx(ref, rel=1e-4)
    assert set(metrics) == {"accuracy"} and 0.0 <= metrics["accuracy"] <= 1.0


def test_rotation_negatives_are_the_turned_positives_of_the_first_rows():
    """N = 2 of B = 5 rows: their o_{t+1}, turned by angles drawn from torch's generator, are
    two more negatives for every row (and the turn is the goals' counter-clockwise one)."""
    model, batch, B, N = _model(rotation_negatives=2), _transitions(5), 5, 2
    torch.manual_seed(7)
    loss, _ = model.loss(batch)
    torch.manual_seed(7)  # the same draws as the loss
    angles = rotation_angles(N)
    low, high = ROTATION_DEG
    assert ((angles.abs() >= low) & (angles.abs() <= high)).all()
    with torch.no_grad():
        z = model.encode(batch["obs"]).double().numpy()
        zn = model.encode(batch["next_obs"]).double().numpy()
        zr = model.encode(rotate_images(batch["next_obs"][:N], angles)).double().numpy()
        pred = model.predict(model.encode(batch["obs"]), batch["action"]).double().numpy()
    ref = np.mean([_row_loss(pred[i], zn[i], [z[j] for j in range(B) if j != i] + list(zr))
                   for i in range(B)])
    assert loss.item() == pytest.approx(ref, rel=1e-4)
    assert loss.item() > _model().loss(batch)[0].item()  # more negatives, the same weights


def test_rotate_images_turns_counter_clockwise_about_the_centre():
    images = _transitions(3)["obs"]
    np.testing.assert_array_equal(rotate_images(images, torch.zeros(3)), images)
    quarter = rotate_images(images, torch.full((3,), 90.0))
    np.testing.assert_array_equal(quarter, torch.rot90(images, 1, dims=(1, 2)))
    dot = torch.zeros(1, 8, 8, 3, dtype=torch.uint8)
    dot[0, 1, 6] = 255  # near the top right corner: a quarter turn moves it to the top left
    assert (rotate_images(dot, torch.tensor([90.0]))[0, :, :, 0] > 100).nonzero().tolist() \
        == [[1, 1]]


@pytest.mark.parametrize("kw, message", [({"rotation_negatives": -1}, "must be >= 0"),
                                         ({"rotation_negatives": 2, "encode_once": True},
                                          "needs transition batches")])
def test_rotation_negatives_bad_settings(kw, message):
    with pytest.raises(UserError, match=message):
        _model(**kw)


def test_own_negative_needs_the_current_candidates():
    with pytest.raises(UserError, match="own_negative needs negatives=current"):
        _model(own_negative=True, negatives="next")


def test_one_encoder_call_per_batch_and_gradients_reach_everything():
    model, calls = _model(), []
    model.encoder.register_forward_hook(lambda m, i, o: calls.append(i[0].shape[0]))
    loss, _ = model.loss(_transitions(4))
    assert calls == [8]  # o_t and o_{t+1} concatenated
    loss.backward()
    for name, p in model.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), name
        assert p.grad.abs().sum() > 0, name


@pytest.mark.parametrize("negatives", ["current", "next"])
def test_encode_once_encodes_each_frame_once_and_drops_copies_of_own_frames(negatives):
    B, T = 2, 3
    model = _model(negatives=negatives, encode_once=True)
    assert model.data_kind == "sequence" and _model().data_kind == "transition"
    calls: list[int] = []
    model.encoder.register_forward_hook(lambda m, i, o: calls.append(i[0].shape[0]))
    batch = _sequences(B, T)
    loss, metrics = model.loss(batch)
    assert calls == [B * (T + 1)]
    with torch.no_grad():
        z = model.encode(batch["obs"].flatten(0, 1)).view(B, T + 1, -1)
        pred = model.predict(z[:, :-1].flatten(0, 1), batch["action"].flatten(0, 1))
    z, pred = z.double().numpy(), pred.view(B, T, -1).double().numpy()
    frames = range(0, T) if negatives == "current" else range(1, T + 1)
    rows = []
    for b in range(B):
        for t in range(T):
            negs = [z[c, f] for c in range(B) for f in frames if (c, f) not in ((b, t), (b, t + 1))]
            rows.append(_row_loss(pred[b, t], z[b, t + 1], negs))
    assert loss.item() == pytest.approx(np.mean(rows), rel=1e-4)


def test_encode_once_gives_the_same_latents_as_transitions():
    model = _model(encode_once=True)
    seq = _sequences(1, 2)
    with torch.no_grad():
        z_seq = model.encode(seq["obs"][0])
        z_tr = model.encode(torch.cat((seq["obs"][0, :2], seq["obs"][0, 1:]), dim=0))
    assert torch.allclose(z_seq[:2], z_tr[:2], atol=1e-5)
    assert torch.allclose(z_seq[1:], z_tr[2:], atol=1e-5)


def test_bf16_autocast_loss_is_float32_and_close():
    model, batch = _model(), _transitions(4)
    loss32, _ = model.loss(batch)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        loss16, _ = model.loss(batch)
    assert loss16.dtype == torch.float32 and torch.isfinite(loss16)
    assert loss16.item() == pytest.approx(loss32.item(), rel=0.05)


def test_planning_interface_and_default_encoders():
    assert isinstance(OursModel(ContrastiveConfig()).encoder, ResNetEncoder)
    assert isinstance(CFMModel(ContrastiveConfig(method="cfm")).encoder, CFMEncoder)
    assert isinstance(OursModel(ContrastiveConfig(encoder="cfm")).encoder, CFMEncoder)
    model, batch = _model(), _transitions(3)
    z = model.encode(batch["obs"])
    assert z.shape == (3, 8)
    assert model.predict(z, batch["action"]).shape == (3, 8)
    d = model.distance(z, z[:1])
    assert d.shape == (3,) and d[0].item() == pytest.approx(0.0, abs=1e-12)  # z - z, exactly 0
    assert d[1].item() == pytest.approx(((z[1] - z[0]) ** 2).sum().item(), rel=1e-6)


@pytest.mark.parametrize("field,value", [("encoder", "vgg"), ("dynamics", "gru"),
                                         ("negatives", "all")])
def test_bad_config_is_a_user_error(field, value):
    with pytest.raises(UserError, match=value):
        OursModel(ContrastiveConfig(**{field: value}))


# ---- forward models ---------------------------------------------------------------------

def test_dynamics_shapes_and_sizes():
    z, a = torch.randn(5, 8), torch.rand(5, 4)
    sizes = {}
    for name in ("linear", "mlp", "reparam_w_tanh"):
        f = build_dynamics(name, 8, 4, 64)
        assert f(z, a).shape == (5, 8)
        sizes[name] = count_parameters(f)
    print("dynamics parameters (z 8, a 4, hidden 64):", sizes)
    assert sizes == {"linear": 12 * 8,  # bias-free (CFM)
                     "mlp": (12 * 64 + 64) + (64 * 64 + 64) + (64 * 8 + 8),
                     "reparam_w_tanh": (12 * 64 + 64) + (64 * 64 + 64) + (64 * 64 + 64)}
    with pytest.raises(UserError, match="reparam_w_tanh"):  # users type it: model.dynamics
        build_dynamics("gru", 8)


def test_reparam_w_tanh_is_a_bounded_state_dependent_linear_map():
    """CFM's form: W = tanh(MLP([z; a])) / sqrt(D) as (D, D), z' = W z."""
    torch.manual_seed(0)
    f = build_dynamics("reparam_w_tanh", 8, 4, 16)
    z, a = torch.randn(3, 8), torch.rand(3, 4)
    W = torch.tanh(f.net(torch.cat((z, a), -1))).view(3, 8, 8) / math.sqrt(8)
    assert torch.allclose(f(z, a), torch.einsum("bij,bj->bi", W, z), atol=1e-6)
    assert torch.equal(f(torch.zeros_like(z), a), torch.zeros(3, 8))  # linear in z: 0 -> 0
    # |W_ij| <= 1/sqrt(D), so every row of W has norm <= 1 and |z'| <= sqrt(D) |z|
    assert (f(z, a).norm(dim=1) <= math.sqrt(8) * z.norm(dim=1) + 1e-5).all()


# ---- DDP: negatives gathered across ranks -----------------------------------------------

def _ddp_worker(rank: int, world: int, init_file: str, out_dir: str) -> None:
    dist.init_process_group("gloo", init_method=f"file://{init_file}", rank=rank,
                            world_size=world)
    torch.set_num_threads(1)
    model = _model()
    full = _transitions(4 * world)
    local = {k: v[rank * 4:(rank + 1) * 4] for k, v in full.items()}
    loss, _ = model.loss(local)
    loss.backward()
    torch.save({"loss": loss.detach(), "grad": [p.grad for p in model.parameters()]},
               Path(out_dir) / f"rank{rank}.pt")
    dist.destroy_process_group()


@pytest.mark.slow  # two spawned processes: 4-13 s on this shared machine
def test_ddp_gathers_negatives_with_gradients(tmp_path):
    world = 2
    mp.spawn(_ddp_worker, args=(world, str(tmp_path / "init"), str(tmp_path)), nprocs=world)
    res = [torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in range(world)]
    # One process on the whole batch: every row sees all 4 * world - 1 other samples.
    model = _model()
    loss, _ = model.loss(_transitions(4 * world))
    loss.backward()
    mean_rank_loss = sum(r["loss"] for r in res) / world
    assert mean_rank_loss.item() == pytest.approx(loss.item(), rel=1e-4)
    for i, p in enumerate(model.parameters()):  # DDP averages the ranks' gradients
        avg = sum(r["grad"][i] for r in res) / world
        assert torch.allclose(avg, p.grad, rtol=1e-3, atol=1e-6)


@pytest.mark.parametrize("norm", ["layer", "batch", "none"])
def test_latent_norm_options(norm):
    model = _model(latent_norm=norm).train()
    z = model.encode(_transitions(8)["obs"]).detach()
    if norm == "layer":  # every latent: zero mean, unit variance over its entries
        assert torch.allclose(z.mean(-1), torch.zeros(8), atol=1e-4)
        var = z.var(-1, unbiased=False)  # v / (v + eps): below 1 while the raw spread is tiny
        assert (var <= 1 + 1e-4).all() and (var > 0.1).all()
        assert torch.cdist(z, z).max() > 0.1  # vs < 0.01 raw: the scale is fixed from step 0
    elif norm == "batch":  # every entry: zero mean, unit variance over the batch
        assert torch.allclose(z.mean(0), torch.zeros(z.shape[1]), atol=1e-4)
    else:  # the paper's encoder: the collapsed start, all latents nearly equal
        assert torch.cdist(z, z).max() < 0.1


def test_unknown_latent_norm_is_a_user_error():
    from ropelab.utils.errors import UserError

    with pytest.raises(UserError, match="latent_norm"):
        _model(latent_norm="group")
