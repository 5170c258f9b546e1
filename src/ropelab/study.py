"""`ropelab reproduce`: the whole study as a chain of stages keyed by config hashes.

A study directory:
```
STUDY/config.yaml            the resolved profile
STUDY/stages.json            one record per finished stage: key, seconds, machine, when
STUDY/data/{nodr,dr}-KEY/    collected data sets
STUDY/runs/METHOD-{nodr,dr}-KEY/   training runs
STUDY/results/{nodr,dr}/NAME/      evaluations (results.json is the raw record of every episode)
STUDY/report.md, report.html, figures/
```
Each stage's directory name carries a hash of everything that determines its output, so editing
the profile reruns exactly the stages it affects; a stage recorded in stages.json is skipped; a
stage that was interrupted resumes (collect and train with `resume=True`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

from ropelab.config import (Config, apply_overrides, config_hash, load_profile, save_config,
                            to_dict)
from ropelab.data.storage import installed_mujoco
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json, write_json
from ropelab.utils.log import get_logger

log = get_logger("ropelab.study")

CONDITIONS = ("nodr", "dr")


def machine_line() -> str:
    """CPU model, core count and native bf16, for the wall-time table."""
    import os

    from ropelab.utils.device import cpu_has_bf16, cpu_model

    cpu = cpu_model() + (" (bf16)" if cpu_has_bf16() else " (fp32 only)")
    try:
        import torch

        if torch.cuda.is_available():
            cpu += f" + {torch.cuda.get_device_name(0)}"
    except ImportError:
        pass
    return f"{cpu}, {os.cpu_count()} cores"


def seed_suffix(seed: int, sep: str) -> str:
    """"" for training seed 0 (stage and directory names as in a one-seed study), else
    `sep` + "seed<N>"."""
    return f"{sep}seed{seed}" if seed else ""


class Study:
    """Runs and records the stages of one study directory."""

    def __init__(self, cfg: Config, out: Path, allow_sim_mismatch: bool = False) -> None:
        self.cfg = cfg
        self.out = Path(out)
        self.allow_sim_mismatch = allow_sim_mismatch
        self.records_path = self.out / "stages.json"
        self.records: dict[str, dict] = (read_json(self.records_path)
                                         if self.records_path.exists() else {})

    # ---- bookkeeping ------------------------------------------------------------------
    def stage(self, name: str, path: Path, fn: Callable[[bool], object]) -> Path:
        """Run `fn(resume)` unless stage `name` (whose output is `path`) is already recorded,
        or another recorded stage made the same `path` (a variant that trains exactly as its
        method does reuses that run)."""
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
        self.records[name] = {"path": str(path.relative_to(self.out)),
                              "seconds": round(time.time() - t0, 1),
                              "machine": machine_line(),
                              "finished": time.strftime("%Y-%m-%d %H:%M:%S")}
        write_json(self.records_path, self.records)
        return path

    # ---- the stages ---------------------------------------------------------------------
    def data_cfg(self, condition: str) -> Config:
        """The config a condition's data set is collected with."""
        return dataclasses.replace(self.cfg, data=dataclasses.replace(self.cfg.data,
                                                                       dr=condition == "dr"))

    def collect_path(self, condition: str) -> Path:
        """Where the condition's data set lives: named by a hash of what decides its bytes.

        The MuJoCo release is part of the key: an upgraded install collects anew (and so
        retrains and re-evaluates, since those keys include the data directory's name).
        """
        cfg = self.data_cfg(condition)
        key = config_hash(cfg.sim, cfg.data, cfg.randomization if cfg.data.dr else None,
                          installed_mujoco())
        return self.out / "data" / f"{condition}-{key}"

    def collect(self, condition: str) -> Path:
        """Collect the condition's data set."""
        from ropelab.data.collect import collect

        cfg, path = self.data_cfg(condition), self.collect_path(condition)
        return self.stage(f"collect/{condition}", path,
                          lambda resume: collect(cfg, path, resume=resume))

    def train(self, method: str, condition: str, data: Path, seed: int = 0,
              base: Config | None = None, label: str | None = None) -> Path:
        """Train `method` with training seed `seed` on the condition's data set (with the
        settings of `base`, a variant's config, when given; `label` names its stage)."""
        from ropelab.train.loop import train

        base = base or self.cfg
        cfg = dataclasses.replace(self.data_cfg(condition), model=base.method_config(method),
                                  train=dataclasses.replace(base.train, seed=seed))
        key = config_hash(cfg.model, cfg.train, data.name)
        path = self.out / "runs" / f"{method}{seed_suffix(seed, '-')}-{condition}-{key}"
        name = f"train/{label or method}/{condition}{seed_suffix(seed, '/')}"
        return self.stage(name, path,
                          lambda resume: train(cfg, data, path, resume=resume,
                                               allow_sim_mismatch=self.allow_sim_mismatch))

    def evaluate(self, name: str, condition: str, data: Path, run: Path | None = None,
                 controller: str | None = None, episodes: Path | None = None,
                 seed: int = 0, base: Config | None = None) -> Path:
        """Evaluate a run (of training seed `seed`) or a controller on the condition's paired
        episodes, planning with `base`'s plan settings (a variant's) when given."""
        from ropelab.eval.evaluate import evaluate
        from ropelab.plan.controllers import ORACLES

        base = base or self.cfg
        cfg = dataclasses.replace(self.cfg, plan=base.plan, eval=dataclasses.replace(
            self.cfg.eval, dr=condition == "dr"))
        # oracle_episodes only changes what an oracle controller runs: out of the other keys
        eval_key = (cfg.eval if controller in ORACLES
                    else dataclasses.replace(cfg.eval, oracle_episodes=0))
        key = config_hash(eval_key, cfg.plan, data.name, run.name if run else controller)
        slug = name.replace(" ", "_")
        path = self.out / "results" / condition / f"{slug}{seed_suffix(seed, '-')}-{key}"
        return self.stage(f"eval/{name}/{condition}{seed_suffix(seed, '/')}", path,
                          lambda resume: evaluate(cfg, data, path, run=run,
                                                  controller=controller, episodes_file=episodes,
                                                  allow_sim_mismatch=self.allow_sim_mismatch,
                                                  label=name))

    def variants(self) -> dict[str, Config]:
        """label -> the config of each `study.variants` and `study.scaling` row (UserError for
        a bad one)."""
        out = {}
        for label, overrides in self.cfg.study_variants().items():
            if label in self.cfg.study.methods or label in self.cfg.study.controllers:
                raise UserError(f"study.variants: {label!r} is already a method or controller")
            if not any(o.startswith("model.method=") for o in overrides):
                raise UserError(f"study.variants.{label}: name its method with model.method=NAME")
            out[label] = apply_overrides(self.cfg, list(overrides))
            out[label].method_config(out[label].model.method)
        return out

    def diagnose(self, label: str, condition: str, data: Path, run: Path, seed: int) -> Path:
        """Representation diagnostics of a run (eval.diagnostics): no planner involved. Named
        by the run, so a variant that reuses a run reuses its diagnostics."""
        from ropelab.eval.diagnostics import diagnose

        path = self.out / "diagnostics" / condition / run.name
        return self.stage(f"diagnose/{label}/{condition}{seed_suffix(seed, '/')}", path,
                          lambda resume: diagnose(run, data, path,
                                                  allow_sim_mismatch=self.allow_sim_mismatch))

    def run(self) -> Path:
        """Every stage of the study, then the report."""
        from ropelab.study_report import write_report

        for method in self.cfg.study.methods:  # an unknown name fails before any stage runs
            self.cfg.method_config(method)
        variants = self.variants()
        self.out.mkdir(parents=True, exist_ok=True)
        save_config(self.cfg, self.out / "config.yaml")
        conditions = CONDITIONS if self.cfg.study.dr else CONDITIONS[:1]
        # Row order: the scaling rows (smallest first, so an interrupted scaling study has
        # its cheap sizes done), the methods, the other variants; each trained, then evaluated.
        scaling = set(self.cfg.scaling_variants())
        order = ([label for label in variants if label in scaling] + list(self.cfg.study.methods)
                 + [label for label in variants if label not in scaling])
        for condition in conditions:
            data = self.collect(condition)
            # The first evaluation (a cheap controller) writes the episode list; every other
            # method and controller reuses that exact file: a paired comparison.
            first, *rest = (["noop"] + [c for c in self.cfg.study.controllers if c != "noop"])
            first_dir = self.evaluate(first, condition, data, controller=first)
            episodes = first_dir / "episodes.json"
            for c in rest:
                self.evaluate(c, condition, data, controller=c, episodes=episodes)
            for label in order:
                vcfg = variants.get(label)
                for s in self.cfg.study.method_seeds(label):
                    run = (self.train(vcfg.model.method, condition, data, s, vcfg, label)
                           if vcfg else self.train(label, condition, data, s))
                    self.evaluate(label, condition, data, run=run, episodes=episodes, seed=s,
                                  base=vcfg)
                    if self.cfg.study.diagnostics:
                        self.diagnose(label, condition, data, run, s)
        return write_report(self.out)


