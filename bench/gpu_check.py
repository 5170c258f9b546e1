"""One GPU check in under 10 minutes: the paper's training step, exact resume, throughput.

1. Throughput: for each method, the trainer's own step (`train.loop._Trainer._step`: lr
   schedule, autocast loss, backward, gradient clip, the per-step loss read and finiteness
   check, Adam) on a `_Trainer` built from the `paper` profile (batch 128, bf16 autocast where
   the device has it, channels_last) with the method swapped in. Batches are synthetic uint8
   images of the real shape, made once and copied to the device every step as the loop does;
   throughput does not depend on image content. Data loading from shards and the epoch's test
   pass are not timed (bench/bench_read.py measures reading). `ours`: the median of
   `--windows` timed windows of `--steps` steps after `--warmup` steps; the other methods one
   window each. Each rate is projected to 30 epochs of 200,000 transitions.
2. Resume: `ours` through `train.train` on a small real data set (collected with the
   project's collector into a temporary directory, or `--data`): 2 epochs of
   `--resume-steps` steps straight, against 1 epoch, stop, `--resume` for the 2nd, and a
   repeat of the straight run. tests/train/test_train_loop.py asserts bit-equal weights and
   optimizer state on CPU; this checks the same. On CUDA the resume runs use deterministic
   cuDNN and `torch.use_deterministic_algorithms(True, warn_only=True)` (any op without a
   deterministic kernel is reported). Verdict: bit-equal passes; a resume that differs while
   the repeat is bit-equal fails (a resume bug); when even the repeat differs (a
   nondeterministic device), it passes only if the resume's largest weight difference is at
   most 10x the repeat's, a heuristic that is printed as such.
3. The goal: <= 20 s per 200,000-transition epoch for `ours` on one H100, PASS/FAIL.

`--out FILE` writes the numbers as JSON (after every stage, so a timeout keeps what ran).
Exit code 0 when the resume check passed, 1 when it failed, 2 for bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

# cuBLAS reads this when it creates its first handle; a fixed workspace is what makes its
# kernels deterministic for the resume check (it does not change the timed kernels' speed).
os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")

import torch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "src")]  # bench.common; ropelab without installing

from bench.common import machine  # noqa: E402
from ropelab.config import Config, load_profile  # noqa: E402
from ropelab.study.estimate import synthetic_batch  # noqa: E402
from ropelab.train import distributed, rundir  # noqa: E402
from ropelab.train.checkpoint import checkpoint_path, load_checkpoint  # noqa: E402
from ropelab.train.loop import _StopSignal, _to, _Trainer, train  # noqa: E402
from ropelab.utils.device import resolve_device  # noqa: E402
from ropelab.utils.errors import UserError  # noqa: E402
from ropelab.utils.io import read_json, write_json  # noqa: E402

METHODS = ("ours", "cfm", "visual_forward", "autoencoder", "planet")
EPOCH_TRANSITIONS = 200_000  # paper: 20,000 trajectories x 10 actions
EPOCHS = 30  # paper
GOAL_EPOCH_S = 20.0  # per 200,000-transition epoch, `ours`, one H100
GOAL_METHOD = "ours"
NONDETERMINISTIC_FACTOR = 10.0  # resume diff allowed vs repeat diff on a nondeterministic device
DATA_LENGTH = 10  # actions per collected trajectory (paper)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def time_method(cfg: Config, data: Path, run_dir: Path, device: torch.device, steps: int,
                warmup: int, windows: int) -> dict[str, Any]:
    """transitions/s of the trainer's step for `cfg.model.method` (module docstring, 1.)."""
    trainer = _Trainer(cfg, data, run_dir, False, rundir.manifest_hash(data),
                       distributed.DistInfo(), device)
    batch = synthetic_batch(trainer.model, trainer.batch_rows)
    stop = _StopSignal()
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    n = 0
    for _ in range(warmup):
        n = trainer._step(_to(batch, device), 1, stop)[2]
    rates = []
    for _ in range(windows):
        _sync(device)
        t0 = time.perf_counter()
        for _ in range(steps):
            n = trainer._step(_to(batch, device), 1, stop)[2]
        _sync(device)
        rates.append(n * steps / (time.perf_counter() - t0))
    rate = statistics.median(rates)
    out = {"transitions_per_step": n, "transitions_per_s": rate, "windows": rates,
           "epoch_s": EPOCH_TRANSITIONS / rate,
           "projected_30_epochs_s": EPOCHS * EPOCH_TRANSITIONS / rate,
           "precision": str(trainer.dtype).removeprefix("torch."),
           "channels_last": cfg.train.channels_last,
           "parameters": sum(p.numel() for p in trainer.model.parameters())}
    if device.type == "cuda":
        out["max_memory_gib"] = torch.cuda.max_memory_allocated(device) / 2**30
    del trainer
    if device.type == "cuda":
        torch.cuda.empty_cache()
    return out


