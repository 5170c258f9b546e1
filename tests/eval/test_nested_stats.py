"""The two-level (seed, episode) bootstrap, paired differences and gap closure (eval.stats)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from ropelab.eval.stats import (POOLED, NestedSummary, by_goal, gap_closure, nested_difference,
                                nested_summary, paired_difference, summarize)
from ropelab.eval.tables import format_cell, paired_table

# Values here are O(1) metres and every statistic is a mean of at most ~10^3 of them, so
# double-precision rounding is ~1e-13; 1e-12 leaves room for any summation order.
EXACT = 1e-12


def _study(rng: np.random.Generator, seeds: int, episodes: int, seed_sd: float,
           episode_sd: float = 0.5, cell_sd: float = 0.2, mean: float = 1.0) -> np.ndarray:
    """values[seed, episode] = mean + seed effect + episode effect + interaction (crossed:
    every seed ran the same episodes)."""
    return (mean + rng.normal(0, seed_sd, (seeds, 1)) + rng.normal(0, episode_sd, (1, episodes))
            + rng.normal(0, cell_sd, (seeds, episodes)))


def test_fixed_seed_gives_the_same_interval_and_another_seed_another():
    x = _study(np.random.default_rng(0), 3, 150, 0.05)
    a, b = nested_summary(x), nested_summary(x)
    # Same inputs, same generator seed: identical bits; the tolerance is 4 ulp of O(1) values.
    assert (a.low, a.high) == pytest.approx((b.low, b.high), rel=1e-15, abs=0)
    c = nested_summary(x, bootstrap_seed=1)
    assert abs(c.low - a.low) + abs(c.high - a.high) > 1e-6
    assert (a.n_seeds, a.n_episodes, a.n_resamples) == (3, 150, 2000)
    assert a.mean == pytest.approx(x.mean(axis=1).mean(), abs=EXACT)
    assert a.seed_means == pytest.approx(tuple(x.mean(axis=1)), abs=EXACT)
    assert a.low < a.mean < a.high


def test_three_seeds_by_150_episodes_is_fast():
    x = _study(np.random.default_rng(0), 3, 150, 0.05)
    nested_summary(x)  # first call pays numpy's lazy imports
    t0 = time.perf_counter()
    nested_summary(x)
    assert time.perf_counter() - t0 < 1.0  # measured ~8 ms on the 2-core test machine


@pytest.mark.parametrize("episodes", [10, 30, 150])
def test_one_seed_is_an_episode_bootstrap_close_to_the_t_interval(episodes):
    x = np.random.default_rng(episodes).normal(1.0, 0.5, episodes)
    s, t = nested_summary(x), summarize(x)
    assert s.n_seeds == 1 and s.mean == pytest.approx(t.mean, abs=EXACT)
    # The expansion undoes the plain percentile interval's (z / t_{E-1}) sqrt((E-1)/E)
    # (0.82 at E = 10); what is left is the ~3% Monte Carlo error of the endpoints at 2000
    # resamples and the skew of the sample: 8% is about 2.5 of those standard errors.
    assert s.half_width == pytest.approx(t.ci95, rel=0.08)
    row = nested_summary(x[None, :])  # a 1-D controller result is one row
    assert (row.low, row.high) == pytest.approx((s.low, s.high), abs=EXACT)


def test_interval_covers_the_true_mean_at_about_the_nominal_rate():
    """200 simulated studies, 3 seeds x 150 episodes, the seed effect a third of the variance
    of the mean. Measured: nested 0.94; the same bootstrap over the 450 values as if they
    were independent episodes: 0.64 (it ignores that seeds and episodes are shared)."""
    hits = flat_hits = 0
    for i in range(200):
        x = _study(np.random.default_rng([7, i]), 3, 150, seed_sd=0.05)
        # 1000 resamples: endpoints to ~4%, at half the time of the default 2000
        s = nested_summary(x, n_resamples=1000, bootstrap_seed=i)
        f = nested_summary(x.ravel(), n_resamples=500, bootstrap_seed=i)
        hits += s.low < 1.0 < s.high
        flat_hits += f.low < 1.0 < f.high
    # Nominal 0.95 +- 3 binomial s.d. over 200 studies (0.015 each) is [0.90, 0.99]; the
    # percentile interval's slight undercoverage at 3 seeds (docs/evaluation.md) is inside it.
    assert 0.90 <= hits / 200 <= 0.99
    assert flat_hits / 200 < 0.85


def test_seed_variance_widens_the_nested_interval():
    rng = np.random.default_rng(3)
    x = _study(rng, 3, 150, seed_sd=0.2)
    nested, flat = nested_summary(x), nested_summary(x.ravel())
    assert nested.half_width > 1.5 * flat.half_width  # measured: 7.4x
    # Copies of one seed carry one seed's information: with the episodes drawn jointly
    # the interval is exactly the one-row interval (an independent draw per seed would
    # shrink it by ~sqrt(3)).
    row = x[0]
    copies = nested_summary(np.stack([row, row, row]))
    single = nested_summary(row)
    assert (copies.low, copies.high) == pytest.approx((single.low, single.high), abs=EXACT)


def test_difference_of_a_result_with_itself_is_zero_with_zero_width():
    x = _study(np.random.default_rng(4), 3, 50, seed_sd=0.1)
    for a, kwargs in ((x[0], {}), (x[:1], {}), (x, {"paired_seeds": True})):
        d = nested_difference(a, a, **kwargs)
        assert (d.mean, d.low, d.high) == pytest.approx((0.0, 0.0, 0.0), abs=EXACT)
    # Without paired_seeds, two 3-seed methods are independent trainings: identical values
    # still leave the seed-to-seed uncertainty of each.
    d = nested_difference(x, x)
    assert d.mean == pytest.approx(0.0, abs=EXACT) and d.high - d.low > 0.05


def test_difference_pairs_episodes_and_broadcasts_a_controller():
    rng = np.random.default_rng(5)
    episode = rng.normal(0, 1.0, 100)  # large shared episode difficulty
    b = 1.0 + episode + rng.normal(0, 0.05, 100)  # a controller
    a = 1.1 + episode + rng.normal(0, 0.05, (3, 100))  # a method, 3 seeds, no seed effect
    d = nested_difference(a, b)
    assert d.mean == pytest.approx(a.mean() - b.mean(), abs=EXACT)
    assert d.low < 0.1 < d.high
    assert d.half_width < 0.1 * nested_summary(a).half_width  # the shared difficulty cancels
    assert (d.n_seeds, d.n_seeds_ref, d.n_episodes) == (3, 1, 100)
    assert d.seed_means == pytest.approx(tuple(a.mean(axis=1) - b.mean()), abs=EXACT)
    one = nested_difference(a[0], b)
    t = paired_difference(dict(enumerate(a[0])), dict(enumerate(b)))
    assert one.half_width == pytest.approx(t.ci95, rel=0.15)  # as for nested_summary


def test_gap_closure_equals_the_hand_computed_value():
    noop = np.array([1.0, 2.0, 3.0])
    oracle = np.array([0.5, 1.0, 1.5])
    method = np.array([[0.8, 1.5, 2.6], [0.9, 1.7, 2.4]])
    g = gap_closure(method, noop, oracle)
    # noop mean 2, oracle mean 1, method per-seed means 49/30 and 5/3: G = (2 - 1.65) / 1
    assert g.mean == pytest.approx(0.35, abs=EXACT)
    assert g.seed_means == pytest.approx((2 - 49 / 30, 2 - 5 / 3), abs=EXACT)
    assert (g.n_seeds, g.n_seeds_ref, g.n_episodes, g.reason) == (2, 1, 3, "")
    assert g.low <= g.mean <= g.high
    # The oracle ran on the first two episodes only: all three means use those two.
    sub = gap_closure(method, noop, [0.5, 1.0, math.nan], oracle_mask=[True, True, False])
    # noop 1.5, oracle 0.75, method (1.15 + 1.3) / 2 = 1.225: (1.5 - 1.225) / 0.75
    assert sub.mean == pytest.approx(0.275 / 0.75, abs=EXACT) and sub.n_episodes == 2
    # A row run on the oracle's episodes only (a latent_oracle row, seeded) gives the same G
    # as one with every episode: it is read on the mask alone.
    partial = np.where([True, True, False], method, math.nan)
    same = gap_closure(partial, noop, [0.5, 1.0, math.nan], oracle_mask=[True, True, False])
    assert same.mean == pytest.approx(sub.mean, abs=EXACT)
    assert same.seed_means == pytest.approx(sub.seed_means, abs=EXACT)
    with pytest.raises(ValueError, match="finite"):  # but inside the mask nothing is missing
        gap_closure(np.where([True, False, True], method, math.nan), noop, oracle)


def test_gap_closure_refuses_a_vanishing_denominator():
    noop = np.array([1.0, 2.0, 3.0])
    method = noop[None, :] - 0.1
    for oracle in (noop, noop + 0.5, noop - 1e-6):
        g = gap_closure(method, noop, oracle)
        assert math.isnan(g.mean) and math.isnan(g.low) and "does not beat noop" in g.reason
    none = gap_closure(method, noop, noop, oracle_mask=[False, False, False])
    assert math.isnan(none.mean) and none.n_episodes == 0
    # A denominator resolved at the point but not in every resample: those resamples are
    # +-inf (no division by ~0) and the reason says how many.
    noisy = gap_closure(method, noop + [0.02, -0.02, 0.0], noop - [0.3, -0.28, 0.0])
    assert "resamples had noop - oracle" in noisy.reason and math.isinf(noisy.high)


def test_by_goal_pools_the_ratio_of_means_over_all_episodes():
    rng = np.random.default_rng(6)
    noop = {"90": rng.uniform(1, 2, 40), "0": rng.uniform(3, 4, 40)}
    oracle = {g: v - d for (g, v), d in zip(noop.items(), (0.5, 2.0))}
    method = {g: v[None, :] - d + rng.normal(0, 0.05, (3, 40))
              for (g, v), d in zip(noop.items(), (0.25, 0.5))}
    out = by_goal(gap_closure, method, noop, oracle, n_resamples=500)
    assert list(out) == ["90", "0", POOLED]
    assert out["90"].mean == pytest.approx(0.5, abs=0.05)  # noise 0.05 / sqrt(120) per cell
    assert out["0"].mean == pytest.approx(0.25, abs=0.05)
    all_m = np.concatenate([method["90"], method["0"]], axis=1)
    all_n = np.concatenate([noop["90"], noop["0"]])
    all_o = np.concatenate([oracle["90"], oracle["0"]])
    expected = (all_n.mean() - all_m.mean()) / (all_n.mean() - all_o.mean())  # ~0.75/2.5
    assert out[POOLED].mean == pytest.approx(expected, abs=EXACT)
    assert out[POOLED].n_episodes == 80 and out[POOLED].n_seeds == 3
    masks = {"90": np.arange(40) < 10, "0": np.ones(40, bool)}
    sub = by_goal(gap_closure, method, noop, oracle, masks, n_resamples=500)
    assert (sub["90"].n_episodes, sub[POOLED].n_episodes) == (10, 50)


def test_bad_inputs_are_errors():
    with pytest.raises(ValueError, match="not paired"):
        nested_difference(np.zeros((2, 5)), np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        nested_summary([1.0, math.nan])
    with pytest.raises(ValueError, match="paired_seeds"):
        nested_difference(np.zeros((2, 5)), np.zeros((3, 5)), paired_seeds=True)
    with pytest.raises(ValueError, match="strata"):
        nested_summary(np.zeros((2, 5)), strata=[0, 1])
    one = nested_summary([[1.0], [2.0]])
    assert one.mean == pytest.approx(1.5, abs=EXACT) and math.isnan(one.low)


def test_table_cells_show_the_longer_side_of_the_percentile_interval():
    s = NestedSummary(mean=1.0, low=0.9, high=1.3, n_seeds=3, n_episodes=150,
                      seed_means=(0.9, 1.0, 1.1))
    assert s.half_width == pytest.approx(0.3, abs=EXACT)
    assert format_cell(s) == "1.00 ± 0.30"
    assert format_cell(NestedSummary(math.nan, math.nan, math.nan, 1, 0, ())) == "n/a"
    table = paired_table({"a − b": {"90": s, "0": NestedSummary(0.1, -0.1, 0.2, 3, 9, ())}},
                         goals=("90", "0"))
    assert "| **1.00 ± 0.30** | 0.10 ± 0.20 |" in table
