"""The paired episode list: generated once from a seed, saved, and run by every method.

An episode is (start state, goal, seed, DR parameters). Starts are the first frames of the
data set's held-out TEST trajectories; a named goal ("0", "45", "90", "135") is the straight
rope of `sim.goal` (any shaped goal of the registry `task.GOALS`); a "random" goal is the final
state of ANOTHER test trajectory (docs/paper.md, "Evaluation").
Episode j of every goal starts from the same test trajectory, and episode (goal, j) depends
only on (EvalConfig.seed, the goal's seed key, j) (`task.goal_seed_key`: the built-in goals
keep their keys, a new goal gets one from its name), so a list with fewer goals or episodes is
a sub-list of a larger one, and registering a goal changes no existing episode.

Two draws (docs/evaluation.md, "Selection and confirmation"): the SELECTION draw above, from
the test split, is the list rows are compared and chosen on. The CONFIRMATION draw
(`draw=CONFIRMATION`: the data set's confirm split, another eval seed) gives every episode a
start of its own: episode j of the i-th goal starts from trajectory `order[j * G + i]` of a
seeded permutation of the split (G goals), so the first N episodes of each goal (the oracle's
subset) start from G * N distinct states and a list with fewer episodes is a sub-list. Its
meta names the draw (`draw`), which every result run on it copies.

The goal image is rendered from the goal state in the episode's own world (same DR visuals as
the observations), so a learned model compares like with like. With `EvalConfig.dr` (or a
`randomization.level` above none: the higher of the two, `RandomizationConfig.applied`) each
episode draws fresh DR (or hard) parameters from its seed; the DR of the test split's collection (if
any) is only recorded (`test_split_dr`), since a start state is valid under any DR draw.

`episodes.json` (format "ropelab-episodes-v1") is self-contained: sim config, states (float64
as JSON numbers, which round-trip exactly), goal images as base64 PNG, and a `digest` of it
all that keys caches (the oracle's) and proves two results ran the same episodes.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from ropelab.config import EvalConfig, RandomizationConfig, SimConfig, from_dict, to_dict
from ropelab.task import GOALS, RANDOM_GOAL, goal_seed_key
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_user_json, write_json
from ropelab.utils.seeding import child_seed, make_rng

FORMAT = "ropelab-episodes-v1"
# child_seed streams under EvalConfig.seed; the confirmation draw's start order has its own
_STREAM_EPISODE, _STREAM_GOAL_TRAJ, _STREAM_CONFIRM_STARTS = 1, 2, 3
SELECTION, CONFIRMATION = "selection", "confirmation"  # the draws; a list's meta `draw`
SPLIT_OF_DRAW = {SELECTION: "test", CONFIRMATION: "confirm"}  # where each draw's starts are


@dataclass
class Episode:
    """One evaluation episode; every controller starts from exactly this."""

    id: str  # "<goal>/<index>", unique in a list; results are paired on it
    goal: str  # "0" | "45" | "90" | "135" | "random"
    index: int  # j-th episode of this goal
    seed: int  # the controller's rng for this episode: make_rng(seed)
    start_trajectory: int  # trajectory of the draw's split whose first frame is the start
    start_state: np.ndarray  # float64 physics state (RopeWorld.get_state)
    goal_links: np.ndarray  # (25, 2) metres
    goal_state: np.ndarray  # float64 physics state of the goal
    goal_image: np.ndarray  # uint8 (H, W, 3), rendered in this episode's world
    goal_trajectory: int | None = None  # the other test trajectory of a "random" goal
    dr: dict | None = None  # DR parameters (RopeWorld.apply_dr), None without DR

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "goal": self.goal, "index": self.index, "seed": self.seed,
                "start_trajectory": self.start_trajectory,
                "start_state": self.start_state.tolist(),
                "goal_trajectory": self.goal_trajectory,
                "goal_links": self.goal_links.tolist(), "goal_state": self.goal_state.tolist(),
                "goal_image_png": encode_png(self.goal_image), "dr": self.dr}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Episode:
        return cls(id=d["id"], goal=d["goal"], index=int(d["index"]), seed=int(d["seed"]),
                   start_trajectory=int(d["start_trajectory"]),
                   start_state=np.asarray(d["start_state"], dtype=np.float64),
                   goal_links=np.asarray(d["goal_links"], dtype=np.float64),
                   goal_state=np.asarray(d["goal_state"], dtype=np.float64),
                   goal_image=decode_png(d["goal_image_png"]),
                   goal_trajectory=d.get("goal_trajectory"), dr=d.get("dr"))


@dataclass
class EpisodeSet:
    """A saved episode list with the simulator it runs in."""

    episodes: list[Episode]
    sim: SimConfig
    meta: dict[str, Any] = field(default_factory=dict)  # data set, eval config, test_split_dr

    @property
    def digest(self) -> str:
        """sha256 (16 hex) of the sim config and every episode: equal digest = same episodes."""
        blob = json.dumps([to_dict(self.sim), [e.to_json() for e in self.episodes]],
                          sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def head(self, per_goal: int) -> EpisodeSet:
        """The first `per_goal` episodes of each goal, in list order (all when 0): a sub-list
        whose episodes are exactly those of the full list, so results on it pair with it."""
        if per_goal == 0:
            return self
        seen: dict[str, int] = {}
        kept = []
        for e in self.episodes:
            seen[e.goal] = seen.get(e.goal, 0) + 1
            if seen[e.goal] <= per_goal:
                kept.append(e)
        return EpisodeSet(kept, self.sim, dict(self.meta))

    @property
    def draw(self) -> str:
        """SELECTION or CONFIRMATION: which draw the list is (lists without the key are
        selection draws, written before the confirmation draw existed)."""
        return self.meta.get("draw", SELECTION)

    def by_goal(self) -> dict[str, list[Episode]]:
        out: dict[str, list[Episode]] = {}
        for e in self.episodes:
            out.setdefault(e.goal, []).append(e)
        return out


def encode_png(image: np.ndarray) -> str:
    """uint8 HWC RGB -> base64 PNG text (lossless)."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8), "RGB").save(buf, "PNG")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def decode_png(text: str) -> np.ndarray:
    """base64 PNG text -> uint8 HWC RGB."""
    with Image.open(io.BytesIO(base64.b64decode(text))) as im:
        return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()


