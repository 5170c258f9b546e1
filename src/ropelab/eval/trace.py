"""Why a learned planner stalls: what it predicted at each action against what happened.

A model controller records, per action (`plan.mpc.MPCPlanner._trace`), the model's distance to
the goal now and the one it predicted for the chosen action, and the chosen drag against the
candidates' drags. From an evaluation's episodes this module summarises, separately for the
first `EARLY` actions and the rest:
- the executed drag length (metres);
- the model's predicted decrease of its distance (now − chosen), and the realised decrease
  (now at t − now at t + 1, for t < A − 1);
- the true decrease of the geom error per action (metres);
- how often the chosen action was the smallest drag on offer (a model that predicts
  "nothing moves" picks small drags), and how often it predicted no decrease at all.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

EARLY = 5  # actions 0..4: where the learned planners do their work (docs/results.md)
PHASES = ("early", "late")


def trace_summary(episodes: Sequence[dict[str, Any]], drag_scale_m: float
                  ) -> dict[str, dict[str, float]] | None:
    """phase -> mean of each quantity over the episodes' actions; None without traces."""
    rows: dict[str, list[list[float]]] = {p: [] for p in PHASES}
    for ep in episodes:
        trace = ep.get("trace")
        if not trace:
            continue
        now = [t["distance_now"] for t in trace]
        for i, t in enumerate(trace):
            realised = now[i] - now[i + 1] if i + 1 < len(trace) else np.nan
            rows[PHASES[i >= EARLY]].append([
                t["chosen_drag"] * drag_scale_m,
                t["distance_now"] - t["distance_chosen"],
                realised,
                ep["errors"][i] - ep["errors"][i + 1],
                float(t["chosen_drag"] <= t["min_drag"] + 1e-6),
                float(t["distance_chosen"] >= t["distance_now"]),
            ])
    if not any(rows.values()):
        return None
    keys = ("drag_m", "predicted_decrease", "realised_decrease", "true_decrease_m",
            "smallest_drag", "no_predicted_gain")
    return {phase: dict(zip(keys, np.nanmean(np.asarray(r, dtype=float), axis=0).tolist()))
            for phase, r in rows.items() if r}


def trace_table(summaries: dict[str, dict[str, dict[str, float]]]) -> str:
    """A Markdown table, one row per method: each quantity early / late."""
    header = ("| method | drag (m) | predicted decrease | realised decrease | true decrease "
              "(m) | smallest drag chosen | no predicted gain |")
    lines = [header, "|---|---|---|---|---|---|---|"]
    for label, s in summaries.items():
        early, late = s.get("early", {}), s.get("late", {})

        def pair(key: str, fmt: str) -> str:
            return " / ".join(format(p[key], fmt) if key in p else "–" for p in (early, late))

        lines.append(f"| {label} | {pair('drag_m', '.3f')} | {pair('predicted_decrease', '.3g')} "
                     f"| {pair('realised_decrease', '.3g')} | {pair('true_decrease_m', '.3f')} "
                     f"| {pair('smallest_drag', '.0%')} | {pair('no_predicted_gain', '.0%')} |")
    return "\n".join(lines) + "\n"
