"""The pipeline's stages: each `run_<stage>` takes a config and paths and returns its artifact.

A stage reads only the previous stage's directory: nothing flows backwards
(docs/architecture.md). `run_reproduce` chains them for a whole study (`ropelab.study`), then
writes its report (`ropelab.report`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ropelab.config import Config
from ropelab.utils.errors import UserError


def run_collect(cfg: Config, out: Path, resume: bool = False) -> Path:
    """Collect a data set into `out` (see ropelab.data.collect); with `data.planner`, part of
    the training split driven by that run's planner (ropelab.plan.collect)."""
    if cfg.data.planner:
        from ropelab.plan.collect import collect_with_planner

        return collect_with_planner(cfg, Path(out), resume=resume)
    from ropelab.data.collect import collect

    return collect(cfg, Path(out), resume=resume)


def run_verify(data: Path) -> None:
    """Verify every shard; raise UserError listing the problems if any."""
    from ropelab.data.layout import read_manifest
    from ropelab.data.sim_version import describe_simulator
    from ropelab.data.verify import verify

    problems = verify(Path(data))
    if problems:
        raise UserError(f"{data}: {len(problems)} problem(s): " + "; ".join(problems))
    print(f"{data}: ok ({describe_simulator(read_manifest(Path(data)))})")


def run_show(data: Path, out: Path, samples: int = 32, seed: int = 0) -> Path:
    """Write a contact sheet of samples and goal images."""
    from ropelab.data.show import show

    return show(Path(data), Path(out), n=samples, seed=seed)


def run_doctor(profiles: tuple[str, ...] = ("demo", "quick"), overrides: list[str] | None = None,
               confirm: bool = False) -> dict:
    """Print the rendering backend, versions, a test render, the CPU and whether it runs bf16
    natively, and (after a few seconds of calibration) the `profiles`' wall time (with
    `overrides`, and the confirmation draw's stages where `confirm`)."""
    import torch

    from ropelab.sim.render import doctor
    from ropelab.utils.device import cpu_has_bf16, cpu_model, resolve_device, resolve_precision

    report = doctor()
    device = resolve_device("auto")
    report.update({
        "torch": torch.__version__, "cuda_available": torch.cuda.is_available(),
        "cpu": cpu_model(), "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "bf16_native": cpu_has_bf16() if device.type == "cpu" else torch.cuda.is_bf16_supported(),
        "autocast": str(resolve_precision("auto", device)).removeprefix("torch."),
    })
    lines = [f"bf16: {'native' if report['bf16_native'] else 'not native'} on {report['cpu']} "
             f"-> training and planning run in {report['autocast']} "
             f"({report['torch_threads']} torch threads, {report['cpu_count']} cores)"]
    if report.get("render_ok"):
        from ropelab.study import StudyPlan, resolve_profile
        from ropelab.study import estimate as est

        plans = {profile: StudyPlan(resolve_profile(profile, overrides or []))
                 for profile in profiles}  # a bad profile fails before the calibration
        cal = est.calibrate()
        report["calibration"] = est.as_dict(cal)
        flag = " --confirm" if confirm else ""
        for profile, plan in plans.items():
            stages = est.estimate(plan, cal, confirm=confirm)
            report[f"estimate_{profile}_s"] = round(sum(stages.values()))
            lines.append(f"estimate: `ropelab reproduce --profile {profile}{flag}` takes "
                         f"{est.describe(stages)} here (CPU, +-25%)")
    print(json.dumps(report, indent=2, default=str))
    print("\n".join(lines))
    return report


def run_train(cfg: Config, data: Path, out: Path, resume: bool = False,
              allow_sim_mismatch: bool = False) -> Path:
    """Train `cfg.model.method` on `data` into the run directory `out`."""
    from ropelab.train.loop import train

    return train(cfg, Path(data), Path(out), resume=resume,
                 allow_sim_mismatch=allow_sim_mismatch)


def run_eval(cfg: Config, data: Path, out: Path, run: Path | None = None,
             controller: str | None = None, episodes_file: Path | None = None,
             allow_sim_mismatch: bool = False) -> Path:
    """Evaluate a run or a controller on the paired episodes of `data`'s test split."""
    from ropelab.eval.evaluate import evaluate

    return evaluate(cfg, Path(data), Path(out), run=run, controller=controller,
                    episodes_file=episodes_file, allow_sim_mismatch=allow_sim_mismatch)


def run_diagnose(run: Path, data: Path, out: Path, options=None,
                 allow_sim_mismatch: bool = False, cache_dir: Path | None = None) -> Path:
    """Representation diagnostics of a trained run on `data` (no planner); returns `out`.
    `options`: an eval.measures.DiagnoseOptions (its defaults when None); `cache_dir`: where
    the action-ranking check's simulations are shared (default `out`)."""
    from ropelab.eval.diagnostics import diagnose

    return diagnose(Path(run), Path(data), Path(out), options,
                    allow_sim_mismatch=allow_sim_mismatch, cache_dir=cache_dir)


def run_plan(cfg: Config, run: Path, goal: str, start: str, out: Path,
             allow_sim_mismatch: bool = False) -> Path:
    """Plan one episode toward `goal` with a trained run; write strip, GIF and errors."""
    from ropelab.plan.episode import plan_episode

    return plan_episode(cfg, Path(run), goal, start, Path(out),
                        allow_sim_mismatch=allow_sim_mismatch)


def run_reproduce(profile: str, out: Path, overrides: list[str] | None = None,
                  allow_sim_mismatch: bool = False, confirm: bool = False) -> Path:
    """Run or resume the whole study of `profile` in `out` (with `confirm`, then its
    confirmation draw on the same runs), then its report; returns report.md."""
    from ropelab.report import write_report
    from ropelab.study import run_study

    return write_report(run_study(profile, Path(out), overrides,
                                  allow_sim_mismatch=allow_sim_mismatch, confirm=confirm))


def run_report(study: Path) -> Path:
    """Regenerate a study's report from its saved evaluation files alone."""
    from ropelab.report import write_report

    return write_report(Path(study))
