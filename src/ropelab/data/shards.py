"""Writing a shard atomically and verifying one against its manifest entry.

A shard is a directory: it is written under a temporary name, read back and compared with the
arrays it came from, fsynced and renamed, so a shard under its final name is complete and
correct (data/layout.py names its files); `check_shard` is what `verify` and `--resume` ask.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.data.layout import (ARRAYS, BRANCH_ARRAYS, DR_FILE, GOALS_FILE, MASK_ARRAYS,
                                 PLANNER_ARRAYS, PLANNER_POLICY, SHARD_META, expected_shapes,
                                 planner_driven, shard_files)
from ropelab.utils.io import fsync_path, read_json, sha256_file, write_json

TMP_PREFIX = "."  # temporary shard dirs are ".shard_00000.<random>.tmp"
TMP_SUFFIX = ".tmp"


def make_temp_shard(split_dir: Path, name: str) -> Path:
    """Create the temporary directory a shard is written into before its rename."""
    split_dir.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{name}.", suffix=TMP_SUFFIX,
                                 dir=split_dir))


def remove_temp_shards(split_dir: Path) -> None:
    """Delete leftovers of interrupted shard writes."""
    for tmp in split_dir.glob(f"{TMP_PREFIX}shard_*{TMP_SUFFIX}"):
        shutil.rmtree(tmp, ignore_errors=True)


def write_shard(tmp: Path, final: Path, arrays: dict[str, np.ndarray], dr: list | None,
                entry: dict[str, Any], goals: list | None = None) -> dict[str, Any]:
    """Write a shard into `tmp`, verify it, fsync it and rename it onto `final`.

    `arrays`: ARRAYS and any of BRANCH_ARRAYS, MASK_ARRAYS and PLANNER_ARRAYS, written in
    that order;
    `goals`: a planner-driven shard's goals.json list (None: no such file). `entry` is the
    shard's manifest entry without checksums; the returned entry has them. Verification
    re-opens every file and compares it with the array it came from, so a shard that
    reaches its final name is known to be complete and correct.
    """
    sha = {}
    order = (*ARRAYS, *BRANCH_ARRAYS, *MASK_ARRAYS, *PLANNER_ARRAYS)
    for name in [n for n in order if n in arrays]:
        path = tmp / f"{name}.npy"
        with open(path, "wb") as f:
            np.save(f, arrays[name], allow_pickle=False)
            f.flush()
            os.fsync(f.fileno())
        back = np.load(path, mmap_mode="r", allow_pickle=False)
        if back.shape != arrays[name].shape or back.dtype != arrays[name].dtype or \
                not np.array_equal(back, arrays[name]):
            raise OSError(f"shard file {path} did not read back as written")
        sha[path.name] = sha256_file(path)
    dr_path = tmp / DR_FILE
    write_json(dr_path, dr)
    sha[DR_FILE] = sha256_file(dr_path)
    if goals is not None:
        write_json(tmp / GOALS_FILE, goals)
        sha[GOALS_FILE] = sha256_file(tmp / GOALS_FILE)
    entry = {**entry, "sha256": sha}
    write_json(tmp / SHARD_META, entry)
    fsync_path(tmp)
    if final.exists():  # a stale copy (e.g. not in the manifest): replace it
        shutil.rmtree(final)
    os.replace(tmp, final)
    fsync_path(final.parent)
    return entry


def check_shard(path: Path, entry: dict[str, Any], manifest: dict[str, Any]) -> list[str]:
    """Problems with the shard at `path` against its manifest `entry` (empty = good)."""
    if not path.is_dir():
        return [f"{path}: missing"]
    problems = []
    if entry.get("config_id") != manifest.get("config_id"):
        problems.append(f"{path}: made with config {entry.get('config_id')}, "
                        f"data set has {manifest.get('config_id')}")
    meta_path = path / SHARD_META
    try:
        meta = read_json(meta_path)
    except (OSError, json.JSONDecodeError):
        meta = None
    if not isinstance(meta, dict):
        problems.append(f"{meta_path}: missing or unreadable")
    elif meta.get("config_id") != entry.get("config_id") or meta.get("sha256") != \
            entry.get("sha256"):
        problems.append(f"{meta_path}: disagrees with the manifest entry of {path.name}")
    planner = planner_driven(manifest["config"]["data"], path.parent.name, entry["index"])
    if planner != (entry.get("policy") == PLANNER_POLICY):
        problems.append(f"{path}: {'not ' if planner else ''}planner-driven in the manifest's "
                        f"config, but its entry says policy {entry.get('policy')!r}")
    shapes = expected_shapes(manifest, entry["trajectories"], planner)
    files = shard_files(manifest, planner)
    for fname in sorted(set(entry.get("sha256", {})) - set(files)):
        problems.append(f"{path / fname}: listed in the entry, but not a file of this shard")
    for fname in files:
        file = path / fname
        if not file.is_file():
            problems.append(f"{file}: missing")
            continue
        if fname.endswith(".npy"):
            try:
                arr = np.load(file, mmap_mode="r", allow_pickle=False)
            except (OSError, ValueError) as e:
                problems.append(f"{file}: unreadable .npy ({e})")
                continue
            if fname in shapes:
                shape, dtype = shapes[fname]
                if arr.shape != shape or arr.dtype != np.dtype(dtype):
                    problems.append(f"{file}: {arr.dtype}{list(arr.shape)}, "
                                    f"expected {dtype}{list(shape)}")
            if fname == "masks.npy" and fname in shapes and arr.shape == shapes[fname][0]:
                problems += _mask_padding(file, arr, manifest["image_size"])
            elif fname == "states.npy" and (arr.dtype != np.float64 or
                                            arr.shape[:2] != shapes["obs.npy"][0][:2]):
                problems.append(f"{file}: {arr.dtype}{list(arr.shape)}, expected float64 "
                                f"[{entry['trajectories']}, {manifest['length'] + 1}, S]")
        if sha256_file(file) != entry.get("sha256", {}).get(fname):
            problems.append(f"{file}: checksum mismatch (corrupted or modified)")
    return problems


def _mask_padding(file: Path, packed: np.ndarray, width: int) -> list[str]:
    """A problem if packed masks set a bit past the image's last column (the padding of a
    width that is not a multiple of 8, which `np.packbits` leaves zero)."""
    if width % 8 == 0 or not packed.size:
        return []
    padding = 0xFF >> (width % 8)  # big-endian: the low bits of the last byte are past the row
    if np.any(packed[..., -1] & padding):
        return [f"{file}: mask bits set past column {width} (not a packed {width}-pixel mask)"]
    return []
