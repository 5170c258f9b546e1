"""Typed views of a study directory's saved files: the evaluations behind each table row,
their final errors (and other per-episode measures) on the one shared episode list, the start
state of each episode, and each run's diagnostics."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.eval.measures import Diagnostics
from ropelab.task import goal_order
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json


@dataclass
class Evaluations:
    """The evaluations behind one table row: one per training seed (a controller has one)."""

    kind: str  # "model" or "controller"
    results: list[dict[str, Any]] = field(default_factory=list)  # results.json, by seed
    dirs: list[Path] = field(default_factory=list)

    def seeds(self) -> list[int]:
        return [r.get("train_seed") or 0 for r in self.results]

    def errors(self, goal: str, ids: list[str], measure: str = "final_error") -> np.ndarray:
        """Final geom errors (or another per-episode `measure` of the records) [seed, episode]
        of a model (or [episode] of a controller), in the order of `ids`; nan for an episode
        the row did not run (an oracle on a subset, `eval.oracle_episodes`) or whose record
        lacks the measure (an older evaluation)."""
        rows = []
        for r in self.results:
            by_id = {e["id"]: e.get(measure, np.nan) for e in r["episodes"] if e["goal"] == goal}
            rows.append([by_id.get(i, np.nan) for i in ids])
        return np.asarray(rows[0] if self.kind == "controller" else rows, dtype=float)

    def episodes(self) -> list[dict[str, Any]]:
        """Every episode record of every seed."""
        return [e for r in self.results for e in r["episodes"]]


def load_rows(study: Path, condition: str) -> dict[str, Evaluations]:
    """label -> its Evaluations under `condition`, seeds in increasing order."""
    rows: dict[str, Evaluations] = {}
    base = study / "results" / condition
    for path in sorted(base.glob("*/results.json")) if base.is_dir() else []:
        results = read_json(path)
        row = rows.setdefault(results["label"], Evaluations(results["kind"]))
        row.results.append(results)
        row.dirs.append(path.parent)
    for row in rows.values():
        order = np.argsort(row.seeds(), kind="stable")
        row.results = [row.results[i] for i in order]
        row.dirs = [row.dirs[i] for i in order]
    return rows


def _longest(rows: dict[str, Evaluations]) -> tuple[dict[str, Any], Path]:
    """The result with the most episodes, and its directory: an oracle may have run a sub-list
    only (eval.oracle_episodes). UserError when the rows ran different episode lists."""
    digests = {r["episodes_digest"] for row in rows.values() for r in row.results}
    if len(digests) > 1:
        raise UserError(f"the results of one table ran on {len(digests)} different episode "
                        "lists; rerun them with the same --episodes-file")
    return max(((r, d) for row in rows.values() for r, d in zip(row.results, row.dirs)),
               key=lambda rd: len(rd[0]["episodes"]))


def episode_ids(rows: dict[str, Evaluations]) -> dict[str, list[str]]:
    """goal -> episode ids of the rows' (one, shared) episode list; UserError otherwise."""
    ids: dict[str, list[str]] = {}
    for e in _longest(rows)[0]["episodes"]:
        ids.setdefault(e["goal"], []).append(e["id"])
    return ids


def episode_starts(rows: dict[str, Evaluations]) -> dict[str, np.ndarray]:
    """goal -> the start state (test trajectory) of each episode, in `episode_ids` order: the
    clusters of the report's intervals. From the records, or for an evaluation older than
    that field from its episodes.json."""
    result, path = _longest(rows)
    starts = {e["id"]: e.get("start_trajectory") for e in result["episodes"]}
    if any(v is None for v in starts.values()):
        listed = read_json(path / "episodes.json")["episodes"]
        starts = {e["id"]: e["start_trajectory"] for e in listed}
    return {g: np.asarray([starts[i] for i in ids]) for g, ids in episode_ids(rows).items()}


Errors = dict[str, dict[str, np.ndarray]]  # label -> goal -> final errors


def final_errors(rows: dict[str, Evaluations], measure: str = "final_error"
                 ) -> tuple[list[str], Errors]:
    """The goals of the rows' one shared episode list (the paper's order first) and label ->
    goal -> final errors (or another record `measure`; [seed, episode], or [episode] for a
    controller)."""
    ids = episode_ids(rows)
    goals = goal_order(ids)
    return goals, {label: {g: row.errors(g, ids[g], measure) for g in goals}
                   for label, row in rows.items()}


def ran(errors: np.ndarray) -> np.ndarray:
    """Which episodes (last axis) a row has results for in every seed."""
    return np.isfinite(errors).reshape(-1, errors.shape[-1]).all(axis=0)


def on_common(a: dict[str, np.ndarray], b: dict[str, np.ndarray],
              starts: dict[str, np.ndarray]
              ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Two rows' goal -> errors, and the episodes' starts, cut to the episodes both ran, for
    a paired difference."""
    keep = {g: ran(a[g]) & ran(b[g]) for g in a}
    return ({g: a[g][..., keep[g]] for g in a}, {g: b[g][..., keep[g]] for g in a},
            {g: starts[g][keep[g]] for g in a})


def diagnostics_of(study: Path, condition: str, result: dict[str, Any]) -> Diagnostics | None:
    """The diagnostics of the run behind one evaluation, if that run was diagnosed."""
    if not result.get("run"):
        return None
    path = study / "diagnostics" / condition / Path(result["run"]).name / "diagnostics.json"
    return Diagnostics(read_json(path)) if path.is_file() else None
