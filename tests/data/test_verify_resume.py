"""Crash safety: SIGKILL in the middle of a shard, --resume, corrupted shards, verify."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

from ropelab.cli import main
from ropelab.data.collect import collect
from ropelab.data.verify import verify
from ropelab.utils.io import read_json


def test_resume_after_sigkill_mid_shard_equals_uninterrupted(tiny_dataset, tmp_path, tiny_flags,
                                                             shard_files, cli):
    """A real process to SIGKILL; the resume runs in this one."""
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "ropelab", "collect", "--out", str(out), *tiny_flags]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            # kill once a shard is finished and the next one is being written
            done = (out / "manifest.json").is_file() and \
                read_json(out / "manifest.json")["splits"]["train"]["shards"]
            if done and list(out.glob("*/.shard_*.tmp")):
                os.kill(proc.pid, signal.SIGKILL)
                break
            time.sleep(0.005)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL, "collection ended before it could be killed"
    assert not read_json(out / "manifest.json")["complete"]
    assert verify(out)  # incomplete: verify says so
    code, stdout, err = cli(*cmd[3:], "--resume")
    assert code == 0, err
    assert "already done" in stdout
    assert verify(out) == []
    assert not list(out.glob("*/.shard_*.tmp"))
    assert shard_files(out) == shard_files(tiny_dataset)
    assert read_json(out / "manifest.json")["splits"] == \
        read_json(tiny_dataset / "manifest.json")["splits"]


def test_verify_names_a_corrupted_shard_and_resume_repairs_it(tiny_dataset, tmp_path, capsys,
                                                              tiny_config, shard_files,
                                                              flip_byte):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    bad = copy / "train" / "shard_00001" / "obs.npy"
    flip_byte(bad)
    problems = verify(copy)
    assert len(problems) == 1 and str(bad) in problems[0] and "checksum" in problems[0]
    assert main(["verify", str(copy)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shard_00001/obs.npy" in err[0]
    collect(tiny_config(), copy, resume=True)  # re-does exactly the corrupted shard
    assert verify(copy) == []
    assert shard_files(copy) == shard_files(tiny_dataset)


def test_verify_catches_wrong_shape_and_missing_file(tiny_dataset, tmp_path):
    import numpy as np

    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    np.save(copy / "test" / "shard_00000" / "actions.npy", np.zeros((4, 5, 3), np.float32))
    (copy / "train" / "shard_00002" / "links.npy").unlink()
    problems = " | ".join(verify(copy))
    assert "test/shard_00000/actions.npy: float32[4, 5, 3], expected float32[4, 5, 4]" in problems
    assert "train/shard_00002/links.npy: missing" in problems


def test_resume_of_a_complete_data_set_does_nothing(tiny_dataset, tmp_path, tiny_config,
                                                    shard_files):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    before = shard_files(copy)
    collect(tiny_config(workers=2), copy, resume=True)  # worker count may differ
    assert shard_files(copy) == before and verify(copy) == []


def test_resume_adopts_finished_shards_missing_from_the_manifest(tiny_dataset, tmp_path,
                                                                 tiny_config):
    """Killed between a shard's rename and the manifest update, or shards copied in from
    another machine: --resume checks their shard.json checksums and keeps them."""
    import json

    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    manifest = read_json(copy / "manifest.json")
    manifest["splits"]["train"]["shards"] = manifest["splits"]["train"]["shards"][:1]
    manifest["complete"] = False
    (copy / "manifest.json").write_text(json.dumps(manifest))
    kept = copy / "train" / "shard_00002" / "obs.npy"
    stamp = kept.stat().st_mtime_ns
    collect(tiny_config(), copy, resume=True)
    assert kept.stat().st_mtime_ns == stamp  # adopted, not re-collected
    assert verify(copy) == []
    assert read_json(copy / "manifest.json")["splits"] == \
        read_json(tiny_dataset / "manifest.json")["splits"]
