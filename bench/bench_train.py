"""Training throughput (transitions/s) of `ours` and `cfm` on this machine, and two studies.

Default: for each method, time optimizer steps at batch 128 under
  plain    fp32 NCHW, written as CFM's reference loop does it (o_t and o_{t+1} encoded in two
           separate encoder calls, NCHW tensors, the same encoder and dynamics modules), on
           glibc's default heap: the baseline of every ratio
  then, with freed memory kept in the heap as the trainer does on CPU (utils/heap.py):
  fp32     the trainer's hot path (`train.loop.forward_backward` + Adam), fp32
  bf16     ... with bf16 autocast, weights NCHW
  bf16+CL  ... and channels_last weights (also timed on the default heap, to isolate the heap)
  +compile ... and torch.compile
  +encode_once  bf16+CL and fp32+CL with a model built with encode_once=True on sequence
           batches (12 trajectories x 11 frames -> 120 transitions per step)
and write section "train" of docs/benchmarks.md: medians over `--rounds` rounds, each round a
fresh process per heap setting. Images are random uint8 (throughput does not depend on
content). `--steps` sets the timed steps per configuration.

`--study compile`: why torch.compile is slower on this CPU. Times eager against compiled for
the element-wise pieces of the encoders at their real sizes, and writes section "compile".

`--study start --data DIR`: the contrastive start (chance plateau and spikes) under lr warm-up
0 vs TrainConfig's default, over seeds, through the real trainer; prints a Markdown table.
`--study encode_once --data DIR`: test accuracy of a method trained with and without
encode_once, both scored on the same transition test batches; prints a Markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import timeit, write_section  # noqa: E402
from ropelab.config import Config, PlanConfig, TrainConfig  # noqa: E402
from ropelab.models.base import WorldModel  # noqa: E402
from ropelab.models.encoders import LEAKY_SLOPE as LEAKY  # noqa: E402
from ropelab.models.losses import info_nce_with_accuracy  # noqa: E402
from ropelab.config import parse_method_config  # noqa: E402
from ropelab.models.registry import build_method  # noqa: E402
from ropelab.train.distributed import LossModule  # noqa: E402
from ropelab.train.loop import compile_loss, forward_backward  # noqa: E402
from ropelab.utils.device import resolve_device  # noqa: E402
from ropelab.utils.heap import keep_freed_memory  # noqa: E402

BATCH = 128  # paper batch size
SEQ_T = 10  # actions per trajectory (paper): 11 frames -> 10 transitions
SEQ_B = BATCH // SEQ_T  # 12 trajectories = 120 transitions per encode-once step (the trainer's
# rule for sequence batches: train.loop.batch_rows)
CPU = resolve_device("cpu")


def _transition_batch(gen: torch.Generator, n: int) -> dict[str, torch.Tensor]:
    img = (n, 64, 64, 3)
    return {"obs": torch.randint(0, 256, img, dtype=torch.uint8, generator=gen),
            "next_obs": torch.randint(0, 256, img, dtype=torch.uint8, generator=gen),
            "action": torch.rand(n, 4, generator=gen) * 2 - 1}


def _sequence_batch(gen: torch.Generator) -> dict[str, torch.Tensor]:
    return {"obs": torch.randint(0, 256, (SEQ_B, SEQ_T + 1, 64, 64, 3), dtype=torch.uint8,
                                 generator=gen),
            "action": torch.rand(SEQ_B, SEQ_T, 4, generator=gen) * 2 - 1}


def _plain_step(model: WorldModel, opt: torch.optim.Optimizer,
                batch: dict[str, torch.Tensor]) -> None:
    """CFM's reference loop: NCHW float images, o_t and o_{t+1} through the encoder separately."""
    x_t = batch["obs"].permute(0, 3, 1, 2).float().div(255).contiguous()
    x_n = batch["next_obs"].permute(0, 3, 1, 2).float().div(255).contiguous()
    z_t = model.encoder(x_t)
    z_n = model.encoder(x_n)
    z_pred = model.dynamics(z_t, batch["action"])
    own = ~torch.eye(z_t.shape[0], dtype=torch.bool)  # negatives: the others' z_t
    loss, _ = info_nce_with_accuracy(z_pred, z_n, z_t, own)
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), TrainConfig.grad_clip)
    opt.step()


