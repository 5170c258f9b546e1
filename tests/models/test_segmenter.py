"""The segmenter part (privileged perception): it learns the rope's mask from the stored
segmentation where the colour threshold fails, the descriptor targets of a batch with masks
are the true masks', planning's descriptor is the segmenter's, and its weights round-trip."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ropelab.config import Config, DataConfig, RandomizationConfig, parse_method_config
from ropelab.data.collect import collect
from ropelab.data.datasets import SequenceDataset, TransitionDataset
from ropelab.models.registry import build_method
from ropelab.models.terms.base import Step
from ropelab.models.terms.segmenter import mask_iou
from ropelab.task import rope_mask
from ropelab.utils.errors import UserError

SEG = {"info_nce": {}, "segmenter": {"width": 8}, "change": {"weight": 1.0, "head": 16}}


@pytest.fixture(scope="module")
def hard(tmp_path_factory):
    """A real tiny hard-visuals data set with its rope masks (dark ropes, bright tables)."""
    cfg = Config(data=DataConfig(trajectories=16, length=2, test_trajectories=4,
                                 shard_trajectories=4, workers=1, seed=5, masks=True),
                 randomization=RandomizationConfig(level="hard"))
    return collect(cfg, tmp_path_factory.mktemp("hard") / "hard")


def _model(terms=SEG, **data):
    torch.manual_seed(0)
    return build_method("ours", parse_method_config({"method": "ours", "terms": terms, **data}))


def _frames(batch):
    images = torch.cat((batch["obs"], batch["next_obs"]))
    return images, torch.cat((batch["mask"], batch["next_mask"]))


def test_the_segmenter_learns_the_rope_where_the_threshold_fails(hard):
    train, test = TransitionDataset(hard, "train"), TransitionDataset(hard, "test")
    model = _model()
    part = model.parts["segmenter"]
    assert 20_000 < sum(p.numel() for p in part.net.parameters()) < 200_000
    images, masks = _frames(test.__getitems__(range(len(test))))
    before = mask_iou(part.segment(images), masks).item()
    opt = torch.optim.Adam(part.net.parameters(), lr=3e-3)
    rng = np.random.default_rng(0)
    for _ in range(60):
        batch = train.__getitems__(rng.choice(len(train), 8, replace=False))
        with torch.no_grad():  # the part reads the frames, not the latents: no encoder graph
            enc = model.read(batch)
        loss, metrics = part.loss(Step(model, enc, None))
        opt.zero_grad()
        loss.backward()
        opt.step()
    predicted = part.segment(images)
    after = mask_iou(predicted, masks).item()
    threshold = torch.from_numpy(rope_mask(images.numpy()))
    assert after > before + 0.2, (before, after)
    # the held-out frames where the colour threshold finds under half of the rope
    per_frame = [(mask_iou(threshold[i], masks[i]).item(), mask_iou(predicted[i], masks[i]).item())
                 for i in range(len(masks))]
    failed = [(t, s) for t, s in per_frame if t < 0.5]
    assert failed, "the hard level should break the threshold on some frame"
    assert np.mean([s for _, s in failed]) > np.mean([t for t, _ in failed]) + 0.1, failed


def test_targets_come_from_the_true_masks_and_planning_from_the_segmenter(hard):
    model = _model()
    batch = TransitionDataset(hard).__getitems__([0, 5, 9])
    images, masks = _frames(batch)
    step = Step(model, model.read(batch), None)
    true = model.descriptor.mask_targets(masks)
    torch.testing.assert_close(step.targets(), true, rtol=0, atol=0)
    assert not torch.allclose(true, model.descriptor.targets(images))  # not the threshold's
    seen = model.descriptor.mask_targets(model.parts["segmenter"].segment(images))
    torch.testing.assert_close(model.head_targets(images), seen, rtol=0, atol=0)
    anchored = model.anchored().encode(images)
    torch.testing.assert_close(anchored[:, model.cfg.z_dim:], seen, rtol=0, atol=0)
    # the change term reads the true masks' change, whatever the segmenter sees
    loss, metrics = model.loss(batch)
    assert torch.isfinite(loss) and {"change", "segmenter", "mask_iou"} <= set(metrics)
    # without a part that asks for them, the masks change nothing: the threshold's targets
    plain = _model({"info_nce": {}, "change": {"weight": 1.0, "head": 16}})
    assert plain.read(batch).masks is None
    torch.testing.assert_close(Step(plain, plain.read(batch), None).targets(),
                               plain.descriptor.targets(images), rtol=0, atol=0)
    # ... and with true_masks, the true masks' (privileged), planning still from pixels
    learned = _model({"info_nce": {}, "metric": {"head": 16, "mode": "descriptor"},
                      "true_masks": {}})
    torch.testing.assert_close(Step(learned, learned.read(batch), None).targets(), true,
                               rtol=0, atol=0)
    loss, metrics = learned.loss(batch)
    assert torch.isfinite(loss) and "metric" in metrics


def test_sequence_batches_carry_the_masks_to_the_parts(hard):
    model = _model(encode_once=True, sequence_length=2)
    batch = SequenceDataset(hard, length=2).__getitems__([0, 3])
    enc = model.read(batch)
    torch.testing.assert_close(enc.masks, batch["mask"].flatten(0, 1), rtol=0, atol=0)
    loss, metrics = model.loss(batch)
    assert torch.isfinite(loss) and "mask_iou" in metrics


def test_a_segmenter_without_masks_or_a_descriptor_says_what_to_do(hard):
    model = _model()
    batch = TransitionDataset(hard).__getitems__([0, 1])
    with pytest.raises(UserError, match=r"\['mask'\]"):
        model.loss({k: v for k, v in batch.items() if "mask" not in k})
    with pytest.raises(UserError, match="regresses one"):
        _model({"info_nce": {}, "segmenter": {}})
    with pytest.raises(UserError, match="multiple of 4"):
        _model({**SEG, "segmenter": {"width": 6}})


def test_a_checkpoint_round_trips_with_weights_only(hard, tmp_path):
    model = _model()
    model.parts["segmenter"].net.out.bias.data.fill_(0.5)  # not the initialisation
    path = tmp_path / "model.pt"
    torch.save({"model": model.state_dict()}, path)
    assert any(k.startswith("segmenter.") for k in model.state_dict())
    again = _model()
    again.load_state_dict(torch.load(path, weights_only=True)["model"])
    images = TransitionDataset(hard).__getitems__([2])["obs"]
    torch.testing.assert_close(again.head_targets(images), model.head_targets(images),
                               rtol=0, atol=0)


def test_the_preset_trains_by_name_and_plans_toward_a_hard_goal_image(hard, tmp_path, cli):
    from PIL import Image

    from ropelab.data.readers import open_dataset
    from ropelab.train.checkpoint import load_model

    run, out = tmp_path / "run", tmp_path / "plan"
    code, _, err = cli("train", "--data", str(hard), "--out", str(run), "--method", "ours",
                       "--epochs", "1", "--batch-size", "8", "--max-steps-per-epoch", "2",
                       "--device", "cpu", "--set", "model.terms={info_nce: {}, segmenter: {},"
                       " change: {weight: 1.0, head: 512}}")
    assert code == 0, err
    model = load_model(run)  # torch.load(weights_only=True)
    assert "segmenter" in model.parts
    goal = tmp_path / "goal.png"
    Image.fromarray(open_dataset(hard).split("test").obs(1, 2)[0]).save(goal)
    code, _, err = cli("plan", "--run", str(run), "--goal", str(goal), "--start", f"{hard}:0",
                       "--out", str(out), "--actions", "2", "--candidates", "8",
                       "--set", "plan.anchor_cost=true")
    assert code == 0, err
    assert (out / "strip.png").is_file() and (out / "plan.json").is_file()
