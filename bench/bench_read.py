"""Random-access read speed of the data set views, one core, warm page cache.

Target: random access must feed training at >= 5,000 transitions/s on one core from a warm
page cache, so that reading the data never limits a training step. Measures a shuffled
DataLoader (batch 128, the paper's batch size) over TransitionDataset and SequenceDataset with
the batched `__getitems__` path, against the per-item path (`__getitem__` + default collate)
as the baseline, in the same run.

    python bench/bench_read.py [--data DIR]   (default: collect a small data set first)
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402
from torch.utils.data import DataLoader  # noqa: E402

from bench.common import write_section  # noqa: E402
from ropelab.config import Config, DataConfig  # noqa: E402
from ropelab.data.datasets import SequenceDataset, TransitionDataset, collate_batched  # noqa
from ropelab.data.readers import open_dataset  # noqa: E402

BATCH = 128  # paper's batch size
TARGET = 5000  # transitions/s on one core (module docstring)


class PerItem(torch.utils.data.Dataset):
    """The baseline: the same view read one item at a time (no `__getitems__`)."""

    def __init__(self, view: torch.utils.data.Dataset):
        self.view = view

    def __len__(self) -> int:
        return len(self.view)

    def __getitem__(self, index: int) -> dict:
        return self.view[index]


def rate(loader: DataLoader, items_per_sample: int, min_samples: int) -> float:
    """Samples (x items_per_sample) per second over whole shuffled epochs, after one warm-up."""
    for _ in loader:  # warm the page cache and the memory maps
        pass
    n, t0 = 0, time.perf_counter()
    while n < min_samples:
        for batch in loader:
            n += batch["action"].shape[0]
    return n * items_per_sample / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, help="an existing data set (T >= 10)")
    parser.add_argument("--samples", type=int, default=20000, help="samples timed per view")
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.data
        if root is None:
            from ropelab.data.collect import collect

            root = collect(Config(data=DataConfig(trajectories=48, length=10, test_trajectories=1,
                                                  shard_trajectories=4, workers=1)),
                           Path(tmp) / "data")
        shards = open_dataset(root).manifest["splits"]["train"]["shards"]
        T = open_dataset(root).split("train").length
        trans = TransitionDataset(root, "train")
        seq = SequenceDataset(root, "train", length=min(10, T))
        g = torch.Generator().manual_seed(0)
        batched = rate(DataLoader(trans, BATCH, shuffle=True, collate_fn=collate_batched,
                                  generator=g), 1, args.samples)
        per_item = rate(DataLoader(PerItem(trans), BATCH, shuffle=True, generator=g), 1,
                        args.samples // 4)
        seq_rate = rate(DataLoader(seq, BATCH, shuffle=True, collate_fn=collate_batched,
                                   generator=g), seq.length, args.samples // seq.length)
    rows = [
        ("TransitionDataset, batched `__getitems__`", f"**{batched:,.0f}**",
         f"{batched / per_item:.1f}x per-item"),
        ("TransitionDataset, per-item `__getitem__` + default collate (baseline)",
         f"{per_item:,.0f}", "1.0x"),
        (f"SequenceDataset (L = {seq.length}), batched, counted in transitions",
         f"{seq_rate:,.0f}", f"{seq_rate / seq.length:,.0f} windows/s"),
    ]
    table = "| view | transitions/s | note |\n|---|---|---|\n" + \
        "\n".join(f"| {a} | {b} | {c} |" for a, b, c in rows)
    text = (
        "## Data set random access (`ropelab.data.datasets`)\n\n"
        f"Shuffled DataLoader, batch {BATCH}, `num_workers=0`, one torch thread, warm page "
        f"cache; {len(trans)} transitions in {len(shards)} shards. Target >= {TARGET:,} "
        f"transitions/s: {'met' if batched >= TARGET else 'NOT met'} "
        f"({batched / TARGET:.1f}x the target). Load average at the end: "
        f"{os.getloadavg()[0]:.1f}.\n\n" + table
    )
    print(text)
    write_section("read", text)


if __name__ == "__main__":
    main()