WARMUP_STEPS = 2  # untimed steps first: oneDNN primitive caches, torch.compile's compilation


def _rate(step, transitions: int, steps: int) -> float:
    """transitions/s over `steps` consecutive steps (not common.timeit's per-call median: a
    training loop pays every step, including the occasional slow one)."""
    for _ in range(WARMUP_STEPS):
        step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return transitions * steps / (time.perf_counter() - t0)


def _trainer_step(model: WorldModel, batch: dict[str, torch.Tensor], dtype: torch.dtype,
                  compile_: bool = False):
    """One step of the trainer's hot path (`forward_backward` + Adam) on a fixed batch."""
    loss_fn = LossModule(model)
    if compile_:
        loss_fn = compile_loss(loss_fn)
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)

    def step():
        forward_backward(loss_fn, batch, model, opt, 1e-4, TrainConfig.grad_clip, CPU, dtype)
        opt.step()
    return step


def _model(method: str, channels_last: bool, **overrides) -> WorldModel:
    torch.manual_seed(0)
    model = build_method(method, **overrides)
    return model.to(memory_format=torch.channels_last) if channels_last else model


PLAIN = "plain fp32 NCHW (CFM loop)"
KEEP = "keep freed memory"  # utils.heap.keep_freed_memory, as the trainer runs on CPU
DEFAULT_HEAP = "bf16 + channels_last, glibc's default heap"
METHODS = ("ours", "cfm")


def bench_heap(heap: str, steps: int) -> dict[str, dict[str, float]]:
    """transitions/s per method and configuration, in this process, on one heap setting.

    "default": glibc's default heap (CFM's loop runs on it): the plain loop and the trainer's
    bf16 + channels_last. "keep": freed memory kept in the heap, as the trainer does on CPU, and
    the trainer's configurations. The setting is process-wide and cannot be undone, so each
    heap setting runs in its own process (`run_throughput`).
    """
    gen = torch.Generator().manual_seed(0)
    tb, sb = _transition_batch(gen, BATCH), _sequence_batch(gen)
    if heap == "keep" and not keep_freed_memory():
        raise SystemExit("bench_train: glibc's mallopt is unavailable here")
    rates: dict[str, dict[str, float]] = {m: {} for m in METHODS}
    for m in METHODS:
        model = _model(m, False)
        opt = torch.optim.Adam(model.parameters(), lr=1e-4)
        plain = _rate(lambda: _plain_step(model, opt, tb), BATCH, steps)
        if heap == "default":
            rates[m][PLAIN] = plain
            rates[m][DEFAULT_HEAP] = _rate(_trainer_step(_model(m, True), tb, torch.bfloat16),
                                           BATCH, steps)
            continue
        rates[m][f"plain, {KEEP}"] = plain
        for name, dtype, cl, comp in (("fp32", torch.float32, False, False),
                                      ("bf16", torch.bfloat16, False, False),
                                      ("bf16 + channels_last", torch.bfloat16, True, False),
                                      ("bf16 + channels_last + compile", torch.bfloat16, True,
                                       True)):
            rates[m][f"{name}, {KEEP}"] = _rate(_trainer_step(_model(m, cl), tb, dtype, comp),
                                                BATCH, steps)
        # encode_once in both precisions: on a CPU without native bf16 the fp32 row is the one
        # that applies (the trainer's precision auto picks fp32 there)
        for name, dtype in (("bf16", torch.bfloat16), ("fp32", torch.float32)):
            rates[m][f"{name} + channels_last + encode_once, {KEEP}"] = _rate(
                _trainer_step(_model(m, True, encode_once=True), sb, dtype), SEQ_B * SEQ_T, steps)
    return rates