def resolve_profile(profile: str, overrides: list[str] | None = None) -> Config:
    """A profile (name in configs/ or a YAML path) with `section.field=value` overrides."""
    return apply_overrides(load_profile(profile), list(overrides or []))


def reproduce(profile: str, out: Path, overrides: list[str] | None = None,
              allow_sim_mismatch: bool = False) -> Path:
    """Run (or resume) the study of `profile` in `out`; returns the report path."""
    cfg = resolve_profile(profile, overrides)
    out = Path(out)
    saved = out / "config.yaml"
    if saved.exists():
        from ropelab.config import load_config

        if to_dict(load_config(saved)) != to_dict(cfg):
            log.info(f"{saved}: profile changed since the last run; stages it affects will rerun")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} exists and is not a directory")
    study = Study(cfg, out, allow_sim_mismatch)
    print_estimate(study)
    return study.run()


def print_estimate(study: Study) -> None:
    """Log how long the stages still to run will take here (a few seconds of calibration)."""
    from ropelab import estimate as est

    if study.cfg.train.device == "cuda" or (study.cfg.train.device == "auto"
                                            and _cuda_available()):
        return  # the calibration times CPU steps; on a GPU it would mislead
    stages = est.estimate(study.cfg, est.calibrate(study.cfg))
    log.info(f"estimate: {est.describe(stages, set(study.records))} on {machine_line()}")


def _cuda_available() -> bool:
    import torch

    return torch.cuda.is_available()
