"""The planning trace: what a learned planner predicted against what happened, per phase."""

from __future__ import annotations

import pytest

from ropelab.eval.trace import EARLY, trace_summary, trace_table


def _step(now: float, chosen: float, drag: float, min_drag: float) -> dict[str, float]:
    return {"distance_now": now, "distance_chosen": chosen, "chosen_drag": drag,
            "min_drag": min_drag, "median_drag": 0.7, "cost_spread": 0.1}


def test_summary_splits_early_and_late_actions():
    n = EARLY + 2
    now = [10.0 - i for i in range(n)]  # the model's distance falls by 1 per action
    trace = [_step(now[i], now[i] - 2.0, 1.0, 0.2) for i in range(EARLY)]
    trace += [_step(now[i], now[i] + 0.5, 0.2, 0.2) for i in range(EARLY, n)]  # stalled
    episode = {"trace": trace, "errors": [5.0 - 0.5 * i for i in range(n + 1)]}
    s = trace_summary([episode, {"trace": None, "errors": []}], drag_scale_m=0.075)
    # exact arithmetic on small floats: 1e-12 is rounding
    assert s["early"]["drag_m"] == pytest.approx(0.075, abs=1e-12)
    assert s["early"]["predicted_decrease"] == pytest.approx(2.0, abs=1e-12)
    assert s["early"]["realised_decrease"] == pytest.approx(1.0, abs=1e-12)
    assert s["early"]["true_decrease_m"] == pytest.approx(0.5, abs=1e-12)
    assert s["late"]["smallest_drag"] == pytest.approx(1.0, abs=1e-12)
    assert s["late"]["no_predicted_gain"] == pytest.approx(1.0, abs=1e-12)
    assert s["early"]["no_predicted_gain"] == pytest.approx(0.0, abs=1e-12)
    # the last action has no realised decrease yet: the late mean uses the one before it
    assert s["late"]["realised_decrease"] == pytest.approx(1.0, abs=1e-12)
    assert "| m | 0.075 / 0.015 |" in trace_table({"m": s})


def test_no_traces_no_summary():
    assert trace_summary([{"trace": None, "errors": [1.0]}], 0.075) is None
