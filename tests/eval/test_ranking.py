"""The action-ranking check and the cost ceilings: the truth ranks perfectly, its negation
worst; the check simulates once and shares; the image-cost and latent oracles plan."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.eval.ranking import ranking_scores, ranking_set, state_count


def test_the_truth_ranks_perfectly_and_its_negation_worst():
    rng = np.random.default_rng(0)
    true = rng.uniform(0, 5, size=(8, 16))
    best = ranking_scores(true, true, kind=np.arange(8) % 2)
    assert best["rho"] == pytest.approx(1.0) and best["regret"] == 0.0
    assert best["near"]["states"] == best["far"]["states"] == 4
    worst = ranking_scores(-true, true)
    assert worst["rho"] == pytest.approx(-1.0) and worst["regret"] > 1.0
    # a monotone transform of the truth ranks as well as the truth
    assert ranking_scores(np.exp(true), true)["rho"] == pytest.approx(1.0)


def test_ranking_set_is_simulated_once_and_reused(tiny_dataset, tmp_path):
    from ropelab.data.readers import open_dataset

    ds = open_dataset(tiny_dataset)
    first = ranking_set(ds, states=4, candidates=3, seed=0, cache_dir=tmp_path)
    assert first.next_images.shape == (4, 3, 64, 64, 3) and first.true_errors.shape == (4, 3)
    assert list(first.goal_kind) == [0, 1, 0, 1]
    (cached,) = tmp_path.glob("ranking-*.npz")
    again = ranking_set(ds, states=4, candidates=3, seed=0, cache_dir=tmp_path)
    assert np.array_equal(again.next_images, first.next_images)
    # the true errors are those of the simulated next frames: sw of identical frames is 0
    from ropelab.task import IMAGE_COSTS

    sw = IMAGE_COSTS.get("sw").obj(first.next_images[0], first.next_images[0, 0])
    assert sw[0] == 0.0 and np.all(sw >= 0)


def test_rank_model_scores_in_range(tiny_dataset, untrained_run, tmp_path):
    import torch

    from ropelab.data.readers import open_dataset
    from ropelab.eval.ranking import rank_model
    from ropelab.train.checkpoint import load_model

    rs = ranking_set(open_dataset(tiny_dataset), states=4, candidates=4, seed=0)
    scores = rank_model(load_model(untrained_run, "best", torch.device("cpu")), rs,
                        torch.device("cpu"))
    for key in ("model", "true_dynamics"):
        assert -1.0 <= scores[key]["rho"] <= 1.0 and scores[key]["regret"] >= 0.0
    assert "model_anchored" not in scores  # ours without a descriptor head: nothing to anchor


def test_a_learned_change_is_also_ranked_under_the_anchored_cost(tiny_dataset):
    import torch

    from ropelab.config import ContrastiveConfig
    from ropelab.data.readers import open_dataset
    from ropelab.eval.ranking import rank_model
    from ropelab.models.registry import build_method

    torch.manual_seed(0)
    model = build_method("ours", ContrastiveConfig(metric_weight=1.0, metric_head=16,
                                                   metric_mode="descriptor")).eval()
    rs = ranking_set(open_dataset(tiny_dataset), states=4, candidates=4, seed=0)
    scores = rank_model(model, rs, torch.device("cpu"))
    assert -1.0 <= scores["model_anchored"]["rho"] <= 1.0
    assert scores["model_anchored"]["regret"] >= 0.0
    head = build_method("ours", ContrastiveConfig(change_head=16, change_weight=1.0)).eval()
    assert "model_anchored" in rank_model(head, rs, torch.device("cpu"))  # the change head
    assert "model_critic" not in scores  # no goal critic


def test_a_goal_critic_is_ranked_by_its_score(tiny_dataset):
    import torch

    from ropelab.config import parse_method_config
    from ropelab.data.readers import open_dataset
    from ropelab.eval.ranking import rank_model
    from ropelab.models.registry import build_method

    torch.manual_seed(0)
    model = build_method("ours", parse_method_config({
        "method": "ours", "encode_once": True,
        "terms": {"info_nce": {}, "critic": {"width": 16, "dim": 8}}})).eval()
    rs = ranking_set(open_dataset(tiny_dataset), states=4, candidates=4, seed=0)
    scores = rank_model(model, rs, torch.device("cpu"))
    assert -1.0 <= scores["model_critic"]["rho"] <= 1.0
    assert scores["model_critic"]["regret"] >= 0.0
    assert "model_anchored" not in scores


def test_states_are_capped_at_the_test_splits_intermediate_frames():
    """Steps 1..T-2 of each test trajectory can be a state: 4 trajectories of 5 actions hold
    12; below that the wanted number stands; a split too short for any is 0 (and `_draw`
    refuses it with its own message)."""
    assert state_count(120, 4, 5) == 12
    assert state_count(7, 4, 5) == 7
    assert state_count(120, 4, 2) == 0
