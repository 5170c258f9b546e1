"""The splits of a data set, what reads each, and the seed stream each is drawn from.

- `train`: what the models learn from.
- `test`: the start states and random goals of the selection draw (the episode list every
  row is compared and chosen on, eval/episodes.py).
- `val` (`data.val_trajectories`): what a run's checkpoint is chosen on and what the screens
  (diagnostics, the action-ranking check) read, so no choice is made on an evaluation
  episode's start or goal. A data set without it falls back to `test`, as before the split
  existed.
- `confirm` (`data.confirm_trajectories`): the start states of the confirmation draw, which
  nothing was chosen on (docs/evaluation.md, "Selection and confirmation").

Shard `i` of split `s` is made from `child_seed(data.seed, SPLIT_STREAMS[s], i)` alone: train
and test keep the streams 0 and 1 they always had, so adding a val or confirm split changes
no byte of the other two.
"""

from __future__ import annotations

from typing import Any

from ropelab.data.layout import SPLITS

VAL, CONFIRM = "val", "confirm"
EXTRA_SPLITS = (VAL, CONFIRM)  # collected only when their data.*_trajectories is set
# split -> its `s` in child_seed(seed, s, i): the format's own splits first, in their order
SPLIT_STREAMS = {name: s for s, name in enumerate((*SPLITS, *EXTRA_SPLITS))}


def has_split(manifest: dict[str, Any], name: str) -> bool:
    """Whether the data set of `manifest` holds a non-empty split `name`."""
    return bool(manifest.get("splits", {}).get(name, {}).get("shards"))


def held_out_split(manifest: dict[str, Any]) -> str:
    """The split checkpoint choice and the screens read: `val` where the data set has one,
    else `test` (a data set collected without `data.val_trajectories`)."""
    return VAL if has_split(manifest, VAL) else "test"
