"""The one trainer: every method trains here, through `WorldModel.loss` and nothing else.

`train(cfg, data_dir, out, resume)` (the `ropelab train` verb) runs Adam with the paper's values
(TrainConfig), a linear lr warm-up, gradient-norm clipping, a held-out pass every epoch, best and
last checkpoints, metrics.csv, TensorBoard scalars and figures. See docs/training.md. The
held-out split is the data set's val split where it has one, else its test split
(`data.splits.held_out_split`): "best" is chosen on it, so with a val split no checkpoint is
chosen on an evaluation episode's start or goal.

Exact resume: a batch order is a pure function of (seed, epoch) (DistributedSampler.set_epoch),
the lr a pure function of the step, and a checkpoint holds model, optimizer, epoch, step, the
batch position inside an epoch and every RNG state; so training 2 epochs equals training 1,
stopping, and resuming 1. Random-shift augmentation (train/augment.py, off by default) draws
its shifts from a generator seeded by (seed, rank, step), so it too is a pure function of the step.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import Tensor
from torch.utils.data import DataLoader, Dataset, DistributedSampler
from tqdm import tqdm

from ropelab.config import Config, TrainConfig
from ropelab.data.layout import read_manifest
from ropelab.data.sim_version import check_dataset_simulator
from ropelab.models.base import WorldModel
from ropelab.train import distributed, rundir
from ropelab.train.augment import augment_batch, check_augment
from ropelab.train.checkpoint import checkpoint_path, load_checkpoint, save_checkpoint, \
    set_rng_state
from ropelab.train.curves import plot_curves, read_metrics_csv, write_metrics_csv
from ropelab.utils.device import autocast, resolve_precision
from ropelab.utils.errors import UserError
from ropelab.utils.heap import keep_freed_memory
from ropelab.utils.log import get_logger
from ropelab.utils.seeding import child_seed, seed_everything

log = get_logger(__name__)

FIGURE_SAMPLES = 16  # test transitions in the fixed figure batch
# curves.png is redrawn at most this often (and after the last epoch, or when the run stops):
# a draw costs ~0.3 s, a large share of a short run's epoch, nothing beside a long one's.
CURVES_EVERY_S = 30.0
# child_seed keys: model init (same on every rank), per-rank RNG streams, DataLoader generator,
# augmentation shifts
INIT_KEY, RANK_KEY, LOADER_KEY, AUGMENT_KEY = 0, 1, 2, 3
RESUME_KEYS = {"model", "optimizer", "epoch", "step", "batch_in_epoch", "rng", "method",
               "best_test_loss", "partial_epoch"}


def lr_at(step: int, tcfg: TrainConfig) -> float:
    """Linear warm-up from lr / warmup_steps to lr over the first warmup_steps steps, then lr."""
    if tcfg.warmup_steps <= 0:
        return tcfg.lr
    return tcfg.lr * min(1.0, (step + 1) / tcfg.warmup_steps)


def build_model(cfg: Config, device: torch.device) -> WorldModel:
    """The registered method, initialised from the training seed, on `device`."""
    from ropelab.models.registry import build_method

    torch.manual_seed(child_seed(cfg.train.seed, INIT_KEY))
    model = build_method(cfg.model.method, cfg.model).to(device)
    if cfg.train.channels_last:
        model = model.to(memory_format=torch.channels_last)
    return model


def build_datasets(model: WorldModel, data_dir: Path,
                   train_trajectories: int = 0) -> dict[str, Dataset]:
    """The data set view the method asks for (`model.data_kind`), for the train split and
    the held-out one (val, else test: `held_out_split`), keyed by split name; the train split
    limited to its first `train_trajectories` trajectories (0: all; the held-out split is
    always whole, so runs on different sizes validate on the same frames).

    The views raise UserError for a directory that is not a data set, an empty split, too
    few trajectories and images of another size than the models take.
    """
    from ropelab.data.datasets import dataset_for
    from ropelab.data.splits import held_out_split

    length = model.sequence_length() if model.data_kind == "sequence" else 0
    held = held_out_split(read_manifest(Path(data_dir)))
    return {s: dataset_for(model.data_kind, data_dir, s, length,
                           train_trajectories if s == "train" else 0) for s in ("train", held)}


def batch_rows(model: WorldModel, batch_size: int, branches: int = 1) -> int:
    """Rows per batch: `batch_size` counts transitions for every method, so a sequence method
    (PlaNet, encode_once) gets batch_size // T windows of T transitions, a branch method
    batch_size // B states of B drags each (at least one row); every method then sees the
    same number of transitions per step and of steps per epoch over a data set's drags."""
    if model.data_kind == "sequence":
        return max(1, batch_size // model.sequence_length())
    if model.data_kind == "branch":
        return max(1, batch_size // branches)
    return batch_size


def batch_indices(ds: Dataset, batch_size: int, info: distributed.DistInfo, *, epoch: int,
                  seed: int, drop_last: bool) -> list[list[int]]:
    """This rank's batches for `epoch`: a DistributedSampler permutation cut into batches.

    Every rank gets the same number of equal-sized batches (the sampler pads), which the
    cross-rank gather of negatives needs. Shuffled also for the test split (with a fixed
    epoch): consecutive transitions share frames (o_{t+1} of one is o_t of the next), so an
    unshuffled batch would hand each row an exact copy of its positive as a negative.
    Training drops a last partial batch when there is a full one (fewer negatives would make
    that step's loss incomparable).
    """
    sampler = DistributedSampler(ds, num_replicas=info.world_size, rank=info.rank,
                                 shuffle=True, seed=seed)
    sampler.set_epoch(epoch)
    idx = list(sampler)
    batches = [idx[i:i + batch_size] for i in range(0, len(idx), batch_size)]
    if drop_last and len(batches) > 1 and len(batches[-1]) < batch_size:
        batches.pop()
    return batches


def _loader(ds: Dataset, batches: list[list[int]], tcfg: TrainConfig, epoch: int) -> DataLoader:
    from ropelab.data.datasets import collate_batched

    # A generator seeded per epoch keeps the global torch RNG out of the loader (exact resume).
    gen = torch.Generator().manual_seed(child_seed(tcfg.seed, LOADER_KEY, epoch))
    return DataLoader(ds, batch_sampler=batches, collate_fn=collate_batched,
                      num_workers=tcfg.num_workers, generator=gen)


def compile_loss(loss_fn: torch.nn.Module) -> Any:
    """torch.compile for a loss module, with `.item()` captured in the graph.

    A method's loss returns its metrics as Python floats (`WorldModel.loss`), so without
    capture_scalar_outputs dynamo breaks the graph at each `.item()` and warns. (On this CPU
    compile is slower than eager anyway: docs/training.md, "Speed".)
    """
    torch._dynamo.config.capture_scalar_outputs = True
    return torch.compile(loss_fn)


def forward_backward(loss_fn: Any, batch: dict[str, Tensor], model: WorldModel,
                     optimizer: torch.optim.Optimizer, lr: float, grad_clip: float,
                     device: torch.device, dtype: torch.dtype,
                     ) -> tuple[Tensor, dict[str, float], Tensor]:
    """The hot path up to the optimizer step: autocast loss, backward, gradient-norm clip.

    Returns (loss, metrics, total gradient norm before clipping); the caller checks both for
    finiteness and then calls `optimizer.step()`. bench/bench_train.py times this same function.
    """
    for group in optimizer.param_groups:
        group["lr"] = lr
    with autocast(device, dtype):
        loss, metrics = loss_fn(batch)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    max_norm = grad_clip if grad_clip > 0 else math.inf
    grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), max_norm)
    return loss, metrics, grad_norm


