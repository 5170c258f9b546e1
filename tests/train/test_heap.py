"""utils.heap.keep_freed_memory: a training-like step stops page-faulting its activations in."""

from __future__ import annotations

import subprocess
import sys

import pytest

# A conv forward/backward whose activations (32 MiB each) are allocated and freed every step;
# prints the minor page faults of 5 steps after 3 warm-up steps.
PROBE = """
import resource, sys, torch
from ropelab.utils.heap import keep_freed_memory
if sys.argv[1] == "keep":
    assert keep_freed_memory()
conv = torch.nn.Conv2d(3, 64, 3, padding=1)
x = torch.rand(32, 3, 64, 64)
def step():
    conv(x).sum().backward()
for _ in range(3):
    step()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):
    step()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", PROBE, mode], capture_output=True, text=True,
                         check=True)
    return int(out.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keep_freed_memory_stops_refaulting_activations() -> None:
    default, keep = _faults("default"), _faults("keep")
    assert default > 5 * (32 << 20) // 4096  # glibc: a fresh mmap per block, every step
    assert keep * 10 < default  # blocks reused from the heap (measured: ~160,000 vs 0-8,000)
