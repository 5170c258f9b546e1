"""Summary statistics for paired evaluations, with numpy alone (scipy is not a dependency).

The 95% confidence intervals use Student's t. Its 0.975 quantile comes from an exact table for
1..30 degrees of freedom (standard values, e.g. NIST/SEMATECH e-Handbook table 1.4.2.7) and, above
30, from the Cornish-Fisher expansion of t in powers of 1/df around the normal quantile
(Abramowitz & Stegun 26.7.5), which is within 1e-4 of the exact value there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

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
