"""ropelab's command line: parse and dispatch only; every verb calls one `stages.run_*`.

Configuration precedence, lowest to highest: dataclass defaults < `--config FILE` (a profile or
a run's config.yaml) < `--set section.field=value` < the verb's explicit flags.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, get_type_hints

from ropelab.utils.errors import UserError

VERBS = "collect, verify, show, doctor, train, eval, diagnose, plan, reproduce, report"


TERMS_EPILOG = "model.terms"  # train's epilog: `_TermsHelp` writes the registered terms there


class _TermsHelp(argparse.HelpFormatter):
    """Help as usual, but the epilog `TERMS_EPILOG` becomes the registered terms, one line
    each, unwrapped; listed only when help is shown, so other commands import no term."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text != TERMS_EPILOG:
            return super()._fill_text(text, width, indent)
        from ropelab.config.terms import term_help

        return "\n".join(indent + line for line in term_help().splitlines())


class _Parser(argparse.ArgumentParser):
    """argparse with bad-usage errors as one stderr line (exit 2), pointing at --help."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _sim_mismatch_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-sim-mismatch", action="store_true",
                   help="use a data set or run made under another MuJoCo release than the "
                   "installed one (a warning instead of an error; results then mix two physics)")


def _positive(kind: type = int) -> Callable[[str], int | float]:
    def parse(text: str) -> int | float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        return value

    return parse


def _non_negative(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


SWITCH: dict[str, Any] = {"action": "store_true", "default": None}  # a bool field set to true
# verb -> its flags that set one config field: (flag, section.field, argparse keywords). The
# help of each is the field's comment in ropelab.config, so flag and config document it once.
CONFIG_FLAGS: dict[str, list[tuple[str, str, dict[str, Any]]]] = {
    "collect": [
        ("--trajectories", "data.trajectories", {"type": _positive()}),
        ("--length", "data.length", {"type": _positive()}),
        ("--test-trajectories", "data.test_trajectories", {"type": _non_negative}),
        ("--shard-trajectories", "data.shard_trajectories", {"type": _positive()}),
        ("--workers", "data.workers", {"type": _non_negative}),
        ("--seed", "data.seed", {"type": int}),
        ("--dr", "data.dr", SWITCH),
        ("--branches", "data.branches", {"type": _positive(), "metavar": "B"}),
        ("--branch-small", "data.branch_small", {"type": float, "metavar": "SHARE"}),
        ("--planner", "data.planner", {"metavar": "RUN"}),
        ("--planner-trajectories", "data.planner_trajectories",
         {"type": _non_negative, "metavar": "N"}),
        ("--planner-epsilon", "data.planner_epsilon", {"type": float, "metavar": "SHARE"}),
    ],
    "train": [
        ("--method", "model.method", {}),
        ("--epochs", "train.epochs", {"type": _positive()}),
        ("--batch-size", "train.batch_size", {"type": _positive()}),
        ("--lr", "train.lr", {"type": _positive(float)}),
        ("--seed", "train.seed", {"type": int}),
        ("--device", "train.device", {"choices": ["auto", "cpu", "cuda"]}),
        ("--precision", "train.precision", {"choices": ["auto", "fp32", "bf16"]}),
        ("--compile", "train.compile", SWITCH),
        ("--max-steps-per-epoch", "train.max_steps_per_epoch", {"type": _non_negative}),
    ],
    "eval": [
        ("--goals", "eval.goals", {}),
        ("--episodes", "eval.episodes", {"type": _positive()}),
        ("--seed", "eval.seed", {"type": int}),
        ("--workers", "eval.workers", {"type": _non_negative}),
        ("--candidates", "plan.candidates", {"type": _positive()}),
        ("--oracle-candidates", "eval.oracle_candidates", {"type": _positive()}),
        ("--actions", "plan.actions", {"type": _positive()}),
        ("--dr", "eval.dr", SWITCH),
    ],
    "plan": [
        ("--actions", "plan.actions", {"type": _positive()}),
        ("--candidates", "plan.candidates", {"type": _positive()}),
        ("--horizon", "plan.horizon", {"type": _positive()}),
        ("--optimizer", "plan.optimizer", {}),
    ],
}


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def _config_flags(p: argparse.ArgumentParser, verb: str, resume: str | None = None) -> None:
    """The verb's CONFIG_FLAGS, each with its config field's comment as help; --resume (with
    this help) for a verb that resumes; then --config and --set."""
    from ropelab.config import Config, field_docs

    sections = get_type_hints(Config)
    for flag, key, kwargs in CONFIG_FLAGS[verb]:
        section, name = key.split(".")
        doc = field_docs(sections[section]).get(name, "").replace("%", "%%")  # % formats help
        p.add_argument(flag, dest=_dest(flag), help=f"{key}: {doc}", **kwargs)
    if resume:
        p.add_argument("--resume", action="store_true", help=resume)
    p.add_argument("--config", metavar="FILE",
                   help="YAML/JSON config file, or a built-in profile's name (see reproduce)")
    p.add_argument("--set", metavar="SECTION.FIELD=VALUE", action="append", default=[],
                   dest="overrides",
                   help="override any config field, e.g. --set sim.settle_steps=10; a method's "
                   "own: --set model.z_dim=16, or by name: --set models.planet.free_nats=1")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (one sub-parser per verb, each with --help)."""
    parser = _Parser(
        prog="ropelab",
        description="Learn to manipulate a rope from pixels: collect data in a MuJoCo rope world, "
        "train contrastive latent dynamics and baselines, plan with MPC, evaluate on paired "
        "episodes and reproduce the paper's tables.",
    )
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True,
                                parser_class=_Parser,
                                help=f"one of: {VERBS}")

    p = sub.add_parser("collect", help="collect a data set of random pick-and-drag trajectories",
                       description="Collect N training trajectories of T random pick-and-drag "
                       "actions (plus a held-out test split) from randomized initial rope shapes, "
                       "in parallel worker processes, as .npy shards. Same seed, same bytes, "
                       "whatever the worker count. --branches B also simulates B-1 other drags "
                       "from every state; --planner RUN drives the last --planner-trajectories "
                       "training trajectories with that run's planner toward training goals.")
    p.add_argument("--out", required=True, type=Path, help="data set directory to create")
    _config_flags(p, "collect", resume="continue an interrupted collection")

    p = sub.add_parser("verify", help="check every shard of a data set",
                       description="Check every shard (shapes, dtypes, checksums, config match); "
                       "names what is wrong and exits 2 if anything is.")
    p.add_argument("data", type=Path, help="data set directory")

    p = sub.add_parser("show", help="write a contact sheet of data samples and goal images",
                       description="Write a PNG contact sheet of random data samples (cf. the "
                       "paper's Figure 4) and the four goal images (cf. Figure 2).")
    p.add_argument("data", type=Path, help="data set directory")
    p.add_argument("--out", required=True, type=Path, help="PNG file to write")
    p.add_argument("--samples", type=_positive(), default=32, help="number of sample frames")
    p.add_argument("--seed", type=int, default=0, help="which samples")

    p = sub.add_parser("doctor", help="report rendering backend, versions and a test render",
                       description="Report the MuJoCo GL backend, package versions, torch "
                       "devices and whether a 64x64 test render works (and how fast), then "
                       "estimate profiles' wall time on this machine from a few seconds of "
                       "calibration (demo and quick, or the --profile ones).")
    from ropelab.config import profile_names

    p.add_argument("--profile", action="append", default=[], dest="profiles",
                   help=f"a profile to estimate ({' | '.join(profile_names())}, or a YAML "
                   "file); repeatable; default demo and quick")
    p.add_argument("--set", metavar="SECTION.FIELD=VALUE", action="append", default=[],
                   dest="overrides", help="override a field of every --profile estimated")
    p.add_argument("--confirm", action="store_true",
                   help="include the confirmation draw's stages, as `reproduce --confirm` runs")

    p = sub.add_parser("train", help="train a method on a data set",
                       description="Train a registered method (built-in, or an installed "
                       "plugin's: an unknown --method lists them all) with the one trainer. "
                       "Writes a run directory: config.yaml, checkpoints (state dicts), "
                       "metrics.csv, TensorBoard events, figures. Runs unchanged under torchrun "
                       "(DDP). --method NAME takes NAME's settings from the config's models.NAME, "
                       "then --set model.FIELD=VALUE.",
                       epilog=TERMS_EPILOG, formatter_class=_TermsHelp)
    p.add_argument("--data", required=True, type=Path, help="data set directory")
    p.add_argument("--out", required=True, type=Path, help="run directory to create")
    _config_flags(p, "train", resume="continue the run in --out exactly")
    _sim_mismatch_flag(p)

    p = sub.add_parser("eval", help="evaluate a trained run or a controller on paired episodes",
                       description="Run a trained model (MPC) or a reference controller (random, "
                       "noop, oracle) on the saved, paired episode list of a data set's test "
                       "split; writes results JSON/CSV, a Markdown table and figures.")
    from ropelab.plan.controllers import CONTROLLERS

    p.add_argument("--run", type=Path, help="run directory of a trained method")
    p.add_argument("--controller", choices=CONTROLLERS.names(),
                   help="a reference controller instead of a model (oracle_cem: the oracle "
                   "with multi-step CEM, eval.oracle_cem_horizon); with --run, a controller "
                   "that scores with the run's model")
    p.add_argument("--data", required=True, type=Path, help="data set (its test split)")
    p.add_argument("--out", required=True, type=Path, help="results directory")
    p.add_argument("--episodes-file", type=Path, help="reuse this episodes.json (paired runs)")
    _config_flags(p, "eval")
    _sim_mismatch_flag(p)

    p = sub.add_parser("diagnose", help="measure a run's latent without planning",
                       description="Representation diagnostics of a trained run on a data "
                       "set's test split: Spearman correlation of the latent distance with the "
                       "true geom error (random and near pairs), a linear probe's R² for the "
                       "link positions (fitted on train frames), and both for the one-step "
                       "prediction. Writes diagnostics.json, diagnostics.md and scatter.png.")
    p.add_argument("--run", required=True, type=Path, help="run directory of a trained method")
    p.add_argument("--data", required=True, type=Path,
                   help="data set (train frames fit the probe; test frames are diagnosed)")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    from ropelab.config import field_docs
    from ropelab.eval.measures import DiagnoseOptions

    default, docs = DiagnoseOptions(), field_docs(DiagnoseOptions)  # the defaults live there
    for flag, kind in (("probe_frames", _positive()), ("test_frames", _positive()),
                       ("pairs", _positive()), ("seed", int), ("ranking_states", _positive()),
                       ("ranking_candidates", _positive())):
        p.add_argument(f"--{flag.replace('_', '-')}", type=kind, default=getattr(default, flag),
                       help=f"{docs[flag]} (default {getattr(default, flag)})")
    p.add_argument("--device", choices=["auto", "cpu", "cuda"], default=default.device,
                   help=docs["device"])
    p.add_argument("--ranking-cache", type=Path, metavar="DIR",
                   help="where the action-ranking check keeps its simulated candidates, to "
                   "share them between runs of one data set (default: --out)")
    _sim_mismatch_flag(p)

    p = sub.add_parser("plan", help="plan one episode toward a goal and draw it",
                       description="Plan with a trained run toward a named goal or a goal image; "
                       "writes a PNG strip and a GIF with the action drawn on each frame, and the "
                       "per-step geom error when the goal state is known.")
    p.add_argument("--run", required=True, type=Path, help="run directory")
    p.add_argument("--goal", required=True,
                   help="a shaped goal (0, 45, 90, 135, or a registered shape) or a 64x64 RGB "
                   "PNG")
    p.add_argument("--start", default="0",
                   help="SEED (random initial shape) or DATASET:INDEX (a test trajectory's start)")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    _config_flags(p, "plan")
    _sim_mismatch_flag(p)

    p = sub.add_parser("reproduce", help="run the whole study and write the report",
                       description="Collect (no DR and DR), train every method, evaluate all of "
                       "them and the controllers on identical episodes, and write report.md and "
                       "report.html with Tables 1-3 and Figure 5. Resumable: finished stages "
                       "(keyed by a hash of their config) are skipped.")
    from ropelab.config import profile_names

    p.add_argument("--profile", default="quick",
                   help=f"{' | '.join(profile_names())}, or a YAML file (default quick)")
    p.add_argument("--out", required=True, type=Path, help="study directory")
    p.add_argument("--set", metavar="SECTION.FIELD=VALUE", action="append", default=[],
                   dest="overrides", help="override a profile field, e.g. --set "
                   "study.methods=[ours,my_plugin_method]")
    p.add_argument("--confirm", action="store_true",
                   help="then rerun study.confirm_rows (all when empty; noop and oracle always) "
                   "with the same trained runs on the confirmation draw: one start per episode "
                   "from the data set's confirm split (data.confirm_trajectories), eval seed "
                   "study.confirm_seed, into results/CONDITION-confirm/")
    _sim_mismatch_flag(p)

    p = sub.add_parser("report", help="regenerate tables and figures from saved results",
                       description="Regenerate report.md / report.html, tables and figures of a "
                       "study directory from its saved evaluation files alone.")
    p.add_argument("study", type=Path, help="study directory written by reproduce")
    return parser


