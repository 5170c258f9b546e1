"""Keep freed memory in the process heap instead of handing it back to the OS (glibc).

Why: glibc serves every allocation above its mmap threshold (32 MiB at most) with a fresh
`mmap` and gives it back with `munmap` when it is freed. A CPU training step allocates and
frees hundreds of MB of activations (one bf16 activation of 256 frames x 64 channels x 32 x 32
is 33 MB), so every step the kernel maps, zeroes and page-faults all of it in again. With
mmap off (M_MMAP_MAX = 0) and trimming off (M_TRIM_THRESHOLD = -1) freed blocks stay in the
heap and are reused (bench/bench_train.py; docs/benchmarks.md, "Training throughput"). This is what
jemalloc or tcmalloc would do, without LD_PRELOAD. The price: the process keeps its peak
resident memory until it exits, so only long-running, allocation-heavy work (the trainer)
calls this. Computation is unchanged, bit for bit.
"""

from __future__ import annotations

import ctypes
import functools

# mallopt parameters, from glibc's <malloc.h>
M_TRIM_THRESHOLD, M_MMAP_MAX = -1, -4


@functools.cache
def keep_freed_memory() -> bool:
    """Turn glibc's mmap and heap trimming off for this process; False where not glibc.

    Idempotent (cached): the setting is process-wide and cannot be scoped.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (macOS, musl): leave the allocator alone
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, -1))
