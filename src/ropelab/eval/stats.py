"""Summary statistics for paired evaluations, with numpy alone (scipy is not a dependency).

Two families:
- One seed: Student-t 95% intervals over episodes (`summarize`, `paired_difference`). Its 0.975
  quantile comes from an exact table for 1..30 degrees of freedom (standard values, e.g.
  NIST/SEMATECH e-Handbook table 1.4.2.7) and, above 30, from the Cornish-Fisher expansion of t
  in powers of 1/df around the normal quantile (Abramowitz & Stegun 26.7.5), which is within
  1e-4 of the exact value there.
- Several training seeds: a two-level bootstrap over values indexed [seed, episode]
  (`nested_summary`, `nested_difference`, `gap_closure`, `by_goal`; see `nested_summary` for
  the resampling scheme and docs/evaluation.md for what the interval means).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

Z975 = 1.959963984540054  # standard normal 0.975 quantile

# t_{0.975, df} for df = 1..30
T975_TABLE = (12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
              2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
              2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423)


def t975(df: int) -> float:
    """The 0.975 quantile of Student's t with `df` degrees of freedom (df >= 1)."""
    if df < 1:
        raise ValueError(f"t quantile needs df >= 1, got {df}")
    if df <= len(T975_TABLE):
        return T975_TABLE[df - 1]
    z = Z975
    return (z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
            + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * df**3))


@dataclass(frozen=True)
class Summary:
    """Mean with its standard error and 95% t confidence interval over n values."""

    n: int
    mean: float
    se: float  # standard error of the mean (sample std with ddof=1, over sqrt(n))
    ci95: float  # half-width of the 95% interval: t_{0.975, n-1} * se
    low: float
    high: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def summarize(values: Sequence[float] | np.ndarray) -> Summary:
    """Mean, standard error and 95% CI; n < 2 gives nan for the spread (no interval exists)."""
    x = np.asarray(values, dtype=float)
    n = int(x.size)
    if n == 0:
        nan = float("nan")
        return Summary(0, nan, nan, nan, nan, nan)
    mean = float(x.mean())
    if n < 2:
        nan = float("nan")
        return Summary(n, mean, nan, nan, nan, nan)
    se = float(x.std(ddof=1) / math.sqrt(n))
    half = t975(n - 1) * se
    return Summary(n, mean, se, half, mean - half, mean + half)


def paired_difference(a: Mapping[str, float], b: Mapping[str, float]) -> Summary:
    """Summary of a[k] - b[k] over the keys (episode ids) both share.

    Pairing removes the episode-to-episode variation both methods see, so the interval is the
    one that says whether a differs from b on these episodes. Raises ValueError without shared
    keys (the two results were not run on the same episode list).
    """
    keys = [k for k in a if k in b]
    if not keys:
        raise ValueError("no shared episodes: the two results are not paired")
    return summarize([a[k] - b[k] for k in keys])


