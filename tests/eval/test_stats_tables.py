"""Statistics (t intervals without scipy) and the paper-layout tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ropelab.eval.stats import paired_difference, pooled_paired_difference, summarize, t975
from ropelab.eval.tables import markdown_table, paired_table


@pytest.mark.parametrize("df, exact", [(1, 12.7062), (5, 2.5706), (30, 2.0423), (31, 2.0395),
                                       (40, 2.0211), (60, 2.0003), (120, 1.9799),
                                       (1000, 1.9623)])
def test_t_quantile(df, exact):
    assert t975(df) == pytest.approx(exact, abs=2e-4)


def test_summary_of_known_values():
    s = summarize([1.0, 2.0, 3.0, 4.0])
    assert s.n == 4 and s.mean == pytest.approx(2.5, rel=1e-12)  # float64 mean of 4 values
    assert s.se == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)
    assert s.ci95 == pytest.approx(3.1824 * s.se)
    assert (s.low, s.high) == pytest.approx((2.5 - s.ci95, 2.5 + s.ci95))
    one = summarize([3.0])
    assert one.mean == pytest.approx(3.0, rel=1e-12) and math.isnan(one.ci95)


def test_interval_covers_the_true_mean_about_95_percent():
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(2000):
        s = summarize(rng.normal(1.0, 2.0, 8))
        hits += s.low < 1.0 < s.high
    assert 0.93 < hits / 2000 < 0.97


def test_paired_difference_uses_shared_episodes_only():
    a = {"90/0": 1.0, "90/1": 2.0, "90/2": 4.0}
    b = {"90/0": 0.5, "90/1": 1.0, "90/9": 9.0}
    d = paired_difference(a, b)
    assert d.n == 2 and d.mean == pytest.approx(0.75)
    with pytest.raises(ValueError, match="not paired"):
        paired_difference({"x": 1.0}, {"y": 1.0})


def test_table_layout_and_paper_numbers():
    s = summarize([1.0, 1.2, 1.4])
    rows = {"cfm": {g: s for g in ("0", "45", "90", "135", "random")}, "ours": {"90": s},
            "mine": {"90": s}, "noop": {"90": s}}
    md = markdown_table(rows, paper={"cfm": {"90": 1.89, "0": 0.58}, "ours": {"90": 1.07},
                                     "mine": {}})
    lines = md.splitlines()
    assert lines[0] == "| method | 90° | 0° | 135° | 45° | random |"
    # a goal the paper has no number for shows "—" in the parentheses
    assert lines[2].startswith("| cfm | 1.20 ± 0.50 (1.89) | 1.20 ± 0.50 (0.58) | 1.20 ± 0.50 "
                               "(—) |")
    assert lines[3] == "| ours | 1.20 ± 0.50 (1.07) | – (—) | – (—) | – (—) | – (—) |"
    assert lines[4] == "| mine | 1.20 ± 0.50 (—) | – (—) | – (—) | – (—) | – (—) |"  # not in paper
    assert lines[5] == "| noop | 1.20 ± 0.50 | – | – | – | – |"  # a controller: no paper column
    diff = paired_table({"a − b": {"90": summarize([1.0, 1.1, 1.2])}}, goals=("90",))
    assert "**1.10 ± 0.25**" in diff


def test_pooled_paired_difference_pairs_within_groups():
    # the same episode id in two groups (goals, seeds) is two pairs, not one
    a = {"90": {"e0": 1.0, "e1": 2.0}, "45": {"e0": 5.0}}
    b = {"90": {"e0": 0.5, "e1": 1.0}, "45": {"e0": 2.0, "e9": 7.0}}
    d = pooled_paired_difference(a, b)
    assert d.n == 3 and d.mean == pytest.approx((0.5 + 1.0 + 3.0) / 3)
