"""The rope-weighted reconstruction loss: weights as documented, rope_weight 0 bit for bit the
paper's loss in all three baselines, the mask valid on domain-randomized frames."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from ropelab.data.datasets import dataset_for
from ropelab.models.conv import obs_to_signed
from ropelab.models.losses import pixel_sq_error, rope_pixel_mask, rope_pixel_weights
from ropelab.models.registry import build_method
from ropelab.task import rope_mask

WINDOW_LENGTH = 3  # PlaNet: windows of 3 actions (4 frames), as in test_baselines


def _frames(root, n: int = 8) -> torch.Tensor:
    """(n, 64, 64, 3) uint8 frames of different trajectories and steps."""
    view = dataset_for("transition", root, "train", 1)
    return view.__getitems__([7 * i for i in range(n)])["obs"]


def test_mask_is_the_planners_rule_and_finds_the_rope_under_dr(tiny_dataset_dr):
    frames = _frames(tiny_dataset_dr)
    mask = rope_pixel_mask(frames)
    for frame, m in zip(frames.numpy(), mask.numpy()):
        assert np.array_equal(m, rope_mask(frame))
    # tests/sim/test_randomize.py shows this rule finds every in-view link and nothing else on
    # DR frames; here: the rope is found in every frame and is a few per cent of the pixels
    # (measured on the tiny data sets: 1.5-2.4%; an empty or table-wide mask is far outside).
    fraction = mask.float().mean(dim=(1, 2))
    assert torch.all((fraction > 0.005) & (fraction < 0.05)), fraction
    table = {tuple(f[2, 2].tolist()) for f in frames}
    assert len(table) > 1, "the frames should come from different DR draws"


@pytest.mark.parametrize("rope_weight", [1.0, 10.0, 50.0])
def test_weights_keep_mean_one_per_frame_and_favour_rope(tiny_dataset_dr, rope_weight):
    frames = _frames(tiny_dataset_dr)
    weights = rope_pixel_weights(frames, rope_weight)
    assert weights.shape == (len(frames), 1, 64, 64) and weights.dtype == torch.float32
    # mean of 4,096 float32 values near 1: rounding ~1e-7 relative
    torch.testing.assert_close(weights.mean(dim=(1, 2, 3)), torch.ones(len(frames)),
                               rtol=0, atol=1e-5)
    mask = rope_pixel_mask(frames)
    for w, m in zip(weights[:, 0], mask):
        ratio = w[m].mean() / w[~m].mean()
        assert float(ratio) == pytest.approx(1 + rope_weight, rel=1e-5)


def test_frame_without_rope_keeps_plain_error():
    table = torch.full((2, 64, 64, 3), 100, dtype=torch.uint8)  # all channels below 150
    pred = torch.randn(2, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(pixel_sq_error(pred, table, 50.0), pixel_sq_error(pred, table),
                               rtol=1e-6, atol=0)


def test_error_on_rope_pixels_counts_more_than_on_table(tiny_dataset):
    """The same total error put on rope pixels costs (1 + w) times what it costs on table."""
    frame = _frames(tiny_dataset, 1)
    mask = rope_pixel_mask(frame)[0]
    target = obs_to_signed(frame)
    on_rope, on_table = target.clone(), target.clone()
    n = int(mask.sum())
    table_idx = torch.nonzero(~mask)[:n]  # as many table pixels as rope pixels
    on_rope[0, :, mask] += 0.5
    on_table[0, :, table_idx[:, 0], table_idx[:, 1]] += 0.5
    w = 10.0
    rope_cost = pixel_sq_error(on_rope, frame, w).sum()
    table_cost = pixel_sq_error(on_table, frame, w).sum()
    assert float(rope_cost / table_cost) == pytest.approx(1 + w, rel=1e-5)
    plain = pixel_sq_error(on_rope, frame).sum() / pixel_sq_error(on_table, frame).sum()
    assert float(plain) == pytest.approx(1.0, rel=1e-5)
    with pytest.raises(ValueError):
        pixel_sq_error(on_rope, frame, -1.0)


# The baselines' losses as they were before rope_weight existed (the paper's form), written out.
def _paper_visual_forward(model, batch):
    pred = model.net(obs_to_signed(batch["obs"]), batch["action"])
    return F.mse_loss(pred.float(), obs_to_signed(batch["next_obs"]))


def _paper_autoencoder(model, batch):
    from ropelab.models.base import obs_to_float

    obs, next_obs = batch["obs"], batch["next_obs"]
    z = model.encoder(obs_to_float(torch.cat([obs, next_obs])))
    recon = F.mse_loss(model.decoder(z).float(), obs_to_signed(torch.cat([obs, next_obs])))
    z_t, z_next = z.float().chunk(2)
    latent = F.mse_loss(model.predict(z_t, batch["action"]), z_next)
    return recon + model.cfg.latent_loss_scale * latent


def _paper_planet(model, batch):
    from ropelab.models.planet import gaussian_kl

    obs, action = batch["obs"], batch["action"]
    f = model._filter(model._embed(obs), action, sample=True)
    target = obs_to_signed(obs.flatten(0, 1)).reshape(*obs.shape[:2], 3, *obs.shape[2:4])
    recon = (model._decode(f["h"], f["s"]).float() - target).square().sum((2, 3, 4)).mean()
    kl = gaussian_kl(f["mq"], f["sq"], f["mp"], f["sp"])
    return recon + model.cfg.kl_scale * kl.clamp(min=model.cfg.free_nats).mean()


PAPER_LOSS = {"visual_forward": _paper_visual_forward, "autoencoder": _paper_autoencoder,
              "planet": _paper_planet}


def _model_and_batch(name, root, channels_last):
    torch.manual_seed(0)
    extra = {"sequence_length": WINDOW_LENGTH} if name == "planet" else {}
    model = build_method(name, **extra)
    if channels_last:  # the trainer's memory format
        model = model.to(memory_format=torch.channels_last)
    view = dataset_for(model.data_kind, root, "train", WINDOW_LENGTH)
    step = view.per_trajectory if model.data_kind == "sequence" else 7
    return model, view.__getitems__([step * i for i in range(4)])


@pytest.mark.parametrize("channels_last", [False, True])
@pytest.mark.parametrize("name", list(PAPER_LOSS))
def test_rope_weight_zero_is_the_paper_loss_bit_for_bit(name, channels_last, tiny_dataset):
    model, batch = _model_and_batch(name, tiny_dataset, channels_last)
    assert model.cfg.rope_weight == 0.0  # the default is the paper's setting
    for autocast in (False, True):
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
            torch.manual_seed(1)  # PlaNet samples its posterior
            ours = model.loss(batch)[0]
            torch.manual_seed(1)
            paper = PAPER_LOSS[name](model, batch)
        assert torch.equal(ours, paper), (name, autocast, ours.item(), paper.item())


@pytest.mark.parametrize("name", list(PAPER_LOSS))
def test_rope_weight_changes_the_loss_and_its_gradient(name, tiny_dataset):
    model, batch = _model_and_batch(name, tiny_dataset, channels_last=False)
    grads = []
    for weight in (0.0, 10.0):
        model.cfg.rope_weight = weight
        model.zero_grad()
        torch.manual_seed(1)
        loss, _ = model.loss(batch)
        loss.backward()
        grads.append(torch.cat([p.grad.flatten() for p in model.parameters()
                                if p.grad is not None]))
    # The weights move reconstruction weight from table to rope pixels, so the gradient
    # direction changes; a cosine above 0.999 would mean the option did nothing.
    cosine = F.cosine_similarity(grads[0], grads[1], dim=0)
    assert float(cosine) < 0.999, (name, float(cosine))