def _to(batch: dict[str, Tensor], device: torch.device) -> dict[str, Tensor]:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def _transitions(batch: dict[str, Tensor]) -> int:
    """Transitions in a batch: B for transition batches, B T for sequence batches."""
    return batch["action"].shape[:-1].numel()


@dataclass
class _Mean:
    """Sample-weighted means of loss and metrics, reduced over ranks at the end."""

    sums: dict[str, float] = field(default_factory=dict)
    n: int = 0

    def add(self, loss: float, metrics: dict[str, float], weight: int) -> None:
        for key, value in {"loss": loss, **metrics}.items():
            self.sums[key] = self.sums.get(key, 0.0) + float(value) * weight
        self.n += weight

    def result(self, info: distributed.DistInfo, device: torch.device) -> dict[str, float]:
        keys = sorted(self.sums)
        t = torch.tensor([self.sums[k] for k in keys] + [self.n], dtype=torch.float64,
                         device=device)
        t = distributed.all_reduce_sum(t, info).tolist()
        return {k: v / max(t[-1], 1.0) for k, v in zip(keys, t[:-1])}


class _StopSignal:
    """SIGINT/SIGTERM set a flag; the loop saves last.pt at the next step boundary and exits."""

    def __init__(self) -> None:
        self.signum = 0
        self._old: dict[int, Any] = {}

    def __enter__(self) -> _StopSignal:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.signum = signum

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)