def pooled_paired_difference(a: Mapping[str, Mapping[str, float]],
                             b: Mapping[str, Mapping[str, float]]) -> Summary:
    """`paired_difference` over several groups at once (goals, training seeds): a[g][k] is
    paired with b[g][k], so episode ids only need to be unique within a group."""
    def flat(groups: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
        return {f"{g}/{k}": v for g, values in groups.items() for k, v in values.items()}
    return paired_difference(flat(a), flat(b))


# ---- several training seeds: the two-level (seed, episode) bootstrap ----------------------
BOOTSTRAP_RESAMPLES = 2000  # Monte Carlo error of a 2.5% endpoint ~ 3% of the half-width
BOOTSTRAP_SEED = 0
GAP_REL_TOL = 1e-3  # G needs noop - oracle > this fraction of noop's mean error


@dataclass(frozen=True)
class NestedSummary:
    """A statistic over [seed, episode] values with its 95% percentile bootstrap interval.

    `seed_means` is the statistic evaluated on each seed of the first operand alone (the other
    operands averaged over their seeds), so a reader sees the seed-to-seed spread behind the
    interval. `mean` is nan, and `reason` says why, when the statistic is undefined; `low` and
    `high` are nan when no interval exists (fewer than two episodes).
    """

    mean: float
    low: float
    high: float
    n_seeds: int  # rows of the first operand (training seeds; a controller counts as 1)
    n_episodes: int  # episodes (pairs, for a difference) behind the estimate
    seed_means: tuple[float, ...]
    n_seeds_ref: int = 0  # rows of the reference operand(s): b in a - b, noop/oracle in G
    n_resamples: int = 0
    reason: str = ""
    n_clusters: int = 0  # units the episodes were resampled as (start states; 0: no summary)

    @property
    def half_width(self) -> float:
        """max(mean - low, high - mean): the symmetric display never hides the longer side."""
        return max(self.mean - self.low, self.high - self.mean)

    def as_dict(self) -> dict[str, object]:
        return {**asdict(self), "seed_means": list(self.seed_means)}


def _rows(values: ArrayLike, name: str) -> np.ndarray:
    """(seeds, episodes) float array; a 1-D controller result is one row."""
    x = np.asarray(values, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[0] < 1 or x.shape[1] < 1:
        raise ValueError(f"{name}: expected values [episode] or [seed, episode], got shape "
                         f"{np.shape(values)}")
    if not np.isfinite(x).all():
        raise ValueError(f"{name}: values must be finite (a missing episode is not a value)")
    return x


def _strata(strata: ArrayLike | None, n_episodes: int) -> np.ndarray:
    if strata is None:
        return np.zeros(n_episodes, dtype=int)
    s = np.asarray(strata)
    if s.shape != (n_episodes,):
        raise ValueError(f"strata: expected one label per episode ({n_episodes}), got shape "
                         f"{s.shape}")
    return s


def _draw_counts(rng: np.random.Generator, n: int, n_resamples: int) -> np.ndarray:
    """(B, n) multiplicities of n items in B draws of n indices with replacement.

    Multiplicities are equivalent to the drawn indices for a mean, and make a resample a
    matrix product.
    """
    idx = rng.integers(0, n, size=(n_resamples, n)) + n * np.arange(n_resamples)[:, None]
    return np.bincount(idx.ravel(), minlength=n_resamples * n).reshape(n_resamples, n)


def _clusters(clusters: ArrayLike | None, n_episodes: int) -> np.ndarray:
    """(E,) int cluster index per episode, numbered in order of first appearance (so a start
    per episode is 0, 1, 2, ... whatever its labels: the flat draw); without labels every
    episode is its own."""
    if clusters is None:
        return np.arange(n_episodes)
    c = np.asarray(clusters)
    if c.shape != (n_episodes,):
        raise ValueError(f"clusters: expected one label per episode ({n_episodes}), got shape "
                         f"{c.shape}")
    _, first, inverse = np.unique(c, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=int)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    return rank[inverse.ravel()]


def _episode_counts(rng: np.random.Generator, strata: np.ndarray, clusters: np.ndarray,
                    n_resamples: int) -> np.ndarray:
    """(B, E) episode multiplicities: clusters drawn with replacement, every episode of a
    drawn cluster taken as often as its cluster was drawn.

    Clusters that each lie in one stratum are drawn within their stratum (keeps each one's
    count); a cluster that spans strata (a start state shared by the goals) makes the clusters
    be drawn over all strata at once, which keeps each stratum's count when every cluster holds
    the same number of episodes of each stratum (the design: episode j of every goal shares a
    start). Singleton clusters make this the flat draw within strata, draw for draw (clusters
    are numbered in order of first appearance, `_clusters`).
    """
    counts = np.zeros((n_resamples, strata.size))
    spans = any(np.unique(strata[clusters == c]).size > 1 for c in np.unique(clusters))
    groups = [np.ones(strata.size, bool)] if spans else [strata == s for s in np.unique(strata)]
    for members in groups:
        idx = np.flatnonzero(members)
        labels, local = np.unique(clusters[idx], return_inverse=True)
        counts[:, idx] = _draw_counts(rng, labels.size, n_resamples)[:, local.ravel()]
    return counts


def n_clusters(clusters: ArrayLike | None, n_episodes: int) -> int:
    """How many clusters (distinct start states) `clusters` labels; E without labels."""
    return int(np.unique(_clusters(clusters, n_episodes)).size)


def _replicate_means(operands: Sequence[np.ndarray], strata: np.ndarray, clusters: np.ndarray,
                     n_resamples: int, bootstrap_seed: int, paired_seeds: bool
                     ) -> list[np.ndarray]:
    """Per operand, (B,) bootstrap replicates of its mean of per-seed means.

    One set of episode multiplicities (`_episode_counts`: start-state clusters) is drawn
    first and applied to every operand (episodes are paired); then seeds are drawn for each
    operand independently (independent trainings), or once for all when `paired_seeds`. Each operand's replicate is the mean over resampled
    seeds of the mean over resampled episodes.
    """
    rng = np.random.default_rng(bootstrap_seed)
    counts = _episode_counts(rng, strata, clusters, n_resamples)
    n_ep = strata.size
    out, weights = [], None
    for x in operands:
        n_seeds = x.shape[0]
        if weights is None or not paired_seeds:
            weights = _draw_counts(rng, n_seeds, n_resamples)
        out.append(((weights @ x) * counts).sum(axis=1) / (n_seeds * n_ep))
    return out


def _percentile_interval(replicates: np.ndarray) -> tuple[float, float]:
    """The 2.5% and 97.5% order statistics (Efron's percentile interval; no interpolation,
    so infinite replicates of an unbounded ratio stay order statistics instead of nan)."""
    low, high = np.quantile(replicates, [0.025, 0.975], method="inverted_cdf")
    return float(low), float(high)


def _check_resamples(n_resamples: int) -> None:
    if n_resamples < 40:  # below 40 the 2.5% order statistic is the sample minimum
        raise ValueError(f"n_resamples must be >= 40, got {n_resamples}")


def _interval(mean: float, replicates: np.ndarray, n_seeds: int, n_seeds_ref: int,
              n_episodes: int, seed_means: tuple[float, ...], n_resamples: int,
              reason: str = "", n_units: int | None = None) -> NestedSummary:
    """`n_units`: the clusters the episodes were drawn as (default: every episode its own)."""
    units = n_episodes if n_units is None else n_units
    if n_episodes < 2 or units < 2:
        nan = float("nan")
        why = "fewer than 2 episodes" if n_episodes < 2 else "fewer than 2 start states"
        return NestedSummary(mean, nan, nan, n_seeds, n_episodes, seed_means, n_seeds_ref,
                             n_resamples, reason or f"{why}: no interval", units)
    low, high = _percentile_interval(replicates)
    # Hesterberg's expanded percentile interval ("What teachers should know about the
    # bootstrap", 2015): the percentile interval is too narrow in small samples by about
    # z / t_{n-1} * sqrt((n-1)/n) (18% at n = 10, 1% at n = 150); widening both sides about
    # the mean by the inverse makes one seed's interval match the t interval it replaces. n is
    # the number of units resampled: episodes, or the start states they are clustered in.
    # (Infinite endpoints of an unbounded ratio stay infinite.)
    widen = t975(units - 1) / Z975 * math.sqrt(units / (units - 1))
    with np.errstate(invalid="ignore"):
        low, high = mean - widen * (mean - low), mean + widen * (high - mean)
    return NestedSummary(mean, low, high, n_seeds, n_episodes, seed_means, n_seeds_ref,
                         n_resamples, reason, units)


def nested_summary(values: ArrayLike, *, strata: ArrayLike | None = None,
                   clusters: ArrayLike | None = None, n_resamples: int = BOOTSTRAP_RESAMPLES,
                   bootstrap_seed: int = BOOTSTRAP_SEED) -> NestedSummary:
    """Mean of per-seed means of values[seed, episode] with a two-level bootstrap interval.

    Each resample draws S seeds with replacement, then E episodes with replacement, and
    averages values over the drawn (seed, episode) cells. The episodes are drawn ONCE per
    resample and used for every drawn seed: all seeds ran the same saved episode list, so an
    episode's difficulty is shared by every seed (seeds and episodes are crossed, not nested).
    Drawing episodes afresh per seed would treat each seed as having its own independent
    episodes and shrink the episode part of the variance by a factor S. Seeds are the unit of
    replication for the training randomness: the seed draw carries the seed-to-seed variance,
    the episode draw the variance of the episode list. `strata` (one label per episode, e.g.
    its goal) makes episodes be drawn within each stratum, so a pooled estimate keeps the
    design's fixed number of episodes per goal. `clusters` (one label per episode: its start
    state) resamples clusters instead of episodes: every episode of a drawn start comes along
    (`_episode_counts`), so the interval carries the start-to-start variance that episodes
    sharing a start have in common; without labels every episode is its own cluster (the flat
    episode bootstrap, which treats episodes of one start as independent and is too narrow
    when the start matters). docs/evaluation.md, "Intervals".

    With one seed (or a 1-D controller result) this is the percentile bootstrap over
    episodes, expanded by t_{0.975,E-1} / z_0.975 * sqrt(E / (E-1)) (`_interval`), which makes
    it the t interval up to Monte Carlo error.
    With few seeds the seed draw sees (S-1)/S of the seed variance and no t-quantile, so when
    seeds dominate the variance the interval undercovers (docs/evaluation.md has the numbers).
    Deterministic given `bootstrap_seed`; 2000 resamples of 3 x 150 values take a few milliseconds.
    """
    _check_resamples(n_resamples)
    x = _rows(values, "values")
    strata_, clusters_ = _strata(strata, x.shape[1]), _clusters(clusters, x.shape[1])
    per_seed = x.mean(axis=1)
    mean = float(per_seed.mean())
    reps = _replicate_means([x], strata_, clusters_, n_resamples, bootstrap_seed, False)[0]
    return _interval(mean, reps, x.shape[0], 0, x.shape[1], tuple(float(m) for m in per_seed),
                     n_resamples, n_units=n_clusters(clusters_, x.shape[1]))


def nested_difference(a: ArrayLike, b: ArrayLike, *, paired_seeds: bool = False,
                      strata: ArrayLike | None = None, clusters: ArrayLike | None = None,
                      n_resamples: int = BOOTSTRAP_RESAMPLES,
                      bootstrap_seed: int = BOOTSTRAP_SEED) -> NestedSummary:
    """a - b (means of per-seed means) on the same episodes, with the two-level interval.

    `a` and `b` are [seed, episode] (a trained method) or [episode] (a controller, one row:
    comparing against it broadcasts its per-episode values over the other's seeds). Episodes
    are paired, so every resample applies the SAME episode draw to both: the episode
    difficulty both see cancels, as in `paired_difference`. Seeds are not paired: seed 0 of
    one method and seed 0 of another are independent trainings with nothing in common, so
    each method's seeds are drawn independently, and the interval carries both methods' seed
    variance. `paired_seeds=True` is for the other case, where row s of `a` and of `b` come
    from the same trained model (one run evaluated two ways, e.g. two planners): then one seed
    draw serves both and the seed effect cancels like the episode effect. `seed_means` are
    a's seeds each minus b's mean of per-seed means (row-wise a_s - b_s when seeds are paired).
    `strata` and `clusters` as in `nested_summary`.
    """
    _check_resamples(n_resamples)
    xa, xb = _rows(a, "a"), _rows(b, "b")
    if xa.shape[1] != xb.shape[1]:
        raise ValueError(f"a has {xa.shape[1]} episodes, b {xb.shape[1]}: not paired")
    if paired_seeds and xa.shape[0] != xb.shape[0]:
        raise ValueError(f"paired_seeds needs as many seeds in a ({xa.shape[0]}) as in b "
                         f"({xb.shape[0]})")
    strata_, clusters_ = _strata(strata, xa.shape[1]), _clusters(clusters, xa.shape[1])
    ma, mb = xa.mean(axis=1), xb.mean(axis=1)
    per_seed = ma - mb if paired_seeds else ma - mb.mean()
    ra, rb = _replicate_means([xa, xb], strata_, clusters_, n_resamples, bootstrap_seed,
                              paired_seeds)
    return _interval(float(ma.mean() - mb.mean()), ra - rb, xa.shape[0], xb.shape[0],
                     xa.shape[1], tuple(float(m) for m in per_seed), n_resamples,
                     n_units=n_clusters(clusters_, xa.shape[1]))


def gap_closure(method: ArrayLike, noop: ArrayLike, oracle: ArrayLike,
                oracle_mask: ArrayLike | None = None, *, strata: ArrayLike | None = None,
                clusters: ArrayLike | None = None, rel_tol: float = GAP_REL_TOL,
                n_resamples: int = BOOTSTRAP_RESAMPLES, bootstrap_seed: int = BOOTSTRAP_SEED) -> NestedSummary:
    """G = (noop - method) / (noop - oracle): the share of the noop-to-oracle gap closed.

    A ratio of means over the episodes (SoftGym's normalised performance), not a mean of
    per-episode ratios, which explode on episodes where the oracle barely beats noop. 0 is
    doing nothing, 1 is the greedy one-step bound; values outside [0, 1] are possible.
    `method` is [seed, episode]; `noop` and `oracle` are controllers ([episode]) or seeded.
    `oracle_mask` (bool per episode) names the episodes the oracle was run on (`oracle` is
    ignored elsewhere): numerator and denominator both use those episodes only, and
    `n_episodes` says how many normalised G. The interval resamples the method's seeds and the
    episodes, with the same episode draw for method, noop and oracle (one paired ratio);
    `strata` and `clusters` as in `nested_summary` (a start drawn for one is drawn for all).

    G is undefined (nan, with `reason`) when noop - oracle <= rel_tol * |mean noop|: the oracle
    does not beat doing nothing on these episodes, and dividing by ~0 would only amplify
    noise. A resample whose own denominator falls under that bound gets G = +-inf (the sign of
    its numerator): the interval then reaches infinity when the data cannot bound G.
    """
    _check_resamples(n_resamples)
    # method and oracle may lack the episodes outside the mask (a row run on the oracle's)
    xm, xn, xo = (np.asarray(method, dtype=float), _rows(noop, "noop"),
                  np.asarray(oracle, dtype=float))
    n_ep = xn.shape[1]
    mask = np.ones(n_ep, bool) if oracle_mask is None else np.asarray(oracle_mask, dtype=bool)
    if xm.shape[-1] != n_ep or xo.shape[-1] != n_ep or mask.shape != (n_ep,):
        raise ValueError(f"method, noop, oracle and oracle_mask must cover the same {n_ep} "
                         "episodes")
    nan = float("nan")
    n_used = int(mask.sum())
    if n_used == 0:
        return NestedSummary(nan, nan, nan, np.atleast_2d(xm).shape[0], 0, (), xn.shape[0],
                             n_resamples, "no episode has an oracle result")
    xm = _rows(xm[..., mask], "method")
    strata_, clusters_ = _strata(strata, n_ep)[mask], _clusters(clusters, n_ep)[mask]
    units = n_clusters(clusters_, n_used)
    xn, xo = xn[:, mask], _rows(xo[..., mask], "oracle")
    noop_mean, oracle_mean = xn.mean(axis=1).mean(), xo.mean(axis=1).mean()
    den, tol = noop_mean - oracle_mean, rel_tol * abs(noop_mean)
    per_seed = tuple(float((noop_mean - m) / den) if den > tol else nan
                     for m in xm.mean(axis=1))
    if not den > tol:
        return NestedSummary(nan, nan, nan, xm.shape[0], n_used, per_seed, xn.shape[0],
                             n_resamples, f"noop - oracle = {den:.3g} <= {tol:.3g} "
                             f"({rel_tol:g} of noop's mean): the oracle does not beat noop",
                             units)
    rm, rn, ro = _replicate_means([xm, xn, xo], strata_, clusters_, n_resamples,
                                  bootstrap_seed, False)
    num_b, den_b = rn - rm, rn - ro
    ok = den_b > rel_tol * np.abs(rn)
    reps = np.where(ok, num_b / np.where(ok, den_b, 1.0), np.sign(num_b) * np.inf)
    bad = int((~ok).sum())
    reason = (f"{bad} of {n_resamples} resamples had noop - oracle <= {rel_tol:g} of noop's "
              "mean (G = +-inf there)") if bad else ""
    return _interval(float((noop_mean - xm.mean(axis=1).mean()) / den), reps, xm.shape[0],
                     xn.shape[0], n_used, per_seed, n_resamples, reason, units)


POOLED = "all"  # the key of the pooled entry of `by_goal`


def by_goal(stat: Callable[..., NestedSummary], *operands: Mapping[str, ArrayLike],
            goals: Sequence[str] | None = None,
            clusters: Mapping[str, ArrayLike] | None = None,
            **kwargs: object) -> dict[str, NestedSummary]:
    """`stat` per goal and over all goals pooled (key "all"), e.g.
    `by_goal(gap_closure, method, noop, oracle)` with each operand goal -> [seed, ]episode.

    Pooling concatenates the goals' episode lists along the episode axis (a method's seed s
    is the same trained model in every goal, so seed draws are shared across goals) and
    passes the goal of each episode as `strata`: episodes are redrawn within their goal, so
    the pooled estimate keeps the design's episodes per goal instead of adding the variance of
    a random goal mix the design does not have. `clusters` (goal -> one start-state label per
    episode) resamples start states, per goal and pooled; pooled, a start shared by several
    goals is one cluster, drawn with all its goals' episodes together. Goals: `goals`, else
    those every operand has, in the first operand's order. kwargs (n_resamples,
    bootstrap_seed, ...) go to `stat`.
    """
    keys = list(goals) if goals is not None else [g for g in operands[0]
                                                  if all(g in o for o in operands)]
    per_goal = {g: {} if clusters is None else {"clusters": clusters[g]} for g in keys}
    out = {g: stat(*(o[g] for o in operands), **per_goal[g], **kwargs) for g in keys}
    if keys:
        pooled = [np.concatenate([np.asarray(o[g]) for g in keys], axis=-1) for o in operands]
        labels = np.concatenate([np.full(np.shape(operands[0][g])[-1], i)
                                 for i, g in enumerate(keys)])
        starts = {} if clusters is None else {
            "clusters": np.concatenate([np.asarray(clusters[g]) for g in keys])}
        out[POOLED] = stat(*pooled, strata=labels, **starts, **kwargs)
    return out


# ---- rank correlation ------------------------------------------------------------------------
def rank_average(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n of a 1-D array, ties given the mean of the ranks they span."""
    x = np.asarray(x, dtype=np.float64).ravel()
    order = np.argsort(x, kind="stable")
    sorted_x = x[order]
    starts = np.flatnonzero(np.r_[True, sorted_x[1:] != sorted_x[:-1]])  # first of each tie
    ends = np.r_[starts[1:], x.size]  # one past the last
    group = np.repeat(np.arange(starts.size), ends - starts)
    ranks = np.empty(x.size)
    ranks[order] = (starts + ends + 1)[group] / 2.0  # mean of ranks starts+1 .. ends
    return ranks


def pearson(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson correlation; NaN when either side is constant or has fewer than 2 values."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.size < 2:
        return math.nan
    dx, dy = x - x.mean(), y - y.mean()
    denom = math.sqrt(float(dx @ dx) * float(dy @ dy))
    return float(dx @ dy) / denom if denom > 0 else math.nan


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation: Pearson of the average-tie ranks (scipy's definition)."""
    if np.size(x) != np.size(y):
        raise ValueError(f"spearman needs equal lengths, got {np.size(x)} and {np.size(y)}")
    return pearson(rank_average(x), rank_average(y))


def permutation_spearman(x: np.ndarray, y: np.ndarray, permutations: int,
                         rng: np.random.Generator) -> tuple[float, float]:
    """(Spearman ρ of x and y, two-sided permutation p-value over `permutations` shuffles).

    Spearman is Pearson on centred ranks; the shuffles permute y's ranks, all at once. A
    shuffle that ties the observed ρ counts as extreme (1e-9 absorbs float rounding); p is
    (1 + extreme) / (1 + permutations), never 0. NaN, NaN when either side is constant.
    """
    rx, ry = (r - r.mean() for r in (rank_average(x), rank_average(y)))
    norm = float(np.sqrt((rx @ rx) * (ry @ ry)))
    if norm == 0:
        return math.nan, math.nan
    rho = float(rx @ ry) / norm
    shuffled = rng.permuted(np.broadcast_to(ry, (permutations, ry.size)), axis=1)
    null = shuffled @ rx / norm
    p = (1 + int((np.abs(null) >= abs(rho) - 1e-9).sum())) / (permutations + 1)
    return rho, p