def run_throughput(steps: int, rounds: int) -> str:
    """`rounds` rounds, each a fresh process per heap setting (alternating); medians per row.

    Rounds, not one long run, because step times on this machine drift by ~±15% over minutes
    (page-fault and neighbour load); the median over alternating rounds keeps the drift out of
    the ratios, and the range shows it.
    """
    samples: dict[str, dict[str, list[float]]] = {m: {} for m in METHODS}
    for r in range(rounds):
        for heap in ("default", "keep"):
            out = subprocess.run([sys.executable, __file__, "--child-heap", heap, "--steps",
                                  str(steps)], check=True, capture_output=True, text=True)
            child = json.loads(out.stdout.strip().splitlines()[-1])
            for m in METHODS:
                for name, rate in child[m].items():
                    samples[m].setdefault(name, []).append(rate)
            print(f"round {r + 1}/{rounds}, heap {heap}: done", file=sys.stderr)
    med = {m: {n: statistics.median(v) for n, v in samples[m].items()} for m in METHODS}
    lines = ["Training throughput, transitions/s at batch 128 (Adam step included): median over "
             f"{rounds} rounds, each round a fresh process per heap setting, {steps} timed steps "
             f"per configuration after {WARMUP_STEPS} warm-up steps; torch threads "
             f"{torch.get_num_threads()}; [min-max] over rounds. Ratio: median against the "
             "median of the plain loop of the same method (first row). Rows marked 'keep freed "
             "memory' run with the allocator setting the trainer uses on CPU (`utils/heap.py`); "
             "the first two rows run on glibc's default heap, as CFM's loop does.", "",
             "| configuration | ours | ratio | cfm | ratio |", "|---|---:|---:|---:|---:|"]
    for n in samples["ours"]:
        cells = []
        for m in METHODS:
            lo, hi = min(samples[m][n]), max(samples[m][n])
            cells.append(f"{med[m][n]:.1f} [{lo:.0f}-{hi:.0f}] | "
                         f"{med[m][n] / med[m][PLAIN]:.2f}x")
        lines.append(f"| {n} | {' | '.join(cells)} |")
    return "\n".join(lines)


# ---- why compile is slower here ---------------------------------------------------------
def study_compile() -> str:
    """Eager vs torch.compile for the encoders' element-wise ops, at a training step's sizes.

    The stem activation of `ours` (256 frames: o_t and o_{t+1} of batch 128; 64 channels at
    64 x 64; bf16, channels_last) goes through LeakyReLU and max-pool forward and backward; the
    bool mask is what autograd saves for LeakyReLU's backward.
    """
    import torch.nn.functional as F

    gen = torch.Generator().manual_seed(0)
    x = torch.randn(2 * BATCH, 64, 64, 64, generator=gen).to(
        torch.bfloat16, memory_format=torch.channels_last)
    xg = x.clone().requires_grad_()

    def leaky_fwd_bwd(t):
        y = F.leaky_relu(t, LEAKY)
        y.backward(torch.ones_like(y))

    def pool_fwd_bwd(t):
        y = F.max_pool2d(t, 3, 2, 1)
        y.backward(torch.ones_like(y))

    cases = (("bool mask x > 0 (saved for LeakyReLU's backward)", lambda t: t > 0, x),
             ("LeakyReLU forward", lambda t: F.leaky_relu(t, LEAKY), x),
             ("LeakyReLU forward + backward", leaky_fwd_bwd, xg),
             ("max-pool 3/2 forward + backward", pool_fwd_bwd, xg))
    lines = [f"Eager against `torch.compile` (inductor, default mode) on one bf16 channels_last "
             f"activation of {tuple(x.shape)} ({x.numel() / 1e6:.1f} M elements), the stem of "
             f"`ours` in a training step; ms per call, median of 5 calls after 2 warm-up "
             f"calls; torch threads {torch.get_num_threads()}.", "",
             "| operation | eager (ms) | compiled (ms) | compiled / eager |",
             "|---|---:|---:|---:|"]
    for name, fn, inp in cases:
        torch._dynamo.reset()
        eager = timeit(lambda: fn(inp), repeat=5, warmup=2) * 1e3
        compiled_fn = torch.compile(fn)
        compiled = timeit(lambda: compiled_fn(inp), repeat=5, warmup=2) * 1e3
        lines.append(f"| {name} | {eager:.1f} | {compiled:.1f} | {compiled / eager:.2f}x |")
    return "\n".join(lines)


# ---- studies (through the real trainer) ------------------------------------------------
def _step_losses(run: Path) -> list[float]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    return [e.value for e in acc.Scalars("train/loss_step")]


def _test_rows(run: Path) -> list[dict]:
    from ropelab.train.curves import read_metrics_csv

    return [r for r in read_metrics_csv(run / "metrics.csv") if r["split"] == "test"]


