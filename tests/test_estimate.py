"""Wall-time estimates: one per stage the study runs, proportional to the calibrated unit costs,
and `ropelab doctor` prints the bf16 line and the demo/quick estimates."""

from __future__ import annotations

import dataclasses
import json

import pytest

from ropelab.cli import main
from ropelab.study import StudyPlan, resolve_profile, seed_suffix
from ropelab.study.estimate import (FITTED, METHOD_RATIOS, NOMINAL, NOMINAL_ENV,
                                    ROTATION_NEGATIVE_COST, STAGE_OVERHEAD_S, Calibration,
                                    calibrate, describe, estimate)


def _calibration(**changes) -> Calibration:
    base = Calibration(reset_s=0.03, action_s=0.008, render_s=0.0006, precision="float32",
                       batch_size=128, train_step_s={"ours": 1.0},
                       plan_action_s={"ours": 0.005}, cores=2)
    return dataclasses.replace(base, **changes)


def test_one_estimate_per_stage_of_the_study():
    cfg = resolve_profile("quick")
    stages = estimate(StudyPlan(cfg), _calibration())
    methods, controllers = cfg.study.methods, cfg.study.controllers
    expected = {f"collect/{c}" for c in ("nodr", "dr")}
    expected |= {f"{kind}/{m}/{c}{seed_suffix(s, '/')}" for kind in ("train", "eval")
                 for m in methods for s in cfg.study.method_seeds(m) for c in ("nodr", "dr")}
    expected |= {f"eval/{x}/{c}" for x in controllers for c in ("nodr", "dr")}
    # quick's oracle searches K = 20 with eval.oracle_match: one matched oracle per wider K
    expected |= {f"eval/{x}/{c}" for x in StudyPlan(cfg).matched_oracles()
                 for c in ("nodr", "dr")}
    assert "train/ours/dr/seed2" in expected and "train/planet/dr/seed1" not in expected
    assert set(stages) == expected
    assert all(s > 0 for s in stages.values())


def test_training_time_scales_with_the_step_time():
    cfg = resolve_profile("demo")
    slow = estimate(StudyPlan(cfg), _calibration(train_step_s={"ours": 2.0}))
    fast = estimate(StudyPlan(cfg), _calibration())
    # train stages = steps x step time + a constant per stage: twice the step, twice the
    # variable part (the constant cancels in the difference); 1e-9 s is float rounding
    for key in ("train/ours/nodr",):
        constant = STAGE_OVERHEAD_S * FITTED["train"]
        assert slow[key] - fast[key] == pytest.approx(fast[key] - constant, rel=1e-9)
    assert slow["collect/nodr"] == pytest.approx(fast["collect/nodr"], rel=1e-12)
    # cfm is scaled from ours by its measured ratio (fp32 here)
    assert fast["train/cfm/nodr"] != pytest.approx(fast["train/ours/nodr"], rel=1e-3)


def test_describe_skips_finished_stages():
    stages = {"collect/nodr": 60.0, "train/ours/nodr": 240.0, "eval/noop/nodr": 60.0}
    assert describe(stages).startswith("about 6 min")
    assert "1 stage(s) already done" in describe(stages, {"collect/nodr"})
    assert describe(stages, set(stages)).startswith("nothing left to run")


def test_calibrate_times_this_machine(monkeypatch):
    """The real calibration (the suite runs with NOMINAL_ENV), at the smoke profile's batch
    and K so that it takes a second: every unit cost measured, none of them NOMINAL's."""
    monkeypatch.delenv(NOMINAL_ENV, raising=False)
    cfg = resolve_profile("smoke")
    cal = calibrate(cfg)
    assert cal.batch_size == cfg.train.batch_size and cal.precision in METHOD_RATIOS
    assert set(cal.train_step_s) == set(cal.plan_action_s) == {"ours"}
    timed = [cal.reset_s, cal.action_s, cal.render_s, *cal.train_step_s.values(),
             *cal.plan_action_s.values()]
    assert all(t > 0 for t in timed)
    assert cal.reset_s != NOMINAL["reset_s"] and cal.train_step_s["ours"] != NOMINAL["train_step_s"]