def config_from_args(args: argparse.Namespace):
    """Defaults < --config < --set < explicit flags, as a resolved `Config`."""
    from ropelab.config import Config, apply_overrides, load_profile

    cfg = load_profile(args.config) if getattr(args, "config", None) else Config()
    flags = [f"{key}={value}" for flag, key, _ in CONFIG_FLAGS.get(args.verb, [])
             if (value := getattr(args, _dest(flag), None)) is not None]
    return apply_overrides(cfg, list(getattr(args, "overrides", [])) + flags)


def _collect(args: argparse.Namespace) -> None:
    from ropelab import stages

    print(stages.run_collect(config_from_args(args), args.out, resume=args.resume))


def _verify(args: argparse.Namespace) -> None:
    from ropelab import stages

    stages.run_verify(args.data)


def _show(args: argparse.Namespace) -> None:
    from ropelab import stages

    print(stages.run_show(args.data, args.out, samples=args.samples, seed=args.seed))


def _doctor(args: argparse.Namespace) -> None:
    from ropelab import stages

    stages.run_doctor(tuple(args.profiles) or ("demo", "quick"), args.overrides, args.confirm)


def _train(args: argparse.Namespace) -> None:
    from ropelab import stages

    print(stages.run_train(config_from_args(args), args.data, args.out, resume=args.resume,
                           allow_sim_mismatch=args.allow_sim_mismatch))


