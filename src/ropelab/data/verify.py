"""`ropelab verify DIR`: check every shard against the manifest and name what is wrong.

Checks, per split: the manifest parses and has the expected format; the collection finished;
every planned shard is listed and present; each shard's files (the branch, mask and planner
files included where the config has them) exist with the shapes and dtypes the config implies
(packed masks also with no bit past the image's last column), match their manifest
checksums, and were made with the data set's config (`config_id`, also recorded in the
shard's own shard.json) from its split's seed stream (data/splits.py); the counts add up; the splits are those the config collects (a val or confirm split where its
`data.*_trajectories` is set, none elsewhere).
"""

from __future__ import annotations

from pathlib import Path

from ropelab.config import DataConfig, from_dict
from ropelab.data.collect import shard_seed, split_sizes
from ropelab.data.identity import config_id
from ropelab.data.layout import MANIFEST, read_manifest
from ropelab.data.shards import check_shard
from ropelab.utils.errors import UserError


def verify(root: Path) -> list[str]:
    """Readable problems with data set `root` (empty list = every shard is intact)."""
    root = Path(root)
    try:
        manifest = read_manifest(root)
    except UserError as e:
        return [str(e)]
    try:
        return _check(root, manifest)
    except (KeyError, TypeError, AttributeError, UserError) as e:
        return [f"{root / MANIFEST}: malformed manifest ({type(e).__name__}: {e})"]


def _check(root: Path, manifest: dict) -> list[str]:
    problems = []
    if config_id(manifest["config"]) != manifest["config_id"]:
        problems.append(f"{root / MANIFEST}: config does not match its config_id")
    if not manifest.get("complete"):
        problems.append(f"{root}: collection incomplete; finish it with `ropelab collect "
                        "--resume` and the same flags")
    data = from_dict(DataConfig, manifest["config"]["data"], "manifest config.data")
    planned = [name for name, _ in split_sizes(data)]
    if sorted(manifest["splits"]) != sorted(planned):
        problems.append(f"{root / MANIFEST}: splits {sorted(manifest['splits'])}, but "
                        f"its config collects {sorted(planned)}")
    for split in [name for name in planned if name in manifest["splits"]]:
        info = manifest["splits"][split]
        shards = info["shards"]
        indices = sorted(e["index"] for e in shards)
        missing = sorted(set(range(info["planned_shards"])) - set(indices))
        if missing:
            problems.append(f"{root / split}: shard(s) {missing} not finished")
        if len(indices) != len(set(indices)):
            problems.append(f"{root / split}: duplicate shard entries in the manifest")
        n = sum(e["trajectories"] for e in shards)
        if not missing and n != manifest["counts"][split]["trajectories"]:
            problems.append(f"{root / split}: shards hold {n} trajectories, manifest counts "
                            f"{manifest['counts'][split]['trajectories']}")
        for entry in shards:
            problems += check_shard(root / split / entry["name"], entry, manifest)
            if entry.get("seed") != shard_seed(data.seed, split, entry["index"]):
                problems.append(f"{root / split / entry['name']}: seed {entry.get('seed')} is "
                                f"not split {split!r}'s stream (data/splits.py)")
        listed = {e["name"] for e in shards}
        for extra in sorted((root / split).glob("shard_*")):
            if extra.name not in listed:
                problems.append(f"{extra}: not in the manifest")
    return problems
