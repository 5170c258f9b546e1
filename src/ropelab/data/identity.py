"""What decides a data set's bytes: its config identity (`config_id`, which resume, verify
and every shard entry check) and the study's key for its directory (`key_view`).

A field that changes no byte (the worker count, the output path, a key-neutral field at its
default, the settings of a feature that is off) is left out of both, so data sets collected
before such a field existed keep their IDs and their directories.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from ropelab.config import DataConfig, RandomizationConfig, SimConfig, config_hash
from ropelab.data.layout import NEUTRAL_DATA_DEFAULTS, branch_count
from ropelab.utils.errors import UserError

NOT_IDENTITY = ("workers", "out")  # DataConfig fields that change no byte of a data set


def key_view(data: DataConfig) -> DataConfig:
    """`data` with the fields that change no byte (NOT_IDENTITY) at their defaults: what the
    study hashes into a data set's directory name, so that e.g. another worker count reuses
    the data set (and every directory keyed before this rule keeps its name)."""
    return dataclasses.replace(data, **{f.name: f.default for f in dataclasses.fields(data)
                                        if f.name in NOT_IDENTITY})


def _data_identity(data: dict[str, Any]) -> dict[str, Any]:
    """`data` less what changes no byte: NOT_IDENTITY, the run's path, key-neutral fields at
    their defaults, and the share settings of a feature that is off."""
    unused = {"planner", *(["branch_small"] if branch_count(data) == 1 else []),
              *([] if data.get("planner_trajectories") else ["planner_epsilon"])}
    return {k: v for k, v in data.items() if k not in NOT_IDENTITY and k not in unused
            and not (k in NEUTRAL_DATA_DEFAULTS and v == NEUTRAL_DATA_DEFAULTS[k])}


def identity(config: dict[str, Any]) -> dict[str, Any]:
    """The part of a collection config that decides the bytes (used for resume and verify).

    Worker count and output path do not change a single byte (shards are seed-pure), and the
    randomization ranges matter only when DR is on. A key-neutral data field at its default
    is left out (so every data set keeps its ID); a planner-driven collection's run enters
    through its `planner` section (checkpoint sha256 and planning settings), not its path,
    so a different run never resumes into the directory and a moved one still does.
    """
    data = _data_identity(config["data"])
    view = {"sim": config["sim"], "data": data,
            "randomization": config["randomization"] if randomized(config) else None}
    if config.get("planner") is not None:
        view["planner"] = {k: v for k, v in config["planner"].items() if k != "run"}
    return view


def randomized(config: dict[str, Any]) -> bool:
    """Whether a collection config randomizes: `data.dr`, or a `randomization.level` above
    none (RandomizationConfig.applied; the level is recorded only when set)."""
    return bool(config["data"]["dr"]) or \
        config["randomization"].get("level", "none") != "none"


def config_id(config: dict[str, Any]) -> str:
    """Short hash of `identity(config)`."""
    return config_hash(identity(config))


def collection_config(sim: SimConfig, randomization: RandomizationConfig,
                      data: DataConfig) -> dict[str, Any]:
    """The manifest's `config` section as plain JSON (key-neutral fields at their default
    left out: `recorded`)."""
    return {"sim": recorded(sim), "randomization": recorded(randomization),
            "data": recorded(data)}


def recorded(section: Any) -> dict[str, Any]:
    """A config dataclass as plain JSON without its key-neutral fields at their defaults: a
    field added later is written down only where it changes something."""
    return json.loads(json.dumps({
        f.name: getattr(section, f.name) for f in dataclasses.fields(section)
        if not (f.metadata.get("key_neutral") and getattr(section, f.name) == f.default)}))


def check_config_match(manifest: dict[str, Any], config: dict[str, Any], where: Path) -> None:
    """UserError unless `config` would produce the same bytes as the one in `manifest`."""
    old, new = identity(manifest["config"]), identity(config)
    if old == new:
        return
    sections = [*new, *(sec for sec in old if sec not in new)]
    old, new = ({sec: view.get(sec) or {} for sec in sections} for view in (old, new))
    diffs = [f"{sec}.{k}: {old[sec].get(k)!r} -> {new[sec].get(k)!r}"
             for sec in sections for k in sorted(set(old[sec]) | set(new[sec]))
             if old[sec].get(k) != new[sec].get(k)]
    raise UserError(f"{where} was collected with a different config ({'; '.join(diffs)}); "
                    "use the same flags to --resume, or a new --out")
