"""The run directory's bookkeeping: what makes one command rerun a run, and resume safe.

RUN/config.yaml is the resolved Config; RUN/run.json records the method, git revision, package
versions, seeds and the SHA-256 of the data set's manifest. Resuming compares the new request
with both, so a run never silently continues under another method, config or data set.
"""

from __future__ import annotations

import hashlib
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from ropelab.config import Config, load_config, save_config, to_dict
from ropelab.data.layout import MANIFEST
from ropelab.data.sim_version import check_simulator, simulator_record
from ropelab.train.checkpoint import checkpoint_path, resolve
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json, write_json

# Config fields that may change on --resume: more epochs, and knobs that do not change results.
RESUMABLE_FIELDS = {("train", "epochs"), ("train", "num_workers"), ("train", "figure_every")}
# Sections whose values shape training (sim/eval/plan sections are read by other stages).
TRAINING_SECTIONS = ("model", "train")
PACKAGES = ("ropelab", "torch", "numpy", "mujoco", "gymnasium")


def manifest_hash(data_dir: Path) -> str:
    """SHA-256 of DIR/manifest.json: names the data set a run was trained on."""
    path = Path(data_dir) / MANIFEST
    if not path.is_file():
        raise UserError(f"{data_dir} is not a ropelab data set (no {MANIFEST}); "
                        "collect one with: ropelab collect --out DIR")
    return hashlib.sha256(path.read_bytes()).hexdigest()


def git_revision() -> str | None:
    """`git rev-parse HEAD` of the source tree, or None outside a git checkout."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def package_versions() -> dict[str, str]:
    """Versions of the packages a result depends on (missing ones are left out)."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def check_run_simulator(run: Path, allow: bool = False) -> None:
    """`check_simulator` for a run: its model learned the physics of the MuJoCo release
    it was trained under, so planning it in another release is a mismatch too."""
    run_json = Path(run) / "run.json"
    if run_json.is_file():
        check_simulator(read_json(run_json), run_json, allow)


def check_fresh(out: Path) -> None:
    """A new run must not overwrite a trained one."""
    if resolve(out, "best", required=False) is not None:
        raise UserError(f"{out} already holds a trained run; pass --resume to continue it "
                        "or choose another --out")


def _diff(new: dict[str, Any], old: dict[str, Any]) -> list[str]:
    diffs = []
    for section in TRAINING_SECTIONS:
        for key in sorted(set(new.get(section, {})) | set(old.get(section, {}))):
            if (section, key) in RESUMABLE_FIELDS:
                continue
            a, b = new.get(section, {}).get(key), old.get(section, {}).get(key)
            if a != b:
                diffs.append(f"{section}.{key}={a!r} (run has {b!r})")
    return diffs


def check_resume(cfg: Config, out: Path, data_hash: str) -> None:
    """Resume only the same method, training config and data set; UserError otherwise."""
    if not checkpoint_path(out, "last").is_file():
        raise UserError(f"--resume: {out} has no checkpoints/last.pt to resume from")
    saved_cfg = out / "config.yaml"
    if not saved_cfg.is_file():
        raise UserError(f"--resume: {out} has no config.yaml; it is not a ropelab run")
    old = to_dict(load_config(saved_cfg))
    if cfg.model.method != old["model"]["method"]:
        raise UserError(f"--resume: {out} is a {old['model']['method']!r} run, not "
                        f"{cfg.model.method!r}; choose another --out")
    diffs = _diff(to_dict(cfg), old)
    if diffs:
        raise UserError(f"--resume: config differs from the run's: {'; '.join(diffs)}; "
                        f"resume with --config {saved_cfg} --resume")
    run_json = out / "run.json"
    if run_json.is_file() and read_json(run_json).get("data_manifest_sha256") != data_hash:
        raise UserError(f"--resume: {out} was trained on another data set (manifest hash "
                        "differs); pass the same --data")


def write_run_files(cfg: Config, out: Path, data_dir: Path, data_hash: str,
                    extra: dict[str, Any], resumed: bool) -> None:
    """Write config.yaml and run.json (on resume, keep the first start time, count resumes)."""
    save_config(cfg, out / "config.yaml")
    old = read_json(out / "run.json") if resumed and (out / "run.json").is_file() else {}
    manifest = read_json(Path(data_dir) / MANIFEST)
    data_seed = manifest.get("config", {}).get("data", {}).get("seed")
    write_json(out / "run.json", {
        "method": cfg.model.method,
        "git_revision": git_revision(),
        "versions": package_versions(),
        "simulator": simulator_record(manifest["config"]["sim"]),
        "seeds": {"train": cfg.train.seed, "data": data_seed, **extra.pop("seeds", {})},
        "data_dir": str(Path(data_dir).resolve()),
        "data_manifest_sha256": data_hash,
        "command": sys.argv,
        "started": old.get("started", time.strftime("%Y-%m-%dT%H:%M:%S")),
        "resumes": old.get("resumes", 0) + 1 if old else 0,
        **extra,
    })