def check_goals(goals: tuple[str, ...] | list[str]) -> None:
    """UserError naming the first unknown goal."""
    for g in goals:
        if g not in GOALS:
            raise UserError(f"unknown goal {g!r}: use a comma list of {', '.join(GOALS.names())}")
    if not goals:
        raise UserError("no goals given: use e.g. --goals 90,0,135,45,random")


def make_episode_set(data_dir: Path, eval_cfg: EvalConfig, sim: SimConfig | None = None,
                     randomization: RandomizationConfig | None = None,
                     draw: str = SELECTION) -> EpisodeSet:
    """Draw the episode list for `eval_cfg` from `data_dir`'s held-out split (see module doc):
    the test split for the SELECTION draw, the confirm split for the CONFIRMATION draw.

    `sim` defaults to the data set's simulator config; another one is a UserError, since the
    test states belong to the data set's model. `randomization` (the DR ranges, used only with
    `eval_cfg.dr`) defaults to the data set's ranges, else RandomizationConfig().
    """
    from ropelab.data.identity import recorded
    from ropelab.data.readers import open_dataset
    from ropelab.sim import RopeWorld, goal as named_goal
    from ropelab.sim.randomize import draw_dr

    check_goals(eval_cfg.goals)
    if eval_cfg.episodes < 1:
        raise UserError(f"eval.episodes must be >= 1, got {eval_cfg.episodes}")
    if draw not in SPLIT_OF_DRAW:
        raise ValueError(f"unknown draw {draw!r}: {SELECTION} or {CONFIRMATION}")
    split = SPLIT_OF_DRAW[draw]
    ds = open_dataset(data_dir)
    has_test = bool(ds.manifest.get("splits", {}).get(split, {}).get("shards"))
    n_test = ds.split(split).n_trajectories if has_test else 0
    if n_test == 0 and draw == CONFIRMATION:
        raise UserError(f"{data_dir} has no confirm split: the confirmation draw starts from "
                        "it; collect with --set data.confirm_trajectories=N")
    if n_test == 0:
        raise UserError(f"{data_dir} has no test split: evaluation starts from held-out "
                        "trajectories; collect with --test-trajectories >= 1")
    if sim is not None and to_dict(sim) != to_dict(ds.sim):
        raise UserError(f"{data_dir} was collected with another sim config than the one given; "
                        "evaluate with the data set's sim config (drop the sim.* overrides)")
    sim = ds.sim
    if RANDOM_GOAL in eval_cfg.goals and n_test < 2:
        raise UserError(f"{data_dir}: a 'random' goal needs >= 2 test trajectories")
    rcfg = randomization or ds.randomization or RandomizationConfig()
    applied = rcfg.applied(eval_cfg.dr)  # the level: the higher of rcfg's and eval.dr's
    test = ds.split(split)
    last = test.length  # index of a trajectory's final frame
    start_of = _confirmation_starts(data_dir, eval_cfg, n_test) if draw == CONFIRMATION \
        else _selection_starts(eval_cfg, n_test)

    world = RopeWorld(sim)
    episodes: list[Episode] = []
    try:
        for i, g in enumerate(eval_cfg.goals):
            gkey = goal_seed_key(g)
            fixed = None if g == RANDOM_GOAL else named_goal(g, sim)
            for j in range(eval_cfg.episodes):
                seed = child_seed(eval_cfg.seed, _STREAM_EPISODE, gkey, j)
                start = start_of(i, j)
                dr = draw_dr(applied, make_rng(seed, 0), n_links=sim.n_links,
                             table_half_m=sim.table_half_m) if applied else None
                other = None
                if fixed is None:
                    other = int(make_rng(eval_cfg.seed, _STREAM_GOAL_TRAJ, j)
                                .integers(0, n_test - 1))
                    other += other >= start  # any test trajectory but the start's
                    goal_links = test.links(other, last)[0].astype(np.float64)
                    goal_state = test.states(other, last)[0]
                else:
                    goal_links = np.asarray(fixed.links, dtype=np.float64)
                    goal_state = np.asarray(fixed.state, dtype=np.float64)
                world.apply_dr(dr)
                world.set_state(goal_state)
                episodes.append(Episode(
                    id=f"{g}/{j:04d}", goal=g, index=j, seed=seed, start_trajectory=start,
                    start_state=test.states(start, 0)[0], goal_links=goal_links,
                    goal_state=goal_state, goal_image=world.render(), goal_trajectory=other,
                    dr=dr))
    finally:
        world.close()
    meta = {"data": str(Path(data_dir).resolve()), "data_config_id": ds.manifest.get("config_id"),
            "test_split_dr": bool(ds.manifest["config"]["data"]["dr"]),
            f"{split}_trajectories": int(n_test), "eval": to_dict(eval_cfg),
            "randomization": recorded(rcfg) if applied else None}
    if draw == CONFIRMATION:  # a selection list's meta stays what it always was
        meta.update(draw=CONFIRMATION, split=split)
    return EpisodeSet(episodes, sim, meta)


