"""An evaluation's results.json (format "ropelab-results-v1"): reading it, and the per-goal
summaries and error curves computed from its episode records. Imports no model code, so the
report reads evaluations without torch."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.eval import stats
from ropelab.eval.figures import Curve
from ropelab.eval.shape import succeeded, success_column
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json

RESULTS_FORMAT = "ropelab-results-v1"


def summarize_records(records: list[dict[str, Any]], n_links: int = 0,
                      thresholds_mm: Sequence[float] = ()) -> dict[str, dict[str, Any]]:
    """Per goal: final-error Summary fields plus mean IoU and XOR, in first-seen goal order;
    with records that carry `final_chamfer`, its mean, and for each threshold the share of
    episodes whose per-link final error (over `n_links`) is below it (eval.shape)."""
    by_goal: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by_goal.setdefault(r["goal"], []).append(r)
    out = {}
    for goal, rs in by_goal.items():
        final = [r["final_error"] for r in rs]
        s = stats.summarize(final)
        out[goal] = {**s.as_dict(), "start_mean": float(np.mean([r["errors"][0] for r in rs])),
                     "iou_mean": float(np.mean([r["iou"] for r in rs])),
                     "xor_mean": float(np.mean([r["xor"] for r in rs]))}
        if all("final_chamfer" in r for r in rs):
            out[goal]["chamfer_mean"] = float(np.mean([r["final_chamfer"] for r in rs]))
        for t in thresholds_mm:
            out[goal][success_column(t)] = float(succeeded(final, n_links, t).mean())
    return out


def error_curves(records: list[dict[str, Any]]) -> dict[str, Curve]:
    """Per goal: (mean, low, high) of the geom error after each action 0..A."""
    by_goal: dict[str, list[list[float]]] = {}
    for r in records:
        by_goal.setdefault(r["goal"], []).append(r["errors"])
    curves = {}
    for goal, rows in by_goal.items():
        errs = np.asarray(rows)  # (n, A+1)
        per_step = [stats.summarize(errs[:, t]) for t in range(errs.shape[1])]
        mean = np.array([s.mean for s in per_step])
        half = np.nan_to_num(np.array([s.ci95 for s in per_step]))
        curves[goal] = (mean, mean - half, mean + half)
    return curves


def load_summary(d: dict[str, Any]) -> stats.Summary:
    """A Summary from its dict in results.json."""
    return stats.Summary(**{k: d[k] for k in ("n", "mean", "se", "ci95", "low", "high")})


def load_results(out: Path) -> dict[str, Any]:
    """An evaluation's results.json; UserError if `out` has none."""
    path = Path(out) / "results.json"
    if not path.is_file():
        raise UserError(f"{out} has no results.json: run `ropelab eval --out {out}` first")
    d = read_json(path)
    if d.get("format") != RESULTS_FORMAT:
        raise UserError(f"{path} is not a {RESULTS_FORMAT} file")
    return d
