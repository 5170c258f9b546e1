"""Training throughput (transitions/s) of `ours` and `cfm` on this machine, and two studies.

Default: for each method, time optimizer steps at batch 128 under
  plain    fp32 NCHW, written as CFM's reference loop does it (o_t and o_{t+1} encoded in two
           separate encoder calls, NCHW tensors, the same encoder and dynamics modules)
  fp32     the trainer's hot path (`train.loop.forward_backward` + Adam), fp32
  bf16     ... with bf16 autocast, weights NCHW
  bf16+CL  ... and channels_last weights
  +compile ... and torch.compile
  +encode_once  bf16+CL with a model built with encode_once=True on sequence batches
           (13 trajectories x 11 frames -> 130 transitions per step)
and write section "train" of docs/benchmarks.md. Images are random uint8 (throughput does
not depend on content). `--steps` sets the timed steps per configuration.

`--study start --data DIR`: the contrastive start (chance plateau and spikes) under lr warm-up
0 vs TrainConfig's default, over seeds, through the real trainer; prints a Markdown table.
`--study encode_once --data DIR`: test accuracy of cfm trained with and without encode_once,
both scored on the same transition test batches; prints a Markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import write_section  # noqa: E402
from ropelab.config import Config, ModelConfig, TrainConfig, from_dict  # noqa: E402
from ropelab.models.base import WorldModel  # noqa: E402
from ropelab.models.losses import info_nce_with_accuracy  # noqa: E402
from ropelab.models.registry import build_method  # noqa: E402
from ropelab.train.distributed import LossModule  # noqa: E402
from ropelab.train.loop import forward_backward  # noqa: E402
from ropelab.utils.device import resolve_device  # noqa: E402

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
    for _ in range(WARMUP_STEPS):
        step()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    return transitions * steps / (time.perf_counter() - t0)


def bench_method(method: str, steps: int) -> dict[str, float]:
    """transitions/s per configuration for one method."""
    gen = torch.Generator().manual_seed(0)
    tb, sb = _transition_batch(gen, BATCH), _sequence_batch(gen)
    rates: dict[str, float] = {}

    def trainer_step(model, loss_fn, dtype, batch):
        opt = torch.optim.Adam(model.parameters(), lr=1e-4)

        def step():
            forward_backward(loss_fn, batch, model, opt, 1e-4, TrainConfig.grad_clip, CPU, dtype)
            opt.step()
        return step

    torch.manual_seed(0)
    model = build_method(method)
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    rates["plain fp32 NCHW (CFM loop)"] = _rate(lambda: _plain_step(model, opt, tb), BATCH, steps)
    for name, dtype, cl, comp in (("fp32", torch.float32, False, False),
                                  ("bf16", torch.bfloat16, False, False),
                                  ("bf16 + channels_last", torch.bfloat16, True, False),
                                  ("bf16 + channels_last + compile", torch.bfloat16, True, True)):
        torch.manual_seed(0)
        model = build_method(method)
        if cl:
            model = model.to(memory_format=torch.channels_last)
        loss_fn = LossModule(model)
        if comp:
            loss_fn = torch.compile(loss_fn)
        rates[name] = _rate(trainer_step(model, loss_fn, dtype, tb), BATCH, steps)
    torch.manual_seed(0)
    model = build_method(method, encode_once=True).to(memory_format=torch.channels_last)
    rates["bf16 + channels_last + encode_once"] = _rate(
        trainer_step(model, LossModule(model), torch.bfloat16, sb), SEQ_B * SEQ_T, steps)
    return rates


def run_throughput(steps: int) -> str:
    results = {m: bench_method(m, steps) for m in ("ours", "cfm")}
    names = list(results["ours"])
    lines = ["Training throughput, transitions/s at batch 128 (Adam step included; "
             f"{steps} timed steps after {WARMUP_STEPS} warm-up steps; torch threads "
             f"{torch.get_num_threads()}). Ratio: against the plain loop of the same method.", "",
             "| configuration | ours | ratio | cfm | ratio |", "|---|---:|---:|---:|---:|"]
    for n in names:
        o, c = results["ours"], results["cfm"]
        first = names[0]
        lines.append(f"| {n} | {o[n]:.1f} | {o[n] / o[first]:.2f}x | {c[n]:.1f} | "
                     f"{c[n] / c[first]:.2f}x |")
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


# Remedies for the contrastive start compared by `--study start` (name -> config overrides).
START_VARIANTS = {
    "warm-up 0 (default)": {"warmup_steps": 0},
    "warm-up 200": {"warmup_steps": 200},
    "mlp dynamics, warm-up 0": {"dynamics": "mlp", "warmup_steps": 0},
    "latent BatchNorm": {"latent_norm": "batch", "warmup_steps": 0},
    "latent LayerNorm": {"latent_norm": "layer", "warmup_steps": 0},
}


def study_start(data: Path, epochs: int, seeds: int, method: str) -> str:
    """Remedies for the collapsed start: steps until the loss leaves chance, largest step loss."""
    from ropelab.train import train

    chance = math.log(BATCH)
    lines = [f"{method}, batch {BATCH}, {epochs} epochs on {data}; chance loss ln {BATCH} = "
             f"{chance:.2f}. 'leaves chance': first step with loss < ln {BATCH} - 0.5.", "",
             "| start | seed | leaves chance (step) | max step loss | "
             "test acc per epoch |", "|---|---:|---:|---:|---|"]
    for name, over in START_VARIANTS.items():
        model_over = {k: v for k, v in over.items() if k != "warmup_steps"}
        for seed in range(seeds):
            cfg = Config(model=ModelConfig(method=method, **model_over), train=TrainConfig(
                epochs=epochs, seed=seed, warmup_steps=over["warmup_steps"], figure_every=0))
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
    cfg = from_dict(ModelConfig, ckpt["model_config"])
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


def study_encode_once(data: Path, epochs: int, seeds: int, method: str,
                      warmup: int = 0) -> str:
    from ropelab.train import train

    lines = [f"{method}, {epochs} epochs on {data}; both scored on the same shuffled transition "
             f"test batches of {BATCH} (127 negatives), best checkpoint; train batches of {BATCH} "
             f"transitions, or {SEQ_B} trajectories = {SEQ_B * SEQ_T} transitions with "
             f"encode_once; lr warm-up {warmup} steps.", "",
             "| encode_once | seed | test loss | test accuracy | seconds |",
             "|---|---:|---:|---:|---:|"]
    for once in (False, True):
        for seed in range(seeds):
            # batch_size counts transitions; the trainer makes it SEQ_B windows (batch_rows).
            batch = BATCH
            cfg = Config(model=ModelConfig(method=method, encode_once=once),
                         train=TrainConfig(epochs=epochs, seed=seed, figure_every=0,
                                           batch_size=batch, warmup_steps=warmup))
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                run = train(cfg, data, Path(tmp) / "run")
                seconds = time.perf_counter() - t0
                loss, acc = _transition_test_accuracy(run, data)
            lines.append(f"| {once} | {seed} | {loss:.3f} | {acc:.3f} | {seconds:.0f} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=4, help="timed steps per configuration")
    p.add_argument("--study", choices=["start", "encode_once"], help="run a study instead")
    p.add_argument("--data", type=Path, help="data set for --study")
    p.add_argument("--epochs", type=int, default=5, help="epochs per study run")
    p.add_argument("--seeds", type=int, default=2, help="seeds per study setting")
    p.add_argument("--method", default="cfm", help="method for --study")
    args = p.parse_args()
    if args.study is None:
        md = run_throughput(args.steps)
        print(md)
        write_section("train", md)
        return
    if args.data is None:
        p.error("--study needs --data")
    study = study_start if args.study == "start" else study_encode_once
    print(study(args.data, args.epochs, args.seeds, args.method))


if __name__ == "__main__":
    main()