def _selection_starts(eval_cfg: EvalConfig, n: int) -> Callable[[int, int], int]:
    """(goal index, j) -> start trajectory: episode j of every goal from the same one."""
    order = make_rng(eval_cfg.seed).permutation(n)
    return lambda i, j: int(order[j % n])


def _confirmation_starts(data_dir: Path, eval_cfg: EvalConfig, n: int
                         ) -> Callable[[int, int], int]:
    """(goal index, j) -> start trajectory: a start of its own for every episode; UserError
    when the confirm split holds fewer trajectories than the list has episodes."""
    goals = len(eval_cfg.goals)
    needed = goals * eval_cfg.episodes
    if n < needed:
        raise UserError(f"{data_dir}: the confirmation draw gives each of its {needed} episodes "
                        f"({goals} goals x {eval_cfg.episodes}) a start of its own, but the "
                        f"confirm split holds {n} trajectories; collect with "
                        f"--set data.confirm_trajectories={needed} (or more)")
    order = make_rng(eval_cfg.seed, _STREAM_CONFIRM_STARTS).permutation(n)
    return lambda i, j: int(order[j * goals + i])


def save_episodes(path: Path, eset: EpisodeSet) -> Path:
    """Write `episodes.json` atomically; returns the path."""
    write_json(path, {"format": FORMAT, "digest": eset.digest, "sim": to_dict(eset.sim),
                      **eset.meta, "episodes": [e.to_json() for e in eset.episodes]})
    return Path(path)


def load_episodes(path: Path) -> EpisodeSet:
    """Read an `episodes.json`; UserError if it is missing, foreign or was edited."""
    path = Path(path)
    d = read_user_json(path, f"episodes file not found: {path}")
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise UserError(f"{path} is not a {FORMAT} episode list (written by ropelab eval)")
    meta = {k: v for k, v in d.items() if k not in ("format", "digest", "sim", "episodes")}
    eset = EpisodeSet([Episode.from_json(e) for e in d["episodes"]],
                      from_dict(SimConfig, d["sim"], "episodes.sim"), meta)
    if eset.digest != d.get("digest"):
        raise UserError(f"{path}: digest mismatch (the file was edited); regenerate it")
    return eset
