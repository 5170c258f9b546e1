"""bench/gpu_check.sh at a tiny size on the CPU: every number is there, the resume is exact."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "bench" / "gpu_check.sh"
METHODS = ("ours", "cfm", "visual_forward", "autoencoder", "planet")


def _run(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHON": sys.executable}  # the interpreter running the tests
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True,
                          env=env, timeout=300)


def test_tiny_cpu_run_reports_every_number_and_an_exact_resume(tmp_path):
    out = tmp_path / "gpu_check.json"
    # the smallest run that takes every path: two windows (the median), a warm-up, one step
    # before and one after the resume's checkpoint
    done = _run("--device", "cpu", "--steps", "1", "--windows", "2", "--warmup", "1",
                "--batch", "4", "--resume-steps", "1", "--out", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    report = json.loads(out.read_text())
    assert report["batch"] == 4 and "synthetic" in report["data"]["throughput"]
    assert "collected" in report["data"]["resume"]
    assert list(report["throughput"]) == list(METHODS)
    for method, r in report["throughput"].items():
        assert r["transitions_per_s"] > 0 and math.isfinite(r["transitions_per_s"]), method
        assert r["transitions_per_step"] == (10 if method == "planet" else 4)  # batch_rows
        # the projections are the rate's, to rounding
        assert r["epoch_s"] == pytest.approx(200_000 / r["transitions_per_s"], rel=1e-9)
        assert r["projected_30_epochs_s"] == pytest.approx(30 * r["epoch_s"], rel=1e-9)
    assert len(report["throughput"]["ours"]["windows"]) == 2
    goal = report["goal"]
    assert goal["method"] == "ours" and goal["passed"] == (goal["epoch_s"] <= 20.0)
    resume = report["resume"]
    assert resume["passed"] and resume["bit_equal"] and resume["repeat_bit_equal"]
    assert (resume["steps_before"], resume["steps_after"], resume["steps_straight"]) == (1, 1, 2)
    assert "resume: 1 steps, checkpoint, resume 1 more" in done.stdout
    assert "goal: <= 20 s per 200,000-transition epoch" in done.stdout


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the refusal without CUDA")
def test_cuda_without_a_gpu_is_one_line_and_exit_2():
    done = _run("--device", "cuda")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "gpu_check: --device cuda asked for CUDA, but torch sees no CUDA device"]