# Remedies for the contrastive start compared by `--study start`: key -> (description, model
# overrides, lr warm-up steps). Each names its latent_norm, so the table does not depend on the
# current default.
START_VARIANTS = {
    "none": ("paper encoder (latent_norm none), warm-up 0", {"latent_norm": "none"}, 0),
    "warmup200": ("paper encoder, warm-up 200", {"latent_norm": "none"}, 200),
    "mlp": ("paper encoder, mlp dynamics", {"latent_norm": "none", "dynamics": "mlp"}, 0),
    "batch": ("BatchNorm on the latent", {"latent_norm": "batch"}, 0),
    "layer": ("LayerNorm on the latent (default)", {"latent_norm": "layer"}, 0),
}


def study_start(data: Path, epochs: int, seeds: int, method: str,
                variants: list[str] | None = None) -> str:
    """Remedies for the collapsed start: steps until the loss leaves chance, largest step loss."""
    from ropelab.train import train

    chance = math.log(BATCH)
    lines = [f"{method}, batch {BATCH}, {epochs} epochs on {data}; chance loss ln {BATCH} = "
             f"{chance:.2f}. 'leaves chance': first step with loss < ln {BATCH} - 0.5.", "",
             "| start | seed | leaves chance (step) | max step loss | "
             "test acc per epoch |", "|---|---:|---:|---:|---|"]
    for key in variants or list(START_VARIANTS):
        name, model_over, warmup = START_VARIANTS[key]
        for seed in range(seeds):
            cfg = Config(model=parse_method_config({"method": method, **model_over}), train=TrainConfig(
                epochs=epochs, seed=seed, warmup_steps=warmup, figure_every=0))
            with tempfile.TemporaryDirectory() as tmp:
                run = train(cfg, data, Path(tmp) / "run")
                losses, rows = _step_losses(run), _test_rows(run)
            left = next((i + 1 for i, v in enumerate(losses) if v < chance - 0.5), None)
            accs = " ".join(f"{r['accuracy']:.2f}" for r in rows)
            lines.append(f"| {name} | {seed} | {left or 'never'} | {max(losses):.2f} | "
                         f"{accs} |")
    return "\n".join(lines)


@torch.no_grad()
def _transition_test_accuracy(run: Path, data: Path) -> tuple[float, float]:
    """Loss and accuracy of a run's best model on transition test batches of 128."""
    from ropelab.data.datasets import TransitionDataset
    from ropelab.train.checkpoint import checkpoint_path, load_checkpoint

    ckpt = load_checkpoint(checkpoint_path(run, "best"))
    cfg = parse_method_config(ckpt["model_config"])
    model = build_method(cfg.method, dataclasses.replace(cfg, encode_once=False))
    model.load_state_dict(ckpt["model"])
    model.eval()
    ds = TransitionDataset(data, "test")
    order = torch.randperm(len(ds), generator=torch.Generator().manual_seed(0)).tolist()
    tot_loss = tot_acc = n = 0.0
    for i in range(0, len(ds) - BATCH + 1, BATCH):  # shuffled: see train.loop.batch_indices
        loss, metrics = model.loss(ds.__getitems__(order[i:i + BATCH]))
        tot_loss, tot_acc, n = tot_loss + loss.item(), tot_acc + metrics["accuracy"], n + 1
    return tot_loss / n, tot_acc / n


def _planning_errors(run: Path, data: Path, episodes: Path, out: Path) -> dict[str, float]:
    """Final geometric error per episode id: one-step MPC (PlanConfig defaults) with the best
    checkpoint of `run` on the saved episode list `episodes`."""
    from ropelab.eval.evaluate import evaluate
    from ropelab.eval.results import load_results

    evaluate(Config(), data, out, run=run, episodes_file=episodes, progress=False)
    return {r["id"]: r["final_error"] for r in load_results(out)["episodes"]}


