"""utils.heap.keep_freed_memory: a training-like step stops page-faulting its activations in."""

from __future__ import annotations

import subprocess
import sys

import pytest

# A conv forward/backward whose activations (32 MiB each) are allocated and freed every step;
# prints the minor page faults of 5 steps after 3 warm-up steps, first with glibc's defaults,
# then (one interpreter: the setting applies to the allocations made after it) with
# keep_freed_memory().
PROBE = """
import resource, torch
from ropelab.utils.heap import keep_freed_memory
conv = torch.nn.Conv2d(3, 64, 3, padding=1)
x = torch.rand(32, 3, 64, 64)
def faults():
    for _ in range(3):
        conv(x).sum().backward()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(5):
        conv(x).sum().backward()
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
default = faults()
assert keep_freed_memory()
print(default, faults())
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keep_freed_memory_stops_refaulting_activations() -> None:
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         check=True)
    default, keep = map(int, out.stdout.split()[-2:])
    assert default > 5 * (32 << 20) // 4096  # glibc: a fresh mmap per block, every step
    assert keep * 10 < default  # blocks reused from the heap (measured: ~160,000 vs 0-8,000)
