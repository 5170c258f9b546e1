"""`ropelab eval`: run a trained model (MPC) or a reference controller on the paired episodes.

Writes into `out`:
- `episodes.json`: the episode list that was run (a copy when `--episodes-file` was given),
- `results.json`: config, who ran (method + run path, or controller), the episode digest, DR
  facts (episodes under DR? at which randomization level? model trained with DR? test split
  collected with DR?), per-goal summaries and every episode's record (errors after actions
  0..A, actions, IoU, XOR),
- `episodes.csv` (one row per episode: the final geom error, IoU, XOR, seconds, the error
  after every action, the final chamfer distance and success at each `EvalConfig` threshold),
  `summary.csv` (per goal: n, mean, s.e., 95% CI of the final geom error, mean IoU and XOR,
  mean chamfer distance, success rates), `table.md` (paper layout), `curves.png`,
- `frames/<goal>.npy`: every frame of each goal's first episode (for the Figure-5 grid) and
  `examples/<goal>.png`: that episode as a strip with the actions drawn and the goal.

Episodes: generated from `cfg.eval` and the data set's test split, unless `episodes_file` is
given, in which case that list is run as is (its goals and counts win over `cfg.eval`). The
oracle is expensive, so its records are cached per episode digest and the config fields its
registry entry names (`depends_on`: for the oracle its K and the actions) in `oracle_cache/`
beside the episode file (or in `out`); `eval.oracle_candidates` 0 is `plan.candidates`; with
`eval.oracle_episodes` N the oracle controllers run only the first N episodes of each goal
(`results.json` keeps the full list's digest, so the rows still pair, and its eval config
names N).
"""

from __future__ import annotations

import csv
import dataclasses
import io
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.config import Config, RandomizationConfig, config_hash, to_dict
from ropelab.data.layout import MANIFEST
from ropelab.data.sim_version import check_dataset_simulator
from ropelab.eval.results import (RESULTS_FORMAT, error_curves, load_summary,
                                  summarize_records)
from ropelab.eval.episodes import EpisodeSet, load_episodes, make_episode_set, save_episodes
from ropelab.eval.figures import curves_by_goal
from ropelab.eval.rollout import rollout
from ropelab.eval.shape import chamfer_distance, succeeded, success_column
from ropelab.eval.tables import markdown_table
from ropelab.plan.controllers import CONTROLLERS
from ropelab.sim.draw import save_png, strip
from ropelab.sim.randomize import segmented_picks
from ropelab.task import goal_order
from ropelab.train.checkpoint import load_checkpoint, resolve
from ropelab.train.rundir import check_run_simulator
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write, read_json, write_json



def _check_who(run: Path | None, controller: str | None) -> None:
    """A run (MPC), a controller, or a controller that scores with a run; UserError else."""
    needs_run = controller is not None and CONTROLLERS.get(controller).meta.get("needs_run")
    if run is None and controller is None:
        raise UserError("give --run RUN, --controller NAME, or both for a controller that "
                        "scores with a trained model")
    if needs_run and run is None:
        raise UserError(f"controller {controller!r} scores with a trained model: give --run")
    if run is not None and controller is not None and not needs_run:
        raise UserError(f"controller {controller!r} plans without a model: drop --run, or "
                        "drop --controller to plan with the run's model")
    if run is not None:
        resolve(Path(run))


def run_facts(run: Path) -> dict[str, Any]:
    """Method name and settings, training seed, whether the run was trained on a DR data set
    and at which randomization level (None if unknown).

    The method and its settings come from the checkpoint, the seed from run.json; DR and the
    randomization level from the manifest of the data set that run.json's `data_dir` names
    (`config.data.dr`, `config.randomization.level`), when that data set is still readable.
    """
    path = resolve(run)
    ckpt = load_checkpoint(path)
    method = ckpt["method"]
    dr = None
    run_json = Path(run) / "run.json"
    run_info = read_json(run_json) if run_json.is_file() else {}
    data_dir = run_info.get("data_dir")
    manifest = Path(data_dir) / MANIFEST if data_dir else None
    level = None
    if manifest is not None and manifest.is_file():
        config = read_json(manifest)["config"]
        dr = bool(config["data"]["dr"])
        level = _trained_level(config, dr)
    return {"method": method, "checkpoint": path.stem, "trained_with_dr": dr,
            "trained_level": level,
            "data_dir": data_dir, "train_seed": run_info.get("seeds", {}).get("train"),
            "method_config": ckpt.get("model_config")}