def _eval(args: argparse.Namespace) -> None:
    from ropelab import stages

    print(stages.run_eval(config_from_args(args), args.data, args.out, run=args.run,
                          controller=args.controller, episodes_file=args.episodes_file,
                          allow_sim_mismatch=args.allow_sim_mismatch))


def _diagnose(args: argparse.Namespace) -> None:
    from ropelab import stages

    import dataclasses

    from ropelab.eval.measures import DiagnoseOptions

    options = DiagnoseOptions(**{f.name: getattr(args, f.name)
                                 for f in dataclasses.fields(DiagnoseOptions)})
    print(stages.run_diagnose(args.run, args.data, args.out, options,
                              allow_sim_mismatch=args.allow_sim_mismatch,
                              cache_dir=args.ranking_cache))


def _plan(args: argparse.Namespace) -> None:
    from ropelab import stages

    print(stages.run_plan(config_from_args(args), args.run, args.goal, args.start, args.out,
                          allow_sim_mismatch=args.allow_sim_mismatch))


def _reproduce(args: argparse.Namespace) -> None:
    from ropelab import stages

    print(stages.run_reproduce(args.profile, args.out, overrides=args.overrides,
                               allow_sim_mismatch=args.allow_sim_mismatch,
                               confirm=args.confirm))


def _report(args: argparse.Namespace) -> None:
    from ropelab import stages

    print(stages.run_report(args.study))


DISPATCH: dict[str, Callable[[argparse.Namespace], None]] = {
    "collect": _collect, "verify": _verify, "show": _show, "doctor": _doctor, "train": _train,
    "eval": _eval, "diagnose": _diagnose, "plan": _plan, "reproduce": _reproduce, "report": _report,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run one verb; user errors print one line and return 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        DISPATCH[args.verb](args)
    except UserError as e:
        print(f"ropelab {args.verb}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ropelab {args.verb}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