def test_nominal_calibration_times_nothing(monkeypatch):
    monkeypatch.setenv(NOMINAL_ENV, "1")
    cal = calibrate(methods=("ours", "planet"))
    assert (cal.reset_s, cal.action_s, cal.render_s) == (
        NOMINAL["reset_s"], NOMINAL["action_s"], NOMINAL["render_s"])
    assert cal.train_step_s == {"ours": NOMINAL["train_step_s"],
                                "planet": NOMINAL["train_step_s"]}
    assert cal.precision in METHOD_RATIOS and cal.batch_size == 128


def test_the_study_ranking_sizes_default_to_the_verbs():
    """study.ranking_* (what a study diagnoses with) default to `ropelab diagnose`'s
    defaults, so only a profile that sets them (smoke) checks other sizes."""
    from ropelab.config import Config
    from ropelab.eval.diagnostics import study_options
    from ropelab.eval.measures import DiagnoseOptions

    assert study_options(Config()) == DiagnoseOptions()
    smoke = study_options(resolve_profile("smoke"))
    assert (smoke.ranking_states, smoke.ranking_candidates) == (4, 4)


def test_diagnose_prices_the_ranking_sizes_of_the_config():
    """Smaller ranking sizes, smaller diagnose stages; the states are capped at the test
    split's intermediate frames (smoke: 4 trajectories of 3 actions, so 4)."""
    cfg = resolve_profile("demo", ["study.diagnostics=true"])
    big = estimate(StudyPlan(cfg), _calibration())["diagnose/ours/nodr"]
    cfg.study.ranking_states, cfg.study.ranking_candidates = 4, 4
    small = estimate(StudyPlan(cfg), _calibration())["diagnose/ours/nodr"]
    assert small < big
    smoke = resolve_profile("smoke", ["study.diagnostics=true", "study.methods=[cfm]",
                                      "study.dr=false"])
    capped = estimate(StudyPlan(smoke), _calibration())["diagnose/cfm/nodr"]
    smoke.study.ranking_states = 400  # more than the split holds: the same 4 states
    assert estimate(StudyPlan(smoke), _calibration())["diagnose/cfm/nodr"] == pytest.approx(
        capped, rel=1e-12)


def test_doctor_prints_bf16_and_estimates(capsys):
    assert main(["doctor"]) == 0
    out = capsys.readouterr().out
    report = json.loads(out[:out.rindex("}") + 1])
    assert isinstance(report["bf16_native"], bool) and report["torch_threads"] >= 1
    assert report["cpu"] and report["estimate_demo_s"] < report["estimate_quick_s"]
    lines = out[out.rindex("}") + 1:].strip().splitlines()
    assert lines[0].startswith("bf16: ") and "torch threads" in lines[0]
    assert any("--profile demo" in line and "min" in line for line in lines)
    assert any("--profile quick" in line for line in lines)


def test_doctor_estimates_the_profiles_it_is_given_with_their_confirmation(capsys):
    assert main(["doctor", "--profile", "benchmark", "--confirm"]) == 0
    out = capsys.readouterr().out
    report = json.loads(out[:out.rindex("}") + 1])
    assert report["estimate_benchmark_s"] > 0 and "estimate_demo_s" not in report
    assert "`ropelab reproduce --profile benchmark --confirm` takes" in out
    assert "confirm" in out[out.rindex("}") + 1:]  # the confirmation stages are priced


def test_doctor_refuses_an_unknown_profile_before_calibrating(cli):
    code, _, err = cli("doctor", "--profile", "nosuch")
    assert code != 0 and "nosuch" in err