def _trained_level(config: dict[str, Any], dr: bool) -> str:
    """The randomization level a data set's manifest config was collected at (a manifest from
    before `randomization.level` counts as `none`, as such a collection was)."""
    level = config.get("randomization", {}).get("level", "none")
    applied = RandomizationConfig(level=level).applied(dr)
    return applied.level if applied is not None else "none"


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    with atomic_write(path, "w") as f:
        f.write(buf.getvalue())


def _setting(cfg: Config, fields: str | tuple[str, ...]) -> Any:
    """The value of a dotted config field ("eval.oracle_candidates"), or a list of them."""
    if isinstance(fields, tuple):
        return [_setting(cfg, f) for f in fields]
    section, name = fields.split(".", 1)
    return getattr(getattr(cfg, section), name)


def cache_key(cfg: Config, eset: EpisodeSet, controller: str) -> str:
    """What a run-free controller's records depend on, hashed: the episode list and the fields
    its registry entry names (`depends_on`), else every plan and eval field."""
    fields = CONTROLLERS.get(controller).meta.get("depends_on")
    settings = ({k: _setting(cfg, f) for k, f in fields.items()} if fields is not None
                else {"plan": to_dict(cfg.plan), "eval": to_dict(cfg.eval)})
    return config_hash({"digest": eset.digest, **settings})


def _oracle_records(cfg: Config, eset: EpisodeSet, cache_dir: Path, keep: set[str],
                    progress: bool, name: str = "oracle") -> list[dict[str, Any]]:
    key = cache_key(cfg, eset, name)
    records_path = cache_dir / f"{name}-{key}.json"
    frames_path = cache_dir / f"{name}-{key}-frames.npz"
    if records_path.is_file() and frames_path.is_file():
        records = read_json(records_path)
        with np.load(frames_path) as frames:
            for r in records:
                r["frames"] = frames[r["id"].replace("/", "_")] if r["id"] in keep else None
        return records
    records = rollout(name, eset, cfg.plan, cfg.eval, progress=progress, keep_frames=keep)
    write_json(records_path, [{k: v for k, v in r.items() if k != "frames"} for r in records])
    with atomic_write(frames_path) as f:
        np.savez(f, **{r["id"].replace("/", "_"): r["frames"] for r in records
                       if r["frames"] is not None})
    return records


def evaluate(cfg: Config, data: Path, out: Path, run: Path | None = None,
             controller: str | None = None, episodes_file: Path | None = None,
             progress: bool = True, allow_sim_mismatch: bool = False,
             label: str | None = None) -> Path:
    """Evaluate `run` (MPC with its model) or `controller` on paired episodes; returns `out`.

    `label` names the row in tables (default: the method or controller name); the study
    passes a variant's label, e.g. "ours cem h3"."""
    _check_who(run, controller)
    if cfg.eval.oracle_episodes < 0:
        raise UserError(f"eval.oracle_episodes must be >= 0 (0 = every episode), got "
                        f"{cfg.eval.oracle_episodes}")
    check_dataset_simulator(Path(data), allow_sim_mismatch)
    if run is not None:
        check_run_simulator(Path(run), allow_sim_mismatch)
    out = Path(out)
    if episodes_file is not None:
        eset = load_episodes(Path(episodes_file))
    else:
        eset = make_episode_set(Path(data), cfg.eval, randomization=cfg.randomization)
    out.mkdir(parents=True, exist_ok=True)
    save_episodes(out / "episodes.json", eset)
    by_goal = eset.by_goal()
    keep = {eps[0].id for eps in by_goal.values()}

    facts = run_facts(Path(run)) if run is not None else {
        "method": None, "checkpoint": None, "trained_with_dr": None, "trained_level": None,
        "data_dir": None, "train_seed": None, "method_config": None}
    label = label or controller or facts["method"]
    cfg = dataclasses.replace(cfg, eval=dataclasses.replace(
        cfg.eval, oracle_candidates=cfg.eval.oracle_k(cfg.plan.candidates)))
    # a true-simulator search runs the first eval.oracle_episodes of each goal; without a
    # model its records depend on the episodes alone, so they are cached beside them
    oracle = controller is not None and CONTROLLERS.get(controller).meta.get("oracle", False)
    eset_run = eset.head(cfg.eval.oracle_episodes) if oracle else eset
    if oracle and run is None:
        cache = (Path(episodes_file).parent if episodes_file else out) / "oracle_cache"
        records = _oracle_records(cfg, eset_run, cache, keep, progress, controller)
    else:
        records = rollout(controller, eset_run, cfg.plan, cfg.eval,
                          run=Path(run).resolve() if run is not None else None,
                          device=cfg.train.device, keep_frames=keep, progress=progress)

    by_id = {e.id: e for e in eset.episodes}
    for r in records:  # measures of the final state beside the rollout's own
        episode = by_id[r["id"]]
        r["final_chamfer"] = chamfer_distance(np.asarray(r["final_links"]), episode.goal_links)
        r["start_trajectory"] = episode.start_trajectory
    summary = summarize_records(records, eset.sim.n_links, cfg.eval.success_thresholds_mm())
    _write_outputs(out, cfg, eset, records, summary, label, run, controller, facts)
    return out