@contextlib.contextmanager
def deterministic(device: torch.device) -> Iterator[list[str]]:
    """Deterministic cuDNN and torch algorithms on CUDA (a no-op on CPU, which the trainer's
    tests show deterministic as it is); yields the messages of ops that have no
    deterministic kernel, and restores the previous settings."""
    found: list[str] = []
    if device.type != "cuda":
        yield found
        return
    cudnn = torch.backends.cudnn
    saved = (cudnn.deterministic, cudnn.benchmark, torch.are_deterministic_algorithms_enabled(),
             torch.is_deterministic_algorithms_warn_only_enabled())
    cudnn.deterministic, cudnn.benchmark = True, False
    torch.use_deterministic_algorithms(True, warn_only=True)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield found
        found += sorted({str(w.message) for w in caught if "determinis" in str(w.message)})
    finally:
        cudnn.deterministic, cudnn.benchmark = saved[0], saved[1]
        torch.use_deterministic_algorithms(saved[2], warn_only=saved[3])


def _state_diff(a: dict[str, Any], b: dict[str, Any]) -> tuple[bool, float]:
    """(bit-equal?, largest |a - b|) over the model weights and the optimizer state."""
    pairs = [(a["model"][k], b["model"][k]) for k in a["model"]]
    for key, state in a["optimizer"]["state"].items():
        pairs += [(v, b["optimizer"]["state"][key][n]) for n, v in state.items()
                  if isinstance(v, torch.Tensor)]
    equal = a["model"].keys() == b["model"].keys() and all(torch.equal(x, y) for x, y in pairs)
    diff = max((float((x.double() - y.double()).abs().max()) for x, y in pairs if x.numel()),
               default=0.0)
    return equal, diff


def check_resume(cfg: Config, data: Path, tmp: Path, steps: int,
                 device: torch.device) -> dict[str, Any]:
    """2 epochs straight vs 1 + resume 1, and a repeat of the straight run (docstring, 2.)."""
    one, two = (dataclasses.replace(cfg, train=dataclasses.replace(
        cfg.train, epochs=e, max_steps_per_epoch=steps)) for e in (1, 2))
    t0 = time.perf_counter()
    with deterministic(device) as nondeterministic_ops:
        straight = train(two, data, tmp / "straight")
        split = train(one, data, tmp / "split")
        steps_before = load_checkpoint(checkpoint_path(split, "last"))["step"]
        train(two, data, split, resume=True)
        repeat = train(two, data, tmp / "repeat")
    a, b, c = (load_checkpoint(checkpoint_path(r, "last")) for r in (straight, split, repeat))
    equal, diff = _state_diff(a, b)
    repeat_equal, repeat_diff = _state_diff(a, c)
    if a["step"] != b["step"]:
        passed, verdict = False, f"the resumed run took {b['step']} steps, not {a['step']}"
    elif equal:
        passed, verdict = True, "bit-equal weights and optimizer state"
    elif repeat_equal:
        passed, verdict = False, (f"resume differs (max |diff| {diff:.3g}) while a repeat "
                                  "of the straight run is bit-equal: a resume bug")
    else:
        passed = diff <= NONDETERMINISTIC_FACTOR * repeat_diff
        verdict = (f"not bit-equal; the device is not deterministic here (repeat max |diff| "
                   f"{repeat_diff:.3g}); resume max |diff| {diff:.3g} "
                   f"{'<=' if passed else '>'} {NONDETERMINISTIC_FACTOR:g}x that (heuristic)")
    return {"method": cfg.model.method, "batch": cfg.train.batch_size,
            "steps_before": steps_before, "steps_after": b["step"] - steps_before,
            "steps_straight": a["step"], "bit_equal": equal, "max_abs_diff": diff,
            "repeat_bit_equal": repeat_equal, "repeat_max_abs_diff": repeat_diff,
            "deterministic_settings": device.type == "cuda",
            "nondeterministic_ops": nondeterministic_ops, "passed": passed,
            "verdict": verdict, "seconds": time.perf_counter() - t0}


