"""The three baselines (visual_forward, autoencoder, planet) on real rope images.

Each method trains a few Adam steps on one fixed small batch from the tiny data set at the
precision the trainer picks on this CPU (`precision: auto`: bf16 autocast where the CPU has
native bf16, fp32 elsewhere), then the trained model is checked through the planner's
interface: distances, state-dict round trip, and the figure hook.

Why not always bf16: without native bf16 (an AVX2-only CPU) PyTorch emulates it, and the 60
steps these tests then took lasted 16 minutes there (2026-12-18, AMD EPYC), where the trainer
itself would run fp32.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ropelab.data.datasets import TransitionDataset, dataset_for
from ropelab.models.registry import build_method
from ropelab.utils.device import autocast, resolve_precision
from ropelab.utils.images import GRID_GAP_PX, image_grid

BASELINES = ("visual_forward", "autoencoder", "planet")
# Adam steps on the fixed batch: by 10 the loss of visual_forward and autoencoder is below
# 0.41 of its start (the test asks < 0.8); PlaNet's falls later and not monotonically (0.9 at
# 10 steps, 0.71 at 20), so it keeps 20
TRAIN_STEPS = {"visual_forward": 10, "autoencoder": 10, "planet": 20}
LR = 1e-3  # paper / CFM learning rate
TRANSITIONS = 8  # batch size of the transition methods
WINDOWS, WINDOW_LENGTH = 4, 3  # PlaNet: 4 windows of 3 actions (4 frames)
FIGURE_ROWS = {"visual_forward": 3, "autoencoder": 4, "planet": 3}


@pytest.fixture(scope="module")
def frames(tiny_dataset) -> TransitionDataset:
    """Transitions of the tiny data set's train split (12 trajectories x 5 actions)."""
    return TransitionDataset(tiny_dataset, "train")


def _batch(root, data_kind: str) -> dict[str, torch.Tensor]:
    """A fixed batch through the trainer's own data view for `data_kind`."""
    view = dataset_for(data_kind, root, "train", WINDOW_LENGTH)
    if data_kind == "sequence":  # one window from each of the first trajectories
        return view.__getitems__([i * view.per_trajectory for i in range(WINDOWS)])
    # varied trajectories and steps (stride 7 over 5-step trajectories), so the shapes differ
    return view.__getitems__([7 * i for i in range(TRANSITIONS)])


def _images(frames: TransitionDataset, *indices: int) -> tuple[torch.Tensor, torch.Tensor]:
    """obs (B, 64, 64, 3) uint8 and action (B, 4) of the given transitions."""
    batch = frames.__getitems__(list(indices))
    return batch["obs"], batch["action"]


def _build(name: str, seed: int = 0):
    torch.manual_seed(seed)
    windows = {"sequence_length": WINDOW_LENGTH} if name == "planet" else {}  # PlaNet's setting
    return build_method(name, **windows)


@pytest.fixture(scope="module", params=BASELINES)
def trained(request, tiny_dataset):
    """(name, model, batch, losses) after TRAIN_STEPS Adam steps on one fixed batch."""
    name = request.param
    model = _build(name)
    batch = _batch(tiny_dataset, model.data_kind)
    opt = torch.optim.Adam(model.parameters(), lr=LR)
    cpu = torch.device("cpu")
    dtype = resolve_precision("auto", cpu)  # the trainer's choice here
    losses = []
    for _ in range(TRAIN_STEPS[name]):
        with autocast(cpu, dtype):
            loss, metrics = model.loss(batch)
        assert loss.dtype == torch.float32 and loss.ndim == 0
        assert all(isinstance(v, float) for v in metrics.values())
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return name, model, batch, losses


def test_loss_falls_at_the_trainers_precision(trained):
    name, _, _, losses = trained
    assert np.all(np.isfinite(losses)), losses
    first, last = np.mean(losses[:3]), np.mean(losses[-3:])
    assert last < 0.8 * first, f"{name}: loss {first:.4g} -> {last:.4g}: {losses}"


def test_distance_zero_for_same_image_larger_for_other_shape(trained, frames):
    name, model, _, _ = trained
    same = _images(frames, 0)[0]  # trajectory 0, frame 0
    other = _images(frames, frames.per_trajectory)[0]  # trajectory 1: another reset shape
    with torch.no_grad():
        z_same, z_other = model.encode(same), model.encode(other)
        d_same = model.distance(z_same, z_same)
        d_other = model.distance(z_same, z_other)
    # Zero up to float rounding: PlaNet's distance runs the goal through its posterior net
    # and compares distributions, so an image against itself gives 0 only to rounding
    # (3.5e-17 seen on other frames); 1e-6 is far below the distance of another shape.
    assert d_same.shape == (1,) and abs(d_same.item()) <= 1e-6, f"{name}: {d_same}"
    # > 0, not a margin: after 20 steps PlaNet's posterior still carries little of the image
    # (it first learns the background; the KL passes free nats only later), so its distances
    # are small but, being exact float32 functions of different images, not zero.
    assert d_other.item() > 0.0, f"{name}: {d_other}"