def episodes_level(eset: EpisodeSet) -> str:
    """The randomization level the episodes ran under (RANDOMIZATION_LEVELS): hard where
    their DR draws are the hard visuals' (picks then come from the rope's segmentation,
    sim.randomize), dr for any other draw, else none."""
    draws = [e.dr for e in eset.episodes if e.dr is not None]
    if any(segmented_picks(d) for d in draws):
        return "hard"
    return "dr" if draws else "none"


def _write_outputs(out: Path, cfg: Config, eset: EpisodeSet, records: list[dict[str, Any]],
                   summary: dict[str, dict[str, Any]], label: str, run: Path | None,
                   controller: str | None, facts: dict[str, Any]) -> None:
    episodes_dr = any(e.dr is not None for e in eset.episodes)
    level = episodes_level(eset)
    frames_dir, examples_dir = out / "frames", out / "examples"
    by_id = {e.id: e for e in eset.episodes}
    for r in records:
        if r["frames"] is None:
            continue
        with atomic_write(frames_dir / f"{r['goal']}.npy") as f:
            np.save(f, r["frames"])
        episode = by_id[r["id"]]
        save_png(strip(r["frames"], r["actions"], eset.sim, episode.goal_image, size=96),
                 examples_dir / f"{r['goal']}.png")
    results = {
        "format": RESULTS_FORMAT, "label": label,
        "kind": "model" if run is not None else "controller",
        "method": facts["method"], "controller": controller,
        "run": str(Path(run).resolve()) if run is not None else None,
        "checkpoint": facts["checkpoint"],
        "train_seed": facts["train_seed"], "method_config": facts["method_config"],
        "episodes_digest": eset.digest, "episodes_file": str((out / "episodes.json").resolve()),
        "dr": {"episodes_under_dr": episodes_dr, "model_trained_with_dr": facts["trained_with_dr"],
               "test_split_dr": eset.meta.get("test_split_dr"), "episodes_level": level,
               "model_trained_level": facts["trained_level"]},
        "config": {"plan": to_dict(cfg.plan), "eval": to_dict(cfg.eval),
                   "sim": to_dict(eset.sim)},
        "episodes_meta": eset.meta,  # how the list was drawn (its eval config wins)
        "summary": summary,
        "frames": {r["goal"]: f"frames/{r['goal']}.npy" for r in records
                   if r["frames"] is not None},
        "episodes": [{k: v for k, v in r.items() if k != "frames"} for r in records],
    }
    write_json(out / "results.json", results)
    n_actions = max(len(r["errors"]) for r in records)
    thresholds = cfg.eval.success_thresholds_mm()
    successes = [success_column(t) for t in thresholds]
    n_links = eset.sim.n_links
    _write_csv(out / "episodes.csv",
               ["id", "goal", "index", "final_error", "iou", "xor", "seconds",
                *[f"error_{t}" for t in range(n_actions)], "final_chamfer", *successes],
               [[r["id"], r["goal"], r["index"], f"{r['final_error']:.6f}", f"{r['iou']:.6f}",
                 r["xor"], f"{r['seconds']:.3f}", *[f"{e:.6f}" for e in r["errors"]],
                 f"{r['final_chamfer']:.6f}",
                 *[int(succeeded(r["final_error"], n_links, t)) for t in thresholds]]
                for r in records])
    columns = ("mean", "se", "ci95", "low", "high", "start_mean", "iou_mean", "xor_mean",
               "chamfer_mean", *successes)
    _write_csv(out / "summary.csv", ["goal", "n", *columns],
               [[g, s["n"], *(f"{s[k]:.6f}" for k in columns)] for g, s in summary.items()])
    table = markdown_table({label: {g: load_summary(s) for g, s in summary.items()}},
                           goals=goal_order(summary))
    with atomic_write(out / "table.md", "w") as f:
        f.write(f"# {label}\n\n{table}")
    curves_by_goal(error_curves(records), out / "curves.png",
                   title=f"{label}: geom error vs action (mean, 95% CI)")