def study_encode_once(data: Path, epochs: int, seeds: int, method: str, warmup: int = 0,
                      episodes: Path | None = None) -> str:
    """Train `method` with and without encode_once over seeds: test accuracy on the same
    transition batches, and (with `episodes`) planning on the same saved episodes, paired."""
    from ropelab.eval.stats import paired_difference, pooled_paired_difference, summarize
    from ropelab.train import train

    lines = [f"{method}, {epochs} epochs on {data}; both scored on the same shuffled transition "
             f"test batches of {BATCH} (127 negatives), best checkpoint; train batches of {BATCH} "
             f"transitions, or {SEQ_B} trajectories = {SEQ_B * SEQ_T} transitions with "
             f"encode_once; lr warm-up {warmup} steps."
             + (f" Planning: one-step MPC, K = {PlanConfig.candidates}, {PlanConfig.actions} "
                f"actions, on the episodes of {episodes}; final geometric error (m), mean and "
                "95% CI over episodes." if episodes else ""), "",
             "| encode_once | seed | test loss | test accuracy | final error (m) | seconds |",
             "|---|---:|---:|---:|---:|---:|"]
    errors: dict[tuple[bool, int], dict[str, float]] = {}
    for once in (False, True):
        for seed in range(seeds):
            # batch_size counts transitions; the trainer makes it SEQ_B windows (batch_rows).
            cfg = Config(model=parse_method_config({"method": method, "encode_once": once}),
                         train=TrainConfig(epochs=epochs, seed=seed, figure_every=0,
                                           batch_size=BATCH, warmup_steps=warmup))
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                run = train(cfg, data, Path(tmp) / "run")
                seconds = time.perf_counter() - t0
                loss, acc = _transition_test_accuracy(run, data)
                plan = "-"
                if episodes is not None:
                    errors[once, seed] = _planning_errors(run, data, episodes, Path(tmp) / "eval")
                    s = summarize(list(errors[once, seed].values()))
                    plan = f"{s.mean:.3f} ± {s.ci95:.3f}"
            lines.append(f"| {once} | {seed} | {loss:.3f} | {acc:.3f} | {plan} | {seconds:.0f} |")
    if episodes is not None:
        lines += ["", "Paired differences of the final error, encode_once minus default "
                  "(negative: encode_once plans better), mean and 95% CI:", "",
                  "| seeds | pairs | difference (m) |", "|---|---:|---:|"]
        for seed in range(seeds):
            d = paired_difference(errors[True, seed], errors[False, seed])
            lines.append(f"| {seed} | {d.n} | {d.mean:+.3f} ± {d.ci95:.3f} |")
        d = pooled_paired_difference({str(s): errors[True, s] for s in range(seeds)},
                                     {str(s): errors[False, s] for s in range(seeds)})
        lines.append(f"| all {seeds} (episode x seed pairs) | {d.n} | {d.mean:+.3f} ± "
                     f"{d.ci95:.3f} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=8, help="timed steps per configuration")
    p.add_argument("--rounds", type=int, default=3, help="rounds of the throughput table")
    p.add_argument("--child-heap", choices=["default", "keep"], help=argparse.SUPPRESS)
    p.add_argument("--study", choices=["start", "encode_once", "compile"],
                   help="run a study instead of the throughput table")
    p.add_argument("--data", type=Path, help="data set for --study")
    p.add_argument("--epochs", type=int, default=5, help="epochs per study run")
    p.add_argument("--seeds", type=int, default=2, help="seeds per study setting")
    p.add_argument("--method", default="cfm", help="method for --study")
    p.add_argument("--variants", help="--study start: comma list of "
                   f"{','.join(START_VARIANTS)} (default: all)")
    p.add_argument("--episodes", type=Path,
                   help="--study encode_once: also plan on this saved episodes.json")
    args = p.parse_args()
    if args.child_heap:  # one round of one heap setting, for run_throughput: JSON on stdout
        print(json.dumps(bench_heap(args.child_heap, args.steps)))
        return
    if args.study is None:
        md = run_throughput(args.steps, args.rounds)
        print(md)
        write_section("train", md)
        return
    if args.study == "compile":
        md = study_compile()
        print(md)
        write_section("compile", md)
        return
    if args.data is None:
        p.error(f"--study {args.study} needs --data")
    if args.study == "start":
        variants = args.variants.split(",") if args.variants else None
        unknown = set(variants or []) - set(START_VARIANTS)
        if unknown:
            p.error(f"unknown --variants {sorted(unknown)}: use {', '.join(START_VARIANTS)}")
        print(study_start(args.data, args.epochs, args.seeds, args.method, variants))
    else:
        print(study_encode_once(args.data, args.epochs, args.seeds, args.method,
                                episodes=args.episodes))


if __name__ == "__main__":
    main()