def test_scaling_rows_cost_in_proportion_to_their_data():
    cfg = resolve_profile("scaling")
    stages = estimate(StudyPlan(cfg), _calibration())
    assert "train/ours n=32000/nodr" not in stages  # that size is train/ours/nodr itself
    constant = STAGE_OVERHEAD_S * FITTED["train"]
    small, large = stages["train/ours n=2000/nodr"], stages["train/ours n=16000/nodr"]
    # 8x the steps; the validation passes over the one shared test split do not scale, so
    # the ratio lies between 1 and 8
    assert 1 < (large - constant) / (small - constant) < 8
    assert stages["train/ours n=16000/nodr"] < stages["train/ours/nodr"]


def test_rotated_negatives_cost_their_frames():
    cfg = resolve_profile("demo")
    plain = ("model.method=ours", "model.encode_once=false")  # rotations need transitions
    cfg.study.variants = {"ours plain": plain,
                          "ours rot64": (*plain, "model.rotation_negatives=64")}
    stages = estimate(StudyPlan(cfg), _calibration())
    constant = STAGE_OVERHEAD_S * FITTED["train"]
    ratio = ((stages["train/ours rot64/nodr"] - constant)
             / (stages["train/ours plain/nodr"] - constant))
    # 64 rotated frames beside the 2 x 128 of a batch, each ROTATION_NEGATIVE_COST of one
    # (float rounding only: 1e-9)
    assert ratio == pytest.approx(1 + ROTATION_NEGATIVE_COST * 64 / 256, rel=1e-9)


def test_encode_once_costs_the_frames_it_encodes():
    cfg = resolve_profile("demo")  # its ours encodes each frame of a 10-drag window once
    cfg.study.variants = {"ours plain": ("model.method=ours", "model.encode_once=false")}
    stages = estimate(StudyPlan(cfg), _calibration())
    constant = STAGE_OVERHEAD_S * FITTED["train"]
    ratio = ((stages["train/ours/nodr"] - constant)
             / (stages["train/ours plain/nodr"] - constant))
    assert ratio == pytest.approx((1 + 1 / 10) / 2, rel=1e-9)  # 11 frames per 10 drags, not 20


def test_a_variant_that_repeats_a_training_is_not_estimated_again():
    """The study reuses a run that an earlier row trains with the same settings (it records
    no stage for the copy), so the estimate must not count that training twice: a plan-only
    variant of a variant plans, and trains nothing."""
    cfg = resolve_profile("demo")
    cfg.study.variants = {
        "ours rot64": ("model.method=ours", "model.rotation_negatives=64"),
        "ours rot64 projected": ("model.method=ours", "model.rotation_negatives=64",
                                 "plan.project_predictions=true"),
        "ours cem h3": ("model.method=ours", "plan.horizon=3", "plan.optimizer=cem")}
    stages = estimate(StudyPlan(cfg), _calibration())
    assert "train/ours rot64/nodr" in stages and "eval/ours rot64 projected/nodr" in stages
    assert "train/ours rot64 projected/nodr" not in stages
    assert "train/ours cem h3/nodr" not in stages and "eval/ours cem h3/nodr" in stages


def test_the_estimate_prices_exactly_the_plans_stages():
    """Diagnose and latent-oracle stages included; a stage that reuses a run costs nothing;
    the first diagnosis of a condition also pays the ranking check's simulations."""
    cfg = resolve_profile("beyond", ["study.latent_oracle=true",
                                     "study.controllers=[noop,oracle,oracle_sw]"])
    plan = StudyPlan(cfg)
    stages = estimate(plan, _calibration())
    assert set(stages) == {s.name for s in plan.stages if not s.reuses}
    assert "eval/ours latent_oracle/nodr" in stages and "eval/oracle_sw/nodr" in stages
    assert stages["diagnose/ours/nodr"] > stages["diagnose/ours/nodr/seed1"]
    assert stages["eval/oracle_sw/nodr"] > stages["eval/oracle/nodr"]  # it renders too


def test_a_method_it_cannot_price_is_one_clear_error():
    from ropelab.utils.errors import UserError

    with pytest.raises(UserError, match="cannot price method 'mine'"):
        _calibration().method_cost("mine")
