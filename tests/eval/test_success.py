"""The absolute measures beside G (eval.shape): the order-free chamfer distance, success at the
per-link thresholds of EvalConfig, and where evaluate writes them."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from ropelab.config import Config, EvalConfig, PlanConfig, config_hash
from ropelab.eval.evaluate import evaluate
from ropelab.eval.results import load_results, summarize_records
from ropelab.eval.shape import chamfer_distance, per_link_mm, succeeded, success_column
from ropelab.task import geom_error, straight_links

SPACING = 0.02  # m, the rope's link spacing (SimConfig)
EXACT = 1e-12  # distances of O(0.1) m from a handful of float operations: rounding ~1e-16


def test_chamfer_is_zero_on_the_goal_and_blind_to_link_order():
    goal = straight_links(90.0, 25, SPACING)
    assert chamfer_distance(goal, goal) == pytest.approx(0.0, abs=EXACT)
    shuffled = goal[np.random.default_rng(0).permutation(25)]
    assert chamfer_distance(shuffled, goal) == pytest.approx(0.0, abs=EXACT)
    assert geom_error(shuffled, goal) > 1.0  # matched by index, the same shape is far


def test_chamfer_of_a_shifted_rope_against_the_geom_error():
    goal = straight_links(0.0, 25, SPACING)
    sideways = goal + [0.0, 0.01]  # every link 1 cm off the line: both measures say 1 cm
    assert chamfer_distance(sideways, goal) == pytest.approx(0.01, abs=EXACT)
    assert geom_error(sideways, goal) / 25 == pytest.approx(0.01, abs=EXACT)
    along = goal + [SPACING, 0.0]  # one spacing along itself: 24 links land on goal links
    assert chamfer_distance(along, goal) == pytest.approx(SPACING / 25, abs=EXACT)
    assert geom_error(along, goal) / 25 == pytest.approx(SPACING, abs=EXACT)


def test_chamfer_is_symmetric_and_at_most_the_per_link_geom_error():
    rng = np.random.default_rng(1)
    for _ in range(20):
        a, b = rng.normal(0, 0.1, (25, 2)), rng.normal(0, 0.1, (25, 2))
        assert chamfer_distance(a, b) == pytest.approx(chamfer_distance(b, a), abs=EXACT)
        assert chamfer_distance(a, b) <= geom_error(a, b) / 25 + EXACT
    with pytest.raises(ValueError, match="chamfer"):
        chamfer_distance(np.zeros((0, 2)), np.zeros((3, 2)))


def test_success_is_the_per_link_error_below_the_threshold():
    # 10 mm per link over 25 links is 0.25 m of summed geom error; 1e-9 m either side is
    # far above float rounding of 0.25 and far below any measured difference
    errors = np.array([0.25 - 1e-9, 0.25 + 1e-9, 0.0, 3.0])
    assert per_link_mm(0.25, 25) == pytest.approx(10.0, abs=EXACT)
    assert succeeded(errors, 25, 10.0).tolist() == [1.0, 0.0, 1.0, 0.0]
    assert success_column(10.0) == "success_10mm" and success_column(2.5) == "success_2.5mm"
    records = [{"goal": "90", "final_error": e, "errors": [4.0, e], "iou": 0.1, "xor": 3,
                "final_chamfer": 0.01 * i} for i, e in enumerate(errors)]
    summary = summarize_records(records, 25, (10.0, 40.0))["90"]
    assert summary["success_10mm"] == pytest.approx(0.5, abs=EXACT)
    assert summary["success_40mm"] == pytest.approx(0.75, abs=EXACT)
    assert summary["chamfer_mean"] == pytest.approx(0.015, abs=EXACT)


def test_thresholds_are_config_fields_that_key_nothing_at_their_defaults():
    e = EvalConfig()
    assert e.success_thresholds_mm() == (10.0, 40.0)
    assert config_hash(e) == config_hash(EvalConfig(success_strict_mm=10.0))
    assert config_hash(e) != config_hash(EvalConfig(success_loose_mm=50.0))


def test_evaluate_writes_chamfer_starts_and_success(tmp_path, tiny_dataset):
    cfg = Config(plan=PlanConfig(candidates=4, actions=1),
                 eval=EvalConfig(goals=("90", "0"), episodes=2, workers=1,
                                 success_loose_mm=200.0))
    out = evaluate(cfg, tiny_dataset, tmp_path / "noop", controller="noop", progress=False)
    results = load_results(out)
    assert results["config"]["eval"]["oracle_candidates"] == 4  # 0: plan.candidates
    episodes = results["episodes"]
    # episode j of every goal starts from the same test trajectory (eval.episodes)
    assert [e["start_trajectory"] for e in episodes[:2]] == \
        [e["start_trajectory"] for e in episodes[2:]]
    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    for row, e in zip(rows, episodes):
        assert float(row["final_chamfer"]) == pytest.approx(e["final_chamfer"], abs=1e-6)
        assert 0 < e["final_chamfer"] <= e["final_error"] / 25 + EXACT
        assert row["success_200mm"] == str(int(e["final_error"] / 25 * 1000 < 200.0))
    with open(out / "summary.csv") as f:
        summary = list(csv.DictReader(f))
    assert {"chamfer_mean", "success_10mm", "success_200mm"} <= set(summary[0])