def test_planning_interface_batches_candidates(trained, frames):
    """K candidate actions from one image scored against one goal, as the MPC planner does."""
    name, model, _, _ = trained
    k = 5
    image = _images(frames, 0)[0].expand(k, -1, -1, -1)
    goal = _images(frames, frames.per_trajectory)[0]
    actions = torch.from_numpy(np.random.default_rng(0).uniform(-1, 1, (k, 4)).astype(np.float32))
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        pred = model.predict(model.encode(image), actions)
        cost = model.distance(pred, model.encode(goal))
    assert cost.shape == (k,) and torch.isfinite(cost).all(), f"{name}: {cost}"
    assert cost.std() > 0, f"{name}: the action does not change the predicted cost"


def _outputs(model, obs, action, batch) -> list[torch.Tensor]:
    """Everything the planner and the trainer read from a model, on fixed inputs."""
    with torch.no_grad():
        z = model.encode(obs)
        pred = model.predict(z, action)
        torch.manual_seed(0)  # PlaNet samples its posterior in the loss
        return [z, pred, model.distance(pred, z[:1]), model.loss(batch)[0]]


def test_state_dict_round_trip(trained, frames, tmp_path):
    name, model, batch, _ = trained
    path = tmp_path / "model.pt"
    torch.save(model.state_dict(), path)
    fresh = _build(name, seed=1)
    fresh.load_state_dict(torch.load(path, weights_only=True))
    obs, action = _images(frames, 0, frames.per_trajectory)
    before, after = _outputs(model, obs, action, batch), _outputs(fresh, obs, action, batch)
    for a, b in zip(before, after):
        assert torch.equal(a, b), name


def test_figure_is_uint8_grid_of_truth_and_prediction(trained):
    name, model, batch, _ = trained
    grid = model.figure(batch)
    assert grid.dtype == np.uint8 and grid.ndim == 3 and grid.shape[2] == 3
    rows = FIGURE_ROWS[name]
    assert grid.shape[0] == rows * (64 + GRID_GAP_PX) + GRID_GAP_PX, (name, grid.shape)


def test_image_grid_pads_short_rows_and_rejects_bad_input():
    a = np.full((3, 4, 5, 3), 7, np.uint8)
    grid = image_grid([a, a[:1]])
    g = GRID_GAP_PX
    assert grid.shape == (2 * (4 + g) + g, 3 * (5 + g) + g, 3)
    assert (grid[g : g + 4, g : g + 5] == 7).all()
    assert (grid[2 * g + 4 : 2 * g + 8, 2 * g + 5 : 2 * g + 10] == 0).all()  # padded tile
    with pytest.raises(ValueError):
        image_grid([a.astype(np.float32)])
    with pytest.raises(ValueError):
        image_grid([])


def test_planet_shared_goal_posterior_equals_the_full_one():
    """distance's one-goal path (W_e e computed once) matches the posterior on [h, e] per row."""
    model = _build("planet")
    gen = torch.Generator().manual_seed(0)
    belief = torch.randn(100, model.cfg.belief_dim, generator=gen)
    embed = torch.randn(1, model.embed_dim, generator=gen)
    shared = model.rssm.posterior_shared(belief, embed)
    full = model.rssm.posterior(belief, embed.expand(100, -1))
    for a, b in zip(shared, full):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)
    per_row = model.rssm.posterior_shared(belief, embed.expand(100, -1))  # (K, E) works too
    torch.testing.assert_close(per_row[0], full[0], rtol=1e-5, atol=1e-5)


def test_visual_forward_plans_with_a_chosen_image_cost(frames):
    """`cost=sw`: the distance is the registered image cost of the (rendered) images, row by
    row against one goal or one goal per row; the weights and training are CFM's either way."""
    from ropelab.task import IMAGE_COSTS
    from ropelab.utils.errors import UserError

    model = build_method("visual_forward", cost="sw")
    images = _images(frames, 0, 5, 10, 15)[0]  # four different ropes
    z = model.encode(images)
    expected = IMAGE_COSTS.get("sw").obj(images.numpy(), images[0].numpy())
    d = model.distance(z, z[:1])
    # encode -> [-1, 1] -> uint8 is exact for uint8 images (x / 127.5 - 1, rounded back)
    assert np.allclose(d.numpy(), expected, rtol=1e-6) and d[0] == 0 and (d[1:] > 0).all()
    assert torch.allclose(model.distance(z, z.flip(0))[0], d[-1])  # one goal per row
    with pytest.raises(UserError, match="image cost"):
        build_method("visual_forward", cost="nope")
