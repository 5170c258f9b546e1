"""The start-state cluster bootstrap (eval.stats, `clusters=`): episodes that share a start are
resampled together, so a start effect widens the interval; with a start per episode it is the
flat episode bootstrap."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.eval.stats import (POOLED, by_goal, gap_closure, n_clusters, nested_difference,
                                nested_summary, summarize)

GOALS = ("90", "0", "135", "45", "random")
EXACT = 1e-12  # O(1) values, means of <= 10^3 of them: rounding is ~1e-13
# Monte Carlo error of a percentile endpoint: ~3% of the half-width at 2000 resamples, ~1.5% at
# 8000; two independent estimates differ by ~2.1% (sd) at 8000, so 8% is about 4 sd.
MC_REL = 0.08
RESAMPLES = 8000


def _shared_starts(rng: np.random.Generator, starts: int = 10, start_sd: float = 1.0,
                   noise_sd: float = 0.1) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """goal -> [episode] values and goal -> start labels, episode j of every goal from start j
    (the design of eval.episodes), the start's effect much larger than the rest."""
    effect = rng.normal(0, start_sd, starts)
    values = {g: 2.0 + effect + rng.normal(0, noise_sd, starts) for g in GOALS}
    labels = {g: np.arange(starts) for g in GOALS}
    return values, labels


def test_shared_starts_widen_the_pooled_interval_to_the_starts_own():
    values, starts = _shared_starts(np.random.default_rng(0))
    flat = by_goal(nested_summary, values, n_resamples=RESAMPLES)[POOLED]
    clustered = by_goal(nested_summary, values, clusters=starts, n_resamples=RESAMPLES)[POOLED]
    assert clustered.mean == pytest.approx(flat.mean, abs=EXACT)
    assert (flat.n_clusters, clustered.n_clusters) == (50, 10)
    # 50 episodes but only 10 independent starts: the flat interval is ~sqrt(5) too narrow
    assert clustered.half_width > 1.8 * flat.half_width
    # the right answer: the t interval of the 10 per-start means (each start's goals averaged)
    per_start = np.mean([values[g] for g in GOALS], axis=0)
    assert clustered.half_width == pytest.approx(summarize(per_start).ci95, rel=MC_REL)


def test_a_start_per_episode_is_the_flat_bootstrap():
    rng = np.random.default_rng(1)
    values = {g: rng.normal(2.0, 0.5, 10) for g in GOALS}
    flat = by_goal(nested_summary, values, n_resamples=RESAMPLES)
    labels = {g: rng.permutation(1000)[:10] + 1000 * i for i, g in enumerate(GOALS)}
    same = by_goal(nested_summary, values, clusters=labels, n_resamples=RESAMPLES)
    for key in flat:  # a start per episode, whatever its labels: the same draws, bit for bit
        assert (same[key].low, same[key].high) == pytest.approx(
            (flat[key].low, flat[key].high), abs=EXACT)
        assert same[key].n_clusters == flat[key].n_clusters
    # the same episodes listed in another order meet other draws of the same scheme: equal
    # to the flat interval up to Monte Carlo error
    order = {g: rng.permutation(10) for g in GOALS}
    other = by_goal(nested_summary, {g: values[g][order[g]] for g in GOALS},
                    clusters={g: labels[g][order[g]] for g in GOALS}, n_resamples=RESAMPLES)
    for key in flat:
        assert other[key].mean == pytest.approx(flat[key].mean, abs=EXACT)
        # the full width: two endpoints' errors average, where the longer side is the max
        # of two noisy sides
        width, flat_width = other[key].high - other[key].low, flat[key].high - flat[key].low
        assert width == pytest.approx(flat_width, rel=MC_REL)
        assert abs(other[key].low - flat[key].low) > EXACT  # the draws did differ


def test_gap_closure_and_differences_draw_the_same_starts_for_every_operand():
    rng = np.random.default_rng(2)
    values, starts = _shared_starts(rng)
    method = {g: np.stack([v - 0.8 + rng.normal(0, 0.05, v.size) for _ in range(3)])
              for g, v in values.items()}  # 3 seeds
    oracle = {g: np.full_like(v, 0.2) + rng.normal(0, 0.01, v.size) for g, v in values.items()}
    mask = {g: np.ones(v.size, bool) for g, v in values.items()}
    g_flat = by_goal(gap_closure, method, values, oracle, mask)[POOLED]
    g_cl = by_goal(gap_closure, method, values, oracle, mask, clusters=starts)[POOLED]
    assert g_cl.mean == pytest.approx(g_flat.mean, abs=EXACT)
    assert g_cl.n_clusters == 10 and g_cl.low < g_cl.mean < g_cl.high
    # the start effect is common to method and noop: the paired difference cancels it, so
    # clustering cannot blow the difference up the way it widens a single row's mean
    d_cl = by_goal(nested_difference, method, values, clusters=starts)[POOLED]
    s_cl = by_goal(nested_summary, method, clusters=starts)[POOLED]
    assert d_cl.half_width < 0.5 * s_cl.half_width


def test_an_oracle_subset_counts_its_own_starts():
    values, starts = _shared_starts(np.random.default_rng(3))
    mask = {g: np.arange(10) < 4 for g in GOALS}
    oracle = {g: np.full(10, 0.1) for g in GOALS}
    method = {k: v - 0.5 for k, v in values.items()}
    g = by_goal(gap_closure, method, values, oracle, mask, clusters=starts)
    assert (g[POOLED].n_episodes, g[POOLED].n_clusters) == (20, 4)
    assert g["90"].n_clusters == 4


def test_one_start_has_no_interval_and_labels_must_match_the_episodes():
    x = np.random.default_rng(4).normal(1, 0.5, 6)
    s = nested_summary(x, clusters=np.zeros(6, int))
    assert np.isnan(s.low) and "start states" in s.reason and s.n_clusters == 1
    assert n_clusters(None, 6) == 6 and n_clusters(["a", "b", "a"], 3) == 2
    with pytest.raises(ValueError, match="clusters"):
        nested_summary(x, clusters=np.arange(5))