def train(cfg: Config, data_dir: Path, out: Path, resume: bool = False,
          allow_sim_mismatch: bool = False) -> Path:
    """Train `cfg.model.method` on the data set `data_dir` into the run directory `out`.

    Runs as one process, or as one rank of a torchrun job (DDP) with no change. Returns `out`.
    Raises UserError for bad input: a wrong data path, images of another size, an unknown
    method, a resume that does not match the run, a non-finite loss or gradient.
    """
    check_augment(cfg.train)
    data_dir, out = Path(data_dir), Path(out)
    data_hash = rundir.manifest_hash(data_dir)
    check_dataset_simulator(data_dir, allow_sim_mismatch)
    if resume:
        rundir.check_resume(cfg, out, data_hash)
    else:
        rundir.check_fresh(out)
    info, device = distributed.setup(cfg.train.device)
    try:
        _Trainer(cfg, data_dir, out, resume, data_hash, info, device).run()
    except BaseException:
        distributed.teardown(info, finished=False)
        raise
    distributed.teardown(info, finished=True)
    return out


class _Trainer:
    """State of one training run; `run` is the loop. Only rank 0 writes files."""

    def __init__(self, cfg: Config, data_dir: Path, out: Path, resume: bool, data_hash: str,
                 info: distributed.DistInfo, device: torch.device) -> None:
        self.cfg, self.tcfg, self.out, self.info, self.device = cfg, cfg.train, out, info, device
        self.dtype = resolve_precision(cfg.train.precision, device)
        # CPU steps re-allocate large activations every step (utils/heap.py; bench_train.py)
        self.kept_heap = device.type == "cpu" and keep_freed_memory()
        self.model = build_model(cfg, device)
        self.data = build_datasets(self.model, data_dir, cfg.train.trajectories)
        self.held_out = next(s for s in self.data if s != "train")  # what "best" is chosen on
        branches = self.data["train"].branches if self.model.data_kind == "branch" else 1
        self.batch_rows = batch_rows(self.model, self.tcfg.batch_size, branches)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=cfg.train.lr,
                                          weight_decay=cfg.train.weight_decay)
        self.loss_module = distributed.LossModule(self.model)
        step_fn = distributed.wrap(self.loss_module, info, device)
        self.step_fn = compile_loss(step_fn) if cfg.train.compile else step_fn
        self.epoch = self.step = self.skip = 0
        self.partial = _Mean()  # train sums of the epoch in progress (saved on interrupt)
        self.best = math.inf
        self.rows: list[dict[str, Any]] = []
        self.curves_drawn = (time.monotonic(), 0)  # when curves.png was drawn, from how many rows
        rank_seed = child_seed(cfg.train.seed, RANK_KEY, info.rank)
        if resume:
            self._restore()
        else:
            seed_everything(rank_seed)
        if info.is_main:
            rundir.write_run_files(cfg, out, data_dir, data_hash, resumed=resume, extra={
                "seeds": {"init": child_seed(cfg.train.seed, INIT_KEY), "rank0": rank_seed},
                "world_size": info.world_size, "device": str(device),
                "precision": str(self.dtype).removeprefix("torch."),
                "parameters": sum(p.numel() for p in self.model.parameters()),
                "data_kind": self.model.data_kind, "keep_freed_memory": self.kept_heap,
                "transitions": {s: len(d) for s, d in self.data.items()},
            })
        self.figure_batch = self._figure_batch()

    def _restore(self) -> None:
        path = checkpoint_path(self.out, "last")
        # Loaded on the CPU: RNG states must be CPU tensors (torch.set_rng_state refuses a CUDA
        # one), and load_state_dict copies weights and optimizer moments to the device, leaving
        # Adam's step counters on the CPU, where an uninterrupted run keeps them.
        ckpt = load_checkpoint(path)
        missing = RESUME_KEYS - set(ckpt)
        if missing:
            raise UserError(f"--resume: {path} lacks {sorted(missing)} (written by another "
                            "ropelab version); start a new run")
        if ckpt["method"] != self.cfg.model.method:
            raise UserError(f"--resume: {self.out} holds a {ckpt['method']!r} checkpoint, "
                            f"not {self.cfg.model.method!r}")
        self.model.load_state_dict(ckpt["model"])
        self.optimizer.load_state_dict(ckpt["optimizer"])
        self.epoch, self.step, self.skip = ckpt["epoch"], ckpt["step"], ckpt["batch_in_epoch"]
        self.best = ckpt["best_test_loss"]
        self.partial = _Mean(dict(ckpt["partial_epoch"]["sums"]), ckpt["partial_epoch"]["n"])
        self.rows = [r for r in read_metrics_csv(self.out / "metrics.csv")
                     if r["epoch"] <= self.epoch]
        # Other ranks' RNG streams are not saved (only rank 0 writes): they restart from a
        # seed keyed by the step. Single-process resume is exact.
        if self.info.is_main:
            set_rng_state(ckpt["rng"])
        else:
            seed_everything(child_seed(self.tcfg.seed, RANK_KEY, self.info.rank, self.step))
        log.info("resuming %s at epoch %d, step %d", self.out, self.epoch, self.step)

    def _figure_batch(self) -> dict[str, Tensor]:
        """A fixed batch of test samples, evenly spaced through the split."""
        ds = self.data[self.held_out]
        n = min(FIGURE_SAMPLES, len(ds))
        idx = [round(i * (len(ds) - 1) / max(n - 1, 1)) for i in range(n)]
        return _to(ds.__getitems__(idx), self.device)

    # ---- the loop ---------------------------------------------------------------------
    def run(self) -> Path:
        tb = self._tensorboard()
        try:
            with _StopSignal() as stop:
                while self.epoch < self.tcfg.epochs:
                    self._epoch(self.epoch + 1, stop, tb)
        finally:
            if tb is not None:
                tb.close()
            if self.info.is_main and self.curves_drawn[1] < len(self.rows):
                self._draw_curves()
        return self.out

    def _draw_curves(self) -> None:
        plot_curves(self.rows, self.out / "figures" / "curves.png", title=self.cfg.model.method)
        self.curves_drawn = (time.monotonic(), len(self.rows))

    def _tensorboard(self) -> Any:
        if not self.info.is_main:
            return None
        from torch.utils.tensorboard import SummaryWriter

        return SummaryWriter(log_dir=str(self.out / "tb"), purge_step=self.step or None)

    def _epoch(self, epoch: int, stop: _StopSignal, tb: Any) -> None:
        t0 = time.perf_counter()
        batches = batch_indices(self.data["train"], self.batch_rows, self.info,
                                epoch=epoch, seed=self.tcfg.seed, drop_last=True)
        if self.tcfg.max_steps_per_epoch > 0:
            batches = batches[:self.tcfg.max_steps_per_epoch]
        done, self.skip = self.skip, 0
        mean, self.partial = self.partial, _Mean()  # a mid-epoch resume carries its sums
        bar = tqdm(_loader(self.data["train"], batches[done:], self.tcfg, epoch),
                   total=len(batches), initial=done, desc=f"epoch {epoch}/{self.tcfg.epochs}",
                   disable=not self.info.is_main, leave=False, dynamic_ncols=True)
        self.model.train()
        for batch in bar:
            loss, metrics, n, stopping = self._step(_to(batch, self.device), epoch, stop)
            done += 1
            mean.add(loss, metrics, n)
            if tb is not None:
                tb.add_scalar("train/loss_step", loss, self.step)
                tb.add_scalar("train/lr", lr_at(self.step - 1, self.tcfg), self.step)
            rate = mean.n * self.info.world_size / (time.perf_counter() - t0)
            bar.set_postfix(loss=f"{loss:.3f}", acc=f"{metrics.get('accuracy', math.nan):.3f}",
                            tps=f"{rate:.0f}", refresh=False)
            if stopping:
                self.partial = mean
                self._save("last", epoch - 1, done)
                self._exit(stop.signum)
        bar.close()
        seconds = time.perf_counter() - t0
        train_row = mean.result(self.info, self.device)
        test_row = self.evaluate()
        if not math.isfinite(test_row["loss"]):
            raise UserError(f"{self.held_out} loss is {test_row['loss']} after epoch {epoch} (step "
                            f"{self.step}); kept the last good checkpoint "
                            f"{checkpoint_path(self.out, 'last')}; try a lower --lr")
        self.epoch, self.partial = epoch, _Mean()
        self._write_figure(epoch)
        self._log_epoch(epoch, train_row, test_row, seconds, tb)
        if test_row["loss"] < self.best:
            self.best = test_row["loss"]
            self._save("best", epoch, 0, test_row["loss"])
        self._save("last", epoch, 0, test_row["loss"])
        if self._agree(stop.signum != 0):
            self._exit(stop.signum)

    def _step(self, batch: dict[str, Tensor], epoch: int,
              stop: _StopSignal) -> tuple[float, dict[str, float], int, bool]:
        """One optimizer step; a non-finite loss or gradient stops before the weights change.

        Returns (loss, metrics, transitions, stop) where stop says some rank got SIGINT/SIGTERM;
        one all-reduce per step makes every rank agree on both checks.
        """
        lr = lr_at(self.step, self.tcfg)
        if self.tcfg.augment_shift:
            batch = augment_batch(batch, self.tcfg.augment_shift, self.tcfg.augment_pairs,
                                  self._augment_generator())
        loss, metrics, grad_norm = forward_backward(self.step_fn, batch, self.model,
                                                    self.optimizer, lr, self.tcfg.grad_clip,
                                                    self.device, self.dtype)
        value = loss.item()
        bad_loss, bad_grad, stopping = distributed.any_rank(
            [not math.isfinite(value), not bool(torch.isfinite(grad_norm)), stop.signum != 0],
            self.info, self.device)
        if bad_loss or bad_grad:
            what = "loss" if bad_loss else "gradient norm"
            last = checkpoint_path(self.out, "last")
            kept = (f"kept the last good checkpoint {last} (epoch {self.epoch})" if self.epoch
                    else "no epoch had finished, so there is no checkpoint")
            raise UserError(f"non-finite {what} at step {self.step + 1} (epoch {epoch}, lr "
                            f"{lr:.3g}); stopped, {kept}; try a lower --lr or more "
                            "train.warmup_steps")
        self.optimizer.step()
        self.step += 1
        self.model.on_step(self.step)
        return value, metrics, _transitions(batch), stopping

    def _augment_generator(self) -> torch.Generator:
        """This step's shifts: a CPU generator keyed by (seed, rank, step), apart from the global
        RNG, so resume (also mid-epoch, also on other ranks) draws the same shifts."""
        key = child_seed(self.tcfg.seed, AUGMENT_KEY, self.info.rank, self.step)
        return torch.Generator().manual_seed(key)

    def _agree(self, flag: bool) -> bool:
        return distributed.any_rank([flag], self.info, self.device)[0]

    def _exit(self, signum: int) -> None:
        name = signal.Signals(signum).name if signum else "a signal on another rank"
        log.info("%s: saved %s at step %d; continue with --resume", name,
                 checkpoint_path(self.out, "last"), self.step)
        raise SystemExit(128 + (signum or signal.SIGTERM))

    @torch.no_grad()
    def evaluate(self) -> dict[str, float]:
        """Sample-weighted loss and metrics over the whole held-out split (all ranks).

        The same shuffled held-out batches every epoch (a fixed sampler epoch), so epochs
        compare.
        """
        ds = self.data[self.held_out]
        batches = batch_indices(ds, self.batch_rows, self.info, epoch=0,
                                seed=self.tcfg.seed, drop_last=False)
        mean = _Mean()
        self.model.eval()
        for batch in _loader(ds, batches, self.tcfg, 0):
            batch = _to(batch, self.device)
            with autocast(self.device, self.dtype):
                loss, metrics = self.loss_module(batch)
            mean.add(loss.item(), metrics, _transitions(batch))
        self.model.train()
        return mean.result(self.info, self.device)

    # ---- files (rank 0) ---------------------------------------------------------------
    def _save(self, which: str, epoch: int, batch_in_epoch: int,
              test_loss: float = math.nan) -> None:
        if self.info.is_main:
            save_checkpoint(checkpoint_path(self.out, which), self.model, self.optimizer,
                            epoch=epoch, step=self.step, batch_in_epoch=batch_in_epoch,
                            best_test_loss=self.best, test_loss=test_loss,
                            partial_epoch={"sums": self.partial.sums, "n": self.partial.n})

    def _write_figure(self, epoch: int) -> None:
        """The method's figure on the fixed test batch (called on every rank: it may gather)."""
        every = self.tcfg.figure_every
        if every <= 0 or epoch % every:
            return
        self.model.eval()
        with torch.no_grad(), autocast(self.device, self.dtype):
            image = self.model.figure(self.figure_batch)
        self.model.train()
        if image is None or not self.info.is_main:
            return
        from PIL import Image

        from ropelab.utils.io import atomic_write

        with atomic_write(self.out / "figures" / f"epoch_{epoch:03d}.png") as f:
            Image.fromarray(image).save(f, format="PNG")

    def _log_epoch(self, epoch: int, train_row: dict[str, float], test_row: dict[str, float],
                   seconds: float, tb: Any) -> None:
        lr = lr_at(self.step - 1, self.tcfg)
        held = self.held_out
        for split, row in (("train", train_row), (held, test_row)):
            self.rows.append({"epoch": epoch, "step": self.step, "split": split, **row,
                              "lr": lr, "seconds": round(seconds, 3)})
        if not self.info.is_main:
            return
        write_metrics_csv(self.out / "metrics.csv", self.rows)
        for split, row in (("train", train_row), (held, test_row)):
            for key, value in row.items():
                tb.add_scalar(f"{split}/{key}", value, self.step)
        tb.flush()
        if time.monotonic() - self.curves_drawn[0] >= CURVES_EVERY_S:
            self._draw_curves()
        acc = {s: f" acc {r['accuracy']:.3f}" if "accuracy" in r else ""
               for s, r in (("train", train_row), (held, test_row))}
        log.info("epoch %d/%d step %d: train loss %.4f%s | %s loss %.4f%s | %.1f s",
                 epoch, self.tcfg.epochs, self.step, train_row["loss"], acc["train"], held,
                 test_row["loss"], acc[held], seconds)
