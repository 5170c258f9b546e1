"""Coverage of the study's two-level bootstrap interval, by simulation (docs/evaluation.md).

Simulated studies with known truth: values[s, e] = seed_s + episode_e + noise_se, the episode
effect shared by every seed (all seeds run the same episode list), E = 150 episodes, episode
s.d. 0.5, seed x episode s.d. 0.2, and a seed s.d. from 0 to 0.2. For each design cell, the
share of the grand mean's variance that comes from the seeds, and how often
`stats.nested_summary`'s 95% interval covers the true mean (0; the episode and seed effects
are fresh draws in every study, so the estimand is the population mean). Writes section
"coverage" of docs/benchmarks.md.

    python bench/bench_coverage.py [--studies 500]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import write_section  # noqa: E402
from ropelab.eval.stats import nested_summary  # noqa: E402

EPISODES = 150
EPISODE_SD, NOISE_SD = 0.5, 0.2
SEED_SDS = (0.0, 0.05, 0.1, 0.2)
SEED_COUNTS = (3, 5, 10)


def seed_share(seeds: int, seed_sd: float) -> float:
    """The seeds' part of the variance of the grand mean under the simulation's model."""
    seed_var = seed_sd**2 / seeds
    return seed_var / (seed_var + EPISODE_SD**2 / EPISODES + NOISE_SD**2 / (seeds * EPISODES))


def coverage(seeds: int, seed_sd: float, studies: int) -> float:
    """The fraction of `studies` simulated studies whose interval covers the true mean."""
    hits = 0
    for i in range(studies):
        rng = np.random.default_rng([seeds, int(seed_sd * 1000), i])
        x = (rng.normal(0, seed_sd, (seeds, 1)) + rng.normal(0, EPISODE_SD, (1, EPISODES))
             + rng.normal(0, NOISE_SD, (seeds, EPISODES)))
        s = nested_summary(x, n_resamples=1000, bootstrap_seed=i)
        hits += s.low <= 0.0 <= s.high
    return hits / studies


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--studies", type=int, default=500, help="simulated studies per cell")
    args = p.parse_args()
    se = 0.5 / np.sqrt(args.studies)  # the largest binomial s.e. of a coverage estimate
    lines = [f"Coverage of the 95% two-level bootstrap interval (expanded percentile, 1000 "
             f"resamples) in {args.studies} simulated studies per cell: E = {EPISODES} episodes "
             f"shared by the seeds, episode s.d. {EPISODE_SD}, seed x episode s.d. {NOISE_SD}; "
             "cell: coverage (seed share of the grand mean's variance). Monte Carlo s.e. "
             f"<= {se:.3f}.", "",
             "| seeds | " + " | ".join(f"seed s.d. {sd}" for sd in SEED_SDS) + " |",
             "|---|" + "---:|" * len(SEED_SDS)]
    for seeds in SEED_COUNTS:
        cells = [f"{coverage(seeds, sd, args.studies):.2f} ({seed_share(seeds, sd):.2f})"
                 for sd in SEED_SDS]
        lines.append(f"| {seeds} | " + " | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr)
    write_section("coverage", "\n".join(lines))


if __name__ == "__main__":
    main()