def collect_data(out: Path, batch: int, steps: int, trajectories: int | None) -> Path:
    """A small real data set from the project's collector (`ropelab collect`), big enough
    for `steps` full training batches, with a 2-trajectory test split."""
    try:
        from ropelab.data.collect import collect
    except ImportError as e:  # e.g. a GPU machine whose Python has torch but no MuJoCo
        raise UserError(f"collecting needs {e.name}, which this Python lacks; collect a data "
                        "set elsewhere (ropelab collect) and pass --data DIR") from None

    n = trajectories or max(2, math.ceil(batch * steps / DATA_LENGTH))
    cfg = load_profile("paper")
    cfg = dataclasses.replace(cfg, data=dataclasses.replace(
        cfg.data, trajectories=n, length=DATA_LENGTH, test_trajectories=2,
        shard_trajectories=max(1, math.ceil(n / 4)), workers=0, seed=0, dr=False))
    return collect(cfg, out)


def device_facts(device: torch.device) -> dict[str, Any]:
    facts: dict[str, Any] = {"device": str(device), "torch": torch.__version__,
                             "machine": machine()}
    if device.type == "cuda":
        facts.update(name=torch.cuda.get_device_name(device), cuda=torch.version.cuda,
                     cudnn=torch.backends.cudnn.version(),
                     bf16=torch.cuda.is_bf16_supported(),
                     cudnn_tf32=torch.backends.cudnn.allow_tf32,
                     matmul_tf32=torch.backends.cuda.matmul.allow_tf32)
    return facts


def _print_throughput(results: dict[str, dict[str, Any]]) -> None:
    print(f"\n{'method':<15} {'trans/step':>10} {'trans/s':>10} {'s/epoch':>9} "
          f"{'30 epochs':>10}  windows (trans/s)")
    for m, r in results.items():
        print(f"{m:<15} {r['transitions_per_step']:>10} {r['transitions_per_s']:>10.0f} "
              f"{r['epoch_s']:>9.1f} {r['projected_30_epochs_s'] / 60:>7.1f} min  "
              + " ".join(f"{w:.0f}" for w in r["windows"]))


def main(argv: list[str] | None = None) -> int:
    """Run the check; bad input (UserError) is one line on stderr and exit code 2."""
    try:
        return run(argv)
    except UserError as e:
        print(f"gpu_check: {e}", file=sys.stderr)
        return 2


