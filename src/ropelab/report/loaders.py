"""Typed views of a study directory's saved files: the evaluations behind each table row,
their final errors on the one shared episode list, and each run's diagnostics."""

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

    def errors(self, goal: str, ids: list[str]) -> np.ndarray:
        """Final geom errors [seed, episode] of a model (or [episode] of a controller), in the
        order of `ids`; nan for an episode the row did not run (an oracle on a subset,
        `eval.oracle_episodes`)."""
        rows = []
        for r in self.results:
            by_id = {e["id"]: e["final_error"] for e in r["episodes"] if e["goal"] == goal}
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


def episode_ids(rows: dict[str, Evaluations]) -> dict[str, list[str]]:
    """goal -> episode ids of the rows' (one, shared) episode list; UserError otherwise."""
    digests = {r["episodes_digest"] for row in rows.values() for r in row.results}
    if len(digests) > 1:
        raise UserError(f"the results of one table ran on {len(digests)} different episode "
                        "lists; rerun them with the same --episodes-file")
    # the longest result: an oracle may have run a sub-list only (eval.oracle_episodes)
    longest = max((r for row in rows.values() for r in row.results),
                  key=lambda r: len(r["episodes"]))
    ids: dict[str, list[str]] = {}
    for e in longest["episodes"]:
        ids.setdefault(e["goal"], []).append(e["id"])
    return ids


Errors = dict[str, dict[str, np.ndarray]]  # label -> goal -> final errors


def final_errors(rows: dict[str, Evaluations]) -> tuple[list[str], Errors]:
    """The goals of the rows' one shared episode list (the paper's order first) and label ->
    goal -> final errors ([seed, episode], or [episode] for a controller)."""
    ids = episode_ids(rows)
    goals = goal_order(ids)
    return goals, {label: {g: row.errors(g, ids[g]) for g in goals}
                   for label, row in rows.items()}


def ran(errors: np.ndarray) -> np.ndarray:
    """Which episodes (last axis) a row has results for in every seed."""
    return np.isfinite(errors).reshape(-1, errors.shape[-1]).all(axis=0)


def on_common(a: dict[str, np.ndarray], b: dict[str, np.ndarray]
              ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Two rows' goal -> errors cut to the episodes both ran, for a paired difference."""
    keep = {g: ran(a[g]) & ran(b[g]) for g in a}
    return ({g: a[g][..., keep[g]] for g in a}, {g: b[g][..., keep[g]] for g in a})


def diagnostics_of(study: Path, condition: str, result: dict[str, Any]) -> Diagnostics | None:
    """The diagnostics of the run behind one evaluation, if that run was diagnosed."""
    if not result.get("run"):
        return None
    path = study / "diagnostics" / condition / Path(result["run"]).name / "diagnostics.json"
    return Diagnostics(read_json(path)) if path.is_file() else None
