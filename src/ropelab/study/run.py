"""`ropelab reproduce`: execute a study plan's stages in a study directory, resumably.

A study directory holds `config.yaml` (the resolved profile), `stages.json` (one record per
finished stage: its path, seconds, machine, when) and the stage directories that
`study.plan` names. A stage recorded in stages.json is skipped; so is one whose directory
another recorded stage made (a variant that trains exactly as its method does reuses that
run); a stage that was interrupted resumes (collect and train with `resume=True`). The
report (`ropelab.report`) is written from the saved files afterwards. With `confirm` the
plan's confirmation stages run after its own (`StudyPlan.confirm_stages`): the trained runs
are the recorded ones, so a finished study only draws the confirmation episodes and
evaluates on them.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from pathlib import Path

from ropelab.config import Config, apply_overrides, load_config, load_profile, save_config
from ropelab.config import to_dict
from ropelab.study.plan import Stage, StudyPlan
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json, write_json
from ropelab.utils.log import get_logger

log = get_logger("ropelab.study")


def machine_line() -> str:
    """CPU model, core count and native bf16, for the wall-time table."""
    from ropelab.utils.device import cpu_has_bf16, cpu_model

    cpu = cpu_model() + (" (bf16)" if cpu_has_bf16() else " (fp32 only)")
    try:
        import torch

        if torch.cuda.is_available():
            cpu += f" + {torch.cuda.get_device_name(0)}"
    except ImportError:
        pass
    return f"{cpu}, {os.cpu_count()} cores"


class Study:
    """Runs and records the stages of one study directory."""

    def __init__(self, cfg: Config, out: Path, allow_sim_mismatch: bool = False,
                 confirm: bool = False) -> None:
        self.cfg = cfg
        self.plan = StudyPlan(cfg)
        self.plan.stages  # resolves every row: a bad name fails before any stage runs
        self.confirm = confirm
        if confirm:  # a bad study.confirm_rows or a too small confirm split fails here too
            self.plan.confirm_stages
            _check_confirm_split(cfg, self.plan)
        self.out = Path(out)
        self.allow_sim_mismatch = allow_sim_mismatch
        self.records_path = self.out / "stages.json"
        self.records: dict[str, dict] = (read_json(self.records_path)
                                         if self.records_path.exists() else {})

    def stage(self, name: str, path: Path, fn: Callable[[bool], object]) -> Path:
        """Run `fn(resume)` unless stage `name` (whose output is `path`) is already recorded,
        or another recorded stage made the same `path`."""
        if name in self.records and path.exists():
            log.info(f"skip {name} (done in {self.records[name]['seconds']:.0f} s)")
            return path
        rel = str(path.relative_to(self.out))
        same = next((n for n, r in self.records.items() if r["path"] == rel), None)
        if same is not None and path.exists():
            log.info(f"skip {name}: the same as {same}")
            return path
        resume = path.exists()
        log.info(f"{'resume' if resume else 'run'} {name}")
        t0 = time.time()
        fn(resume)
        self.records[name] = {"path": rel, "seconds": round(time.time() - t0, 1),
                              "machine": machine_line(),
                              "finished": time.strftime("%Y-%m-%d %H:%M:%S")}
        write_json(self.records_path, self.records)
        return path

    def execute(self, s: Stage) -> Path:
        """Run one planned stage (or skip it, see `stage`)."""
        out, data = self.out / s.path, self.out / s.data
        allow = self.allow_sim_mismatch
        if s.kind == "collect":
            from ropelab.data.collect import collect
            from ropelab.plan.collect import collect_with_planner

            cfg, fn = s.cfg, collect
            if cfg.data.planner:  # the plan names the planner's run inside the study
                cfg = dataclasses.replace(cfg, data=dataclasses.replace(
                    cfg.data, planner=str(self.out / cfg.data.planner)))
                fn = collect_with_planner
            return self.stage(s.name, out, lambda resume: fn(cfg, out, resume=resume))
        if s.kind == "train":
            from ropelab.train.loop import train

            return self.stage(s.name, out, lambda resume: train(
                s.cfg, data, out, resume=resume, allow_sim_mismatch=allow))
        if s.kind == "eval":
            from ropelab.eval.evaluate import evaluate

            return self.stage(s.name, out, lambda resume: evaluate(
                s.cfg, data, out, run=self.out / s.run if s.run else None,
                controller=s.controller or None,
                episodes_file=self.out / s.episodes if s.episodes else None,
                allow_sim_mismatch=allow, label=s.label))
        if s.kind == "episodes":
            return self.stage(s.name, out, lambda resume: _draw_confirmation(s.cfg, data, out))
        if s.kind == "diagnose":
            from ropelab.eval.diagnostics import diagnose, study_options

            return self.stage(s.name, out, lambda resume: diagnose(
                self.out / s.run, data, out, study_options(s.cfg), allow_sim_mismatch=allow,
                cache_dir=out.parent / "ranking"))  # shared by the condition's runs
        raise ValueError(f"unknown stage kind {s.kind!r}")

    def run(self) -> Path:
        """Every stage of the plan, in order (then the confirmation's, with `confirm`);
        returns the study directory."""
        self.out.mkdir(parents=True, exist_ok=True)
        save_config(self.cfg, self.out / "config.yaml")
        for s in self.plan.stages + (self.plan.confirm_stages if self.confirm else []):
            self.execute(s)
        return self.out


def _check_confirm_split(cfg: Config, plan: StudyPlan) -> None:
    """UserError unless the data sets hold a start for every confirmation episode of the
    named goals, and one per goal of every other goal set (whose draw takes as many episodes
    per goal as the split holds: `StudyPlan.confirm_episodes`)."""
    goals, episodes = len(cfg.eval.goals), cfg.eval.episodes
    if cfg.data.confirm_trajectories < goals * episodes:
        raise UserError(f"--confirm gives each of {goals} goals x {episodes} episodes a start "
                        f"of its own: set data.confirm_trajectories >= {goals * episodes} "
                        f"(it is {cfg.data.confirm_trajectories}), e.g. --set "
                        f"data.confirm_trajectories={goals * episodes}")
    for goal_set in plan.goal_sets[1:]:
        if plan.confirm_episodes(goal_set) < 1:
            n = len(plan.goals_of(goal_set))
            raise UserError(f"--confirm toward the {n} goals of {goal_set!r} needs "
                            f"data.confirm_trajectories >= {n} (it is "
                            f"{cfg.data.confirm_trajectories})")


def _draw_confirmation(cfg: Config, data: Path, out: Path) -> Path:
    """Write the confirmation draw's episodes.json for `cfg.eval` from `data`'s confirm
    split into `out`."""
    from ropelab.eval.episodes import CONFIRMATION, make_episode_set, save_episodes

    eset = make_episode_set(data, cfg.eval, randomization=cfg.randomization, draw=CONFIRMATION)
    return save_episodes(out / "episodes.json", eset)


def resolve_profile(profile: str, overrides: list[str] | None = None) -> Config:
    """A profile (a built-in name or a YAML path) with `section.field=value` overrides."""
    return apply_overrides(load_profile(profile), list(overrides or []))


def run_study(profile: str, out: Path, overrides: list[str] | None = None,
              allow_sim_mismatch: bool = False, confirm: bool = False) -> Path:
    """Run (or resume) the study of `profile` in `out`, with `confirm` also its confirmation
    draw; returns the study directory."""
    cfg = resolve_profile(profile, overrides)
    out = Path(out)
    saved = out / "config.yaml"
    if saved.exists() and to_dict(load_config(saved)) != to_dict(cfg):
        log.info(f"{saved}: profile changed since the last run; stages it affects will rerun")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} exists and is not a directory")
    study = Study(cfg, out, allow_sim_mismatch, confirm)
    print_estimate(study)
    return study.run()


def print_estimate(study: Study) -> None:
    """Log how long the stages still to run will take here (a few seconds of calibration)."""
    from ropelab.study import estimate as est

    if study.cfg.train.device == "cuda" or (study.cfg.train.device == "auto"
                                            and _cuda_available()):
        return  # the calibration times CPU steps; on a GPU it would mislead
    cal = est.calibrate(study.cfg, methods=("ours", *est.unpriced_methods(study.plan)))
    stages = est.estimate(study.plan, cal, confirm=study.confirm)
    log.info(f"estimate: {est.describe(stages, set(study.records))} on {machine_line()}")


def _cuda_available() -> bool:
    import torch

    return torch.cuda.is_available()