def run(argv: list[str] | None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", choices=["cuda", "cpu"], default="cuda")
    p.add_argument("--steps", type=int, default=20, help="timed steps per window")
    p.add_argument("--windows", type=int, default=5, help=f"timed windows for {GOAL_METHOD}")
    p.add_argument("--warmup", type=int, default=5, help="untimed steps per method first")
    p.add_argument("--methods", default=",".join(METHODS),
                   help=f"comma list to time (default: all; {GOAL_METHOD} is always timed)")
    p.add_argument("--batch", type=int, default=None, help="transitions per step (default: "
                   "the paper profile's, 128)")
    p.add_argument("--resume-steps", type=int, default=2, help="steps per epoch of the "
                   "resume check (2 epochs)")
    p.add_argument("--data", type=Path, help="an existing data set for the resume check "
                   "(default: collect one into a temporary directory)")
    p.add_argument("--trajectories", type=int, help="trajectories to collect (default: "
                   "enough for the resume check's batches)")
    p.add_argument("--out", type=Path, help="write the numbers as JSON here")
    args = p.parse_args(argv)
    methods = [m for m in args.methods.split(",") if m]
    unknown = set(methods) - set(METHODS)
    if unknown:
        p.error(f"unknown --methods {sorted(unknown)}: use {', '.join(METHODS)}")
    if min(args.steps, args.windows, args.resume_steps) < 1 or args.warmup < 0:
        p.error("--steps, --windows and --resume-steps must be >= 1, --warmup >= 0")
    methods = [GOAL_METHOD] + [m for m in methods if m != GOAL_METHOD]
    t_start = time.perf_counter()
    device = resolve_device(args.device)
    cfg = load_profile("paper")
    batch = args.batch or cfg.train.batch_size
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(
        cfg.train, device=args.device, batch_size=batch, num_workers=0, figure_every=0))
    report: dict[str, Any] = {"device": device_facts(device), "batch": batch,
                              "steps": args.steps, "windows": args.windows,
                              "warmup": args.warmup}

    def save() -> None:
        report["seconds"] = time.perf_counter() - t_start
        if args.out is not None:
            write_json(args.out, report)

    print(f"gpu_check on {report['device'].get('name', device)}; {machine()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="gpu_check_") as tmp_name:
        tmp = Path(tmp_name)
        if args.data is not None:
            data, how = args.data, f"existing data set {args.data}"
        else:
            data = collect_data(tmp / "data", batch, args.resume_steps, args.trajectories)
            how = "collected with ropelab's collector into a temporary directory"
        rundir.manifest_hash(data)  # UserError unless `data` is a data set
        counts = read_json(data / "manifest.json")["counts"]
        report["data"] = {
            "throughput": "synthetic uint8 batches of the real shapes (throughput does not "
                          "depend on image content); data loading not timed",
            "resume": f"{how}: {counts['train']['transitions']} train / "
                      f"{counts['test']['transitions']} test transitions"}
        print(f"data: throughput on {report['data']['throughput']}; resume on "
              f"{report['data']['resume']}", flush=True)

        report["throughput"] = {}
        for m in methods:
            mcfg = dataclasses.replace(cfg, model=cfg.method_config(m))
            report["throughput"][m] = time_method(
                mcfg, data, tmp / f"speed-{m}", device, args.steps, args.warmup,
                args.windows if m == GOAL_METHOD else 1)
            r = report["throughput"][m]
            print(f"{m}: {r['transitions_per_s']:.0f} transitions/s "
                  f"({r['precision']}, channels_last {r['channels_last']})", flush=True)
            save()
        _print_throughput(report["throughput"])

        epoch_s = report["throughput"][GOAL_METHOD]["epoch_s"]
        name = report["device"].get("name", str(device))
        report["goal"] = {"method": GOAL_METHOD, "limit_epoch_s": GOAL_EPOCH_S,
                          "epoch_s": epoch_s, "passed": epoch_s <= GOAL_EPOCH_S,
                          "on_h100": "H100" in name, "batch": batch}
        save()

        print(f"\nresume check ({GOAL_METHOD}, batch {batch}, 2 epochs of "
              f"{args.resume_steps} steps)...", flush=True)
        resume = check_resume(dataclasses.replace(cfg, model=cfg.method_config(GOAL_METHOD)),
                              data, tmp, args.resume_steps, device)
        report["resume"] = resume
        save()
    print(f"resume: {resume['steps_before']} steps, checkpoint, resume {resume['steps_after']} "
          f"more vs {resume['steps_straight']} straight: {resume['verdict']} -> "
          f"{'PASS' if resume['passed'] else 'FAIL'}")
    for op in resume["nondeterministic_ops"]:
        print(f"  no deterministic kernel: {op}")
    goal = report["goal"]
    where = "" if goal["on_h100"] else f" (this device is {name}, not an H100)"
    print(f"goal: <= {GOAL_EPOCH_S:.0f} s per {EPOCH_TRANSITIONS:,}-transition epoch for "
          f"{GOAL_METHOD} on one H100 at batch {batch}: {epoch_s:.1f} s -> "
          f"{'PASS' if goal['passed'] else 'FAIL'}{where}")
    print(f"total {report['seconds']:.0f} s")
    return 0 if resume["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
